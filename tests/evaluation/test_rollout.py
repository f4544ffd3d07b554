"""The reference evaluation path: one real episode per call."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import coevo  # noqa: F401
from coevo.body import controller as C
from coevo.body import morphology as M
from coevo.evaluation.contract import EpisodeResult
from coevo.evaluation.rollout import rollout

STUDY = {"terminate_when_unhealthy": False, "healthy_reward": 0.0, "contact_cost_weight": 0.0}


def test_rollout_matches_a_hand_written_episode():
    rng = np.random.default_rng(0)
    weights = rng.normal(0, 0.1, 728)
    body = M.DEFAULT_BOUNDS.sample(rng)
    kwargs = {"terminate_when_unhealthy": False}
    result = rollout(body, weights, "flat", seed=3, env_kwargs=kwargs, max_steps=120)
    assert isinstance(result, EpisodeResult)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.steps = 0  # type: ignore[misc]

    env = gym.make("coevo/TerrainAnt-v0", morphology=body, terrain="flat", **kwargs)
    obs, _ = env.reset(seed=3)
    total, terms = 0.0, {}
    for _ in range(120):
        obs, reward, terminated, truncated, info = env.step(C.act(weights, obs))
        total += float(reward)
        for k in ("reward_forward", "reward_ctrl", "reward_contact", "reward_survive"):
            terms[k] = terms.get(k, 0.0) + float(info[k])
        assert not terminated
    assert result.total_return == total
    assert result.reward_terms == terms
    assert result.steps == 120 and result.reason == "time_limit"
    assert result.final_x == float(info["x_position"])
    assert result.total_return == pytest.approx(sum(terms.values()), abs=1e-9)


def test_rollout_is_deterministic_per_seed():
    w = np.random.default_rng(1).normal(0, 0.2, 728)
    a = rollout(None, w, "rough:block_size=2,floor_height=0.4", seed=0, env_kwargs=STUDY, max_steps=80)
    b = rollout(None, w, "rough:block_size=2,floor_height=0.4", seed=0, env_kwargs=STUDY, max_steps=80)
    c = rollout(None, w, "rough:block_size=2,floor_height=0.4", seed=1, env_kwargs=STUDY, max_steps=80)
    assert a == b and a.total_return != c.total_return
    assert a.reward_terms["reward_survive"] == 0.0 and a.reward_terms["reward_contact"] == 0.0


def test_study_terminations_through_rollout():
    zero = np.zeros(728)
    stalled = rollout(None, zero, "flat", seed=0, env_kwargs={**STUDY, "stall_window": 60}, max_steps=400)
    assert stalled.reason == "stalled" and 60 <= stalled.steps < 400
    # control: without a stall window the same episode runs to its limit
    assert rollout(None, zero, "flat", seed=0, env_kwargs=STUDY, max_steps=50).reason == "time_limit"


def test_blow_up_returns_non_finite_instead_of_raising(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    weights = np.full(728, np.nan)  # NaN actions from the first step
    result = rollout(None, weights, "flat", seed=0, env_kwargs=STUDY, max_steps=100)
    assert result.reason == "non_finite" and result.steps == 1
    assert result.total_return == 0.0 and np.isfinite(result.final_x)


def test_bad_arguments_raise_value_errors():
    with pytest.raises(ValueError, match="morphology: back_left_lower_length must be > 0"):
        rollout({"back_left_lower_length": -1.0}, np.zeros(728), "flat", seed=0, env_kwargs={})
    with pytest.raises(ValueError, match="terrain"):
        rollout(None, np.zeros(728), "volcano", seed=0, env_kwargs={})
    with pytest.raises(ValueError, match="728"):
        rollout(None, np.zeros(10), "flat", seed=0, env_kwargs={})
    with pytest.raises(ValueError, match="env_kwargs"):
        rollout(None, np.zeros(728), "flat", seed=0, env_kwargs={"terrain": "flat"})
