"""A partitioned run read as the thesis reads it: an ensemble of its partition
generalists (``coevo.run.partition.generalists``) that scores each terrain by the
best of them, the member with the highest score there (mean return − penalty; ties:
the first member), whose episodes give the terrain's distance, steps and ends.

The pick is made on the very episodes it reports (an oracle over G per terrain, as
the thesis's graphs take the maximum over G): an upper bound on what choosing one
generalist per terrain beforehand would give. ``coevo evaluate`` and ``coevo
compare`` call it with ``--entry ensemble`` and label it so; the cache of its scores
is keyed by ``coevo.evaluation.cache.digest_of`` the members, never one entry's digest.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from coevo.evaluation.suite import TerrainScore, score_entry

ENSEMBLE = "ensemble"
"""The ``--entry`` value of the ensemble reading."""


def ensemble_label(members: Sequence[Any]) -> str:
    """What the ensemble of ``members`` (archive entries) is, wherever it is shown."""
    n = len(members)
    return (f"ensemble of {n} partition generalist{'s' * (n != 1)} (archive entr{'ies' if n != 1 else 'y'} "
            f"{', '.join(str(e.index) for e in members)}): per terrain the best of them")


def best_of(per_member: Sequence[Sequence[TerrainScore]]) -> list[tuple[TerrainScore, int]]:
    """Per terrain (the lists are aligned: member k's scores on the same terrains),
    the highest-scoring member's ``TerrainScore`` and its position k; a NaN score
    loses to any number; ties go to the first member."""
    out = []
    for scores in zip(*per_member):
        key = [s.score if math.isfinite(s.score) else -math.inf for s in scores]
        k = key.index(max(key))
        out.append((scores[k], k))
    return out


def score_ensemble(members: Sequence[Any], terrains: list[str], *, settings: Any, episode_steps: int,
                   seeds: list[int], evaluator: Any) -> list[tuple[TerrainScore, int]]:
    """Every member's episodes on ``terrains`` (``score_entry``), then `best_of`: per
    terrain the chosen member's scores and its archive index."""
    per = [score_entry(m.morphology, m.weights, terrains, settings=settings, episode_steps=episode_steps,
                       seeds=seeds, penalty=m.penalty, evaluator=evaluator) for m in members]
    return [(s, members[k].index) for s, k in best_of(per)]
