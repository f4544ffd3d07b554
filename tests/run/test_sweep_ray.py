"""``coevo sweep --backend ray`` on a real local Ray cluster of two nodes (a head
and a second ``ray start --address`` on this machine, one CPU each): each run is
a Ray task; SIGKILLing the Ray worker that runs one mid-sweep makes Ray retry the
task, which resumes the run from its checkpoint; every run ends as it does in a
local sweep."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import psutil
import pytest
from clihelpers import assert_same_run, coevo, entry_point
from rayhelpers import free_port, ray_environment, ray_node

from test_sweep import write_sweep

pytestmark = [pytest.mark.ray, pytest.mark.slow]  # end to end: real clusters, real runs


@pytest.fixture(scope="module")
def two_nodes():
    with ray_environment() as env:
        with ray_node(env, "head", ["--head", f"--port={free_port()}", "--num-cpus=1"]) as address:
            with ray_node(env, "worker", [f"--address={address}", "--num-cpus=1"]):
                yield env, address


def _train_under_ray_worker() -> psutil.Process | None:
    """A ``coevo train`` process started by a Ray worker (its parent), if one runs."""
    for p in psutil.process_iter(["cmdline"]):
        try:
            cmd = " ".join(p.info["cmdline"] or [])
            if "coevo.cli train" in cmd and "ray" in " ".join(p.parent().cmdline()).lower():
                return p
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess, AttributeError):
            continue
    return None


def test_a_sweep_on_two_nodes_survives_a_killed_worker(two_nodes, tmp_path: Path):
    env, address = two_nodes
    sweep = write_sweep(tmp_path, generations=12)
    local, out = tmp_path / "local", tmp_path / "ray"
    coevo("sweep", str(sweep), "--out", str(local), "--parallel", "2")

    killed: list[int] = []

    def kill_one_mid_run() -> None:
        deadline = time.time() + 240
        while time.time() < deadline and not killed:
            train = _train_under_ray_worker()
            run = next((Path(a) for a in (train.cmdline() if train else []) if a.startswith(str(out))), None)
            if train is not None and run is not None and (run / "checkpoint.npz").is_file():
                worker = train.parent()
                killed.append(worker.pid)
                os.kill(worker.pid, signal.SIGKILL)  # the Ray worker; its coevo train dies with it
                return
            time.sleep(0.1)

    t = threading.Thread(target=kill_one_mid_run)
    t.start()
    p = subprocess.run([*entry_point(), "sweep", str(sweep), "--out", str(out), "--backend", "ray",
                        "--address", address], capture_output=True, text=True, env=env, timeout=600)
    t.join()
    assert p.returncode == 0, p.stderr + p.stdout
    assert killed, "no Ray worker was killed mid-run: the test proved nothing"
    for name in ("both-s3", "both-s4", "flat-s3", "flat-s4"):
        assert_same_run(out / name, local / name)
