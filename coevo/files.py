"""File helpers every writer of coevo's files uses: a whole file written atomically
(`atomic_write_bytes`: a kill leaves the old file or the new one, never a cut one),
a line appended and fsynced (`append_line`), and files opened without following a
symbolic link (`open_no_follow`, `LinkRefused`).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a temp file in the same folder, fsync, rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; run files are for sharing
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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


def append_line(path: Path, line: str) -> None:
    """Append ``line`` to ``path``, flushed and fsynced (a kill leaves at most the last
    line cut, which a resume rewrites: ``coevo.run.checkpoint.records_before``)."""
    with os.fdopen(open_no_follow(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT), "a") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())
