"""Walkers from Python (``coevo.walker``, ``coevo.api``): the numbers are the CLI's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import coevo
from clihelpers import assert_same_run, coevo as run_coevo, write_tiny

ROOT = Path(__file__).resolve().parent.parent
WALKER = ROOT / "docs" / "learning" / "walker1000-s0"
TERRAINS = ["flat", "rough:block_size=2,floor_height=0.4", "hills:scale=10,floor_height=2.4,seed=3"]


@pytest.fixture(scope="module")
def walker():
    return coevo.load_walker(WALKER)


def test_import_coevo_stays_cheap():
    code = ("import sys, coevo; heavy = [m for m in ('coevo.walker', 'coevo.api', 'mujoco', 'coevo.config') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_load_walker_is_the_archive_entry(walker):
    doc = json.loads((WALKER / "archive.json").read_text())
    last = doc["entries"][-1]
    assert walker.entry == last["index"] and walker.generation == last["generation"]
    assert walker.score == last["score"]
    assert walker.body == last["morphology"]
    assert walker.weights.shape == (728,) and walker.morphology.shape == (16,)
    assert walker.steps == 1000  # the run's validation episode length
    first = coevo.load_walker(WALKER / "archive.json", entry=0)
    assert first.entry == 0 and first.generation < walker.generation
    with pytest.raises(ValueError, match="entry"):
        coevo.load_walker(WALKER, entry="most")


@pytest.mark.parametrize("seed", [None, 7])
def test_rollout_gives_coevo_evaluates_numbers(walker, seed):
    steps = 150
    args = ["evaluate", "--archive", str(WALKER), "--steps", str(steps), "--workers", "1", "--json"]
    for t in TERRAINS:
        args += ["--terrain", t]
    doc = json.loads(run_coevo(*args).stdout)
    scores = doc["groups"]["terrains"]["scores"]
    if seed is not None:  # evaluate has no seed flag: its first seed is the default, another one differs
        other = [walker.rollout(t, steps=steps, seed=seed) for t in TERRAINS]
        assert [e.seed for e in other] == [seed] * 3
        assert [e.distance for e in other] != [s["distances"][0] for s in scores]
        return
    for t, s in zip(TERRAINS, scores):
        ep = walker.rollout(t, steps=steps)
        assert ep.terrain == s["terrain"]
        assert (ep.distance, ep.steps, ep.reason, ep.score) == (s["distances"][0], s["steps"][0], s["reasons"][0],
                                                               s["score"])


def test_own_loop_with_make_env_and_act_is_rollout(walker):
    terrain = "hills:scale=10,floor_height=2.4,seed=3"
    ep = walker.rollout(terrain, steps=120)
    env = walker.make_env(terrain, steps=120)
    obs, info = env.reset(seed=walker.seed)
    start, steps, total = info["x_position"], 0, 0.0
    while True:
        action = walker.act(obs)
        assert action.shape == (8,) and np.all(np.abs(action) <= 1)
        obs, reward, terminated, truncated, info = env.step(action)
        steps, total = steps + 1, total + float(reward)
        if terminated or truncated:
            break
    env.close()
    assert info["x_position"] - start == ep.distance
    assert (steps, total - walker.penalty) == (ep.steps, ep.score)


def test_rollout_rejects_bad_steps(walker):
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="steps must be"):
            walker.rollout("flat", steps=bad)


def test_train_from_python_is_coevo_train(tmp_path: Path):
    cfg = write_tiny(tmp_path, generations=2)
    lib = coevo.train(cfg, out=tmp_path / "lib", workers=1, backend="process")
    run_coevo("train", "-c", str(cfg), "--out", str(tmp_path / "cli"), "--workers", "1", "--quiet")
    assert lib == tmp_path / "lib"
    assert_same_run(lib, tmp_path / "cli")
    assert len((lib / "metrics.jsonl").read_text().splitlines()) == 2
    assert coevo.load_walker(lib).rollout("flat", steps=10).steps == 10
    with pytest.raises(FileExistsError, match="resume"):  # a run is there: refused, nothing changed
        coevo.train(cfg, out=lib, workers=1)
    with pytest.raises(ValueError, match="budget.generations"):
        coevo.train({"budget": {"generations": 0}}, out=tmp_path / "bad")
    assert not (tmp_path / "bad").exists()
