"""Run files written beside the run loop, not in its way.

Each generation appends its metrics record and, every ``checkpoint_every``
generations, writes the checkpoint (4-5 MB with xNES's matrix), each fsynced: on
this project's 2-core VM that is ~40 ms a generation of the quickstart, 7 % of its
time with two workers, during which the workers wait for the next generation's
jobs. The trainer serialises each file when the generation ends (so what is
written is that generation's state) and hands the bytes to a ``Writer``, whose one
thread writes them in the order they came: metrics before the checkpoint of the
same generation, each write atomic as before. A kill loses at most the writes
still queued (the files on disk stay a consistent earlier state, which a resume
continues); a failed write stops the writes after it and is raised by the next
``put`` or by ``close``.
"""

from __future__ import annotations

import queue
import threading
from typing import Any, Callable

DEPTH = 16
"""Writes queued at most; ``put`` waits beyond (a slow disk slows the run, never fills memory)."""


class Writer:
    """Runs ``fn(*args)`` calls on one thread, in order (module docstring)."""

    def __init__(self, depth: int = DEPTH) -> None:
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="coevo-writer", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            fn, args = item
            if self._error is None:  # after a failure, nothing later is written (the order is the point)
                try:
                    fn(*args)
                except BaseException as exc:
                    self._error = exc

    def put(self, fn: Callable[..., Any], *args: Any) -> None:
        """Queue ``fn(*args)``; raises the error of an earlier write."""
        self._raise()
        self._queue.put((fn, args))

    def close(self, raise_error: bool = True) -> None:
        """Wait until everything queued is written; then raise a write's error (if asked)."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        if raise_error:
            self._raise()

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error
