"""Constraint handlers: what a decoded body's bound violation costs.

The optimizer never sees constraints: a handler sits between decoding and the
optimizer. For decoded bodies ``morph (n, 16)`` (metres) at generation ``i``::

    handler.check_encoder(encoder)                       # once, after building both
    prep = handler.prepare(morph, lower, upper, i)       # -> Prepared (frozen)
    # simulate prep.simulate_morph[k] where prep.simulate[k]; other returns count as 0
    if prep.repaired_morph is not None:                  # repair with write_back only
        genomes[:, n_weights:] = encoder.encode(prep.repaired_morph)
    values = handler.objective(returns, prep)            # (n,) MINIMISE: to the optimizer
    scores = handler.score(returns, prep)                # (n,) maximise: generalist archive

Members (registry :data:`CONSTRAINTS`, name -> handler class; each class's ``Config``
is its pydantic model, the only source of its defaults):

- ``penalty`` (:mod:`.penalty`): simulate every physical body; penalty
  ``alpha · min(rate**i, max_factor) · violation``; non-physical bodies (a value
  <= 0 or non-finite) are not simulated and get a penalty above every physical one,
  still ordered by their violation. ``objective = penalty - return``.
- ``repair`` (:mod:`.repair`): clip or reflect every value into the bounds, simulate
  the repaired body, no penalty; optionally write the repair back into the genome
  (needs an invertible encoder). ``objective = -return``.
- ``multiobjective`` (:mod:`.multiobjective`): NSGA-II order of (return max,
  violation min), non-physical bodies last; the optimizer is told
  ``front + place / front_size``. ``score`` is the return if feasible, else -inf.

Shared conventions (physical, violation, NaN returns, the one sign flip) are in
:mod:`.base`. Build one with ``CONSTRAINTS.build(spec)`` (or :func:`build_handler`)
from a config, a ``{"kind": ...}`` mapping or a registered name; a run config holds
a :data:`ConstraintConfig`, the union of the members registered now (a plugin's too).
"""

from __future__ import annotations

from typing import Any, Mapping

from pydantic import BaseModel

from coevo.constraints.base import (
    ConstraintConfigBase,
    ConstraintHandler,
    Prepared,
    bound_violation,
    effective_returns,
    is_physical,
)
from coevo.constraints.multiobjective import MultiObjectiveConfig, MultiObjectiveHandler
from coevo.constraints.penalty import PenaltyConfig, PenaltyHandler, penalty_factor
from coevo.constraints.repair import RepairConfig, RepairHandler
from coevo.registry import Registry

CONSTRAINTS: Registry[type[ConstraintHandler]] = Registry("constraint handler")  # make: Member(config)
CONSTRAINTS.register("penalty", PenaltyHandler, "growing linear penalty on bound violation; non-physical bodies not simulated")
CONSTRAINTS.register("repair", RepairHandler, "clip or reflect into the bounds before simulating, no penalty")
CONSTRAINTS.register("multiobjective", MultiObjectiveHandler, "NSGA-II order of (return, violation) told to the optimizer")



def __getattr__(name: str) -> Any:
    if name == "ConstraintConfig":  # the discriminated union a run config holds, as registered now
        return CONSTRAINTS.config_union()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def constraint_config(spec: BaseModel | Mapping[str, Any] | str) -> BaseModel:
    """A config model from a model, a mapping with ``kind``, or a registered name (defaults)."""
    return CONSTRAINTS.config(spec)


def build_handler(spec: BaseModel | Mapping[str, Any] | str = "penalty") -> ConstraintHandler:
    """The handler for ``spec``: ``CONSTRAINTS.build(spec)``."""
    return CONSTRAINTS.build(spec)


__all__ = [
    "CONSTRAINTS", "ConstraintConfig", "ConstraintHandler", "ConstraintConfigBase", "Prepared",
    "build_handler", "constraint_config",
    "PenaltyConfig", "PenaltyHandler", "RepairConfig", "RepairHandler",
    "MultiObjectiveConfig", "MultiObjectiveHandler",
    "bound_violation", "effective_returns", "is_physical", "penalty_factor",
]
