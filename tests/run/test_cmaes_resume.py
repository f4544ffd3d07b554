"""CMA-ES runs resume bit for bit like the NES optimizers: the Ant's genome (d = 744)
puts pycma on TPA step-size adaptation, whose pending mean-shift samples the
checkpoint keeps (issue 31). Killed (SIGKILL) at several generations and resumed,
or finished and extended, a run ends with the uninterrupted run's archive and metrics."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.clihelpers import TINY_TERRAIN, assert_same_run, coevo, entry_point, metrics

pytestmark = pytest.mark.slow  # runs killed and resumed (the quick subset: pytest -m "not slow")

GENERATIONS = 6

_CMAES = f"""
seed = 5
[budget]
generations = {GENERATIONS}
[optimizer]
kind = "cmaes"
sigma0 = 0.05
popsize = 6
[env]
episode_steps = 20
stall_window = 10
[training]
terrains = ["flat", "{TINY_TERRAIN}"]
validate_from = 0
"""


@pytest.fixture(scope="module")
def cmaes_full(tmp_path_factory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("cmaes")
    cfg = tmp / "cmaes.toml"
    cfg.write_text(_CMAES)
    coevo("train", "--config", str(cfg), "--out", str(tmp / "full"), "--workers", "1", "-q")
    return cfg, tmp / "full"


def _kill_after(cfg: Path, run: Path, lines: int) -> int:
    proc = subprocess.Popen([*entry_point(), "train", "--config", str(cfg), "--out", str(run), "--workers", "1", "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    m = run / "metrics.jsonl"
    while time.time() < deadline and proc.poll() is None:
        if m.is_file() and len(m.read_text().splitlines()) >= lines and (run / "checkpoint.npz").is_file():
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return len(m.read_text().splitlines()) if m.is_file() else 0


@pytest.mark.parametrize("after", [1, 3])
def test_cmaes_sigkill_then_resume_equals_uninterrupted(cmaes_full, tmp_path: Path, after: int):
    cfg, full = cmaes_full
    run = tmp_path / "killed"
    done = _kill_after(cfg, run, after)
    assert done < GENERATIONS, "the run finished before the kill: make it longer"
    coevo("train", "--resume", str(run), "--workers", "1", "-q")
    assert len(metrics(run)) == GENERATIONS
    assert_same_run(run, full)


def test_cmaes_finished_run_extends_to_the_longer_run(cmaes_full, tmp_path: Path):
    cfg, full = cmaes_full
    run = tmp_path / "short"
    coevo("train", "--config", str(cfg), "--set", "budget.generations=3", "--out", str(run), "--workers", "1", "-q")
    coevo("train", "--resume", str(run), "--set", f"budget.generations={GENERATIONS}", "--workers", "1", "-q")
    assert_same_run(run, full)
