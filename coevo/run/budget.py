"""What ends a run: whichever of the budget's limits (``BudgetConfig``) is reached
first, and how far along the run is (for the progress display)."""

from __future__ import annotations

from typing import Any

LIMITS = (("generations", "generation", "generations"), ("evaluations", "evaluations", "evaluations"),
          ("env_steps", "env_steps", "env_steps"), ("wall_time_s", "wall_s", "wall_time"))
"""(budget field, trainer-state field, the stop reason it gives), in the order checked."""


def exhausted(budget: Any, state: Any) -> str | None:
    """The stop reason of the first limit ``state`` has reached, or None."""
    for limit, spent, reason in LIMITS:
        cap = getattr(budget, limit)
        if cap is not None and getattr(state, spent) >= cap:
            return reason
    return None


def exhausted_unfinished(budget: Any, state: Any) -> str | None:
    """``exhausted`` ignoring a recorded finish (after a resume extended the budget);
    a run that partitioning finished stays finished."""
    return "partitioned" if state.stop_reason == "partitioned" else exhausted(budget, state)


def fraction_done(budget: Any, state: Any) -> float:
    """How far along the nearest limit the run is, 0..1."""
    parts = [getattr(state, spent) / getattr(budget, limit) for limit, spent, _ in LIMITS if getattr(budget, limit)]
    return min(1.0, max(parts)) if parts else 0.0
