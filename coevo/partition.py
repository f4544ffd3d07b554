"""Environment partitioning (Triebold et al.): when the current phase's generalist
has not improved for ``patience`` generations, the environments on which it scores
at least mean − std of its validation scores become a partition it owns; they
leave E and V, and the next phase trains on the rest, until E is empty."""

from __future__ import annotations

from typing import Any

import numpy as np

from coevo.archive import Archive, Partition


def take(state: Any, archive: Archive, config: Any) -> list[str] | None:
    """Partition now if ``config`` (``PartitionConfig``) says so: record the partition
    in ``archive`` and move ``state`` (``TrainerState``) to the next phase, or finish
    it (``stop_reason = "partitioned"``) when no environment is left; returns the
    environments taken, or None when it is not time."""
    entries = archive.phase_entries(state.phase)
    if not config.enabled or state.since_improvement < config.patience or not entries:
        return None
    owner = entries[-1]
    s = np.array([owner.scores[v] for v in state.val_envs])
    finite = np.isfinite(s)
    thr = float(np.mean(s[finite]) - np.std(s[finite])) if finite.any() else -np.inf
    taken = [v for v, x in zip(state.val_envs, s) if x >= thr]
    if not taken:  # every score non-finite: the whole rest goes
        taken = list(state.val_envs)
    archive.partitions.append(Partition(state.phase, taken, owner.index))
    state.train_envs = [e for e in state.train_envs if e not in taken]
    state.val_envs = [v for v in state.val_envs if v not in taken]
    if not state.train_envs or not state.val_envs:
        state.finished, state.stop_reason = True, "partitioned"
        return taken
    state.phase += 1
    state.phase_generation = 0
    state.since_improvement = 0
    state.best_g = None
    return taken
