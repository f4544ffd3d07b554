"""Helpers of the end-to-end tests: the real ``coevo`` command, a tiny run config,
and comparisons of two run directories (metrics without wall times, archives)."""

from __future__ import annotations

import json
import os
import re
import select
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

TINY_TERRAIN = "rough:block_size=2,floor_height=0.3"

_TINY = """
seed = {seed}
[budget]
generations = {generations}
[optimizer]
kind = "xnes"
sigma0 = 0.05
popsize = 6
[env]
episode_steps = 25
stall_window = 10
[training]
suite = "train"
terrains = ["flat", "{terrain}"]
validate_from = {validate_from}
"""


_TINY_SWEEP = """
seeds = {seeds}
set = ["budget.generations={generations}", "env.episode_steps=25", "optimizer.popsize=6", 'training.terrains=["flat"]']
workers = 1
[arms.a]
set = []
"""


def tiny_sweep(generations: int = 2, seeds: tuple[int, ...] = (0, 1)) -> str:
    """A sweep file of one arm: 6 individuals x 25 steps on flat ground, per seed."""
    return _TINY_SWEEP.format(seeds=list(seeds), generations=generations)


def tiny_config(seed: int = 3, generations: int = 4, validate_from: int = 0) -> str:
    """A run of 6 individuals x 2 environments x 25 steps for a few generations."""
    return _TINY.format(seed=seed, generations=generations, validate_from=validate_from, terrain=TINY_TERRAIN)


def write_tiny(tmp: Path, generations: int = 4, validate_from: int = 0, name: str = "tiny.toml", seed: int = 3) -> Path:
    p = tmp / name
    p.write_text(tiny_config(seed, generations, validate_from))
    return p


def entry_point() -> list[str]:
    """The installed ``coevo`` console script next to this Python (else ``python -m coevo.cli``)."""
    script = Path(sys.executable).parent / "coevo"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "coevo.cli"]


def coevo(*args: str, cwd: Path | None = None, env: dict | None = None, extra_env: dict | None = None,
          check: bool = True, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run the real ``coevo`` command in ``env`` (default: this process's environment)
    plus ``extra_env``, 200 columns wide; ``check``: fail the test on a non-zero exit."""
    full_env = {**(os.environ if env is None else env), "COLUMNS": "200", **(extra_env or {})}
    p = subprocess.run([*entry_point(), *args], capture_output=True, text=True, cwd=cwd, env=full_env,
                       timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"coevo {' '.join(args)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return p


def metrics(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def strip_times(recs: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in recs]


def archive_doc(run: Path) -> tuple[dict, dict]:
    """archive.json and archive.npz (loaded without pickle)."""
    doc = json.loads((run / "archive.json").read_text())
    with np.load(run / "archive.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return doc, arrays


def assert_same_archive(a: Path, b: Path) -> None:
    da, xa = archive_doc(a)
    db, xb = archive_doc(b)
    assert da == db
    assert xa.keys() == xb.keys()
    for k in xa:
        assert np.array_equal(xa[k], xb[k]), k


def assert_same_run(a: Path, b: Path) -> None:
    """The same metrics (wall times aside) and the same archive."""
    assert strip_times(metrics(a)) == strip_times(metrics(b))
    assert_same_archive(a, b)


def pty_run(argv: list[str], cwd: Path, *, columns: int = 100, stop_when=None, key: bytes = b"\x03",
            timeout: float = 300) -> tuple[int, str]:
    """Run ``argv`` on a new pseudo-terminal ``columns`` wide, as a user at a terminal;
    once ``stop_when()`` holds, type ``key`` (Ctrl-C: the terminal sends SIGINT to the
    foreground process group). Returns the exit status and the output, ANSI escapes
    removed and carriage returns as newlines."""
    import pty

    pid, fd = pty.fork()
    if pid == 0:  # the child: the pty is its controlling terminal
        os.chdir(cwd)
        os.environ.update(COLUMNS=str(columns), LINES="30", TERM="xterm")
        os.execv(argv[0], argv)
    out, sent, deadline = b"", False, time.time() + timeout
    try:
        while time.time() < deadline:
            if stop_when is not None and not sent and stop_when():
                os.write(fd, key)
                sent = True
            ready, _, _ = select.select([fd], [], [], 0.1)
            if ready:
                try:
                    chunk = os.read(fd, 65536)
                except OSError:  # EIO: the child closed the terminal
                    break
                if not chunk:
                    break
                out += chunk
        else:
            os.kill(pid, 9)
        _, status = os.waitpid(pid, 0)
    finally:
        os.close(fd)
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", out.decode(errors="replace"))
    return os.waitstatus_to_exitcode(status), text.replace("\r\n", "\n").replace("\r", "\n")
