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


def spent_by(records: list[dict[str, Any]]) -> Any:
    """What a run with these ``metrics.jsonl`` records has spent, as the trainer state's
    fields ``exhausted`` reads (for a run whose checkpoint, holding the state, is gone)."""
    from types import SimpleNamespace

    last = records[-1] if records else {}
    return SimpleNamespace(generation=last.get("generation", -1) + 1, evaluations=last.get("total_evaluations", 0),
                           env_steps=last.get("total_env_steps", 0), wall_s=sum(r.get("wall_s", 0.0) for r in records))


def finished_by(records: list[dict[str, Any]], budget: Any) -> bool:
    """Whether a run with these records ended: a budget limit reached, or its last
    generation partitioned off what was left (``training.partition``)."""
    return exhausted(budget, spent_by(records)) is not None or bool(records and "partitioned" in records[-1])
