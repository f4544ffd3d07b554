"""One-line errors for bad input: no traceback, a non-zero exit."""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import Iterator

import typer

from coevo.errors import ArgumentError
from coevo.evaluation.backends import BackendUnavailable
from coevo.evaluation.contract import WorkersDied

EXIT_BAD_INPUT = 2


def fail(message: str, code: int = EXIT_BAD_INPUT) -> "typer.Exit":
    first = str(message).strip().splitlines()[0] if str(message).strip() else "error"
    print(f"error: {first}", file=sys.stderr)
    return typer.Exit(code)


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Turn the errors bad input raises (ValueError, FileNotFoundError, ...) and a
    backend's missing dependency (``BackendUnavailable``) into one line."""
    try:
        yield
    except ArgumentError as exc:  # the library names the argument; here it is a flag
        raise fail(exc.as_flag()) from None
    except WorkersDied as exc:  # a worker that cannot start, or dies again and again: one line
        raise fail(str(exc), code=1) from None
    except (ValueError, FileNotFoundError, FileExistsError, NotADirectoryError, KeyError, BackendUnavailable) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        raise fail(str(msg)) from None
    except OSError as exc:  # a full disk, a file too large, an unwritable directory
        raise fail(_os_error(exc)) from None


@contextlib.contextmanager
def write_errors() -> Iterator[None]:
    """A write that fails while a command runs (a full disk, ``ulimit -f``, a directory
    made read-only): one line. Run files are written atomically, so what was saved
    before stays whole."""
    try:
        yield
    except OSError as exc:
        raise fail(_os_error(exc) + " (what was saved before is intact)") from None
    except WorkersDied as exc:  # killed workers: the run's last checkpoint stands, --resume continues it
        raise fail(f"{exc} (what was saved before is intact)", code=1) from None


def writable_dir(path: Path, label: str) -> Path:
    """``path`` as a directory the command can write in, created if missing
    (ValueError starting with ``label``, e.g. ``--out x/y.gif``, otherwise), checked
    before any work is done."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocker = next((p for p in [path, *path.parents] if p.exists() and not p.is_dir()), path)
        raise ValueError(f"{label}: {blocker} is a file, not a directory") from None
    except PermissionError:
        raise ValueError(f"{label}: permission denied (cannot create {path})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"{label}: {path} is not writable")
    return path


def local_workers(workers: int) -> int:
    """``--workers`` of a command that evaluates on this machine: refused below 0 (one
    line), capped at the usable CPUs with the same warning line as ``train``."""
    from coevo.evaluation.contract import capped_workers

    if workers < 0:
        raise fail(f"--workers must be 0 (one per core) or more (got {workers})")
    workers, capped = capped_workers(workers)
    if capped:
        print(f"warning: {capped}", file=sys.stderr)
    return workers


def _os_error(exc: OSError) -> str:
    where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
    return f"{where}{exc.strerror or exc}"


def require_mujoco() -> None:
    """Import MuJoCo, or exit with one line. A ``MUJOCO_GL`` naming a backend whose
    library is missing (or no backend at all) makes ``import mujoco`` itself fail,
    before anything runs; simulation needs no OpenGL."""
    try:
        import mujoco  # noqa: F401
    except ModuleNotFoundError:
        raise  # not installed: nothing to do with MUJOCO_GL
    except Exception as exc:  # a bad backend: ImportError, AttributeError or RuntimeError
        if _interrupted(exc):  # a Ctrl-C during a compiled module's init (pybind11: "initialization failed")
            raise KeyboardInterrupt from None
        gl = os.environ.get("MUJOCO_GL")
        if gl is None:
            raise
        raise fail(
            f"MUJOCO_GL={gl}: MuJoCo cannot load this OpenGL backend ({type(exc).__name__}: {exc}); "
            "unset MUJOCO_GL (only rendering needs OpenGL) or install its library (egl: libEGL, osmesa: libOSMesa)"
        ) from None


def _interrupted(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is among ``exc``'s causes: then the failure is the
    user's Ctrl-C, not the cause a message would name."""
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False
