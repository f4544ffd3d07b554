"""PGPE: policy gradients with parameter-based exploration, symmetric sampling.

From Sehnke, Osendorfer, Rückstieß, Graves, Peters & Schmidhuber,
"Parameter-exploring policy gradients", Neural Networks 23(4):551-559, 2010:
its Sec. 2: the gradient of the expected reward with respect to the parameters
of a Gaussian over policy parameters, the symmetric-sampling estimator with its
reward normalisation, and the moving-average baseline.

Search distribution ``N(μ, diag(σ)²)``. coevo minimises, PGPE maximises a
reward: here ``r = −value``. One generation of ``N = λ/2`` pairs::

    ε_k ~ N(0, diag(σ)²),  θ⁺_k = μ + ε_k,  θ⁻_k = μ − ε_k             k = 1..N
    m   = max_k max(r⁺_k, r⁻_k)                        (the best reward of the generation)
    r_T,k = (r⁺_k − r⁻_k) / (2m − r⁺_k − r⁻_k)          (normalised reward difference)
    r_S,k = ((r⁺_k + r⁻_k)/2 − b) / (m − b)             (normalised reward above the baseline)
    μ ← μ + α_μ · (1/N) Σ_k r_T,k ε_k
    σ ← σ + α_σ · (1/N) Σ_k r_S,k (ε_k² − σ²) / σ
    b ← (1 − γ) b + γ · (1/N) Σ_k (r⁺_k + r⁻_k)/2      (b = that mean at generation 0)

Defaults: α_μ = 0.2, α_σ = 0.1 (PyBrain's PGPE, by the paper's authors:
``learningRate``, ``sigmaLearningRate``), γ = 0.1, λ = 4 + ⌊3 ln d⌋ rounded up to even.

Beyond the paper: a normaliser that is 0 (every reward of the pairs equal) gives
a 0 step; σ is floored at ``sigma_min`` (the additive update can cross 0); a told
pair that differs from the asked one (a repaired genome) enters with
ε'_k = (θ'⁺_k − θ'⁻_k)/2, the perturbation halfway between the two rows told.
"""

from __future__ import annotations

import json
import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from coevo.strategies.base import Optimizer, State, mirrored_popsize, rng_from_str, rng_state_to_str


class PGPEConfig(BaseModel):
    """Settings of PGPE; ``None`` means the default for the dimension."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", frozen=True)

    kind: Literal["pgpe"] = "pgpe"
    sigma0: float = Field(0.01, gt=0, le=1e3, description="initial σ of every parameter, genome units")
    popsize: int | None = Field(None, ge=2, description="λ = 2N (even), solutions per generation; None: 4 + ⌊3 ln d⌋ made even")
    alpha_mu: float = Field(0.2, gt=0, le=10, description="learning rate of the mean α_μ (dimensionless)")
    alpha_sigma: float = Field(0.1, ge=0, le=10, description="learning rate of σ α_σ (dimensionless)")
    baseline_decay: float = Field(0.1, gt=0, le=1, description="γ of the baseline's moving average")
    sigma_min: float = Field(1e-12, gt=0, description="floor of every σ, genome units")

    @model_validator(mode="after")
    def _even(self) -> "PGPEConfig":
        if self.popsize is not None and self.popsize % 2:
            raise ValueError(f"symmetric sampling needs an even popsize (got {self.popsize})")
        return self


def pgpe_update(mean: np.ndarray, sigma: np.ndarray, eps: np.ndarray, r_plus: np.ndarray, r_minus: np.ndarray,
                baseline: float, *, alpha_mu: float, alpha_sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """One symmetric PGPE update (Sehnke et al. 2010, Sec. 2.3).

    Args:
        mean, sigma: ``(d,)`` μ and σ (every σ > 0).
        eps: ``(N, d)`` the perturbations ε_k, θ±_k = μ ± ε_k.
        r_plus, r_minus: ``(N,)`` the rewards of θ⁺_k and θ⁻_k (higher is better).
        baseline: b, the baseline reward.
    Returns:
        the new ``(mean, sigma)`` (σ not yet floored); the inputs are not modified.
    """
    m = max(float(r_plus.max()), float(r_minus.max()))  # m: the best reward of the generation
    denom_t = 2 * m - r_plus - r_minus
    r_t = np.divide(r_plus - r_minus, denom_t, out=np.zeros_like(denom_t), where=denom_t > 0)  # r_T,k
    denom_s = m - baseline
    r_s = ((r_plus + r_minus) / 2 - baseline) / denom_s if denom_s > 0 else np.zeros_like(r_plus)  # r_S,k
    n = len(r_plus)
    new_mean = mean + alpha_mu * (r_t @ eps) / n  # μ ← μ + α_μ (1/N) Σ r_T,k ε_k
    new_sigma = sigma + alpha_sigma * (r_s @ ((eps * eps - sigma * sigma) / sigma)) / n  # σ ← σ + α_σ (1/N) Σ r_S,k (ε² − σ²)/σ
    return new_mean, new_sigma


class PGPE(Optimizer):
    """PGPE with symmetric sampling (see the module docstring). Rows ``2k`` and
    ``2k + 1`` of ``ask()`` are θ⁺_k and θ⁻_k.

    Args:
        x0: ``(d,)`` initial mean μ.
        config: `PGPEConfig` (every σ starts at ``sigma0``).
        seed: an int or a ``numpy.random.SeedSequence``.
    """

    kind = "pgpe"
    Config = PGPEConfig

    def __init__(self, x0: np.ndarray, config: PGPEConfig | None = None, *, seed) -> None:
        config = PGPEConfig() if config is None else config
        x0 = np.array(x0, dtype=np.float64).reshape(-1)
        d = x0.shape[0]
        super().__init__(d, config.popsize or mirrored_popsize(4 + int(math.floor(3 * math.log(d))), True))
        self.config = config
        self._mean = x0
        self.sigmas = np.full(d, float(config.sigma0))
        self.baseline = math.nan  # b: none before the first generation
        self._rng = np.random.default_rng(seed)
        self._eps: np.ndarray | None = None

    @property
    def mean(self) -> np.ndarray:
        return self._mean.copy()

    @property
    def sigma(self) -> float:
        """The geometric mean of the σs."""
        return float(np.exp(np.mean(np.log(self.sigmas))))

    def _ask(self) -> np.ndarray:
        self._eps = self._rng.standard_normal((self.popsize // 2, self.dim)) * self.sigmas  # ε_k ~ N(0, diag σ²)
        out = np.empty((self.popsize, self.dim))
        out[0::2] = self._mean + self._eps  # θ⁺_k = μ + ε_k
        out[1::2] = self._mean - self._eps  # θ⁻_k = μ − ε_k
        return out

    def _tell(self, solutions: np.ndarray, values: np.ndarray) -> None:
        eps, self._eps = self._eps, None
        changed = np.any(solutions != self._asked, axis=1)
        pairs = changed[0::2] | changed[1::2]
        if pairs.any():
            eps = eps.copy()
            eps[pairs] = (solutions[0::2][pairs] - solutions[1::2][pairs]) / 2  # ε'_k = (θ'⁺_k − θ'⁻_k)/2
        r = -values  # rewards: PGPE maximises
        r_plus, r_minus = r[0::2], r[1::2]
        mean_r = float(np.mean((r_plus + r_minus) / 2))
        b = mean_r if math.isnan(self.baseline) else self.baseline
        self._mean, sigmas = pgpe_update(self._mean, self.sigmas, eps, r_plus, r_minus, b,
                                         alpha_mu=self.config.alpha_mu, alpha_sigma=self.config.alpha_sigma)
        self.sigmas = np.maximum(sigmas, self.config.sigma_min)
        g = self.config.baseline_decay
        self.baseline = mean_r if math.isnan(self.baseline) else (1 - g) * self.baseline + g * mean_r  # b ← (1−γ) b + γ r̄

    def stop(self) -> str | None:
        reason = super().stop()
        if reason is None and not np.isfinite(self.sigmas).all():
            reason = "non-finite distribution"
        return reason

    def _state(self) -> State:
        return {"config": self.config.model_dump_json(), "mean": self._mean.copy(), "sigmas": self.sigmas.copy(),
                "baseline": float(self.baseline), "rng": rng_state_to_str(self._rng)}

    @classmethod
    def _from_state(cls, state: State) -> "PGPE":
        opt = cls(np.asarray(state["mean"]), cls.Config.model_validate(json.loads(state["config"])), seed=0)
        opt.sigmas = np.array(state["sigmas"], dtype=np.float64)
        opt.baseline = float(state["baseline"])
        opt._rng = rng_from_str(state["rng"])
        return opt
