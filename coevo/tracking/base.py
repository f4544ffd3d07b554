"""The tracker interface and the thread that keeps trackers off the run's path."""

from __future__ import annotations

import math
import queue
import threading
from pathlib import Path
from typing import Any, Callable


class TrackerUnavailable(ImportError):
    """A tracker's optional dependency is missing; the message says how to install it."""


class Tracker:
    """One tracker of one run. Subclasses implement the methods."""

    @classmethod
    def check(cls) -> None:
        """Raise ``TrackerUnavailable`` (saying how to install it) if the tracker's
        dependency is missing: called before a run starts."""

    def __init__(self, run_dir: Path, config: dict[str, Any], *, first_generation: int, uri: str | None,
                 experiment: str | None = None) -> None:
        """Open the tracker for ``run_dir`` (``config``: the resolved run config as JSON;
        ``first_generation``: where this process starts, > 0 on a resume; ``uri``:
        ``--track-uri``, where the tracker sends its data, if it takes one;
        ``experiment``: ``--track-experiment``, the group of runs, if it has one)."""

    def log(self, record: dict[str, Any]) -> None:
        """One generation's metrics record."""

    def close(self) -> None:
        """Flush and close."""


def scalars(record: dict[str, Any]) -> dict[str, float]:
    """The record's finite numbers (not its flags), by name."""
    return {k: float(v) for k, v in record.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and k != "generation"}


class Tracking:
    """The run's trackers on one thread behind a queue: they are started there
    (``starters``: one callable each, returning the tracker), ``log`` returns at
    once, a tracker that raises (at its start too: a server that does not answer)
    is reported once (``warn``) and dropped, and ``close`` waits at most ``timeout``
    seconds for them to finish (the thread is a daemon: it never holds the process)."""

    def __init__(self, starters: list[Callable[[], Tracker]], warn: Callable[[str], None], timeout: float = 30.0) -> None:
        self.warn, self.timeout = warn, timeout
        self.trackers: list[Tracker] = []
        self._queue: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._serve, args=(list(starters),), name="coevo-tracking", daemon=True)
        self._thread.start()

    def log(self, record: dict[str, Any]) -> None:
        self._queue.put(("log", dict(record)))

    def close(self) -> None:
        self._queue.put(("close", None))
        self._thread.join(self.timeout)
        if self._thread.is_alive():
            self.warn(f"trackers did not finish within {self.timeout:.0f} s; the run's own files are complete")

    def _serve(self, starters: list[Callable[[], Tracker]]) -> None:
        for start in starters:
            try:
                self.trackers.append(start())
            except Exception as exc:
                self.warn(f"tracker {getattr(start, 'name', 'tracker')} did not start and is off for this run: "
                          f"{type(exc).__name__}: {_first_line(exc)}")
        while True:
            what, record = self._queue.get()
            for t in list(self.trackers):
                try:
                    t.log(record) if what == "log" else t.close()
                except Exception as exc:  # a tracker's failure is never the run's
                    self.trackers.remove(t)
                    self.warn(f"tracker {type(t).__name__} failed and is off for this run: "
                              f"{type(exc).__name__}: {_first_line(exc)}")
            if what == "close":
                return


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else "(no message)"
