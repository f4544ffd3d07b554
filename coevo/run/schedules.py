"""Training schedules: which environment of E a generation trains on.

A schedule is a pure function ``pick(generation, n_envs, *, seed, fixed_index) -> int``
of the generation counted from the start of the current training phase (a phase
restarts after each partition), so that a resumed run picks the same environments.
A schedule has no options: ``SCHEDULES.build(name)`` (the families' one way) is the
function, and ``training.schedule`` takes any registered name, a plugin's too.
"""

from __future__ import annotations

import numpy as np

from coevo.registry import Registry

SCHEDULES: Registry = Registry("schedule")


@SCHEDULES("incremental", "Triebold et al.'s schedule: environment i mod |E| at generation i, cycling through E.")
def incremental(generation: int, n_envs: int, *, seed: np.random.SeedSequence, fixed_index: int = 0) -> int:
    return generation % n_envs


@SCHEDULES("random", "A uniformly random environment of E each generation (seeded per generation).")
def random(generation: int, n_envs: int, *, seed: np.random.SeedSequence, fixed_index: int = 0) -> int:
    ss = np.random.SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key) + (generation,))
    return int(np.random.default_rng(ss).integers(n_envs))


@SCHEDULES("fixed", "Always the same environment (fixed_index of E): a specialist.")
def fixed(generation: int, n_envs: int, *, seed: np.random.SeedSequence, fixed_index: int = 0) -> int:
    if not 0 <= fixed_index < n_envs:
        raise ValueError(f"training.fixed_index must be in [0, {n_envs}) (got {fixed_index})")
    return fixed_index
