"""What one generation of the run loop works with, besides the algorithm: its
stages (``Planned``: asked and decoded; ``Learned``: told), the episodes it asks
for (``Batch``) and those a map ran (``Episodes``), the statistics the metrics
record, and a constraint handler's ``Prepared`` cut to one individual (validation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np


@dataclass
class Batch:
    """Episodes to run: ``jobs``, and for each the ``(individual, environment)`` cell
    of the ``shape = (n, k)`` arrays its result goes to."""

    jobs: list
    where: list[tuple[int, int]]
    shape: tuple[int, int]

    def gather(self, results: list) -> "Episodes":
        """The ``Episodes`` of ``results`` (one per job, in job order); their ``results``
        individual by individual, whatever the job order (the observation statistics
        take them in that order)."""
        order = sorted(range(len(results)), key=self.where.__getitem__)
        out = Episodes(np.zeros(self.shape), np.full(self.shape, np.nan), len(self.jobs), 0,
                       [results[t] for t in order])
        for (i, j), r in zip(self.where, results):
            out.returns[i, j] = r.total_return if math.isfinite(r.total_return) else -np.inf
            out.distances[i, j] = r.distance if r.steps else np.nan
            out.steps += r.steps
        return out


@dataclass
class Planned:
    """A generation asked and decoded (``Algorithm.plan``): its training episodes to run."""

    generation: int
    phase: int
    envs: list[str]
    genomes: np.ndarray  # as told to the optimizer (repaired, where the handler writes back)
    weights: np.ndarray  # the controllers that run (observation statistics folded in)
    prep: Any  # the constraint handler's Prepared
    norm: tuple[np.ndarray, np.ndarray] | None
    train: Batch


@dataclass
class Learned:
    """A generation told (``Algorithm.learn``): its training outcome and, on a validating
    generation, the candidate's validation episodes to run."""

    plan: Planned
    train: "Episodes"
    returns: np.ndarray
    scores: np.ndarray
    best: int
    sigma: float
    validation: Batch | None
    candidate: "Candidate | None" = None


@dataclass
class Candidate:
    """The individual a validating generation scores on V (``Algorithm._candidate``): its
    genome, its controller as run (``(1, n_params)``) and the handler's ``Prepared`` (one row)."""

    genome: np.ndarray
    weights: np.ndarray
    prep: Any


@dataclass
class Episodes:
    """What a ``Batch`` of episodes ran (``Batch.gather``): ``(n, k)`` returns (−inf: not finite) and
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
