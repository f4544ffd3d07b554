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
- ``distances.png``: the same heatmaps of the forward distance walked;
- ``body.png``: the generalist's body, two views (``scene.body_picture``);
- ``grid.png``: its last state on nine test-suite terrains, labelled with the
  distance walked (``grid.still``); ``grid.mp4`` (``video``): those episodes;
- ``evaluation.json``: the cached evaluation results (below);
- ``report.md``: the page (``report_page``), embedding the figures, with the run's
  settings, the generalist's body and its score per environment;
- ``report.html``: the same page, self-contained (``report_html``).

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

from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from coevo.files import atomic_write_bytes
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
from coevo.viz.report_files import (  # noqa: F401  (CACHE_FILE, REPORT_FILE: re-exported)
    CACHE_FILE, Report, FIGURES, GRID, GRID_SUITE, GRID_VIDEO, HTML_FILE, REPORT_FILE, SUITE_NAMES,
)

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
    grid: bool = True,
    video: bool = False,
    progress: Progress | None = None,
    steps: int = 0,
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
        grid: render ``grid.png``, the entry's last state on 9 test-suite terrains
            (``coevo.viz.grid.still``; OpenGL as for ``body``).
        video: render ``grid.mp4`` too, the same episodes as a tiled video (slow:
            every frame of 9 episodes).
        progress: ``progress(step, done, total)`` callback.
        steps: control steps per episode (0: the run's validation episodes'); another
            length replays every cell (the archive's scores are for its own length),
            cached in ``evaluation-<steps>steps.json``.
    """
    from coevo.run.archive import load_archive
    from coevo.body.morphology import DEFAULT_MORPHOLOGY
    from coevo.run.load import load_run_config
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
    from coevo.run.rundir import read_metrics

    records = read_metrics(run_dir)
    arch, names, _ = load_archive(run_dir)
    chosen = arch.select(entry) if arch.entries else None
    out.mkdir(parents=True, exist_ok=True)
    rep = Report(out, out / REPORT_FILE)
    if not 0 <= steps <= 1_000_000:
        raise ArgumentError("steps", f"must be 0 (the run's) or 1..1000000 (got {steps})")
    rep.steps = steps or cfg.validation_episode_steps
    replay = rep.steps != cfg.validation_episode_steps
    steps = ["fitness", "morphology", "scores", "body", "grid", "page"]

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
                if t in chosen.scores and not replay:
                    scores[s][t] = float(chosen.scores[t])
                    rep.sources[t] = "validation"
                elif (s in evaluate_suites or replay) and t not in missing:
                    missing.append(t)
        seeds = episode_seeds(cfg.seed, episodes)
        cache_path = out / (CACHE_FILE if not replay else f"evaluation-{rep.steps}steps.json")
        key = cache_key(entry_digest(chosen.morphology, chosen.weights, chosen.penalty),
                        cfg.env.settings(), rep.steps, seeds)
        before = load_cache(cache_path, key)
        done = before
        if evaluate:
            todo = spread([t for t in missing if t not in before], max_envs)
            done = evaluate_terrains(chosen, todo, settings=cfg.env.settings(), episode_steps=rep.steps,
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
            elif s not in evaluate_suites and not replay:
                why = f"outside the run's validation set (--evaluate-suite {s} evaluates them)"
            else:
                why = f"not evaluated (--max-envs {max_envs})"
            rep.notes.append(f"{n} of the {len(suites[s])} {s}-suite environments have no score (blank cells): {why}")
    else:
        rep.notes.append("the archive is empty (no individual validated yet): no scores and no body to show")

    step("body")
    if chosen is not None and body:
        _picture(rep, "body", lambda: _body(chosen))
    step("grid")
    if chosen is not None and (grid or video):
        _pictures_of_grid(rep, chosen, cfg, grid, video)
    if replay:
        rep.notes.append(f"episodes of {rep.steps} control steps (the run validated on {cfg.validation_episode_steps}): "
                         "every cell is evaluated at that length")

    step("page")
    train_terrains = terrain_list(cfg.training.suite, cfg.training.terrains)
    from coevo.viz.report_html import write_html
    from coevo.viz.report_page import markdown

    text = markdown(run_dir, cfg, records, arch, names, chosen, rep, train_terrains, suites, episodes, (lower, upper))
    atomic_write_bytes(rep.page, text.encode())  # a link there is replaced, never written through
    rep.html = write_html(text, out, out / HTML_FILE, title=f"Run report: {run_dir.name}")
    if progress is not None:
        progress("report", len(steps), len(steps))
    return rep


def _picture(rep: Report, name: str, draw: Callable[[], Any]) -> None:
    """Write the picture ``draw()`` returns as figure ``name``; no OpenGL becomes a note."""
    from coevo.viz import gl

    try:
        gl.setup()
        import imageio.v3 as iio

        atomic_write_bytes(rep.out_dir / FIGURES[name], iio.imwrite("<bytes>", draw(), extension=".png"))
        rep.figures[name] = rep.out_dir / FIGURES[name]
    except gl.NoOffscreenGL as exc:
        rep.notes.append(f"no {name} picture: {exc}")


def _body(chosen: Any) -> Any:
    from coevo.viz.scene import body_picture

    return body_picture(chosen.morphology, width=480, height=360)


def _pictures_of_grid(rep: Report, chosen: Any, cfg: Any, still: bool, video: bool) -> None:
    """``grid.png`` and (``video``) ``grid.mp4``: the entry on ``GRID`` terrains of ``GRID_SUITE``."""
    from coevo.terrains import make_terrain
    from coevo.viz import gl, grid

    terrains = [make_terrain(t) for t in spread(suite_terrains(GRID_SUITE), GRID[0] * GRID[1])]
    kwargs = dict(seed=episode_seeds(cfg.seed, 1)[0], env_kwargs=cfg.env.settings(), max_steps=rep.steps)
    recorded = None
    if video:
        try:
            gl.setup()
            made = grid.render_grid(chosen.morphology, chosen.weights, terrains, rep.out_dir / GRID_VIDEO,
                                    grid=GRID, fast=True, **kwargs)
            rep.video, recorded = made.path, made.tiles
        except gl.NoOffscreenGL as exc:
            rep.notes.append(f"no grid video: {exc}")
    if still:  # the video's episodes, when it recorded them
        _picture(rep, "grid", lambda: grid.draw_still(chosen.morphology, recorded, terrains, grid=GRID) if recorded
                 else grid.still(chosen.morphology, chosen.weights, terrains, grid=GRID, **kwargs)[0])
