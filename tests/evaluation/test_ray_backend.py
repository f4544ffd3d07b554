"""The Ray backend on a real local Ray cluster: the same run as the local backend,
through the real ``coevo`` entry point, whether it joins a running cluster
(``--address``) or starts its own instance; killed actors change nothing; retries
are bounded; without Ray the CLI says how to install it.

One cluster (``ray start --head --block``) serves the whole module; every Ray
process these tests start carries a marker in its environment, and the teardowns
check that none is left.
"""

from __future__ import annotations

import os
import secrets
import signal
from pathlib import Path

import numpy as np
import pytest
from clihelpers import assert_same_run, coevo, metrics, tiny_config
from rayhelpers import free_port, ray_environment, ray_node, wait_none_marked

from coevo.evaluation.ray_backend import INSTALL_HINT, split_contiguous

pytestmark = [pytest.mark.ray, pytest.mark.slow]  # end to end: real clusters, real runs

TINY = tiny_config(seed=5)


# ---------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def ray_env():
    """Environment for everything Ray here (``rayhelpers.ray_environment``)."""
    with ray_environment() as env:
        yield env


@pytest.fixture(scope="module")
def cluster(ray_env):
    """A running 2-CPU Ray cluster (its head only); yields its address."""
    with ray_node(ray_env, "head", ["--head", f"--port={free_port()}", "--num-cpus=2"]) as address:
        yield address


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("cfg") / "tiny.toml"
    p.write_text(TINY)
    return p


@pytest.fixture(scope="module")
def local_run(tiny, tmp_path_factory) -> Path:
    """The reference: the local (process) backend."""
    run = tmp_path_factory.mktemp("local") / "run"
    coevo("train", "--config", str(tiny), "--out", str(run), "--backend", "process", "--workers", "1", "-q")
    assert len(metrics(run)) == 4
    return run


def jobs_for_tests(n: int):
    from coevo.evaluation.contract import Job
    from coevo.body.morphology import DEFAULT_MORPHOLOGY

    rng = np.random.default_rng(1)
    return [Job(np.array(DEFAULT_MORPHOLOGY), rng.normal(0, 0.1, 728), "flat", k, max_steps=10) for k in range(n)]


# ---------------------------------------------------------------- tests


def test_split_contiguous_covers_in_order():
    for n in range(0, 12):
        for k in range(1, 6):
            chunks = split_contiguous(n, k)
            assert [i for c in chunks for i in c] == list(range(n))
            assert len(chunks) == min(n, k)
            sizes = [len(c) for c in chunks]
            assert not sizes or (max(sizes) - min(sizes) <= 1 and sizes == sorted(sizes, reverse=True))
    with pytest.raises(ValueError):
        split_contiguous(3, 0)


def test_cli_joins_a_cluster_and_matches_local(cluster, ray_env, local_run, tiny, tmp_path):
    run = tmp_path / "ray"
    coevo("train", "--config", str(tiny), "--out", str(run), "--backend", "ray", "--address", cluster,
          "--workers", "2", "-q", env=ray_env)
    assert_same_run(local_run, run)


def test_cli_starts_and_stops_a_local_instance(ray_env, local_run, tiny, tmp_path):
    marker = secrets.token_hex(8)  # this run's processes only, not the module's cluster
    env = dict(ray_env, COEVO_RAY_TEST=marker)
    run = tmp_path / "ray-local"
    coevo("train", "--config", str(tiny), "--out", str(run), "--backend", "ray", "--workers", "2", "-q", env=env)
    assert_same_run(local_run, run)
    assert not wait_none_marked(marker), "the local Ray instance must be shut down when the run ends"


def test_killed_actors_neither_end_nor_change_the_run(cluster, local_run, tiny, tmp_path):
    import ray

    from coevo.config import load_config
    from coevo.evaluation.ray_backend import RayEvaluator
    from coevo.run.trainer import Trainer

    calls, killed = [0], []
    pids: dict = {}  # the first actors' processes

    def kill_mid_map(sent) -> None:
        """Dispatch 3: ``ray.kill`` an actor just given a chunk; dispatch 7: SIGKILL the
        process of a first actor still alive (a crash, as the OOM killer does)."""
        calls[0] += 1
        if calls[0] == 3:
            ray.kill(sent[0])
            killed.append(sent[0])
        elif calls[0] == 7:
            victim = next(a for a in [*sent, *ev.actors] if a in pids and a not in killed)
            os.kill(pids[victim], signal.SIGKILL)
            killed.append(victim)

    # the CLI tests run the default inner evaluator (batch, when it exists); this one the other
    ev = RayEvaluator(address=cluster, num_actors=2, chunks_per_actor=2, on_dispatch=kill_mid_map)
    try:
        ev.start()
        pids.update(zip(ev.actors, ray.get([a.pid.remote() for a in ev.actors])))
        trainer = Trainer(load_config(tiny), tmp_path / "killed", evaluator=ev)
        trainer.start()
        assert trainer.run() == "generations"
        assert len(killed) == 2 and calls[0] > 7
        assert ev.restarts >= 2  # each killed actor was replaced
        assert not set(ev.actors) & set(killed)
    finally:
        ev.close()
    assert not ray.is_initialized(), "close() disconnects what it connected"
    assert_same_run(local_run, tmp_path / "killed")


def test_retries_are_bounded(cluster):
    import ray

    from coevo.evaluation.ray_backend import RayEvaluator

    def kill_all(sent) -> None:
        for a in sent:
            ray.kill(a)

    ev = RayEvaluator(address=cluster, num_actors=1, max_retries=2, on_dispatch=kill_all)
    try:
        with pytest.raises(RuntimeError, match=r"jobs 0\.\.2 failed on 3 actors"):
            ev.map(jobs_for_tests(3))
        assert ev.restarts == 3  # every dead actor is replaced, the last one too
        # episode errors are the caller's, not the actor's: raised, not retried
        ev.on_dispatch = None
        bad = jobs_for_tests(2)
        bad[1] = type(bad[1])(bad[1].morphology, np.zeros(5), "flat", 0, {}, 10)
        before = ev.restarts
        with pytest.raises(ValueError):
            ev.map(bad)
        assert ev.restarts == before
        good = ev.map(jobs_for_tests(3))  # and the evaluator still works
        from coevo.evaluation.pool import LocalEvaluator

        assert good == LocalEvaluator(1).map(jobs_for_tests(3))
    finally:
        ev.close()


def test_unreachable_address_is_one_line(ray_env, tmp_path):
    addr = f"127.0.0.1:{free_port()}"  # nothing listens there
    p = coevo("train", "--backend", "ray", "--address", addr, "--out", str(tmp_path / "run"), env=ray_env, check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and addr in p.stderr


def test_without_ray_the_cli_says_how_to_install(tmp_path):
    fake = tmp_path / "no-ray" / "ray"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ModuleNotFoundError(\"No module named 'ray'\", name='ray')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(fake.parent), os.environ.get("PYTHONPATH")])))
    p = coevo("train", "--backend", "ray", "--out", str(tmp_path / "run"), env=env, check=False)
    assert p.returncode == 2
    assert p.stderr.strip() == f"error: {INSTALL_HINT}"
    assert not (tmp_path / "run").exists()
