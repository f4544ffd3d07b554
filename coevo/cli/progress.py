"""Progress on stderr for every long command: a Rich display on a terminal; in a pipe or
a log file, one plain line at most every ``EVERY_S`` seconds (and at each step's end),
so a log shows a run advancing without a line per tick."""

from __future__ import annotations

import sys
import time
from typing import Callable

EVERY_S = 10.0
"""Seconds between two plain progress lines of one task (a pipe or a log file)."""


def live() -> bool:
    """Whether stderr is a terminal (Rich's view of it, so ``FORCE_COLOR``/``TERM`` count)."""
    from rich.console import Console

    return Console(stderr=True).is_terminal


def plain(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def clock(seconds: float) -> str:
    """``seconds`` as ``1:02:03`` or ``2:03``."""
    s = int(max(0, seconds))
    h, m = divmod(s // 60, 60)
    return f"{h}:{m:02d}:{s % 60:02d}" if h else f"{m}:{s % 60:02d}"


class Steps:
    """Progress of a command's steps (``callback(prefix)(step, done, total)``, the
    evaluation cache's and the report's protocol): a Rich bar per step on a terminal,
    plain lines ``NAME: PREFIX STEP done/total (elapsed m:ss)`` otherwise."""

    def __init__(self, name: str, *, quiet: bool = False) -> None:
        self.name, self.quiet = name, quiet
        self._progress = None
        self._tasks: dict[str, int] = {}
        self._last: dict[str, float] = {}
        self._t0 = time.perf_counter()

    def __enter__(self) -> "Steps":
        if not self.quiet and live():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._progress = Progress(TextColumn("{task.description}"), BarColumn(bar_width=24), MofNCompleteColumn(),
                                      TextColumn("elapsed"), TimeElapsedColumn(), console=Console(stderr=True),
                                      transient=True)
            self._progress.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.stop()

    def callback(self, prefix: str = "") -> Callable[[str, int, int], None]:
        def on_progress(step: str, done: int, total: int) -> None:
            label = f"{prefix} {step}".strip()
            if self.quiet:
                return
            if self._progress is not None:
                if label not in self._tasks:
                    self._tasks[label] = self._progress.add_task(label, total=total)
                self._progress.update(self._tasks[label], completed=done, total=total)
                return
            now = time.perf_counter()
            if done in (0, total) or now - self._last.get(label, -1e9) >= EVERY_S:
                self._last[label] = now
                plain(f"{self.name}: {label} {done}/{total} (elapsed {clock(now - self._t0)})")

        return on_progress
