"""The Markdown page of a run's report (``coevo.viz.report.build_report`` writes it
as ``report.md``, and ``coevo.viz.report_html`` turns it into ``report.html``)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from coevo.evaluation.suite import WALKS_M
from coevo.viz.report_files import CACHE_FILE, FIGURES, GRID_VIDEO, SUITE_NAMES, Report


def _num(v: Any, fmt: str = ".2f") -> str:
    if v is None:
        return "–"
    v = float(v)
    if not math.isfinite(v):
        return "−∞" if v < 0 else ("∞" if v > 0 else "NaN")
    return format(v, fmt)


def _made_with(run_dir: Path) -> str:
    """The package versions of the run's first ``provenance.json`` record."""
    from coevo.run.provenance import read_provenance

    made = read_provenance(run_dir)
    if not made:
        return "not recorded (no provenance.json)"
    return ", ".join(f"{k} {v}" for k, v in made[0].get("versions", {}).items() if v)


def _stop_reason(run_dir: Path) -> str:
    from coevo.run.checkpoint import read_checkpoint
    from coevo.run.rundir import CHECKPOINT_FILE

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


def markdown(run_dir, cfg, records, arch, names, chosen, rep: Report, train_terrains, suites, episodes, bounds) -> str:
    from coevo.body.morphology import DEFAULT_MORPHOLOGY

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
        f"| episode | {cfg.env.episode_steps} control steps"
        + (f" (validation and the evaluations here: {cfg.validation_episode_steps})" if cfg.validation_episode_steps != cfg.env.episode_steps else "")
        + " |",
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
        if "grid" in rep.figures or rep.video is not None:
            lines += ["## At a glance", ""]
            if "grid" in rep.figures:
                lines += [f"![the generalist on nine test terrains]({FIGURES['grid']})", "",
                          f"The generalist at the end of one {rep.steps}-step episode on nine test-suite "
                          "terrains, evenly spread over the suite (`coevo evaluate`'s first seed): each tile says the "
                          "distance walked and how the episode ended.", ""]
            if rep.video is not None:
                lines += [f"The same episodes as a video: [{GRID_VIDEO}]({GRID_VIDEO}).", ""]
            else:
                lines += [f"`coevo report {run_dir} --video` renders them as a video ({GRID_VIDEO}); "
                          f"`coevo render -a {run_dir} --suite test --grid 3x3 --steps 1000 -o grid.mp4` for the "
                          "study's 1000-step episode.", ""]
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
                      ("Train-suite cells come from the archive entry's validation scores (the run's V); the others "
                       if rep.steps == cfg.validation_episode_steps else
                       f"Every cell replayed in {rep.steps}-step episodes ")
                      + f"from evaluation (`coevo evaluate`'s seeds, {episodes} episode(s) each, cached in "
                      f"`{CACHE_FILE if rep.steps == cfg.validation_episode_steps else f'evaluation-{rep.steps}steps.json'}`)."
                      " Blank: no score.", ""]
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
