"""The learning options of a run: observation normalisation (folded into the
weights, replayed exactly, resumed bit for bit), k environments per generation,
and the distance walked that metrics and evaluations report."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from coevo.body import controller
from coevo.config import load_config
from coevo.evaluation.rollout import rollout
from coevo.evaluation.suite import score_entry
from coevo.body.morphology import DEFAULT_MORPHOLOGY
from coevo.run.normalisation import ObsStats, fold
from coevo.run.trainer import Trainer

BASE = {
    "seed": 2,
    "budget": {"generations": 4},
    "optimizer": {"kind": "snes", "sigma0": 0.05, "popsize": 6, "mirrored": True},
    "constraints": {"kind": "repair"},
    "env": {"episode_steps": 20, "stall_window": 8},
    "training": {"terrains": ["flat", "rough:block_size=3,floor_height=0.2"], "validate_from": 0},
    "obs_norm": {"enabled": True},
}


def run(tmp: Path, *overrides: str, resume_at: int | None = None) -> tuple[list[dict], dict, dict]:
    cfg = load_config(base=BASE, overrides=list(overrides))
    if resume_at is None:
        tr = Trainer(cfg, tmp, workers=1)
        tr.start()
        tr.run()
    else:
        tr = Trainer(load_config(base=BASE, overrides=[*overrides, f"budget.generations={resume_at}"]), tmp, workers=1)
        tr.start()
        tr.run()
        Trainer.resume(tmp, overrides=[f"budget.generations={cfg.budget.generations}"]).run()
    recs = [json.loads(l) for l in (tmp / "metrics.jsonl").read_text().splitlines()]
    for r in recs:
        r.pop("wall_s")
    with np.load(tmp / "archive.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return recs, json.loads((tmp / "archive.json").read_text()), arrays


def test_fold_computes_on_raw_observations_what_the_weights_compute_on_normalised_ones():
    rng = np.random.default_rng(0)
    params = rng.normal(0, 0.3, (5, controller.N_PARAMS))
    mean, std = rng.normal(0, 2, controller.N_OBS), rng.uniform(0.1, 5, controller.N_OBS)
    obs = rng.normal(mean, std, (5, controller.N_OBS))
    np.testing.assert_allclose(controller.forward(fold(params, mean, std), obs),
                               controller.forward(params, (obs - mean) / std), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(fold(params, np.zeros(27), np.ones(27)), params)  # the identity before statistics


def test_stats_are_the_mean_and_floored_std_of_the_observations():
    rng = np.random.default_rng(1)
    obs = rng.normal(3.0, 2.0, (400, controller.N_OBS))
    obs[:, 0] = 1.5  # a component that never moves: its std is floored
    st = ObsStats()
    for chunk in np.array_split(obs, 7):  # episodes of different lengths
        st.add(len(chunk), chunk.sum(axis=0), np.square(chunk).sum(axis=0))
    mean, std = st.mean_std(0.1)
    np.testing.assert_allclose(mean, obs.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(std[1:], obs.std(axis=0)[1:], rtol=1e-9)
    assert std[0] == 0.1
    back = ObsStats.from_json(json.loads(json.dumps(st.to_json())))  # the checkpoint's round trip: exact
    assert back.count == st.count and np.array_equal(back.total, st.total) and np.array_equal(back.squares, st.squares)


def test_episodes_report_the_observations_the_controller_saw_and_the_distance():
    w = np.random.default_rng(2).normal(0, 0.3, controller.N_PARAMS)
    r = rollout(DEFAULT_MORPHOLOGY, w, "flat", seed=4, max_steps=30)
    env = gymnasium.make("coevo/TerrainAnt-v0", max_episode_steps=30)
    obs, info = env.reset(seed=4)
    seen, x0 = [], info["x_position"]
    for _ in range(r.steps):
        seen.append(obs)
        obs, _, term, trunc, info = env.step(controller.act(w, obs))
    env.close()
    seen = np.array(seen)
    assert r.steps == 30 and r.start_x == x0
    np.testing.assert_allclose(r.obs_sum, seen.sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(r.obs_sq, np.square(seen).sum(axis=0), rtol=1e-12)
    assert r.distance == r.final_x - r.start_x == info["x_position"] - x0
    assert r.speed == pytest.approx(r.distance / (30 * 0.05))


def test_normalised_entries_replay_their_validation_scores_exactly(tmp_path: Path):
    recs, doc, arrays = run(tmp_path)
    entry = doc["entries"][-1]
    assert "obs_mean" in entry and arrays[entry["obs_std"]].min() >= 0.1
    assert recs[0]["generalist_score"] is not None
    # the statistics move after the first generation: later entries ran a folded controller
    assert any(not np.array_equal(arrays[e["weights"]], arrays[e["genome"]][:728]) for e in doc["entries"][1:]) or \
        len(doc["entries"]) == 1
    cfg = load_config(base=BASE)
    tr = Trainer(cfg, tmp_path / "scratch", workers=1)
    for t, want in entry["scores"].items():  # the stored weights, the validation seed of each environment
        (again,) = score_entry(arrays[f"morphology_{entry['index']}"], arrays[entry["weights"]], [t],
                               settings=cfg.env.settings(), episode_steps=cfg.env.episode_steps,
                               seeds=[tr._val_seed[t]], penalty=entry["penalty"], evaluator=tr.evaluator)
        assert again.score == want, t
    assert all(r["validation_distance"] is not None for r in recs)


def test_a_normalised_run_resumes_bit_for_bit(tmp_path: Path):
    whole = run(tmp_path / "whole")
    resumed = run(tmp_path / "resumed", resume_at=2)
    assert whole[0] == resumed[0]
    assert whole[1] == resumed[1]
    assert whole[2].keys() == resumed[2].keys()
    for k in whole[2]:
        assert np.array_equal(whole[2][k], resumed[2][k]), k


def test_k_environments_are_dealt_so_every_worker_gets_each(tmp_path: Path):
    # a pool deals job t to worker t mod workers: individual by individual, worker j of
    # k = 2 would run environment j's episodes alone (unbalanced: flat and rough differ)
    cfg = load_config(base=BASE, overrides=["training.envs_per_generation=2"])
    tr = Trainer(cfg, tmp_path, workers=1)
    tr.start()
    batch = tr.plan(0, 0).train
    assert len({j.terrain for j in batch.jobs}) == 2
    for w in range(2):
        share = batch.jobs[w::2]
        assert {j.terrain for j in share} == {j.terrain for j in batch.jobs}, w
    # the gathered results are individual by individual whatever the job order
    # (the observation statistics take them in that order)
    res = [type("R", (), {"total_return": float(t), "distance": 0.0, "steps": 1})() for t in range(len(batch.jobs))]
    got = batch.gather(res)
    assert [batch.where[int(r.total_return)] for r in got.results] == sorted(batch.where)
    assert all(got.returns[i, j] == t for t, (i, j) in enumerate(batch.where))


def test_normalisation_changes_the_run_and_off_is_the_raw_controller(tmp_path: Path):
    on = run(tmp_path / "on")
    off = run(tmp_path / "off", "obs_norm.enabled=false")
    assert [r["best"] for r in on[0]][0] == [r["best"] for r in off[0]][0]  # generation 0: identity statistics
    assert [r["best"] for r in on[0]] != [r["best"] for r in off[0]]
    for e in off[1]["entries"]:
        assert "obs_mean" not in e
        assert np.array_equal(off[2][e["weights"]], off[2][e["genome"]][:728])


def test_k_environments_per_generation(tmp_path: Path):
    recs, _, _ = run(tmp_path, "training.envs_per_generation=2", "obs_norm.enabled=false",
                     "training.terrains=[\"flat\", \"rough:block_size=3,floor_height=0.2\", \"rough:block_size=1,floor_height=0.2\"]")
    assert [len(r["train_envs"]) for r in recs] == [2, 2, 2, 2]
    names = [t.split(",seed")[0] for r in recs for t in r["train_envs"]]
    # incremental: environments 0 1 | 2 0 | 1 2 | 0 1 of E
    assert names == ["flat", "rough:block_size=3,floor_height=0.2", "rough:block_size=1,floor_height=0.2", "flat",
                     "rough:block_size=3,floor_height=0.2", "rough:block_size=1,floor_height=0.2", "flat",
                     "rough:block_size=3,floor_height=0.2"]
    assert all(r["evaluations"] == 6 * 2 + 3 for r in recs)  # 6 individuals x 2, then the best on |V| = 3
