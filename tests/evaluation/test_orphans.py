"""No worker outlives the process that started it: the parent is SIGKILLed while its
pool is starting (a parent-death signal set in each worker, which also checks that
its parent is still there once it is set)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import psutil
import pytest

pytestmark = pytest.mark.slow  # end to end: real coevo runs through the entry point

START = {
    "batch": "from coevo.evaluation.batch_pool import BatchPool\np = BatchPool(6)\np.start()\n",
    "process": (
        "import numpy as np\nfrom coevo.evaluation.contract import Job\nfrom coevo.evaluation.pool import LocalEvaluator\n"
        "from coevo.body.morphology import DEFAULT_MORPHOLOGY\n"
        "jobs = [Job(DEFAULT_MORPHOLOGY, np.zeros(728), 'flat', k, max_steps=1000) for k in range(40)]\n"
        "LocalEvaluator(6).map(jobs)\n"
    ),
}


def workers_of(parent: psutil.Process) -> list[psutil.Process]:
    out = []
    for c in parent.children(recursive=True):
        try:
            if "resource_tracker" not in " ".join(c.cmdline()):
                out.append(c)
        except psutil.Error:
            pass
    return out


@pytest.mark.parametrize("backend", sorted(START))
def test_workers_die_with_a_parent_killed_while_they_start(backend):
    proc = subprocess.Popen([sys.executable, "-c", START[backend] + "import time\ntime.sleep(120)\n"])
    parent = psutil.Process(proc.pid)
    seen: list[psutil.Process] = []
    deadline = time.time() + 60
    while len(seen) < 2 and time.time() < deadline:  # some workers exist, others may still be starting
        seen = workers_of(parent)
        time.sleep(0.02)
    assert seen, "the pool started no worker"
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    gone, alive = psutil.wait_procs(seen, timeout=30)
    assert not alive, [p.pid for p in alive]


def test_workers_beyond_the_cpus_are_capped_and_absurd_counts_refused(tmp_path):
    from clihelpers import coevo, write_tiny
    from coevo.evaluation.contract import usable_cpus

    cfg = write_tiny(tmp_path, generations=1)
    p = coevo("train", "--config", str(cfg), "--out", str(tmp_path / "run"), "--workers", "1000", "-q")
    assert f"--workers 1000: capped at {usable_cpus()}" in p.stderr
    bad = coevo("train", "--config", str(cfg), "--out", str(tmp_path / "x"), "--workers", "100000", check=False)
    assert bad.returncode == 2 and "--workers" in bad.stderr and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "x").exists()


RAY_DRIVER = (
    "import numpy as np\nfrom coevo.evaluation.contract import Job\nfrom coevo.evaluation.ray_backend import RayEvaluator\n"
    "from coevo.body.morphology import DEFAULT_MORPHOLOGY\n"
    "ev = RayEvaluator(num_actors=1)\n"
    "ev.map([Job(DEFAULT_MORPHOLOGY, np.zeros(728), 'flat', k, {}, 20) for k in range(2)])\n"
    "print('READY', flush=True)\nimport time\ntime.sleep(300)\n"
)


def test_a_local_ray_instance_dies_with_a_sigkilled_driver():
    """Ray's agents (DashboardAgent, RuntimeEnvAgent) alone linger ~60 s after the
    driver's SIGKILL; coevo's reaper takes every process of the instance down."""
    pytest.importorskip("ray")
    proc = subprocess.Popen([sys.executable, "-c", RAY_DRIVER], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "READY"
        parent = psutil.Process(proc.pid)
        seen = parent.children(recursive=True)
        names = " ".join(p.name() for p in seen)
        assert "raylet" in names and any("Agent" in " ".join(p.cmdline()) for p in seen), names
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    gone, alive = psutil.wait_procs(seen, timeout=30)
    assert not alive, [(p.pid, p.cmdline()) for p in alive]
