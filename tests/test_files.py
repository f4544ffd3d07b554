"""coevo.files: whole files written atomically, lines appended, no write through a
symbolic link; coevo.procs: a child dies with its parent."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from coevo.files import LinkRefused, append_line, atomic_write_bytes, open_no_follow


def test_atomic_write_replaces_the_file_and_leaves_no_temp_file(tmp_path: Path):
    path = tmp_path / "archive.json"
    path.write_bytes(b"old")
    atomic_write_bytes(path, b"new")
    assert path.read_bytes() == b"new"
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # run files are for sharing
    assert sorted(p.name for p in tmp_path.iterdir()) == ["archive.json"]


def test_a_failed_atomic_write_keeps_the_old_file(tmp_path: Path):
    path = tmp_path / "archive.json"
    path.write_bytes(b"old")
    with pytest.raises(TypeError):
        atomic_write_bytes(path, "not bytes")  # fails inside the write, after the temp file exists
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["archive.json"]


def test_append_line_appends(tmp_path: Path):
    path = tmp_path / "metrics.jsonl"
    append_line(path, "1\n")
    append_line(path, "2\n")
    assert path.read_text() == "1\n2\n"


def test_no_write_through_a_symbolic_link(tmp_path: Path):
    target = tmp_path / "elsewhere"
    target.write_text("keep")
    (tmp_path / "metrics.jsonl").symlink_to(target)
    with pytest.raises(LinkRefused, match="metrics.jsonl: a symbolic link"):
        append_line(tmp_path / "metrics.jsonl", "x\n")
    with pytest.raises(LinkRefused):
        open_no_follow(tmp_path / "metrics.jsonl", os.O_RDONLY)
    assert target.read_text() == "keep"


def test_a_child_started_with_dies_with_ends_when_its_parent_is_killed():
    parent = (
        "import os, subprocess, sys, time\n"
        "from coevo.procs import dies_with\n"
        "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'],"
        " preexec_fn=dies_with(os.getpid()))\n"
        "print(child.pid, flush=True)\n"
        "time.sleep(120)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", parent], stdout=subprocess.PIPE, text=True)
    child = int(proc.stdout.readline())
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    for _ in range(100):
        try:
            if psutil.Process(child).status() == psutil.STATUS_ZOMBIE:
                break  # killed, not yet reaped
        except psutil.NoSuchProcess:
            break
        time.sleep(0.1)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the child outlived its parent")
