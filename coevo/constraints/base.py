"""What every constraint handler shares: the bound violation, :class:`Prepared`, the interface.

A handler wraps the genome -> fitness path in two steps, around the simulation::

    prep = handler.prepare(morph, lower, upper, generation)   # before simulating
    # simulate prep.simulate_morph[i] for each i with prep.simulate[i]
    values = handler.objective(returns, prep)   # (n,) to MINIMISE: tell the optimizer
    scores = handler.score(returns, prep)       # (n,) to MAXIMISE: the generalist archive

Conventions shared by all members:
- A body is *physical* when all 16 values are finite and > 0. Bodies that are not
  physical are never simulated (``simulate`` False): their return counts as 0 whatever
  the trainer passes for them, and ``simulate_morph`` holds the bounds' midpoint
  there so the array is always simulatable.
- ``violation`` is the total bound violation ``Σ_j max(0, lb_j - M_j) + max(0, M_j - ub_j)``
  of the *decoded* body, metres, with each term capped at ``violation_cap`` and a
  non-finite value counting as the cap: always finite and >= 0, ordered by distance up
  to the cap.
- A NaN return (a failed simulation) counts as -inf: the worst return.
- The sign flips in one place: ``objective = -score`` for ``penalty`` and ``repair``;
  ``multiobjective`` tells the optimizer Pareto-rank values instead.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from coevo.encoders.base import N_MORPH, as_batch, check_bounds


class ConstraintConfigBase(BaseModel):
    """Fields every handler's config has."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", frozen=True)

    violation_cap: float = Field(
        1e3, gt=0,
        description="Cap on one value's bound violation, metres; a non-finite value counts as "
        "the cap. Keeps violations and penalties finite.",
    )


def is_physical(morph: np.ndarray) -> np.ndarray:
    """``(n,)`` bool: every value of the row finite and > 0."""
    with np.errstate(invalid="ignore"):
        return (np.isfinite(morph) & (morph > 0)).all(axis=1)


def bound_violation(morph: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                    cap: float) -> np.ndarray:
    """``(n,)`` total bound violation, metres; each term ``min(cap, distance)``, non-finite -> cap."""
    with np.errstate(invalid="ignore", over="ignore"):
        d = np.maximum(0.0, lower - morph) + np.maximum(0.0, morph - upper)
    d = np.where(np.isfinite(morph), np.minimum(d, cap), cap)
    return d.sum(axis=1)


def midpoint(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    return 0.5 * (lower + upper)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Prepared:
    """What a handler decided before the simulation; arrays are read-only.

    Attributes:
        simulate_morph: ``(n, 16)`` metres, the body each individual is simulated with.
        simulate: ``(n,)`` bool; False: don't simulate, the return counts as 0.
        penalty: ``(n,)`` >= 0, finite, subtracted from the return in :meth:`score`.
        violation: ``(n,)`` >= 0, finite, bound violation of the decoded body (capped, metres).
        physical: ``(n,)`` bool, the decoded body is finite and > 0 everywhere.
        generation: the generation it was prepared for.
        repaired_morph: ``(n, 16)`` or None; when set (``repair`` with ``write_back``), the
            trainer replaces the morphology genes by ``encoder.encode(repaired_morph)``.
    """

    simulate_morph: np.ndarray
    simulate: np.ndarray
    penalty: np.ndarray
    violation: np.ndarray
    physical: np.ndarray
    generation: int
    repaired_morph: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("simulate_morph", "simulate", "penalty", "violation", "physical"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        if self.repaired_morph is not None:
            object.__setattr__(self, "repaired_morph", _frozen(self.repaired_morph))

    def __len__(self) -> int:
        return self.simulate.shape[0]


def effective_returns(returns: Any, prepared: Prepared) -> np.ndarray:
    """``(n,)`` returns as the handlers count them: 0 where not simulated, NaN -> -inf."""
    r = np.asarray(returns, dtype=np.float64).reshape(-1)
    if r.shape != (len(prepared),):
        raise ValueError(f"returns must have shape ({len(prepared)},), got {np.shape(returns)}")
    r = np.where(prepared.simulate, r, 0.0)
    return np.where(np.isnan(r), -np.inf, r)


class ConstraintHandler(ABC):
    """Turns decoded bodies and returns into optimizer values and archive scores.

    Build one from its config (``None``: the defaults). See the module doc for the
    calling sequence; ``lower``/``upper`` are ``(16,)`` metres with ``0 < lower <= upper``.
    """

    Config: ClassVar[type[ConstraintConfigBase]]

    def __init__(self, config: ConstraintConfigBase | None = None) -> None:
        if config is None:
            config = self.Config()
        if not isinstance(config, self.Config):
            raise TypeError(f"{type(self).__name__} needs a {self.Config.__name__}, got {type(config).__name__}")
        self.config = config

    def check_encoder(self, encoder: Any) -> None:
        """Raise ``ValueError`` if this handler cannot work with ``encoder``; call it once
        after building both. Only ``repair`` with ``write_back`` has a requirement."""

    def prepare(self, morph: Any, lower: Any, upper: Any, generation: int) -> Prepared:
        """Decide, for decoded bodies ``morph (n, 16)`` (metres) at ``generation`` (>= 0),
        what is simulated with which body, and the penalties."""
        m, _ = as_batch(morph, N_MORPH, "morphology")
        lo, up = check_bounds(lower, upper)
        if int(generation) != generation or generation < 0:
            raise ValueError(f"generation must be an integer >= 0, got {generation!r}")
        return self._prepare(m, lo, up, int(generation))

    @abstractmethod
    def _prepare(self, morph: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 generation: int) -> Prepared: ...

    def score(self, returns: Any, prepared: Prepared) -> np.ndarray:
        """``(n,)`` to maximise, for the generalist archive: ``return - penalty``."""
        return effective_returns(returns, prepared) - prepared.penalty

    def objective(self, returns: Any, prepared: Prepared) -> np.ndarray:
        """``(n,)`` to minimise, for the optimizer: ``-(return - penalty)``, the sign flip."""
        return -self.score(returns, prepared)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.config!r})"
