"""The brain: a 27 → 20 → 8 tanh MLP with a bias on each layer, as pure numpy.

Flat layout of the ``N_PARAMS = 728`` weights (the layout of Triebold's code:
one matrix per layer, output-major, the bias in column 0)::

    params[0:560]   layer 1, shape (20, 28): row j = hidden unit j,
                    column 0 its bias, column 1 + i the weight of observation i
    params[560:728] layer 2, shape (8, 21):  row k = action k,
                    column 0 its bias, column 1 + j the weight of hidden unit j

    hidden = tanh(b1 + W1 @ obs)        action = tanh(b2 + W2 @ hidden)

so ``params[j * 28 + 1 + i]`` connects observation ``i`` to hidden unit ``j``
and ``params[560 + k * 21 + 1 + j]`` hidden unit ``j`` to action ``k``.
Outputs lie in [-1, 1], the Ant's action range. (Unlike Triebold's code, the
hidden layer has tanh too, as in the thesis's follow-up, and its bias unit is 1.)

Everything is batched over a leading population axis ``n``: ``unpack`` once per
episode, then ``forward_unpacked`` every control step.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

N_OBS = 27
N_HIDDEN = 20
N_ACT = 8
LAYER1 = N_HIDDEN * (N_OBS + 1)  # 560
LAYER2 = N_ACT * (N_HIDDEN + 1)  # 168
N_PARAMS = LAYER1 + LAYER2
"""728 weights."""


class Weights(NamedTuple):
    """Unpacked weights with a leading batch axis n: W1 (n, 20, 27), b1 (n, 20),
    W2 (n, 8, 20), b2 (n, 8) (views of the flat parameters)."""

    W1: np.ndarray
    b1: np.ndarray
    W2: np.ndarray
    b2: np.ndarray


def unpack(params: np.ndarray) -> Weights:
    """Split ``(n, 728)`` (or ``(728,)``, giving n = 1) flat parameters by the layout."""
    p = np.asarray(params, dtype=np.float64)
    if p.ndim == 1:
        p = p[None]
    if p.ndim != 2 or p.shape[1] != N_PARAMS:
        raise ValueError(f"controller: expected params of shape (n, {N_PARAMS}), got {np.shape(params)}")
    l1 = p[:, :LAYER1].reshape(-1, N_HIDDEN, N_OBS + 1)
    l2 = p[:, LAYER1:].reshape(-1, N_ACT, N_HIDDEN + 1)
    return Weights(l1[:, :, 1:], l1[:, :, 0], l2[:, :, 1:], l2[:, :, 0])


def forward_unpacked(weights: Weights, obs: np.ndarray) -> np.ndarray:
    """Actions ``(n, 8)`` in [-1, 1] for observations ``(n, 27)``."""
    obs = np.asarray(obs, dtype=np.float64)
    hidden = np.tanh(weights.b1 + np.einsum("nji,ni->nj", weights.W1, obs))
    return np.tanh(weights.b2 + np.einsum("nkj,nj->nk", weights.W2, hidden))


def forward(params: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Batched forward pass: ``params (n, 728)``, ``obs (n, 27)`` → actions ``(n, 8)``."""
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim != 2 or obs.shape[1] != N_OBS:
        raise ValueError(f"controller: expected obs of shape (n, {N_OBS}), got {obs.shape}")
    weights = unpack(params)
    if weights.W1.shape[0] != obs.shape[0]:
        raise ValueError(
            f"controller: {weights.W1.shape[0]} parameter rows for {obs.shape[0]} observations"
        )
    return forward_unpacked(weights, obs)


def act(params: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """One individual: ``params (728,)``, ``obs (27,)`` → action ``(8,)``."""
    return forward(np.asarray(params)[None], np.asarray(obs)[None])[0]
