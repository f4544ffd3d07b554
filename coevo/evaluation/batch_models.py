"""The batch path's job triage and models: which jobs ``mujoco.batch`` can run
(``prepare``; the others take the reference path), the compiled model of each
(body, terrain, settings) with a bounded LRU between maps (``ModelCache``,
``models_for``), which models may share one ``Batch`` (``layout``), and handing freed
heap memory back after a map (``trim_heap``).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Sequence

import mujoco
import numpy as np

from coevo.body import controller, physics
from coevo.body import morphology as morph
from coevo.evaluation.contract import Job
from coevo.lru import Lru


@dataclass(frozen=True, eq=False)
class Prepared:
    """A job the batch path can run, with its settings and ``xml_file``."""

    index: int
    job: Job
    settings: physics.AntSettings
    xml_file: str


class ModelCache(Lru):
    """Bounded LRU of ``physics.AntModel`` by (morphology bytes, ``TerrainData``,
    settings, xml_file), counting hits and misses. ``TerrainData`` hashes by
    identity, and ``make_terrain`` gives one object per canonical spec, so for spec
    strings the key is the terrain's name."""

    def __init__(self, size: int) -> None:
        super().__init__(size)
        self.hits = 0
        self.misses = 0

    def get(self, key: tuple):
        ant = super().get(key)
        if ant is None:
            self.misses += 1
        else:
            self.hits += 1
        return ant


def build_or_none(*args: Any):
    """``physics.build``, or None where MuJoCo's compiler refuses the body (a segment
    too thin or short: ``Error: mass and inertia ...``, ``fromto points too close``)."""
    try:
        return physics.build(*args)
    except ValueError as exc:
        if str(exc).startswith("Error:"):
            return None
        raise


DATA_SIZES = (
    "nq", "nv", "nu", "na", "nbody", "nbvh", "nbvhdynamic", "njnt", "ngeom", "nsite", "ncam", "nlight",
    "nflex", "nflexvert", "nflexedge", "ntendon", "nwrap", "nsensordata", "nmocap", "nuserdata", "neq",
    "nplugin", "npluginstate", "nhistory", "narena", "nJmom", "nD", "nB", "nC", "ntree",
)
"""``MjModel`` sizes that shape ``MjData``: models agreeing on them share a ``Batch``."""


def layout(model: mujoco.MjModel) -> tuple:
    return tuple(getattr(model, k, None) for k in DATA_SIZES)


def trim_heap() -> None:
    """Hand freed heap memory back to the OS (glibc's ``malloc_trim``; a no-op
    elsewhere). Models and batches of a few MB each, built and dropped every
    generation, otherwise leave glibc's heap holding freed memory and the
    resident size creeps up (+25 % over 200 generations without it)."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


@lru_cache(maxsize=1)
def _malloc_trim():
    try:
        return ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return None


def weights_of(prepared: Sequence[Prepared]) -> np.ndarray:
    """The jobs' controller parameters, one float64 row each: ``(n, 728)``."""
    return np.stack([np.asarray(p.job.weights, dtype=np.float64).reshape(-1) for p in prepared])


def prepare(index: int, job: Job) -> Prepared | None:
    """The job if the batch path reproduces it, else None (the reference path)."""
    settings = job.settings
    if settings.include_cfrc_ext_in_observation or not settings.exclude_current_positions_from_observation:
        return None  # not the controller's 27 observations: the reference raises or runs as it does
    if int(job.max_steps) < 1 or np.size(job.weights) != controller.N_PARAMS:
        return None
    return Prepared(index, job, settings, job.xml_file)


def models_for(cache: "ModelCache", members: list[Prepared]) -> list:
    """Each member's ``physics.AntModel`` (None: uncompilable): from the cache, else built."""
    have: dict[tuple, Any] = {}
    todo: dict[tuple, tuple] = {}
    keys = []
    for p in members:
        m = morph.as_morphology(p.job.morphology)
        terrain = physics.resolve_terrain(p.job.terrain)
        key = (m.tobytes(), terrain, p.settings, p.xml_file)  # TerrainData hashes by identity
        keys.append(key)
        if key in have or key in todo:
            continue
        ant = cache.get(key)
        if ant is None:
            todo[key] = (m, terrain, p.settings, p.xml_file)
        else:
            have[key] = ant
    # built in this thread: the build is mostly Python (MjSpec edits, spawn geometry),
    # so build threads only contend for the GIL (measured slower than one)
    for key, args in todo.items():
        ant = have[key] = build_or_none(*args)
        if ant is not None:
            cache.put(key, ant)
    return [have[k] for k in keys]
