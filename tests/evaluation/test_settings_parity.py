"""Every ``AntSettings`` field reaches both evaluation paths: set to a value that
changes the episode, the batched evaluator still gives the Gymnasium reference's
result bit for bit (or raises what it raises)."""

from __future__ import annotations

import numpy as np
import pytest

from coevo.body import morphology as M
from coevo.body.ant_settings import AntSettings
from coevo.evaluation.batch import BatchEvaluator
from coevo.evaluation.contract import Job
from coevo.evaluation.rollout import rollout

TERRAIN = "rough:block_size=2,floor_height=0.4"  # not a plane: the spawn height uses spawn_margin
STEPS = 60

CASES = [  # (field, value, the other settings of both episodes compared)
    ("frame_skip", 3, {}),
    ("forward_reward_weight", 2.0, {}),
    ("ctrl_cost_weight", 0.1, {}),
    ("contact_cost_weight", 0.0, {}),
    ("contact_force_range", (-0.3, 0.3), {}),
    ("healthy_reward", 0.5, {}),
    ("main_body", "aux_1", {}),  # the front left hip (by name), which the torso swings about
    ("terminate_when_unhealthy", False, {"healthy_z_range": (0.2, 0.7)}),
    ("healthy_z_range", (0.2, 0.7), {}),
    ("reset_noise_scale", 0.05, {}),
    ("stall_window", 15, {"stall_distance": 0.3}),
    ("stall_distance", 0.3, {"stall_window": 15}),
    ("flip_threshold", 0.95, {}),
    ("spawn_margin", 0.2, {}),
]
OBSERVATION_CASES = [  # not the controller's 27 observations: both paths raise
    ("exclude_current_positions_from_observation", False),
    ("include_cfrc_ext_in_observation", True),
]


def job(settings: AntSettings) -> Job:
    rng = np.random.default_rng(3)
    return Job(M.DEFAULT_MORPHOLOGY, rng.normal(0, 0.3, 728), TERRAIN, 11, settings, STEPS)


def reference(j: Job):
    return rollout(j.morphology, j.weights, j.terrain, seed=j.seed, env_kwargs=j.settings, max_steps=j.max_steps)


def test_the_cases_cover_every_setting():
    fields = [c[0] for c in CASES] + [c[0] for c in OBSERVATION_CASES]
    assert sorted(fields) == sorted(AntSettings.model_fields)
    for field, value, _ in CASES:
        assert value != AntSettings.model_fields[field].default, field


def test_every_setting_changes_the_episode_and_both_paths_agree():
    jobs, bases = [], []
    for field, value, others in CASES:
        jobs.append(job(AntSettings(**others, **{field: value})))
        bases.append(job(AntSettings(**others)))
    want = [reference(j) for j in jobs]
    for (field, *_), w, base in zip(CASES, want, bases):
        assert w != reference(base), f"{field}: the episode does not change, the case proves nothing"
    with BatchEvaluator(1) as ev:
        got = ev.map(jobs)
        assert ev.fallbacks == 0  # every job ran batched, none on the reference path
    for (field, *_), g, w in zip(CASES, got, want):
        assert g == w, field
    reasons = {w.reason for w in want}
    assert {"unhealthy", "stalled", "flipped", "time_limit"} <= reasons, reasons


@pytest.mark.parametrize("field, value", OBSERVATION_CASES)
def test_an_observation_the_controller_cannot_take_fails_on_both_paths(field, value):
    j = job(AntSettings(**{field: value}))
    with pytest.raises(ValueError):
        reference(j)
    with BatchEvaluator(1) as ev, pytest.raises(ValueError):
        ev.map([j])
