"""The 27-20-8 tanh MLP: shapes, batching, range, and the documented layout."""

from __future__ import annotations

import numpy as np
import pytest

from coevo.body import controller as C


def _reference(params: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """A plain loop over the documented layout, written independently."""
    hidden = np.zeros(20)
    for j in range(20):
        acc = params[j * 28]
        for i in range(27):
            acc += params[j * 28 + 1 + i] * obs[i]
        hidden[j] = np.tanh(acc)
    out = np.zeros(8)
    for k in range(8):
        acc = params[560 + k * 21]
        for j in range(20):
            acc += params[560 + k * 21 + 1 + j] * hidden[j]
        out[k] = np.tanh(acc)
    return out


def test_sizes():
    assert C.N_PARAMS == 728 == 28 * 20 + 21 * 8
    w = C.unpack(np.arange(2 * 728, dtype=float).reshape(2, 728))
    assert w.W1.shape == (2, 20, 27) and w.b1.shape == (2, 20)
    assert w.W2.shape == (2, 8, 20) and w.b2.shape == (2, 8)
    assert w.b1[1, 0] == 728 and w.W1[0, 0, 0] == 1 and w.b2[0, 0] == 560


def test_batched_equals_per_individual_and_reference():
    rng = np.random.default_rng(0)
    params = rng.normal(0, 0.5, (23, 728))
    obs = rng.normal(0, 2, (23, 27))
    batched = C.forward(params, obs)
    assert batched.shape == (23, 8)
    for i in range(23):
        assert np.array_equal(batched[i], C.act(params[i], obs[i]))
        np.testing.assert_allclose(batched[i], _reference(params[i], obs[i]), rtol=0, atol=1e-12)
    # unpacking once per episode gives the same actions
    assert np.array_equal(C.forward_unpacked(C.unpack(params), obs), batched)


def test_outputs_in_action_range():
    rng = np.random.default_rng(1)
    params = rng.normal(0, 50, (10, 728))
    out = C.forward(params, rng.normal(0, 100, (10, 27)))
    assert np.all(np.abs(out) <= 1.0) and np.isfinite(out).all()
    assert np.abs(out).max() > 0.99  # big weights saturate, they do not escape the range


@pytest.mark.parametrize("i, j, k", [(0, 0, 0), (26, 19, 7), (5, 11, 3)])
def test_layout_a_weight_affects_exactly_its_output(i, j, k):
    obs = np.zeros(27)
    obs[i] = 1.0
    params = np.zeros(728)
    assert np.array_equal(C.act(params, obs), np.zeros(8))
    params[j * 28 + 1 + i] = 0.7  # observation i -> hidden j
    params[560 + k * 21 + 1 + j] = 2.0  # hidden j -> action k
    out = C.act(params, obs)
    expected = np.zeros(8)
    expected[k] = np.tanh(2.0 * np.tanh(0.7))
    np.testing.assert_allclose(out, expected, atol=1e-15)
    # the same weights with observation i silent: nothing moves
    assert np.array_equal(C.act(params, np.roll(obs, 1) if i != 26 else np.roll(obs, -1)), np.zeros(8))
    # biases: hidden j's bias alone drives action k; action k's bias alone drives only it
    p2 = np.zeros(728)
    p2[j * 28] = 0.3
    p2[560 + k * 21 + 1 + j] = 1.0
    np.testing.assert_allclose(C.act(p2, np.zeros(27)), expected * 0 + np.eye(8)[k] * np.tanh(np.tanh(0.3)))
    p3 = np.zeros(728)
    p3[560 + k * 21] = -0.4
    np.testing.assert_allclose(C.act(p3, np.zeros(27)), np.eye(8)[k] * np.tanh(-0.4))


def test_bad_shapes():
    with pytest.raises(ValueError, match="728"):
        C.forward(np.zeros((2, 700)), np.zeros((2, 27)))
    with pytest.raises(ValueError, match="27"):
        C.forward(np.zeros((2, 728)), np.zeros((2, 26)))
    with pytest.raises(ValueError, match="parameter rows"):
        C.forward(np.zeros((3, 728)), np.zeros((2, 27)))
