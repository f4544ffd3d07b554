"""Observation normalisation: the controller sees ``(obs − mean) / std``, with
``mean`` and ``std`` the running statistics of every observation its population's
training episodes gave it so far (Salimans et al. 2017, "Evolution Strategies as
a Scalable Alternative to Reinforcement Learning", Sec. 2.2 and its code's
``RunningStat``; Mania et al. 2018, "Simple random search provides a competitive
approach to reinforcement learning", ARS V2: the variants that do well on the
harder MuJoCo tasks, Ant among them).

The statistics are frozen inside each generation, so every individual of a
generation, and the validation of its best, sees the same ones; they are updated
after the generation from the training episodes' sums (``EpisodeResult.obs_sum``,
``obs_sq``), leaving out episodes that blew up (``non_finite``: the states before a
blow-up can be huge, and the statistics never forget). A normalised layer is a layer: ``W (obs − m)/s + b = (W/s) obs +
(b − (W/s) m)``, so the trainer `fold`\\ s the statistics into the first layer's
weights and every evaluation backend runs the normalised controller unchanged.
An archive entry stores the folded weights it was evaluated with (``weights``;
``evaluate``, ``render`` and ``report`` replay exactly that network) beside its
genome and the statistics.

The variance is floored at ``min_std²`` (Salimans et al.'s code: 1e-2), so a
component that barely moves is not blown up; before any observation
(count 0) the statistics are mean 0, std 1: the identity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from coevo.body.controller import LAYER1, N_HIDDEN, N_OBS


class ObsNormConfig(BaseModel):
    """Observation normalisation of the controller's inputs (off: the study's raw inputs)."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", validate_assignment=True)

    enabled: bool = Field(False, description="Normalise observations by their running mean and std.")
    min_std: float = Field(0.1, gt=0, le=1e3, description="Floor of each component's std, observation units.")


@dataclass
class ObsStats:
    """Running sums over observations: ``count`` observations, their per-component
    ``total`` and sum of squares ``squares`` (``(27,)`` each, float64)."""

    count: int = 0
    total: np.ndarray = field(default_factory=lambda: np.zeros(N_OBS))
    squares: np.ndarray = field(default_factory=lambda: np.zeros(N_OBS))

    def add(self, steps: int, obs_sum, obs_sq) -> None:
        """Add one episode's sums (``steps`` observations); an empty one, or one with a
        non-finite or overflowing sum, adds nothing."""
        if steps and len(obs_sum) and np.isfinite(obs_sum).all() and np.isfinite(obs_sq).all():
            self.count += int(steps)
            self.total = self.total + np.asarray(obs_sum, dtype=np.float64)
            self.squares = self.squares + np.asarray(obs_sq, dtype=np.float64)

    def mean_std(self, min_std: float) -> tuple[np.ndarray, np.ndarray]:
        """``(mean, std)``, ``(27,)`` each; mean 0 and std 1 before any observation."""
        if self.count == 0:
            return np.zeros(N_OBS), np.ones(N_OBS)
        mean = self.total / self.count
        var = np.maximum(self.squares / self.count - np.square(mean), min_std**2)
        return mean, np.sqrt(var)

    def to_json(self) -> dict:
        return {"count": self.count, "total": self.total.tolist(), "squares": self.squares.tolist()}

    @classmethod
    def from_json(cls, doc: dict) -> "ObsStats":
        return cls(int(doc["count"]), np.array(doc["total"], dtype=np.float64), np.array(doc["squares"], dtype=np.float64))


def fold(params: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Controller parameters ``(n, 728)`` that compute on ``obs`` what ``params``
    compute on ``(obs − mean)/std``: layer 1's weights divided by ``std`` per input,
    its bias less the divided weights times ``mean`` (``coevo.body.controller`` layout)."""
    p = np.array(params, dtype=np.float64, copy=True)
    one = p.ndim == 1
    if one:
        p = p[None]
    l1 = p[:, :LAYER1].reshape(-1, N_HIDDEN, N_OBS + 1)
    w = l1[:, :, 1:] / std  # W / s
    l1[:, :, 0] -= w @ mean  # b − (W / s) m
    l1[:, :, 1:] = w
    p[:, :LAYER1] = l1.reshape(-1, LAYER1)
    return p[0] if one else p
