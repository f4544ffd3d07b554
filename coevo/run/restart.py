"""Restarts with a growing population, IPOP-style (Auger & Hansen 2005, "A restart
CMA evolution strategy with increasing population size", CEC 2005): when the
generalist has not improved for ``patience`` generations, the search begins again
with a fresh optimizer of the same kind, σ back at its ``sigma0`` and λ multiplied
by ``popsize_factor``, at most ``max_restarts`` times.

Unlike IPOP, which restarts when a run's own termination criteria fire, the
trigger is the archive's improvement counter (``Archive.since_improvement``), the
one partitioning waits on; the archive is kept, so a restart never loses the
generalist, and the new search enters the archive only by beating it. The new
search's mean is the generalist's genome (``start = "generalist"``) or a fresh
draw of the initial genes as at generation 0 (``"random"``, as IPOP does).

``due`` decides (it changes nothing), ``grown`` gives the new search's optimizer
config; ``coevo.run.algorithm`` (``Algorithm._maybe_restart``) builds the optimizer,
its seeds addressed by the restart's number (``coevo.run.seeding.search_key``).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from coevo.run.archive import Archive


class RestartConfig(BaseModel):
    """Restarts of the search when the generalist stops improving (off: one search per phase)."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", validate_assignment=True)

    enabled: bool = Field(False, description="Restart the optimizer when g stops improving (IPOP-style).")
    patience: int = Field(100, ge=1, description="Generations without an archive append (from validate_from on) "
                                                 "before a restart.")
    popsize_factor: float = Field(2.0, ge=1, le=100, description="Each restart multiplies λ by this (IPOP: 2), "
                                  "rounded to what the optimizer takes (even with mirrored samples), at most its maximum.")
    start: Literal["generalist", "random"] = Field(
        "generalist", description="The new search's mean: the archive's last entry's genome (generalist) or a fresh "
        "draw of the initial genes, as at generation 0 (random, as IPOP does).")
    max_restarts: int = Field(9, ge=1, le=1000, description="Restarts at most; then the last search runs on.")


def due(archive: Archive, phase: int, restarts: int, config: RestartConfig) -> bool:
    """Whether the search restarts now: restarts on, fewer than ``max_restarts`` so far,
    ``patience`` generations without an append (``archive.since_improvement``) and a
    generalist in ``phase`` to keep (partitioning's condition too)."""
    return (config.enabled and restarts < config.max_restarts and archive.since_improvement >= config.patience
            and bool(archive.phase_entries(phase)))


def grown(optimizer: Any, popsize: int, factor: float) -> Any:
    """The optimizer config (``optimizer``, any member's: a pydantic model with
    ``popsize``) of the next search: ``popsize`` × ``factor``, rounded half up, at
    most the config's bound on ``popsize``, made even when it samples ``mirrored``
    pairs; every other field as it is (``sigma0`` included: σ starts again)."""
    cap = _popsize_cap(type(optimizer))
    lam = min(math.floor(popsize * factor + 0.5), cap)
    if getattr(optimizer, "mirrored", False) and lam % 2:
        lam = lam + 1 if lam < cap else lam - 1
    return type(optimizer).model_validate({**optimizer.model_dump(), "popsize": lam})


def _popsize_cap(model: type[BaseModel]) -> int:
    """The largest ``popsize`` the config model allows (its ``le`` bound)."""
    from coevo.strategies.base import MAX_POPSIZE

    field = model.model_fields.get("popsize")
    bounds = [m.le for m in (field.metadata if field is not None else []) if getattr(m, "le", None) is not None]
    return int(min(bounds)) if bounds else MAX_POPSIZE
