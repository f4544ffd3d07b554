"""Score one archive entry on a set of environments (``coevo evaluate``)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from coevo.body.ant_settings import AntSettings
from coevo.evaluation.contract import CONTROL_DT, Evaluator, Job
from coevo.evaluation.pool import LocalEvaluator


WALKS_M = 10.0
"""A distance (m) an episode must reach to count in ``summarise``'s ``walks`` share."""


@dataclass
class TerrainScore:
    """One entry's episodes on one terrain: per episode its return, forward distance
    (m, torso x at the end − x after the reset), steps and how it ended."""

    terrain: str
    returns: list[float]  # one per episode
    score: float  # mean return − the entry's penalty
    distances: list[float] = field(default_factory=list)
    steps: list[int] = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)

    @property
    def distance(self) -> float:
        """Mean forward distance over the episodes, m (NaN if none was simulated)."""
        return float(np.mean(self.distances)) if self.distances else float("nan")

    @property
    def speed(self) -> float:
        """Mean forward speed, m/s: the distances over the episodes' durations."""
        t = sum(self.steps) * CONTROL_DT
        return float(sum(self.distances) / t) if t else float("nan")

    def to_json(self) -> dict[str, Any]:
        return {"terrain": self.terrain, "score": self.score, "returns": self.returns, "distance": self.distance,
                "speed": self.speed, "distances": self.distances, "steps": self.steps, "reasons": self.reasons}


TERRAINS_PER_MAP = 16
"""Terrains whose episodes ``score_entry`` hands the evaluator in one ``map``."""


def score_entry(
    morphology: np.ndarray,
    weights: np.ndarray,
    terrains: list[str],
    *,
    settings: AntSettings,
    episode_steps: int,
    seeds: list[int],
    penalty: float = 0.0,
    evaluator: Evaluator | None = None,
) -> list[TerrainScore]:
    """Run ``len(seeds)`` episodes on each terrain; ``score`` is the mean return − ``penalty``.
    The evaluator gets `TERRAINS_PER_MAP` terrains' episodes at a time, so however many
    terrains are scored, at most that many terrains' models (~9 MB each) are alive."""
    ev = evaluator or LocalEvaluator(1)
    results = []
    for first in range(0, len(terrains), TERRAINS_PER_MAP):
        results += ev.map([Job(morphology, weights, t, s, settings, episode_steps)
                           for t in terrains[first : first + TERRAINS_PER_MAP] for s in seeds])
    out = []
    k = 0
    for t in terrains:
        rs = results[k : k + len(seeds)]
        k += len(seeds)
        rets = [float(r.total_return) for r in rs]
        out.append(TerrainScore(t, rets, float(np.mean(rets)) - penalty,
                                [float(r.distance) if r.steps else float("nan") for r in rs],  # nan: not simulated
                                [int(r.steps) for r in rs], [r.reason for r in rs]))
    return out


def summarise(scores: list[TerrainScore]) -> dict[str, Any]:
    """Mean and std of the scores, overall and per terrain type (flat, rough, hills);
    the median and mean distance, the share of environments whose mean distance is at
    least ``WALKS_M`` and the episodes' termination reasons."""
    vals = np.array([s.score for s in scores])
    dist = np.array([s.distance for s in scores])
    by_kind: dict[str, list[TerrainScore]] = {}
    for s in scores:
        by_kind.setdefault(s.terrain.split(":")[0], []).append(s)
    reasons = Counter(r for s in scores for r in s.reasons)
    return {
        "mean": float(vals.mean()) if len(vals) else float("nan"),
        "std": float(vals.std()) if len(vals) else float("nan"),
        "n": len(vals),
        **_distances(dist),
        "reasons": dict(sorted(reasons.items())),
        "by_type": {
            k: {"mean": float(np.mean([s.score for s in v])), "std": float(np.std([s.score for s in v])), "n": len(v),
                **_distances(np.array([s.distance for s in v]))}
            for k, v in by_kind.items()
        },
    }


def _distances(dist: np.ndarray) -> dict[str, float]:
    f = dist[np.isfinite(dist)]
    if not f.size:
        return {"median_distance": float("nan"), "mean_distance": float("nan"), "walks": float("nan")}
    return {"median_distance": float(np.median(f)), "mean_distance": float(np.mean(f)),
            "walks": float(np.mean(f >= WALKS_M))}
