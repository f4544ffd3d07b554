"""``coevo train``'s progress on stderr: a Rich display on a terminal, one plain line at
most every ``progress.EVERY_S`` seconds in a pipe or a log file (and at the first and
last generation), both naming their figures: the generation's best fitness, the latest
validation score (the validated individual's g this generation), the generalist's g
(the archive's last entry) with the median distance it walked on V, control steps per
second, the elapsed time and the time left."""

from __future__ import annotations

import time
from typing import Any

from coevo.cli.progress import EVERY_S, clock, live, plain


def _fmt(x: float | None, unit: str = "") -> str:
    return "-" if x is None else f"{x:.1f}{unit}"


class Figures:
    """The figures of the run so far, updated from each generation's record."""

    def __init__(self, trainer) -> None:
        self.trainer = trainer
        self.t0 = time.perf_counter()
        self.steps0 = trainer.state.env_steps
        self.frac0 = trainer.fraction_done()
        self.validation: float | None = None
        self.best: float | None = None
        self.generation = trainer.state.generation

    def update(self, rec: dict[str, Any]) -> None:
        self.generation, self.best = rec["generation"], rec["best"]
        if rec["generalist_score"] is not None:
            self.validation = rec["generalist_score"]

    def generalist(self) -> tuple[float | None, float | None]:
        """The generalist's g and the median distance (m) it walked in its validation episodes."""
        import numpy as np

        entries = self.trainer.archive.entries
        if not entries:
            return None, None
        e = entries[-1]
        d = np.array([v for v in e.distances.values()], dtype=float)
        d = d[np.isfinite(d)]
        return e.score, (float(np.median(d)) if d.size else None)

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def steps_per_s(self) -> float:
        t = self.elapsed()
        return (self.trainer.state.env_steps - self.steps0) / t if t > 0 else 0.0

    def left(self) -> str:
        done = self.trainer.fraction_done() - self.frac0
        if done <= 0:
            return "-"
        return clock(self.elapsed() / done * max(0.0, 1.0 - self.trainer.fraction_done()))

    def line(self) -> str:
        g, dist = self.generalist()
        return (f"gen {self.generation}  best {_fmt(self.best)}  latest validation {_fmt(self.validation)}  "
                f"generalist g {_fmt(g)} (median {_fmt(dist, ' m')})  archive {len(self.trainer.archive.entries)}  "
                f"{self.steps_per_s():,.0f} steps/s  elapsed {clock(self.elapsed())}  left {self.left()}")


def run_with_progress(trainer, quiet: bool, tracking=None) -> str:
    """``trainer.run`` with the progress display (module docstring); the stop reason."""
    def track(tr, rec) -> None:
        if tracking is not None:
            tracking.log(rec)

    if quiet:
        return trainer.run(on_generation=track)
    fig = Figures(trainer)
    if not live():
        last = [-1e9]

        def on_line(tr, rec) -> None:
            track(tr, rec)
            fig.update(rec)
            now = time.perf_counter()
            if now - last[0] >= EVERY_S or tr.budget_reason() is not None:
                last[0] = now
                plain(fig.line())

        return trainer.run(on_line)
    return _rich(trainer, fig, track)


def _rich(trainer, fig: Figures, track) -> str:
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    console = Console(stderr=True)
    if console.width >= 130:
        figures = ("best {task.fields[best]:>7}  latest validation {task.fields[val]:>7}  generalist g "
                   "{task.fields[g]:>7} ({task.fields[dist]})  archive {task.fields[arch]}")
        columns = [TextColumn("gen {task.fields[gen]}"), BarColumn(bar_width=20), TextColumn(figures),
                   TextColumn("{task.fields[sps]} steps/s"), TextColumn("elapsed"), TimeElapsedColumn(),
                   TextColumn("left"), TimeRemainingColumn()]
    else:  # 80 columns: short labels, said once; time left kept
        console.print("val: the latest validation score, g: the generalist's (the archive's last entry) "
                      "and the median distance it walked", highlight=False)
        figures = "best {task.fields[best]} val {task.fields[val]} g {task.fields[g]} {task.fields[dist]}"
        columns = [TextColumn("gen {task.fields[gen]}"), BarColumn(bar_width=6), TextColumn(figures),
                   TextColumn("{task.fields[sps]}/s"), TextColumn("left"), TimeRemainingColumn()]

    def fields() -> dict[str, Any]:
        g, dist = fig.generalist()
        return dict(gen=fig.generation, best=_fmt(fig.best), val=_fmt(fig.validation), g=_fmt(g),
                    dist=_fmt(dist, " m"), arch=len(trainer.archive.entries), sps=f"{fig.steps_per_s():,.0f}")

    with Progress(*columns, console=console, transient=False) as progress:
        task = progress.add_task("train", total=1000, completed=int(1000 * trainer.fraction_done()), **fields())

        def on_generation(tr, rec) -> None:
            track(tr, rec)
            fig.update(rec)
            progress.update(task, completed=int(1000 * tr.fraction_done()), **fields())

        return trainer.run(on_generation)
