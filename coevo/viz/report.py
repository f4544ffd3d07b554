"""A run's report (``coevo report``): PNG figures and one Markdown page.

``build_report(run_dir, out_dir)`` writes into ``out_dir``:

- ``fitness.png``: best, mean and median fitness per generation, the best marked
  by the training environment's type; the generalist score g and the archive
  additions below (``plots.fitness_figure``);
- ``morphology.png``: the 16 leg parameters of the archive entries over the
  generations (``plots.morphology_figure``);
- ``scores.png``: the generalist's score per environment as heatmaps over the
  terrain parameters, train and test suites side by side, flat alongside
  (``plots.scores_figure``);
- ``body.png``: the generalist's body, two views (``scene.body_picture``);
- ``evaluation.json``: the cached evaluation results (below);
- ``report.md``: the page, embedding the figures, with the run's settings, the
  generalist's body and its score per environment.

**Where scores come from.** An environment of the run's validation set V (the
train suite by default) is scored by the archive entry's own per-environment
``scores`` (what the run measured: validation seeds, return − penalty). The
other environments of the test suite (and of the train suite, with
``evaluate_suites=("train", "test")``) are scored by evaluation: ``coevo.evaluation.suite.score_entry`` with the seeds ``coevo
evaluate`` uses (so the numbers agree with it), on worker processes. Evaluation
results are cached in ``evaluation.json``, keyed by the entry (a digest of its
morphology and weights), the env settings, the episode length and the seeds; a
second report evaluates only what is missing. An environment with no score is a
blank cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from coevo.errors import ArgumentError

from coevo.evaluation.cache import (  # noqa: F401  (re-exported for the report)
    cache_key,
    entry_digest,
    episode_seeds,
    evaluate_terrains,
    load_cache,
    save_cache,
    suite_terrains,
)
from coevo.evaluation.suite import WALKS_M

CACHE_FILE = "evaluation.json"
REPORT_FILE = "report.md"
FIGURES = {"fitness": "fitness.png", "morphology": "morphology.png", "scores": "scores.png",
           "distances": "distances.png", "body": "body.png"}
SUITE_NAMES = ("train", "test")

Progress = Callable[[str, int, int], None]
"""``progress(step, done, total)``: called as the report advances."""


# --------------------------------------------------------------------------- inputs


def spread(items: Sequence[Any], at_most: int | None) -> list[Any]:
    """At most ``at_most`` of ``items``, evenly spread over them (all if None)."""
    if at_most is None or at_most >= len(items):
        return list(items)
    if at_most <= 0:
        return []
    idx = np.unique(np.round(np.linspace(0, len(items) - 1, at_most)).astype(int))
    return [items[i] for i in idx]


# --------------------------------------------------------------------------- the report


@dataclass
class Report:
    """What ``build_report`` wrote (paths in ``out_dir``) and noticed."""

    out_dir: Path
    page: Path
    figures: dict[str, Path] = field(default_factory=dict)
    scores: dict[str, dict[str, float]] = field(default_factory=dict)  # suite -> terrain -> score
    distances: dict[str, dict[str, float]] = field(default_factory=dict)  # suite -> terrain -> distance walked, m
    sources: dict[str, str] = field(default_factory=dict)  # terrain -> "validation" | "evaluated"
    notes: list[str] = field(default_factory=list)
    evaluated: int = 0


def build_report(
    run_dir: str | Path,
    out_dir: str | Path | None = None,
    *,
    entry: str | int = "last",
    evaluate: bool = True,
    evaluate_suites: Sequence[str] = ("test",),
    workers: int = 1,
    episodes: int = 1,
    max_envs: int | None = None,
    body: bool = True,
    progress: Progress | None = None,
) -> Report:
    """Write the figures and ``report.md`` of the run in ``run_dir`` to ``out_dir``
    (default ``<run_dir>/report``); see the module docstring.

    Args:
        entry: the archive entry to report on: ``last`` (the generalist), ``best``
            or an index.
        evaluate: evaluate the environments of ``evaluate_suites`` the entry has
            no score for; False: only cached scores are used.
        evaluate_suites: the suites to evaluate (``test``; add ``train`` to fill
            the train-suite cells outside the run's V).
        workers: simulation threads for the evaluation (0: one per core).
        episodes: episodes per evaluated environment (their mean is the score).
        max_envs: evaluate at most this many environments, evenly spread over
            those missing (the others stay blank, or cached).
        body: render the body picture (needs offscreen OpenGL; a failure becomes a
            note, not an error).
        progress: ``progress(step, done, total)`` callback.
    """
    from coevo.archive import load_archive
    from coevo.morphology import DEFAULT_MORPHOLOGY
    from coevo.rundir import load_run_config
    from coevo.terrains import terrain_list
    from coevo.viz import plots

    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir / "report"
    cfg = load_run_config(run_dir)
    if episodes < 1:
        raise ArgumentError("episodes", f"must be >= 1 (got {episodes})")
    if max_envs is not None and max_envs < 0:
        raise ArgumentError("max_envs", f"must be >= 0 (got {max_envs})")
    for s in evaluate_suites:
        if s not in SUITE_NAMES:
            raise ArgumentError("evaluate_suite", f"{s!r}: unknown; known: {', '.join(SUITE_NAMES)}")
    lower, upper = cfg.morphology.lower, cfg.morphology.upper
    from coevo.rundir import read_metrics

    records = read_metrics(run_dir)
    arch, names, _ = load_archive(run_dir)
    chosen = arch.select(entry) if arch.entries else None
    out.mkdir(parents=True, exist_ok=True)
    rep = Report(out, out / REPORT_FILE)
    steps = ["fitness", "morphology", "scores", "body", "page"]

    def step(name: str) -> None:
        if progress is not None:
            progress("report", steps.index(name), len(steps))

    step("fitness")
    title = f"{run_dir.name}: {len(records)} generations"
    rep.figures["fitness"] = plots.fitness_figure(records, out / FIGURES["fitness"], title=title)

    step("morphology")
    rep.figures["morphology"] = plots.morphology_figure(
        [e.generation for e in arch.entries],
        np.array([e.morphology for e in arch.entries]).reshape(-1, len(names)),
        names, out / FIGURES["morphology"],
        last_generation=int(records[-1]["generation"]) if records else None,
        phases=[e.phase for e in arch.entries],
        lower=lower, upper=upper, default=np.asarray(DEFAULT_MORPHOLOGY),
    )

    step("scores")
    suites = {s: suite_terrains(s) for s in SUITE_NAMES}
    if chosen is not None:
        scores: dict[str, dict[str, float]] = {s: {} for s in SUITE_NAMES}
        missing: list[str] = []
        for s, ts in suites.items():
            for t in ts:
                if t in chosen.scores:
                    scores[s][t] = float(chosen.scores[t])
                    rep.sources[t] = "validation"
                elif s in evaluate_suites and t not in missing:
                    missing.append(t)
        seeds = episode_seeds(cfg.seed, episodes)
        cache_path = out / CACHE_FILE
        key = cache_key(entry_digest(chosen.morphology, chosen.weights, chosen.penalty),
                        cfg.env.env_kwargs(), cfg.env.episode_steps, seeds)
        before = load_cache(cache_path, key)
        done = before
        if evaluate:
            todo = spread([t for t in missing if t not in before], max_envs)
            done = evaluate_terrains(chosen, todo, env_kwargs=cfg.env.env_kwargs(), episode_steps=cfg.env.episode_steps,
                                     seeds=seeds, workers=workers, cache_path=cache_path, progress=progress)
            done = {**before, **done}
            rep.evaluated = len(set(done) - set(before))
        for s, ts in suites.items():
            for t in ts:
                if t in done and t not in scores[s]:
                    scores[s][t] = float(done[t]["score"])
                    rep.sources[t] = "evaluated"
        rep.scores = scores
        # distances: the validation's where the score came from it, else the evaluation's (mean over episodes)
        rep.distances = {s: {t: (chosen.distances[t] if rep.sources.get(t) == "validation" and t in chosen.distances
                                 else float(np.mean(done[t]["distances"])) if t in done else float("nan"))
                             for t in scores[s]} for s in SUITE_NAMES}
        rep.figures["distances"] = plots.scores_figure(
            [plots.score_grids(s, suites[s], rep.distances[s]) for s in SUITE_NAMES], out / FIGURES["distances"],
            title=f"archive entry {chosen.index} (generation {chosen.generation}): forward distance walked per "
                  "environment, m (blank: not known)", label="distance walked (m)",
        )
        grids = [plots.score_grids(s, suites[s], scores[s]) for s in SUITE_NAMES]
        rep.figures["scores"] = plots.scores_figure(
            grids, out / FIGURES["scores"],
            title=f"archive entry {chosen.index} (generation {chosen.generation}): score per environment "
                  "(blank: no score; hatched: not in the suite)",
        )
        for s in SUITE_NAMES:
            n = sum(1 for t in suites[s] if t not in scores[s])
            if not n:
                continue
            if not evaluate:
                why = "not evaluated (--no-evaluate; cached results are shown)"
            elif s not in evaluate_suites:
                why = f"outside the run's validation set (--evaluate-suite {s} evaluates them)"
            else:
                why = f"not evaluated (--max-envs {max_envs})"
            rep.notes.append(f"{n} of the {len(suites[s])} {s}-suite environments have no score (blank cells): {why}")
    else:
        rep.notes.append("the archive is empty (no individual validated yet): no scores and no body to show")

    step("body")
    if chosen is not None and body:
        from coevo.viz import gl

        try:
            gl.setup()
            import imageio.v3 as iio

            from coevo.viz.scene import body_picture

            iio.imwrite(out / FIGURES["body"], body_picture(chosen.morphology, width=480, height=360))
            rep.figures["body"] = out / FIGURES["body"]
        except gl.NoOffscreenGL as exc:
            rep.notes.append(f"no body picture: {exc}")

    step("page")
    train_terrains = terrain_list(cfg.training.suite, cfg.training.terrains)
    rep.page.write_text(_markdown(run_dir, cfg, records, arch, names, chosen, rep, train_terrains, suites, episodes,
                                  (lower, upper)))
    if progress is not None:
        progress("report", len(steps), len(steps))
    return rep


# --------------------------------------------------------------------------- the page




def _num(v: Any, fmt: str = ".2f") -> str:
    if v is None:
        return "–"
    v = float(v)
    if not math.isfinite(v):
        return "−∞" if v < 0 else ("∞" if v > 0 else "NaN")
    return format(v, fmt)


def _made_with(run_dir: Path) -> str:
    """The package versions of the run's first ``provenance.json`` record."""
    from coevo.rundir import read_provenance

    made = read_provenance(run_dir)
    if not made:
        return "not recorded (no provenance.json)"
    return ", ".join(f"{k} {v}" for k, v in made[0].get("versions", {}).items() if v)


def _stop_reason(run_dir: Path) -> str:
    from coevo.checkpoint import read_checkpoint
    from coevo.rundir import CHECKPOINT_FILE

    try:
        st = read_checkpoint(run_dir / CHECKPOINT_FILE).trainer
    except Exception:  # no checkpoint, or one from another version: not worth failing over
        return "unknown"
    if not st.get("finished"):
        return "in progress (or stopped before its budget)"
    return f"finished ({st['stop_reason']})" if st.get("stop_reason") else "finished"


def _mean(values: Sequence[float]) -> tuple[float, int]:
    v = np.array([x for x in values if math.isfinite(x)])
    return (float(v.mean()) if v.size else float("nan")), int(v.size)


def _markdown(run_dir, cfg, records, arch, names, chosen, rep: Report, train_terrains, suites, episodes, bounds) -> str:
    from coevo.morphology import DEFAULT_MORPHOLOGY

    from coevo.viz.style import KIND_STYLE, MARKER_SYMBOLS

    lines: list[str] = [f"# Run report: `{run_dir.name}`", ""]

    def total(k: str, running: str) -> int:  # the running total if recorded, else the sum
        if records and records[-1].get(running) is not None:
            return int(records[-1][running])
        return sum(int(r.get(k, 0)) for r in records)

    wall = sum(float(r.get("wall_s", 0.0)) for r in records)
    opt = cfg.optimizer
    lines += [
        "| | |", "|---|---|",
        f"| run directory | `{run_dir}` |",
        f"| status | {_stop_reason(run_dir)} |",
        f"| made with | {_made_with(run_dir)} |",
        f"| generations | {len(records)} (phases: {len({r.get('phase', 0) for r in records}) if records else 0}, "
        f"partitions: {len(arch.partitions)}) |",
        f"| episodes / control steps | {total('evaluations', 'total_evaluations')} / {total('env_steps', 'total_env_steps')} |",
        f"| wall time | {wall:.0f} s |",
        f"| seed | {cfg.seed} |",
        f"| optimizer | {opt.kind}" + (f", popsize {getattr(opt, 'popsize')}" if getattr(opt, "popsize", None) else "") + " |",
        f"| encoder / constraints | {cfg.encoder.kind} / {cfg.constraints.kind} |",
        f"| training environments | {len(train_terrains)} ({cfg.training.schedule} schedule) |",
        f"| episode | {cfg.env.episode_steps} control steps |",
        "",
    ]
    lines += ["## Fitness", "",
              f"![fitness per generation]({FIGURES['fitness']})", "",
              "Top: the population's best (markers by the training environment's type: "
              + ", ".join(f"{k} {MARKER_SYMBOLS.get(m, m)}" for k, (_, m) in KIND_STYLE.items())
              + "), mean and median fitness (return − penalty) per generation. Bottom: the generalist score g "
              "(mean over the validation set) where validated; stars: archive additions.", ""]
    lines += ["## Body over the generations", "",
              f"![leg parameters of the archive entries]({FIGURES['morphology']})", "",
              "The 16 leg parameters of each archive entry, held until the next one (dashed: the bounds; "
              "dotted: Gymnasium's Ant).", ""]
    if chosen is None:
        lines += ["## Generalist", "", "The archive is empty: no individual was validated yet.", ""]
    else:
        lines += ["## Generalist", "",
                  f"Archive entry {chosen.index} of {len(arch.entries)}: generation {chosen.generation}, phase "
                  f"{chosen.phase}, generalist score g = {_num(chosen.score)} over {len(chosen.scores)} validation "
                  f"environment(s), penalty {_num(chosen.penalty, '.3g')}.", ""]
        for s in SUITE_NAMES:
            m, n = _mean(list(rep.scores.get(s, {}).values()))
            label = "interpolation" if s == "train" else "extrapolation"
            lines.append(f"- {label} ({s} suite): mean score {_num(m)} over {n} of {len(suites[s])} environments")
        lines.append("")
        if "body" in rep.figures:
            lines += [f"![the generalist's body]({FIGURES['body']})", "",
                      "Upper legs red, lower legs blue; three quarters from the front left, and from above (+x to the right).", ""]
        lines += ["| parameter | value (m) | Gymnasium's Ant (m) | bounds (m) |", "|---|---:|---:|---|"]
        for k, n in enumerate(names):
            lo, hi = float(bounds[0][k]), float(bounds[1][k])
            v = float(chosen.morphology[k])
            flag = "" if lo <= v <= hi else " (out of bounds)"
            lines.append(f"| {n} | {v:.3f}{flag} | {float(DEFAULT_MORPHOLOGY[k]):.3f} | [{lo:g}, {hi:g}] |")
        lines.append("")
        if "scores" in rep.figures:
            lines += ["## Score per environment", "",
                      f"![score per environment]({FIGURES['scores']})", "",
                      "Train-suite cells come from the archive entry's validation scores (the run's V); the others "
                      f"from evaluation (`coevo evaluate`'s seeds, {episodes} episode(s) each, cached in "
                      f"`{CACHE_FILE}`). Blank: no score.", ""]
            lines += ["## Distance walked per environment", "",
                      f"![distance walked per environment]({FIGURES['distances']})", ""]
            for s in SUITE_NAMES:
                d = np.array([v for v in rep.distances.get(s, {}).values() if np.isfinite(v)])
                if d.size:
                    lines.append(f"- {s} suite: median {np.median(d):.1f} m, mean {d.mean():.1f} m, ≥ {WALKS_M:g} m on "
                                 f"{np.mean(d >= 10):.0%} of {d.size} environments")
            lines += ["", "| environment | suite | score | distance (m) | from |", "|---|---|---:|---:|---|"]
            for s in SUITE_NAMES:
                for t in suites[s]:
                    if t in rep.scores.get(s, {}):
                        lines.append(f"| `{t}` | {s} | {_num(rep.scores[s][t])} | "
                                     f"{_num(rep.distances.get(s, {}).get(t, float('nan')), '.1f')} | {rep.sources.get(t, '')} |")
            other = [t for t in chosen.scores if all(t not in suites[s] for s in SUITE_NAMES)]
            for t in other:
                lines.append(f"| `{t}` | (validation only) | {_num(chosen.scores[t])} | validation |")
            lines.append("")
    if arch.partitions:
        lines += ["## Partitions", "", "| phase | owner entry | environments |", "|---|---:|---|"]
        for p in arch.partitions:
            lines.append(f"| {p.phase} | {p.entry} | {len(p.terrains)}: " + ", ".join(f"`{t}`" for t in p.terrains) + " |")
        lines.append("")
    if rep.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in rep.notes] + [""]
    return "\n".join(lines)
