"""``cppn``: a compositional pattern-producing network draws the body.

The morphology genes are the weights of a small fixed network that is queried once
per leg segment (4 legs x upper/lower = 8 queries) and answers that segment's
length and width.

Topology (fixed; 62 genes)::

    inputs (4)  x = [sin θ, cos θ, s, 1]
                θ: the leg's angle around the torso (45°, 135°, 225°, 315°),
                s: +1 for the upper leg, -1 for the lower leg, 1: bias
    hidden (10) h_k = act_k(gain · W1[k] · x),  act = sine, sine, gaussian, gaussian,
                sigmoid, sigmoid, abs, abs, identity, identity
    outputs (2) z = gain · W2 · [h, 1];  value = lb + (ub - lb) · sigmoid(z)
                (z[0] -> the segment's length, z[1] -> its width)

    genes = W1 (10 x 4, row-major) then W2 (2 x 11, row-major): 40 + 22 = 62.

Why this topology:
- The inputs say where a segment sits (angle as sin/cos, upper/lower) and nothing
  else, so any regularity of the body is a regularity of a smooth function of its
  position: symmetric bodies are a low-dimensional, easy-to-reach set rather than a
  coincidence of 16 independent genes. Mirror legs: left/right mirrors (θ and π−θ)
  differ only in the sign of cos θ, front/back mirrors (θ and −θ) only in sin θ. The
  body is left/right symmetric whenever the network ignores cos θ (its 10 weights
  on that input are 0), front/back symmetric when it ignores sin θ, and all legs
  are alike when it ignores both. ``symmetry`` makes such a symmetry exact
  for every gene by feeding |cos θ| and/or |sin θ| instead (at the Ant's 45°
  angles these are constant, so that input then acts as a second bias).
- The activations are the classic CPPN mix: sine (repetition), gaussian and abs
  (symmetric, even functions of their input), sigmoid (a smooth switch), identity
  (linear trends). Two of each give 10 hidden features plus a bias; for generic
  weights those are linearly independent over the 8 query points, so the output
  layer alone can reach every body strictly inside the bounds: the encoding biases
  the search towards regular bodies without excluding any.
- The sigmoid squash puts every output inside its bounds for any genes (non-finite
  genes or overflow give the bounds' midpoint), so this encoder needs no repair and
  no penalty. It is not invertible: :meth:`CPPNEncoder.encode` raises.

Gene scale: the network's weights are ``gain · genes``. With the trainer's initial
genes uniform in [-0.1, 0.1] and the default ``gain = 10`` the weights are uniform in
[-1, 1]: hidden pre-activations reach about ±2, so the activations are in their
non-linear range, and initial bodies spread over most of the bound box with legs
that differ from each other (a gain of 1 would give nearly the same mid-range body
to everyone). ``initial_genes`` is the default uniform [-0.1, 0.1] draw.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from coevo.encoders.base import LEG_DIRECTIONS, Encoder

N_INPUTS = 4
"""sin θ, cos θ, segment (+1 upper / -1 lower), bias."""
HIDDEN_ACTIVATIONS: tuple[str, ...] = (
    "sine", "sine", "gaussian", "gaussian", "sigmoid", "sigmoid", "abs", "abs", "identity", "identity",
)
N_HIDDEN = len(HIDDEN_ACTIVATIONS)
N_OUTPUTS = 2
"""length, width."""
N_GENES = N_HIDDEN * N_INPUTS + N_OUTPUTS * (N_HIDDEN + 1)  # 62

Symmetry = Literal["none", "left_right", "front_back", "radial"]


class CPPNConfig(BaseModel):
    """Config of the ``cppn`` encoder."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", frozen=True)

    kind: Literal["cppn"] = "cppn"
    gain: float = Field(
        10.0, gt=0,
        description="Network weights = gain * genes (dimensionless); 10 maps initial genes in "
        "[-0.1, 0.1] onto weights in [-1, 1].",
    )
    symmetry: Symmetry = Field(
        "none",
        description="Exact symmetry imposed through the inputs: 'left_right' feeds |cos θ| "
        "(legs at θ and 180°-θ identical), 'front_back' feeds |sin θ| (θ and -θ identical), "
        "'radial' both (all legs identical), 'none' sin θ and cos θ as they are.",
    )


def sigmoid(x: np.ndarray) -> np.ndarray:
    """Logistic function, overflow-free: 0.5 · (1 + tanh(x / 2))."""
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _activate(pre: np.ndarray) -> np.ndarray:
    """Apply :data:`HIDDEN_ACTIVATIONS` along the last axis of ``pre`` (..., 10)."""
    out = np.empty_like(pre)
    for k, name in enumerate(HIDDEN_ACTIVATIONS):
        x = pre[..., k]
        if name == "sine":
            out[..., k] = np.sin(x)
        elif name == "gaussian":
            out[..., k] = np.exp(-x * x)
        elif name == "sigmoid":
            out[..., k] = sigmoid(x)
        elif name == "abs":
            out[..., k] = np.abs(x)
        else:  # identity
            out[..., k] = x
    return out


def segment_inputs(symmetry: Symmetry = "none", directions=LEG_DIRECTIONS) -> np.ndarray:
    """The ``(2 * len(directions), 4)`` input rows, leg by leg, upper then lower.

    sin θ and cos θ come from the leg's direction ``(x, y)`` as ``y / r`` and ``x / r``,
    so mirror legs get inputs that are exact negatives of each other (``np.sin`` of
    45° and 135° differ in the last bit)."""
    rows = []
    for x, y in directions:
        r = float(np.hypot(x, y))
        s, c = y / r, x / r
        if symmetry in ("front_back", "radial"):
            s = abs(s)
        if symmetry in ("left_right", "radial"):
            c = abs(c)
        for seg in (1.0, -1.0):
            rows.append((s, c, seg, 1.0))
    return np.array(rows, dtype=np.float64)


def split_genes(genes: np.ndarray, gain: float) -> tuple[np.ndarray, np.ndarray]:
    """Genes ``(n, 62)`` -> weights ``W1 (n, 10, 4)`` and ``W2 (n, 2, 11)``, times ``gain``."""
    n = genes.shape[0]
    w1 = gain * genes[:, : N_HIDDEN * N_INPUTS].reshape(n, N_HIDDEN, N_INPUTS)
    w2 = gain * genes[:, N_HIDDEN * N_INPUTS:].reshape(n, N_OUTPUTS, N_HIDDEN + 1)
    return w1, w2


def hidden_features(w1: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """``[h, 1]`` per query: ``(n, q, 11)`` from ``W1 (n, 10, 4)`` and inputs ``(q, 4)``."""
    h = _activate(np.einsum("nhi,qi->nqh", w1, inputs))
    return np.concatenate([h, np.ones(h.shape[:-1] + (1,))], axis=-1)


def cppn_forward(genes: np.ndarray, inputs: np.ndarray, gain: float) -> np.ndarray:
    """Output pre-activations ``z (n, q, 2)`` of the network for each query row."""
    w1, w2 = split_genes(genes, gain)
    return np.einsum("noh,nqh->nqo", w2, hidden_features(w1, inputs))


def squash(z: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``lb + (ub - lb) · sigmoid(z)`` with ``z (n, 16)``; NaN -> the midpoint; always in bounds."""
    z = np.nan_to_num(z, nan=0.0, posinf=np.inf, neginf=-np.inf)
    return np.clip(lower + (upper - lower) * sigmoid(z), lower, upper)


class CPPNEncoder(Encoder):
    """62 genes, the weights of the fixed CPPN described in the module doc."""

    Config = CPPNConfig
    invertible = False

    def __init__(self, config: CPPNConfig | None = None, lower=None, upper=None) -> None:
        super().__init__(config, lower, upper)
        self.inputs = segment_inputs(self.config.symmetry)
        self.inputs.flags.writeable = False

    @property
    def n_genes(self) -> int:
        return N_GENES

    def _decode(self, genes: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):  # overflow/inf-inf end as ±inf/NaN, squashed below
            z = cppn_forward(genes, self.inputs, self.config.gain)
            # (n, 8 segments, [length, width]) -> (n, 16) = per leg [ul, uw, ll, lw]
            return squash(z.reshape(genes.shape[0], -1), self.lower, self.upper)

    def _encode(self, morph: np.ndarray) -> np.ndarray:
        raise NotImplementedError(
            "the cppn encoder is not invertible (many gene vectors, or none, give a body); "
            "use the 'direct' encoder to write repaired bodies back into the genome"
        )
