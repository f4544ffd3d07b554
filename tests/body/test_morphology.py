"""The 16 leg parameters: names, validation, and what the compiled model holds."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from coevo.body import morphology as M
from coevo.body import physics


def test_names_order_and_defaults():
    assert len(M.PARAM_NAMES) == 16 == len(set(M.PARAM_NAMES))
    assert M.PARAM_NAMES[:4] == (
        "front_left_upper_length",
        "front_left_upper_width",
        "front_left_lower_length",
        "front_left_lower_width",
    )
    assert M.PARAM_NAMES[-1] == "back_right_lower_width"
    assert [leg.name for leg in M.LEGS] == ["front_left", "front_right", "back_left", "back_right"]
    d = M.to_dict(M.DEFAULT_MORPHOLOGY)
    assert d["back_left_upper_length"] == 0.2 * math.sqrt(2)
    assert d["front_right_lower_length"] == 0.4 * math.sqrt(2)
    assert d["back_right_upper_width"] == 0.08
    assert M.IS_LENGTH.sum() == 8 and M.IS_LENGTH[0] and not M.IS_LENGTH[1]
    assert not M.DEFAULT_MORPHOLOGY.flags.writeable


def test_mapping_and_sequence_forms():
    m = M.as_morphology({"back_right_lower_width": 0.15})
    assert m[15] == 0.15 and np.array_equal(m[:15], M.DEFAULT_MORPHOLOGY[:15])
    seq = np.linspace(0.1, 0.2, 16)
    assert np.array_equal(M.as_morphology(list(seq)), seq)
    assert np.array_equal(M.as_morphology(M.to_dict(seq)), seq)
    assert M.is_default(None) and not M.is_default(seq)


@pytest.mark.parametrize(
    "value, message",
    [
        ({"front_left_upper_length": -0.2},
         "morphology: front_left_upper_length must be > 0 and finite (got -0.2)"),
        ({"back_left_lower_width": 0.0}, "morphology: back_left_lower_width must be > 0"),
        ([0.3] * 5 + [float("nan")] + [0.3] * 10, "morphology: front_right_upper_width must be > 0"),
        ([0.3] * 15 + [float("inf")], "morphology: back_right_lower_width must be > 0 and finite (got inf)"),
        ([0.3] * 15, "expected 16 numbers"),
        ({"front_left_thigh": 0.3}, "unknown parameter(s) 'front_left_thigh'"),
        ({"front_left_upper_length": "long"}, "front_left_upper_length must be a number"),
        ("flat", "expected a mapping or 16 numbers"),
    ],
)
def test_bad_morphology_names_the_parameter(value, message):
    with pytest.raises(ValueError) as err:
        M.as_morphology(value)
    assert message in str(err.value)


def test_bounds():
    b = M.MorphologyBounds()
    assert np.array_equal(b.lower, np.where(M.IS_LENGTH, 0.1, 0.08))
    assert np.array_equal(b.upper, np.where(M.IS_LENGTH, 1.5, 0.2))
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert b.contains(b.sample(rng))
    assert not b.contains(np.full(16, 1.0))  # widths of 1 m are out
    wide = M.MorphologyBounds(width=(0.05, 0.2))
    assert wide.contains({"front_left_upper_width": 0.06}) and not b.contains({"front_left_upper_width": 0.06})
    assert b.clip(np.full(16, 5.0)).max() == 1.5
    with pytest.raises(ValueError):
        M.MorphologyBounds(length=(1.0, 0.5))
    with pytest.raises(ValueError):
        M.MorphologyBounds(width=(0.0, 0.2))


def _segment(model, data, geom_name, origin):
    """World ends of a capsule's segment, the one nearer ``origin`` first."""
    g = model.geom(geom_name)
    centre = data.geom_xpos[g.id]
    axis = data.geom_xmat[g.id].reshape(3, 3)[:, 2]
    half = model.geom_size[g.id, 1]
    a, b = centre - axis * half, centre + axis * half
    return (a, b) if np.linalg.norm(a - origin) <= np.linalg.norm(b - origin) else (b, a)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_model_holds_the_parameters(seed):
    rng = np.random.default_rng(seed)
    morph = M.DEFAULT_BOUNDS.sample(rng)
    model = physics.build(morph).model
    default = physics.build().model
    data = mujoco.MjData(model)
    # random joint angles inside their ranges, so the check is not only the straight pose
    for j in range(model.njnt):
        if model.jnt_limited[j]:
            lo, hi = model.jnt_range[j]
            data.qpos[model.jnt_qposadr[j]] = rng.uniform(lo, hi)
    mujoco.mj_forward(model, data)
    for k, leg in enumerate(M.LEGS):
        up_len, up_w, low_len, low_w = morph[4 * k : 4 * k + 4]
        upper, lower = model.geom(leg.upper_geom), model.geom(leg.lower_geom)
        assert model.geom_size[upper.id, 0] == up_w and model.geom_size[lower.id, 0] == low_w
        assert 2 * model.geom_size[upper.id, 1] == pytest.approx(up_len, rel=1e-12)
        assert 2 * model.geom_size[lower.id, 1] == pytest.approx(low_len, rel=1e-12)
        # the hip stub is untouched
        stub = model.geom(f"aux_{k + 1}_geom").id
        assert np.array_equal(model.geom_size[stub], default.geom_size[stub])
        # joints at segment ends: hip at the upper segment's start, ankle at its end,
        # and the lower segment starts at the ankle
        hip = data.xanchor[model.joint(leg.hip_joint).id]
        ankle = data.xanchor[model.joint(leg.ankle_joint).id]
        up_start, up_end = _segment(model, data, leg.upper_geom, hip)
        low_start, _ = _segment(model, data, leg.lower_geom, ankle)
        np.testing.assert_allclose(hip, up_start, atol=1e-9)
        np.testing.assert_allclose(ankle, up_end, atol=1e-9)
        np.testing.assert_allclose(low_start, ankle, atol=1e-9)
        # leg directions as in ant.xml (in each geom's body frame)
        for name in (leg.upper_geom, leg.lower_geom):
            g = model.geom(name).id
            q_new, q_old = model.geom_quat[g], default.geom_quat[g]
            assert abs(np.dot(q_new, q_old)) == pytest.approx(1.0, abs=1e-12)
