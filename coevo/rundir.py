"""A run directory's guards and provenance: one writer at a time, no run written
over what is not a run, and a record of what made it.

- `RunLock`: an exclusive ``fcntl`` lock on ``<run>/.lock`` held while a process
  writes the run; the OS drops it when that process ends (however it ends), so a
  killed run never leaves a stale lock. A second writer gets `RunLocked`.
- `check_new_run_dir`: ``--out`` may be a new or empty directory, or one holding
  only what a run that never reached its first checkpoint wrote; anything else is
  refused (it may be another run's files or unrelated data).
- `provenance`: what made a run (coevo and its git commit when run from a
  checkout, Python, the packages whose releases change results, the CPU, the
  command line, the start time); `record_provenance` appends one record per start
  or resume to ``<run>/provenance.json``; `version_changes` compares a run's
  first record with this process.
- `clean_stale_temp_files`: temp files of atomic writes cut by a kill.
"""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

LOCK_FILE = ".lock"
PROVENANCE_FILE = "provenance.json"
RUN_FILES = {"config.yaml", "metrics.jsonl", "archive.json", "archive.npz", "checkpoint.npz", PROVENANCE_FILE,
             LOCK_FILE, "MUJOCO_LOG.TXT"}
"""What ``coevo train`` writes into a run directory before its first checkpoint."""

BIT_PACKAGES = ("mujoco", "numpy", "gymnasium", "cma")
"""Packages whose releases change a run's numbers (physics, linear algebra, RNG)."""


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
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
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


def check_new_run_dir(run_dir: Path, what: str = "--out") -> None:
    """Refuse a ``run_dir`` that exists and holds anything but a fresh run's files
    (a run with a checkpoint is resumed, not started again)."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        return
    if not run_dir.is_dir():
        raise ValueError(f"{what} {run_dir}: not a directory")
    if (run_dir / "checkpoint.npz").exists():
        raise FileExistsError(f"{what} {run_dir}: a run is already there; use --resume {run_dir}")
    other = sorted(p.name for p in run_dir.iterdir() if p.name not in RUN_FILES and not _temp_file(p.name))
    if other:
        raise FileExistsError(f"{what} {run_dir}: not empty and not a coevo run (holds {', '.join(other[:3])}"
                              f"{', ...' if len(other) > 3 else ''}); choose a new or empty directory")


def _temp_file(name: str) -> bool:
    return name.startswith(".") and name.endswith(".tmp")


def clean_stale_temp_files(run_dir: Path) -> list[str]:
    """Remove the temp files of atomic writes (``.<name>.*.tmp``) a kill left; the
    caller holds the run's lock, so none of them is being written."""
    removed = []
    for p in Path(run_dir).iterdir():
        if p.is_file() and _temp_file(p.name):
            p.unlink()
            removed.append(p.name)
    return removed


def read_metrics(run_dir: Path) -> list[dict[str, Any]]:
    """The run's ``metrics.jsonl`` records; a last line cut short by a kill is skipped,
    a garbled line before it is a ValueError naming the line."""
    from coevo.trainer import METRICS_FILE

    path = Path(run_dir) / METRICS_FILE
    if not path.is_file():
        raise ValueError(f"{run_dir}: not a run directory (no {METRICS_FILE})")
    lines = path.read_text(errors="replace").splitlines()
    out = []
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except ValueError:
            if k == len(lines) - 1:
                break
            raise ValueError(f"{path}: line {k + 1} is not JSON") from None
    return out


def package_versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in ("coevo", *BIT_PACKAGES):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit() -> str | None:
    """The checkout's commit when coevo runs from a git work tree (``+dirty`` with changes)."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return (head + ("+dirty" if dirty else "")) or None


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance(argv: list[str] | None = None) -> dict[str, Any]:
    """What makes this process's runs: versions, commit, machine, command line, time."""
    return {
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": list(sys.argv if argv is None else argv),
        "versions": {**package_versions(), "python": platform.python_version()},
        "git_commit": git_commit(),
        "cpu": cpu_model(),
        "cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "platform": platform.platform(),
    }


def read_provenance(run_dir: Path) -> list[dict[str, Any]]:
    """The records of ``run_dir/provenance.json`` (first: the start), [] if none."""
    try:
        doc = json.loads((Path(run_dir) / PROVENANCE_FILE).read_text())
    except (OSError, ValueError):
        return []
    return doc if isinstance(doc, list) else []


def record_provenance(run_dir: Path, argv: list[str] | None = None) -> dict[str, Any]:
    """Append this process's `provenance` to ``run_dir/provenance.json``; returns it."""
    from coevo.archive import atomic_write_bytes

    rec = provenance(argv)
    records = read_provenance(run_dir) + [rec]
    atomic_write_bytes(Path(run_dir) / PROVENANCE_FILE, json.dumps(records, indent=1).encode())
    return rec


def version_changes(run_dir: Path) -> dict[str, tuple[str | None, str | None]]:
    """``{package: (the run's version, this process's)}`` for the `BIT_PACKAGES` whose
    version differs from the run's first record (empty: none, or no record)."""
    records = read_provenance(run_dir)
    if not records:
        return {}
    then = records[0].get("versions", {})
    now = package_versions()
    return {p: (then.get(p), now.get(p)) for p in BIT_PACKAGES if then.get(p) != now.get(p)}
