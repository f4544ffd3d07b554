"""A run directory's files and guards: the names of its files, one writer at a
time, no run written over what is not a run, and its metrics.

- `RunLock`: an exclusive ``fcntl`` lock on ``<run>/.lock`` held while a process
  writes the run; the OS drops it when that process ends (however it ends), so a
  killed run never leaves a stale lock. A second writer gets `RunLocked`.
- `check_new_run_dir`: ``--out`` may be a new or empty directory, or one holding
  only what a run that never reached its first checkpoint wrote; anything else is
  refused (it may be another run's files or unrelated data).
- `results_without_checkpoint`: a run kept without its checkpoint (as docs/ commits
  runs): its results stand, nothing can continue it, and nothing starts over it.
- `clean_stale_temp_files`: temp files of atomic writes cut by a kill.
- `metrics_line`, `read_metrics`: ``metrics.jsonl``, one record a generation.

What made a run is ``coevo.run.provenance``'s; loading a run's config and archive
entry is ``coevo.run.load``'s.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from coevo.files import open_no_follow
from coevo.run.archive import ARCHIVE_JSON, ARCHIVE_NPZ

CONFIG_FILE = "config.yaml"
METRICS_FILE = "metrics.jsonl"
CHECKPOINT_FILE = "checkpoint.npz"
LOCK_FILE = ".lock"
PROVENANCE_FILE = "provenance.json"
TENSORBOARD_DIR, MLFLOW_STORE_DIR, MLFLOW_RUN_ID_FILE = "tensorboard", "mlruns", "mlflow-run-id"
"""What the trackers (``coevo.tracking``) write into a run directory by default."""
RUN_FILES = {CONFIG_FILE, METRICS_FILE, ARCHIVE_JSON, ARCHIVE_NPZ, CHECKPOINT_FILE, PROVENANCE_FILE, LOCK_FILE,
             TENSORBOARD_DIR, MLFLOW_STORE_DIR, MLFLOW_RUN_ID_FILE,
             "MUJOCO_LOG.TXT"}  # MuJoCo's log: earlier versions of coevo let it write one there
"""What ``coevo train`` writes into a run directory before its first checkpoint."""

class RunLocked(ValueError):
    """Another process is writing this run directory (one line)."""


class RunLock:
    """``with RunLock(run_dir): ...`` holds an exclusive lock on ``run_dir/.lock``."""

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> "RunLock":
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = open_no_follow(self.path, os.O_RDWR | os.O_CREAT)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise RunLocked(f"{self.path.parent}: another coevo process is writing this run directory") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the lock
            self._fd = None

    def __enter__(self) -> "RunLock":
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()


def check_new_run_dir(run_dir: Path, what: str = "") -> None:
    """Refuse a ``run_dir`` that exists and holds anything but a fresh run's files
    (a run with a checkpoint is resumed, not started again)."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        return
    if not run_dir.is_dir():
        raise ValueError(f"{what + ' ' if what else ''}{run_dir}: not a directory")
    if (run_dir / CHECKPOINT_FILE).exists():
        raise FileExistsError(f"{what + ' ' if what else ''}{run_dir}: a run is already there; resume it instead")
    kept = results_without_checkpoint(run_dir)
    if kept is not None:
        raise FileExistsError(f"{what + ' ' if what else ''}{run_dir}: holds a run's results ({len(kept)} generations) "
                              "without its checkpoint: they can be evaluated, not continued or trained over; "
                              "choose a new or empty directory")
    other = sorted(p.name for p in run_dir.iterdir() if p.name not in RUN_FILES and not _temp_file(p.name))
    if other:
        raise FileExistsError(f"{what + ' ' if what else ''}{run_dir}: not empty and not a coevo run (holds {', '.join(other[:3])}"
                              f"{', ...' if len(other) > 3 else ''}); choose a new or empty directory")


def results_without_checkpoint(run_dir: Path) -> list[dict[str, Any]] | None:
    """The metrics records of a run whose checkpoint was written and is not there (its
    results kept without it), or None: a checkpoint is there, or there is at most what
    a run writes before its first checkpoint (``checkpoint_every`` generations)."""
    run_dir = Path(run_dir)
    if os.path.lexists(run_dir / CHECKPOINT_FILE) or not (run_dir / METRICS_FILE).is_file():
        return None
    records = read_metrics(run_dir)
    return records if len(records) > _checkpoint_every(run_dir) else None


def _checkpoint_every(run_dir: Path) -> int:
    """The run's ``checkpoint_every`` from its ``config.yaml`` (1, the default, when
    unreadable), read by the config files' guarded reader (a run copied in may be anyone's)."""
    from coevo.config.document import read_config_file

    try:
        every = read_config_file(Path(run_dir) / CONFIG_FILE).get("checkpoint_every", 1)
    except (OSError, ValueError, AttributeError):
        return 1
    return every if isinstance(every, int) and not isinstance(every, bool) and every >= 1 else 1


_TEMP = re.compile(r"^\.(?P<name>[^/]+)\.[a-z0-9_]+\.tmp$")
"""``coevo.files.atomic_write_bytes``' temp files: ``.<name>.`` + mkstemp's random characters + ``.tmp``."""


def _temp_file(name: str) -> bool:
    """Whether ``name`` is the temp file of an atomic write of one of coevo's run files
    (a user's ``.notes.tmp`` is not)."""
    m = _TEMP.match(name)
    return m is not None and (m["name"] in RUN_FILES or m["name"].startswith("evaluation-")
                              and m["name"].endswith(".json"))


def clean_stale_temp_files(run_dir: Path) -> list[str]:
    """Remove the temp files of atomic writes of run files (``.<name>.XXXXXXXX.tmp``)
    a kill left; the caller holds the run's lock, so none of them is being written."""
    removed = []
    for p in Path(run_dir).iterdir():
        if not p.is_symlink() and p.is_file() and _temp_file(p.name):
            p.unlink()
            removed.append(p.name)
    return removed


def metrics_line(record: dict[str, Any]) -> str:
    """A generation's record as its ``metrics.jsonl`` line (``append_line`` writes it)."""
    return json.dumps(record, allow_nan=True) + "\n"


METRICS_COUNTS = ("generation", "total_evaluations", "total_env_steps")
"""The counts every ``metrics.jsonl`` record holds (what ``compare`` reads of a run)."""


def read_metrics(run_dir: Path) -> list[dict[str, Any]]:
    """The run's ``metrics.jsonl`` records; a last line cut short by a kill is skipped,
    a garbled line before it is a ValueError naming the line."""
    path = Path(run_dir) / METRICS_FILE
    if not path.is_file():
        raise ValueError(f"{run_dir}: not a run directory (no {METRICS_FILE})")
    lines = path.read_text(errors="replace").splitlines()
    out = []
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except (ValueError, RecursionError):
            if k == len(lines) - 1:
                break
            raise ValueError(f"{path}: line {k + 1} is not JSON") from None
        if not isinstance(record, dict):
            raise ValueError(f"{path}: line {k + 1} is not a record (a JSON object)")
        for key in METRICS_COUNTS:
            v = record.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{path}: line {k + 1}: {key!r} must be an integer >= 0"
                                 + (" (missing)" if key not in record else f" (got {str(v)[:40]!r})"))
        out.append(record)
    return out


