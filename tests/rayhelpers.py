"""Helpers of the tests that start real Ray clusters: every Ray process they start
carries a marker in its environment (``COEVO_RAY_TEST``), so a teardown can check
that none is left."""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterator

def marked_processes(marker: str) -> list[int]:
    """PIDs of live processes whose environment holds ``COEVO_RAY_TEST=marker``."""
    import psutil

    out = []
    for p in psutil.process_iter(["pid"]):
        try:
            if p.environ().get("COEVO_RAY_TEST") == marker and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p.pid)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
    return out


def wait_none_marked(marker: str, timeout: float = 30) -> list[int]:
    deadline = time.time() + timeout
    while (left := marked_processes(marker)) and time.time() < deadline:
        time.sleep(0.25)
    return left


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def ray_environment() -> Iterator[dict]:
    """Environment for everything Ray: a private auth token (Ray >= 2.5x checks
    one; older versions ignore it), no usage stats, a short temp dir (Unix socket
    paths are limited to ~107 bytes) and a marker to find our processes by; set in
    this process too (in-process tests connect from here)."""
    import pytest

    pytest.importorskip("ray")
    tmp = Path(tempfile.mkdtemp(prefix="coevo-ray-"))
    token = tmp / "auth_token"
    token.write_text(secrets.token_hex(32))
    extra = {
        "RAY_AUTH_TOKEN_PATH": str(token),
        "RAY_USAGE_STATS_ENABLED": "0",
        "RAY_TMPDIR": str(tmp),
        "COEVO_RAY_TEST": secrets.token_hex(8),
        "COLUMNS": "200",
    }
    with pytest.MonkeyPatch.context() as mp:
        for k, v in extra.items():
            mp.setenv(k, v)
        yield dict(os.environ)
    shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def ray_node(env: dict, name: str, args: list[str]) -> Iterator[str]:
    """``ray start --block`` with ``args`` (``--head ...`` or ``--address ...``) while
    the block runs; yields the head's address (``127.0.0.1:<port>``) or ``args``'
    ``--address``. At exit the node is stopped and, for a head, no marked Ray process
    may be left."""
    log = open(Path(env["RAY_TMPDIR"]) / f"{name}.log", "w+")
    head = "--head" in args
    proc = subprocess.Popen(
        [shutil.which("ray", path=str(Path(sys.executable).parent)) or "ray", "start", *args,
         "--include-dashboard=false", "--disable-usage-stats", "--block", f"--temp-dir={env['RAY_TMPDIR']}"]
        if head else
        [shutil.which("ray", path=str(Path(sys.executable).parent)) or "ray", "start", *args, "--block"],
        stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
    )
    try:
        deadline = time.time() + 120
        while "Ray runtime started" not in Path(log.name).read_text():
            if proc.poll() is not None or time.time() > deadline:
                raise RuntimeError(f"ray start failed:\n{Path(log.name).read_text()}")
            time.sleep(0.2)
        if head:  # the marker check is not vacuous: ray start, the GCS and the raylet carry it
            assert len(marked_processes(env["COEVO_RAY_TEST"])) >= 3
        port = next((a.split("=", 1)[1] for a in args if a.startswith("--port=")), None)
        yield f"127.0.0.1:{port}" if head else next(a.split("=", 1)[1] for a in args if a.startswith("--address="))
        assert proc.poll() is None, "the cluster must outlive the runs that joined it"
    finally:
        proc.send_signal(signal.SIGTERM)  # --block: stops the processes it started
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()
        if head:
            left = wait_none_marked(env["COEVO_RAY_TEST"])
            for pid in left:  # don't leave them running even if the check fails
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            assert not left, f"Ray processes left after the cluster stopped: {left}"


def readme_ray_commands(readme: Path) -> list[list[str]]:
    """The README's cluster commands (the indented block of *Scaling out with Ray*), as
    argv, comments dropped, in order."""
    import shlex

    text = readme.read_text()
    block = text[text.index("### Scaling out with Ray"):]
    lines = [l[4:] for l in block.splitlines() if l.startswith("    ") and l.strip().startswith(("ray ", "coevo "))]
    return [shlex.split(l.split("#", 1)[0]) for l in lines]


def kill_marked(marker: str, grace: float = 30) -> list[int]:
    """SIGTERM every process carrying ``marker``, SIGKILL what is left after ``grace`` s;
    the PIDs that needed SIGKILL. (Not ``ray stop``: it stops every Ray on the host.)"""
    for pid in marked_processes(marker):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
    left = wait_none_marked(marker, grace)
    for pid in left:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    return left


@contextlib.contextmanager
def private_home() -> Iterator[dict]:
    """Environment for a cluster started as the README says: a HOME of its own (so
    ``~/.ray/auth_token`` is the test's), Ray's files in a short temp dir, a marker;
    at exit every marked process is stopped and none may be left."""
    import pytest

    pytest.importorskip("ray")
    tmp = Path(tempfile.mkdtemp(prefix="coevo-rayhome-"))
    (tmp / "home").mkdir()
    (tmp / "ray").mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH")}
    marker = secrets.token_hex(8)
    env.update(HOME=str(tmp / "home"), RAY_TMPDIR=str(tmp / "ray"), RAY_USAGE_STATS_ENABLED="0",
               COEVO_RAY_TEST=marker, COLUMNS="200")
    try:
        yield env
    finally:
        kill_marked(marker)
        left = wait_none_marked(marker, 10)
        shutil.rmtree(tmp, ignore_errors=True)
        assert not left, f"Ray processes left: {left}"
