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
  or resume to ``<run>/provenance.json``, with the plugins its config uses
  (`run_plugins`; `load_run_config` refuses a run whose plugin is missing); `version_changes` compares a run's
  first record with this process.
- `clean_stale_temp_files`: temp files of atomic writes cut by a kill.
- `load_run_config`, `load_run`: a finished or running run's config and an entry
  of its archive, which ``evaluate``, ``render``, ``compare`` and ``report`` start from.
"""

from __future__ import annotations

import json
import os
import platform
import re
import sys
from datetime import datetime, timezone
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coevo.archive import ARCHIVE_JSON, ARCHIVE_NPZ

if TYPE_CHECKING:
    from coevo.config import RunConfig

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

BIT_PACKAGES = ("mujoco", "numpy", "gymnasium", "cma")
"""Packages whose releases change a run's numbers (physics, linear algebra, RNG)."""


class RunLocked(ValueError):
    """Another process is writing this run directory (one line)."""


class LinkRefused(ValueError):
    """A run file is a symbolic link: coevo never writes through one (one line)."""


def open_no_follow(path: Path, flags: int, mode: int = 0o644) -> int:
    """``os.open(path, flags | O_NOFOLLOW)``: a file descriptor of ``path`` itself,
    never of what a symbolic link there points to (`LinkRefused` naming the file)."""
    try:
        return os.open(path, flags | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), mode)
    except OSError as exc:
        if os.path.islink(path):
            raise LinkRefused(f"{path}: a symbolic link; coevo writes its files in place, never through a link "
                              "(remove the link)") from None
        raise exc from None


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


def load_run_config(run_dir: Path, overrides: list[str] | None = None, what: str = "") -> "RunConfig":
    """The resolved config a run saved (``config.yaml`` in ``run_dir``), with
    ``overrides`` (``key=value``); ``what`` (the caller's name for the argument,
    e.g. a CLI flag) starts the error (a ConfigError) when it is not a run."""
    from coevo.config import ConfigError, load_config, read_config_file

    from coevo.plugins import check_run_plugins

    cfg_path = Path(run_dir) / CONFIG_FILE
    if not cfg_path.is_file():
        raise ConfigError(f"{what + ' ' if what else ''}{run_dir}: not a run directory (no {CONFIG_FILE})")
    check_run_plugins(run_dir, what)  # a plugin the run was made with and is missing: one line
    saved = read_config_file(cfg_path)
    if not saved:  # an emptied file would silently mean every default: not this run's config
        raise ConfigError(f"{what + ' ' if what else ''}{cfg_path}: empty; a run's {CONFIG_FILE} holds its whole config")
    return load_config(base=saved, overrides=overrides)


@dataclass(frozen=True)
class LoadedRun:
    """An archive entry and the run it came from (``load_run``)."""

    archive: Any  # coevo.archive.Archive
    entry: Any  # its selected ArchiveEntry
    param_names: list[str]
    run_dir: Path
    config: "RunConfig"


def load_run(path: Path, entry: str | int = "last", what: str = "") -> LoadedRun:
    """An archive entry (``last``: the generalist, ``best`` or an index) and its run,
    from a run directory or its ``archive.json``; ``what`` starts the errors."""
    from coevo.archive import load_archive

    arch, names, run_dir = load_archive(Path(path))
    config = load_run_config(run_dir, what=what)
    return LoadedRun(arch, arch.select(entry), names, run_dir, config)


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
    other = sorted(p.name for p in run_dir.iterdir() if p.name not in RUN_FILES and not _temp_file(p.name))
    if other:
        raise FileExistsError(f"{what + ' ' if what else ''}{run_dir}: not empty and not a coevo run (holds {', '.join(other[:3])}"
                              f"{', ...' if len(other) > 3 else ''}); choose a new or empty directory")


_TEMP = re.compile(r"^\.(?P<name>[^/]+)\.[a-z0-9_]+\.tmp$")
"""``archive.atomic_write_bytes``'s temp files: ``.<name>.`` + mkstemp's random characters + ``.tmp``."""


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


def append_line(path: Path, line: str) -> None:
    """Append ``line`` to ``path``, flushed and fsynced (a kill leaves at most the last
    line cut, which a resume rewrites: ``coevo.checkpoint.records_before``)."""
    with os.fdopen(open_no_follow(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT), "a") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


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
    """The records of ``run_dir/provenance.json`` (first: the start), [] if none or
    unreadable; a document that is not a list of records with ``versions`` is a
    ValueError naming the file."""
    path = Path(run_dir) / PROVENANCE_FILE
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):
        return []
    if not isinstance(doc, list) or not all(isinstance(r, dict) and isinstance(r.get("versions"), dict) for r in doc):
        raise ValueError(f"{path}: not a list of provenance records (objects with 'versions'); "
                         "move it away to continue without the record")
    return doc


def record_provenance(run_dir: Path, argv: list[str] | None = None) -> dict[str, Any]:
    """Append this process's `provenance` to ``run_dir/provenance.json``, with the
    plugins (``coevo.plugins``) owning a member its ``config.yaml`` names; returns it."""
    from coevo.archive import atomic_write_bytes

    rec = provenance(argv)
    rec["plugins"] = [p.to_json() for p in run_plugins(run_dir)]
    records = read_provenance(run_dir) + [rec]
    atomic_write_bytes(Path(run_dir) / PROVENANCE_FILE, json.dumps(records, indent=1).encode())
    return rec


def run_plugins(run_dir: Path) -> list:
    """The installed plugins (``coevo.plugins.Plugin``) that own a member the run's
    ``config.yaml`` names ([] without one)."""
    from coevo.config import read_config_file
    from coevo.plugins import of_config

    path = Path(run_dir) / CONFIG_FILE
    return of_config(read_config_file(path)) if path.is_file() else []


def version_changes(run_dir: Path) -> dict[str, tuple[str | None, str | None]]:
    """``{package: (the run's version, this process's)}`` for the `BIT_PACKAGES` whose
    version differs from the run's first record (empty: none, or no record)."""
    records = read_provenance(run_dir)
    if not records:
        return {}
    then = records[0].get("versions", {})
    now = package_versions()
    return {p: (then.get(p), now.get(p)) for p in BIT_PACKAGES if then.get(p) != now.get(p)}
