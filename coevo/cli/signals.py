"""Ctrl-C (SIGINT) and SIGTERM end a long command with one line saying how to go on,
exit status 128 + the signal (130, 143), no traceback.

``stoppable`` wraps a command: while it runs, SIGINT raises ``KeyboardInterrupt`` and
SIGTERM raises ``Stopped`` in the main thread, and once one came, further ones are
ignored so that the cleanup (workers killed, files flushed, the lock released) runs
to its end. The command catches them where it knows what to say (``resume_line``);
one caught nowhere else (during setup) is a line without a hint.
"""

from __future__ import annotations

import functools
import shlex
import signal
import sys
from pathlib import Path
from typing import Any, Callable

import typer


class Stopped(BaseException):
    """SIGTERM (or another signal ``stoppable`` turns into an exception) arrived."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


STOPS = (KeyboardInterrupt, Stopped)


def signum(exc: BaseException) -> int:
    return exc.signum if isinstance(exc, Stopped) else signal.SIGINT


def describe(exc: BaseException) -> str:
    n = signum(exc)
    return "Ctrl-C (SIGINT)" if n == signal.SIGINT else signal.Signals(n).name


def exit_code(exc: BaseException) -> int:
    return 128 + signum(exc)


def stopped(exc: BaseException, line: str) -> typer.Exit:
    """Print ``stopped by <signal>: <line>`` on stderr; the ``typer.Exit`` to raise."""
    print(f"stopped by {describe(exc)}: {line}", file=sys.stderr, flush=True)
    return typer.Exit(exit_code(exc))


def _ignore_further() -> None:
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)


def _on_int(signum: int, frame: Any) -> None:
    _ignore_further()
    raise KeyboardInterrupt


def _on_term(signum: int, frame: Any) -> None:
    _ignore_further()
    raise Stopped(signum)


def stoppable(command: Callable[..., Any]) -> Callable[..., Any]:
    """``command`` with SIGINT and SIGTERM as exceptions while it runs (module docstring)."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        signal.signal(signal.SIGINT, _on_int)
        signal.signal(signal.SIGTERM, _on_term)
        try:
            return command(*args, **kwargs)
        except STOPS as exc:
            raise stopped(exc, "nothing to continue (it stopped before its work began)") from None
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    return wrapper


def resume_line(run_dir: Path, extra: list[str] | None = None) -> str:
    """What a stopped run kept and the command that continues it: ``coevo train --resume
    DIR`` after a checkpoint, else the command line as given (a start that never reached
    its first checkpoint starts again in the same ``--out``)."""
    from coevo.run.checkpoint import read_checkpoint
    from coevo.run.rundir import CHECKPOINT_FILE

    ck = Path(run_dir) / CHECKPOINT_FILE
    try:
        done = int(read_checkpoint(ck).trainer["generation"]) if ck.is_file() else 0
    except (OSError, ValueError, KeyError):
        done = 0
    if done == 0:
        return f"no generation was checkpointed yet; start again: {shlex.join(['coevo', *sys.argv[1:]])}"
    return (f"the checkpoint holds generations 0-{done - 1}; continue: "
            f"{shlex.join(['coevo', 'train', '--resume', str(run_dir), *(extra or [])])}")
