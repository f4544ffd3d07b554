"""SNES, the separable natural evolution strategy.

From Schaul, Glasmachers & Schmidhuber, "High Dimensions and Heavy Tails for
Natural Evolution Strategies" (GECCO 2011), Algorithm 2 (SNES), and Wierstra et
al., "Natural Evolution Strategies" (JMLR 15, 2014), Sec. 4.2 and Table 1.

Search distribution ``N(μ, diag(σ)²)``: one step size per gene, so genes of
different scales (the 728 controller weights and the body genes) move at their
own rates, at O(dλ) per generation. One generation::

    s_k ~ N(0, I),  z_k = μ + σ ⊙ s_k                        k = 1..λ
    u_k = utility of z_k's rank (best first; xNES's utilities)
    ∇_μ J = Σ u_k s_k
    ∇_σ J = Σ u_k (s_k ⊙ s_k − 1)
    μ ← μ + η_μ σ ⊙ ∇_μ J
    σ ← σ ⊙ exp(η_σ/2 · ∇_σ J)

Defaults (Schaul et al. 2011; Wierstra et al. 2014, Table 1): λ = 4 + ⌊3 ln d⌋,
η_μ = 1, η_σ = (3 + ln d) / (5 √d) — at d = 744, 0.070 against xNES's
η_σ ≈ 2.8e-4, so σ adapts within tens of generations rather than thousands.

As in xNES: tied values share their utilities; a told solution that differs
from the asked one (a repaired genome) enters with s'_k = (z'_k − μ)/σ; with
``mirrored`` the samples come in antithetic pairs ±s (`standard_normal_samples`).
"""

from __future__ import annotations

import json
import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from coevo.strategies.base import (
    MAX_POPSIZE, Optimizer, State, mirrored_popsize, rng_from_str, rng_state_to_str, standard_normal_samples,
)
from coevo.strategies.xnes import default_popsize, utilities


class SNESConfig(BaseModel):
    """Settings of SNES; ``None`` means the papers' default for the dimension."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", frozen=True)

    kind: Literal["snes"] = "snes"
    sigma0: float = Field(0.01, gt=0, le=1e3, description="initial step size of every gene, genome units")
    popsize: int | None = Field(
        None, ge=2, le=MAX_POPSIZE, description=f"λ, solutions per generation, at most {MAX_POPSIZE}; None: 4 + ⌊3 ln d⌋"
    )
    eta_mu: float = Field(1.0, gt=0, le=10, description="learning rate of the mean η_μ (dimensionless)")
    eta_sigma: float | None = Field(
        None, gt=0, le=10, description="learning rate of the step sizes η_σ; None: (3 + ln d)/(5 √d)"
    )
    mirrored: bool = Field(
        False, description="mirrored (antithetic) samples ±s (Brockhoff et al. 2010); the default λ is rounded up to even"
    )
    tol_sigma: float = Field(
        1e-12, ge=0, description="stop() reports once the largest step size < tol_sigma, genome units (0: never)"
    )

    @model_validator(mode="after")
    def _even(self) -> "SNESConfig":
        if self.mirrored and self.popsize is not None and self.popsize % 2:
            raise ValueError(f"mirrored sampling needs an even popsize (got {self.popsize})")
        return self


def default_learning_rate(dim: int) -> float:
    """η_σ = (3 + ln d) / (5 √d) (Schaul et al. 2011; Wierstra et al. 2014, Table 1)."""
    return (3 + math.log(dim)) / (5 * math.sqrt(dim))


def snes_update(
    mean: np.ndarray, sigma: np.ndarray, s: np.ndarray, u: np.ndarray, *, eta_mu: float, eta_sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    """One SNES update (Schaul et al. 2011, Alg. 2).

    Args:
        mean: ``(d,)`` μ.  sigma: ``(d,)`` σ, every entry > 0.
        s: ``(λ, d)`` the standard-normal samples, z_k = μ + σ ⊙ s_k.
        u: ``(λ,)`` their utilities, aligned with ``s``.
    Returns:
        the new ``(mean, sigma)``; the inputs are not modified.
    """
    grad_mu = u @ s  # ∇_μ J = Σ_k u_k s_k
    grad_sigma = u @ (s * s - 1.0)  # ∇_σ J = Σ_k u_k (s_k² − 1)
    new_mean = mean + eta_mu * sigma * grad_mu  # μ ← μ + η_μ σ ⊙ ∇_μ J
    new_sigma = sigma * np.exp(0.5 * eta_sigma * grad_sigma)  # σ ← σ ⊙ exp(η_σ/2 ∇_σ J)
    return new_mean, new_sigma


class SNES(Optimizer):
    """SNES with a step size per gene (see the module docstring).

    Args:
        x0: ``(d,)`` initial mean μ.
        config: `SNESConfig` (every gene starts at σ = ``sigma0``).
        seed: an int or a ``numpy.random.SeedSequence`` for ``np.random.default_rng``.
    """

    kind = "snes"
    Config = SNESConfig

    def __init__(self, x0: np.ndarray, config: SNESConfig | None = None, *, seed) -> None:
        config = SNESConfig() if config is None else config
        x0 = np.array(x0, dtype=np.float64).reshape(-1)
        d = x0.shape[0]
        super().__init__(d, config.popsize or mirrored_popsize(default_popsize(d), config.mirrored))
        self.config = config
        self.eta_mu = float(config.eta_mu)
        self.eta_sigma = float(config.eta_sigma or default_learning_rate(d))
        self._mean = x0
        self.sigmas = np.full(d, float(config.sigma0))
        self._rng = np.random.default_rng(seed)
        self._s: np.ndarray | None = None

    @property
    def mean(self) -> np.ndarray:
        return self._mean.copy()

    @property
    def sigma(self) -> float:
        """The geometric mean of the step sizes (xNES's σ for the same volume)."""
        if (self.sigmas == self.sigmas[0]).all():
            return float(self.sigmas[0])  # exactly, where exp(mean(log)) would round
        return float(np.exp(np.mean(np.log(self.sigmas))))

    def _ask(self) -> np.ndarray:
        self._s = standard_normal_samples(self._rng, self.popsize, self.dim, self.config.mirrored)  # s_k ~ N(0, I)
        return self._mean + self.sigmas * self._s  # z_k = μ + σ ⊙ s_k

    def _tell(self, solutions: np.ndarray, values: np.ndarray) -> None:
        """A modified row z'_k enters with s'_k = (z'_k − μ)/σ."""
        s, self._s = self._s, None
        changed = np.any(solutions != self._asked, axis=1)
        if changed.any():
            s = s.copy()
            s[changed] = (solutions[changed] - self._mean) / self.sigmas
        self._mean, self.sigmas = snes_update(
            self._mean, self.sigmas, s, utilities(values), eta_mu=self.eta_mu, eta_sigma=self.eta_sigma
        )

    def stop(self) -> str | None:
        reason = super().stop()
        if reason is None and not (np.isfinite(self.sigmas).all() and (self.sigmas > 0).all()):
            reason = "non-finite distribution"
        if reason is None and self.sigmas.max() < self.config.tol_sigma:
            reason = f"sigma {self.sigmas.max():.3g} < tol_sigma {self.config.tol_sigma:.3g}"
        return reason

    def _state(self) -> State:
        return {
            "config": self.config.model_dump_json(),
            "mean": self._mean.copy(),
            "sigmas": self.sigmas.copy(),
            "rng": rng_state_to_str(self._rng),
        }

    @classmethod
    def _from_state(cls, state: State) -> "SNES":
        config = cls.Config.model_validate(json.loads(state["config"]))
        opt = cls(np.asarray(state["mean"]), config, seed=0)
        opt.sigmas = np.array(state["sigmas"], dtype=np.float64)
        opt._rng = rng_from_str(state["rng"])
        return opt
