"""Environment partitioning (Triebold et al.): when the current phase's generalist
has not improved for ``patience`` generations, the environments on which it scores
at least mean − std of its validation scores become a partition it owns; they
leave E and V, and the next phase trains on the rest, until E is empty.

``choose`` decides (it changes nothing); ``advance`` moves the trainer's state to
the next phase (the one object it changes); the archive records the partition
itself (``Archive.close_phase``). ``coevo.run.algorithm`` calls the three in turn.
``generalists`` reads a finished run's G: the generalists of its partitions."""

from __future__ import annotations

from typing import Any

import numpy as np

from coevo.errors import ArgumentError
from coevo.run.archive import Archive, ArchiveEntry


def choose(archive: Archive, phase: int, val_envs: list[str], config: Any) -> list[str] | None:
    """The environments ``phase``'s generalist (its last entry in ``archive``) takes
    now, or None when it is not time: partitioning off (``config``, a
    ``PartitionConfig``), fewer than ``patience`` generations without improvement
    (``archive.since_improvement``), or no entry in the phase yet. Taken: the
    environments of ``val_envs`` it scores ≥ mean − std of its finite scores there
    (−inf when none is finite); all of ``val_envs`` when that takes none (NaN scores)."""
    entries = archive.phase_entries(phase)
    if not config.enabled or archive.since_improvement < config.patience or not entries:
        return None
    owner = entries[-1]
    s = np.array([owner.scores[v] for v in val_envs])
    finite = np.isfinite(s)
    thr = float(np.mean(s[finite]) - np.std(s[finite])) if finite.any() else -np.inf
    taken = [v for v, x in zip(val_envs, s) if x >= thr]
    return taken or list(val_envs)  # nothing met the threshold (NaN scores): the whole rest goes


def advance(state: Any, taken: list[str]) -> bool:
    """Move ``state`` (``TrainerState``) past a partition of ``taken``: they leave E and
    V; then the next phase begins, or, when E or V is empty, the run is finished
    (``stop_reason = "partitioned"``). Returns whether training goes on."""
    state.train_envs = [e for e in state.train_envs if e not in taken]
    state.val_envs = [v for v in state.val_envs if v not in taken]
    if not state.train_envs or not state.val_envs:
        state.finished, state.stop_reason = True, "partitioned"
        return False
    state.phase += 1
    state.phase_generation = 0
    return True


def generalists(archive: Archive, what: str = "this archive") -> list[ArchiveEntry]:
    """The run's partition generalists, G in the thesis (``--entry ensemble`` scores a
    terrain by the best of them): the owner of each partition, in order, then the last
    entry when its phase has no partition yet (a run stopped by its budget: that phase's
    generalist holds the environments left). ArgumentError naming ``entry`` when the
    archive (``what``, e.g. its run directory) has no partition."""
    if not archive.partitions:
        raise ArgumentError("entry", "ensemble needs a partitioned run (training.partition.enabled and at least one "
                            f"partition); {what} has none: use last, best or an index")
    owners = [archive.entries[p.entry] for p in archive.partitions]
    last = archive.entries[-1]
    if last.phase not in {p.phase for p in archive.partitions}:
        owners.append(last)
    return list({e.index: e for e in owners}.values())
