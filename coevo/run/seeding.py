"""One seed drives everything: a run's root ``SeedSequence(config.seed)`` and the
children each component draws from, keyed by what they are for.

``child_seed(root, COMPONENT, phase_or_generation, ...)`` is the child at that
``spawn_key``, which is what ``SeedSequence.spawn`` would hand out, but
addressable after a resume (no spawn counter to restore).
"""

from __future__ import annotations

import numpy as np

INIT, OPTIMIZER, EPISODES, SCHEDULE, VALIDATION = range(5)
"""The root's spawn keys, one per component: the initial genes (per search), the
optimizer's sampling (per search), the training episodes' reset seeds (per
generation), the schedule (per phase) and the validation episodes (per environment).
A search is a phase's first (key ``(phase,)``) or one of its restarts (``search_key``)."""

EVALUATION = 100
"""The spawn key of the replays' reset seeds (``coevo evaluate``, ``compare``,
``report``, ``render``): episode k of every terrain uses child (EVALUATION, k)."""

BOOTSTRAP = 101
"""The spawn key of ``coevo compare``'s bootstrap resamples, under a root made of
an arm's run seeds (``coevo.cli.compare_arms``)."""


def child_seed(root: np.random.SeedSequence, *key: int) -> np.random.SeedSequence:
    """The child of ``root`` at ``spawn_key = key`` (``root.spawn()`` addresses children the same way)."""
    return np.random.SeedSequence(root.entropy, spawn_key=tuple(root.spawn_key) + tuple(key))


def search_key(phase: int, restart: int = 0) -> tuple[int, ...]:
    """The key of a search's INIT and OPTIMIZER children: ``(phase,)`` for a phase's
    first search (so runs without restarts keep their seeds), ``(phase, restart)``
    for restart ``restart`` ≥ 1 (``coevo.run.restart``)."""
    return (phase,) if restart == 0 else (phase, restart)


def int_seed(ss: np.random.SeedSequence) -> int:
    """A ``uint32`` seed from ``ss`` (an episode's reset seed)."""
    return int(ss.generate_state(1, dtype=np.uint32)[0])
