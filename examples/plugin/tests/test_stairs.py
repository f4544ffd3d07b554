"""The stairs terrain: a level landing, then equal (or jittered) steps along ±x."""

import numpy as np
import pytest

import coevo_example  # noqa: F401  (registers the members)
from coevo.terrains import make_terrain, parse_terrain_spec
from coevo.terrains.common import grid_x
from coevo_example.stairs import stairs_profile


def test_landing_then_equal_steps_both_ways():
    p = stairs_profile(step_height=0.1, step_length=1.2, landing=2.0, jitter=0.0, seed=0)
    x = grid_x()
    assert np.all(p[np.abs(x) <= 2.0] == 0)
    assert np.array_equal(p, p[::-1])  # the same climb towards -x as towards +x
    ahead = p[x >= 0]
    assert np.all(np.diff(ahead) >= 0)  # it only climbs
    rises = np.diff(ahead)[np.diff(ahead) > 0]
    assert np.allclose(rises, 0.1)  # every step rises step_height
    assert len(rises) == int(np.ceil((160 - 2.0) / 1.2))


def test_jitter_is_seeded_and_bounded():
    a = stairs_profile(step_height=0.1, step_length=2.0, landing=1.0, jitter=0.5, seed=3)
    b = stairs_profile(step_height=0.1, step_length=2.0, landing=1.0, jitter=0.5, seed=3)
    c = stairs_profile(step_height=0.1, step_length=2.0, landing=1.0, jitter=0.5, seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    rises = np.diff(a)[np.diff(a) > 0]
    assert rises.min() >= 0.05 - 1e-12 and rises.max() <= 0.15 + 1e-12 and rises.std() > 0


def test_spec_strings_and_bounds():
    t = make_terrain("stairs:step_height=0.1")
    assert t.name == "stairs:jitter=0,landing=2,seed=0,step_height=0.1,step_length=1.2"
    assert make_terrain(t.name) is t  # generated once per canonical spec
    with pytest.raises(ValueError, match="step_height must be <= 0.5"):
        parse_terrain_spec("stairs:step_height=2")
    with pytest.raises(ValueError, match="step_length must be >= 0.4"):
        parse_terrain_spec("stairs:step_length=0.1")


def test_the_ant_stands_on_the_landing():
    from coevo.evaluation.rollout import rollout

    r = rollout(np.array([0.2 * 2**0.5, 0.08, 0.4 * 2**0.5, 0.08] * 4), np.zeros(728), "stairs:step_height=0.2",
                seed=0, max_steps=40, env_kwargs={"stall_window": None})
    assert r.reason == "time_limit" and r.steps == 40 and abs(r.distance) < 0.5
