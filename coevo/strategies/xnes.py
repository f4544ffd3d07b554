"""xNES, the exponential natural evolution strategy.

From Glasmachers, Schaul, Sun, Wierstra & Schmidhuber, "Exponential Natural
Evolution Strategies" (GECCO 2010), Algorithm 1, and Wierstra, Schaul,
Glasmachers, Sun, Peters & Schmidhuber, "Natural Evolution Strategies" (JMLR 15,
2014), Algorithm 5 (xNES), Sec. 3.1 (fitness shaping) and Table 1 (defaults).

Search distribution ``N(μ, σ² B Bᵀ)`` with ``det B = 1``. One generation::

    s_k ~ N(0, I),  z_k = μ + σ B s_k                       k = 1..λ
    u_k = utility of z_k's rank (best first)
    ∇_δ J = Σ u_k s_k
    ∇_M J = Σ u_k (s_k s_kᵀ − I)
    ∇_σ J = tr(∇_M J) / d
    ∇_B J = ∇_M J − ∇_σ J · I
    μ ← μ + η_μ σ B ∇_δ J
    σ ← σ exp(η_σ/2 · ∇_σ J)
    B ← B expm(η_B/2 · ∇_B J)

Sampling with ``B s`` and updating with ``B ← B expm(·)`` (right
multiplication) is the papers' convention: the gradient is taken in the local
coordinates ``s``. The matrix exponential is a full matrix exponential (not
elementwise); it is computed exactly through an eigendecomposition of the
symmetric ``∇_B J``, which has rank at most λ plus a multiple of the identity,
so it costs O(d²λ) rather than O(d³) (see `times_expm_of_grad_B`).

Defaults (Wierstra et al. 2014, Table 1): λ = 4 + ⌊3 ln d⌋, η_μ = 1,
η_σ = η_B = (9 + 3 ln d) / (5 d √d).

Beyond the papers (the first two leave the papers' maths unchanged):
- tied values share their utilities (the mean of the utilities of the ranks
  they occupy), so the update does not depend on how ties are ordered;
- ``det B = 1`` is restored by dividing ``B`` by ``|det B|^(1/d)`` every
  `RENORMALISE_EVERY` generations; the exponential's determinant is 1 exactly
  (its exponents are made to sum to zero), so this only removes rounding drift;
- a told solution that differs from the asked one (a repaired genome) enters
  the update with the sample that would have produced it,
  s'_k = B⁻¹(z'_k − μ)/σ (no length clipping);
- `XNES.stop` reports when σ falls below ``tol_sigma`` (σ has collapsed: the
  geometric-mean standard deviation is too small to make progress) or the
  distribution became non-finite. The trainer decides what to do with it.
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

RENORMALISE_EVERY = 100
"""Generations between re-normalisations of ``B`` to ``det B = 1`` (an O(d³) LU)."""


class XNESConfig(BaseModel):
    """Settings of xNES; ``None`` means the papers' default for the dimension."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", frozen=True)

    kind: Literal["xnes"] = "xnes"
    sigma0: float = Field(0.01, gt=0, le=1e3, description="initial step size σ, genome units")
    popsize: int | None = Field(
        None, ge=2, le=MAX_POPSIZE, description=f"λ, solutions per generation, at most {MAX_POPSIZE}; None: 4 + ⌊3 ln d⌋"
    )
    eta_mu: float = Field(1.0, gt=0, le=10, description="learning rate of the mean η_μ (dimensionless)")
    eta_sigma: float | None = Field(
        None, gt=0, le=10, description="learning rate of σ, η_σ; None: (9 + 3 ln d)/(5 d √d)"
    )
    eta_B: float | None = Field(
        None, gt=0, le=10, description="learning rate of B, η_B; None: (9 + 3 ln d)/(5 d √d)"
    )
    tol_sigma: float = Field(
        1e-12, ge=0, description="stop() reports once σ < tol_sigma, genome units (0: never)"
    )
    mirrored: bool = Field(
        False, description="mirrored (antithetic) samples ±s (Brockhoff et al. 2010); the default λ is rounded up to even"
    )

    @model_validator(mode="after")
    def _even(self) -> "XNESConfig":
        if self.mirrored and self.popsize is not None and self.popsize % 2:
            raise ValueError(f"mirrored sampling needs an even popsize (got {self.popsize})")
        return self


# -- the maths, as pure functions ------------------------------------------------------
def default_popsize(dim: int) -> int:
    """λ = 4 + ⌊3 ln d⌋ (Wierstra et al. 2014, Table 1); 23 at d = 744."""
    return 4 + int(math.floor(3 * math.log(dim)))


def default_learning_rate(dim: int) -> float:
    """η_σ = η_B = (9 + 3 ln d) / (5 d √d) (Wierstra et al. 2014, Table 1)."""
    return (9 + 3 * math.log(dim)) / (5 * dim * math.sqrt(dim))


def utilities(values: np.ndarray) -> np.ndarray:
    """Rank-based utilities of ``(λ,)`` finite values, lower value = better,
    returned in the order of ``values``. They sum to zero.

    u_k = max(0, ln(λ/2 + 1) − ln k) / Σ_j max(0, ln(λ/2 + 1) − ln j) − 1/λ for
    rank k = 1 (best) .. λ (Wierstra et al. 2014, Sec. 3.1). Equal values share
    the mean utility of the ranks they occupy.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or not np.isfinite(values).all():
        raise ValueError("utilities() needs a 1-D array of finite values")
    lam = len(values)
    ranks = np.arange(1, lam + 1)
    w = np.maximum(0.0, math.log(lam / 2 + 1) - np.log(ranks))
    by_rank = w / w.sum() - 1.0 / lam  # u_k, k = rank
    order = np.argsort(values, kind="stable")  # order[k-1] has rank k
    _, group = np.unique(values[order], return_inverse=True)  # tie groups, in rank order
    by_rank = (np.bincount(group, weights=by_rank) / np.bincount(group))[group]
    u = np.empty(lam)
    u[order] = by_rank
    return u


def times_expm_of_grad_B(B: np.ndarray, s: np.ndarray, u: np.ndarray, c: float) -> np.ndarray:
    """``B · expm(c ∇_B J)`` for ∇_B J = Σ u_k (s_k s_kᵀ − I) − tr(·)/d · I, exactly, in O(d²λ).

    ``s`` is ``(λ, d)``, ``u`` is ``(λ,)``. Write ∇_M J = Sᵀ diag(u) S − (Σu) I.
    With a thin QR ``Sᵀ = Q R`` and ``R diag(u) Rᵀ = V Λ Vᵀ``, ``Sᵀ diag(u) S =
    W Λ Wᵀ`` with orthonormal ``W = Q V`` (d × min(λ, d)). The identity terms
    cancel into one scalar, ∇_B J = W Λ Wᵀ − g I with g = tr(W Λ Wᵀ)/d = ΣΛ/d, so

        expm(c ∇_B J) = e^(−c g) · (I + W (e^(cΛ) − 1) Wᵀ),

    whose determinant e^(−c g d) · e^(c ΣΛ) is 1.
    """
    d = B.shape[0]
    q, r = np.linalg.qr(s.T)  # Sᵀ = Q R, Q: (d, k), R: (k, λ)
    lam_, v = np.linalg.eigh((r * u) @ r.T)  # R diag(u) Rᵀ = V Λ Vᵀ
    w = q @ v  # Sᵀ diag(u) S = W Λ Wᵀ
    g = lam_.sum() / d  # g = tr(Sᵀ diag(u) S) / d = (∇_σ J + Σu)
    bw = B @ w
    return math.exp(-c * g) * (B + (bw * np.expm1(c * lam_)) @ w.T)


def xnes_update(
    mean: np.ndarray,
    sigma: float,
    B: np.ndarray,
    s: np.ndarray,
    u: np.ndarray,
    *,
    eta_mu: float,
    eta_sigma: float,
    eta_B: float,
) -> tuple[np.ndarray, float, np.ndarray]:
    """One xNES update (Glasmachers et al. 2010, Alg. 1; Wierstra et al. 2014, Alg. 5).

    Args:
        mean: ``(d,)`` μ.  sigma: σ.  B: ``(d, d)`` with det B = 1.
        s: ``(λ, d)`` the standard-normal samples, z_k = μ + σ B s_k.
        u: ``(λ,)`` their utilities, aligned with ``s`` (see `utilities`).
    Returns:
        the new ``(mean, sigma, B)``; the inputs are not modified.
    """
    d = mean.shape[0]
    grad_delta = u @ s  # ∇_δ J = Σ_k u_k s_k
    # ∇_M J = Σ_k u_k (s_k s_kᵀ − I) is never formed: its trace, and B expm(·) below, suffice.
    grad_sigma = u @ (np.einsum("ij,ij->i", s, s) - d) / d  # ∇_σ J = tr(∇_M J)/d = Σ_k u_k (‖s_k‖² − d)/d
    # ∇_B J = ∇_M J − ∇_σ J · I  (inside times_expm_of_grad_B)
    new_mean = mean + eta_mu * sigma * (B @ grad_delta)  # μ ← μ + η_μ σ B ∇_δ J
    new_sigma = sigma * math.exp(0.5 * eta_sigma * grad_sigma)  # σ ← σ exp(η_σ/2 ∇_σ J)
    new_B = times_expm_of_grad_B(B, s, u, 0.5 * eta_B)  # B ← B expm(η_B/2 ∇_B J)
    return new_mean, new_sigma, new_B


def unit_determinant(B: np.ndarray) -> np.ndarray:
    """``B / |det B|^(1/d)``, so that ``|det B| = 1``."""
    sign, logdet = np.linalg.slogdet(B)
    if sign == 0 or not math.isfinite(logdet):
        raise FloatingPointError("B became singular")
    return B * math.exp(-logdet / B.shape[0])


# -- the optimizer ----------------------------------------------------------------------
class XNES(Optimizer):
    """xNES with a full ``B`` (see the module docstring).

    Args:
        x0: ``(d,)`` initial mean μ.
        config: `XNESConfig` (``sigma0`` is the initial σ; B starts as I).
        seed: an int or a ``numpy.random.SeedSequence`` for ``np.random.default_rng``.
    """

    kind = "xnes"
    Config = XNESConfig

    def __init__(self, x0: np.ndarray, config: XNESConfig | None = None, *, seed) -> None:
        config = XNESConfig() if config is None else config
        x0 = np.array(x0, dtype=np.float64).reshape(-1)
        d = x0.shape[0]
        super().__init__(d, config.popsize or mirrored_popsize(default_popsize(d), config.mirrored))
        self.config = config
        self.eta_mu = float(config.eta_mu)
        self.eta_sigma = float(config.eta_sigma or default_learning_rate(d))
        self.eta_B = float(config.eta_B or default_learning_rate(d))
        self._mean = x0
        self._sigma = float(config.sigma0)
        self.B = np.eye(d)
        self._rng = np.random.default_rng(seed)
        self._s: np.ndarray | None = None

    @property
    def mean(self) -> np.ndarray:
        return self._mean.copy()

    @property
    def sigma(self) -> float:
        return self._sigma

    def _ask(self) -> np.ndarray:
        self._s = standard_normal_samples(self._rng, self.popsize, self.dim, self.config.mirrored)  # s_k ~ N(0, I)
        return self._mean + self._sigma * (self._s @ self.B.T)  # z_k = μ + σ B s_k

    def _tell(self, solutions: np.ndarray, values: np.ndarray) -> None:
        """A row told as asked uses its sample s_k as drawn; a modified row z'_k
        (e.g. a repaired genome) uses s'_k = B⁻¹(z'_k − μ)/σ, the sample that
        would have produced it (one O(d³) solve, only in generations with one)."""
        s, self._s = self._s, None
        changed = np.any(solutions != self._asked, axis=1)
        if changed.any():
            s = s.copy()
            s[changed] = np.linalg.solve(self.B, ((solutions[changed] - self._mean) / self._sigma).T).T
        self._mean, self._sigma, self.B = xnes_update(
            self._mean, self._sigma, self.B, s, utilities(values),
            eta_mu=self.eta_mu, eta_sigma=self.eta_sigma, eta_B=self.eta_B,
        )
        if (self.generation + 1) % RENORMALISE_EVERY == 0:
            self.B = unit_determinant(self.B)

    def stop(self) -> str | None:
        reason = super().stop()
        if reason is None and not np.isfinite(self.B).all():
            reason = "non-finite distribution"
        if reason is None and self._sigma < self.config.tol_sigma:
            reason = f"sigma {self._sigma:.3g} < tol_sigma {self.config.tol_sigma:.3g}"
        return reason

    def _state(self) -> State:
        return {
            "config": self.config.model_dump_json(),
            "mean": self._mean.copy(),
            "sigma": self._sigma,
            "B": self.B.copy(),
            "rng": rng_state_to_str(self._rng),
        }

    @classmethod
    def _from_state(cls, state: State) -> "XNES":
        config = cls.Config.model_validate(json.loads(state["config"]))
        opt = cls(np.asarray(state["mean"]), config, seed=0)
        opt._sigma = float(state["sigma"])
        opt.B = np.array(state["B"], dtype=np.float64)
        opt._rng = rng_from_str(state["rng"])
        return opt
