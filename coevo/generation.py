"""What one generation of the run loop works with, besides the algorithm: the
episodes a map ran (``Episodes``), the statistics the metrics record, and a
constraint handler's ``Prepared`` cut to one individual (validation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np


@dataclass
class Episodes:
    """What ``Trainer._episodes`` ran: ``(n, k)`` returns (−inf: not finite) and
    forward distances (NaN: not simulated), episodes, control steps, the results."""

    returns: np.ndarray
    distances: np.ndarray
    n: int
    steps: int
    results: list


def finite_stat(stat: Callable[[np.ndarray], Any], x: np.ndarray) -> float:
    """``stat`` (np.mean, np.median) of the finite values of ``x``; NaN if there are none."""
    f = np.asarray(x, dtype=np.float64)
    f = f[np.isfinite(f)]
    return float(stat(f)) if f.size else math.nan


def finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def fitness_stats(scores: np.ndarray) -> dict[str, float | None]:
    """Best, mean and median of the finite scores (None where there are none)."""
    f = scores[np.isfinite(scores)]
    if not f.size:
        return {"best": None, "mean": None, "median": None}
    return {"best": float(f.max()), "mean": float(f.mean()), "median": float(np.median(f))}


def repeat_prepared(prep: Any, i: int, k: int) -> Any:
    """The handler's ``Prepared`` for individual ``i`` alone, repeated ``k`` times."""
    import dataclasses

    rows = np.full(k, i)
    fields = {}
    for f in dataclasses.fields(prep):
        v = getattr(prep, f.name)
        fields[f.name] = v[rows] if isinstance(v, np.ndarray) else v
    return type(prep)(**fields)
