"""What ``coevo sweep`` says per run: at its start whether it is started, resumed,
extended or kept (finished, nothing to do), and at its end the generalist's g, the
median distance it walked in its validation episodes and the time it took."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer


def how(command: list[str]) -> str:
    """``started``, ``resumed``, ``extended`` (finished, its budget raised) or ``kept``
    (finished, nothing to do) for a point's ``coevo train`` command (``coevo.run.sweep.command``)."""
    if "--resume" not in command:
        return "started"
    from coevo.run.checkpoint import read_checkpoint
    from coevo.run.rundir import CHECKPOINT_FILE

    run = Path(command[command.index("--resume") + 1])
    try:
        finished = bool(read_checkpoint(run / CHECKPOINT_FILE).trainer.get("finished"))
    except (OSError, ValueError, KeyError):
        return "resumed"
    if not finished:
        return "resumed"
    return "extended" if any(a.startswith("budget.") for a in command) else "kept"


def outcome(run_dir: Path) -> str:
    """``g = …, median distance … m`` of the run's generalist, or why there is none."""
    import numpy as np

    try:
        entries = json.loads((run_dir / "archive.json").read_text()).get("entries", [])
    except (OSError, ValueError):
        return "no archive"
    if not entries:
        return "the archive is empty"
    e = entries[-1]
    d = [v for v in (e.get("distances") or {}).values() if v is not None and np.isfinite(v)]
    dist = f", median distance {np.median(d):.1f} m" if d else ""
    return f"g = {e['score']:.1f}{dist} (generation {e['generation']})"


class Status:
    """Prints a sweep's per-run lines (module docstring)."""

    def __init__(self, out: Path, commands: dict[str, list[str]]) -> None:
        self.out, self.commands = Path(out), commands
        self.t0: dict[str, float] = {}
        self.how: dict[str, str] = {}
        self.finished: list[str] = []

    def started(self, name: str, prefix: str = "") -> None:
        self.how[name] = how(self.commands[name])
        self.t0[name] = time.perf_counter()
        typer.echo(f"{name}: {prefix}{self.how[name]}")

    def done(self, name: str, code: int) -> None:
        from coevo.run.sweep import error_file

        took = time.perf_counter() - self.t0.get(name, time.perf_counter())
        if code == 0:
            self.finished.append(name)
            typer.echo(f"{name}: done ({self.how.get(name, 'run')}), {outcome(self.out / name)}, {took:.0f} s")
            return
        err = error_file(self.out, name)
        typer.echo(f"{name}: failed (exit {code}" + (f"; {err})" if err.is_file() else ")"))
