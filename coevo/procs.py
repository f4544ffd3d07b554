"""Process helpers: a child process that dies with its parent (`dies_with`, Linux
``prctl(PR_SET_PDEATHSIG)``), so that no process outlives its command. The
evaluation pool's workers (``coevo.evaluation.pool.die_with_parent``) and the
sweep's runs (``coevo.run.sweep``) use it.
"""

from __future__ import annotations

import ctypes
import functools
import os
import signal
from typing import Callable


def dies_with(parent_pid: int) -> Callable[[], None]:
    """A function to call in the child: be killed (SIGKILL) when ``parent_pid`` ends,
    and end now if it has already gone. libc's ``prctl`` is looked up now, in the
    parent: safe as a ``subprocess`` ``preexec_fn`` (nothing is loaded between fork
    and exec)."""
    prctl = _prctl()

    def die() -> None:
        if prctl is None:  # pragma: no cover - not Linux
            return
        prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        if os.getppid() != parent_pid:
            os._exit(1)

    return die


@functools.lru_cache(maxsize=1)
def _prctl():
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return None
