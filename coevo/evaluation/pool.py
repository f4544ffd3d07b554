"""Run many episodes, in this process or on a pool of worker processes.

The order of results is the order of jobs, and each episode depends only on its
job (morphology, weights, terrain, seed, settings), so the same jobs give the same
results whatever the number of workers.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np


@dataclass(frozen=True)
class Job:
    """One episode to simulate.

    Attributes:
        morphology: ``(16,)`` leg parameters in ``PARAM_NAMES`` order, metres.
        weights: ``(728,)`` controller parameters.
        terrain: a terrain spec string (``TerrainData.name``).
        seed: the episode's reset seed.
        env_kwargs: keywords for ``coevo/TerrainAnt-v0``.
        max_steps: control steps before truncation.
    """

    morphology: np.ndarray
    weights: np.ndarray
    terrain: str
    seed: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    max_steps: int = 1000


INVALID_MODEL = "invalid_model"
"""The reason of an episode whose body MuJoCo cannot compile (e.g. a segment so thin
that its mass is below ``mjMINVAL``): it is not simulated and its return is -inf, the
worst, so it costs that individual its fitness and never the run."""


def invalid_model_result():
    """The result of an episode whose body MuJoCo cannot compile."""
    from coevo.evaluation.rollout import EpisodeResult

    return EpisodeResult(total_return=-np.inf, steps=0, reason=INVALID_MODEL, reward_terms={}, final_x=0.0)


def run_job(job: Job):
    from coevo.evaluation.rollout import rollout

    try:
        return rollout(
            job.morphology, job.weights, job.terrain, seed=job.seed, env_kwargs=job.env_kwargs, max_steps=job.max_steps
        )
    except ValueError as exc:
        if not str(exc).startswith("Error:"):  # MuJoCo compiler errors; anything else is a bug
            raise
        return invalid_model_result()


def default_threads() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _init_worker() -> None:
    """One BLAS thread per worker: the parallelism is across processes. (numpy is
    imported by then, so setting ``OMP_NUM_THREADS`` here would have no effect.)"""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")


class LocalEvaluator:
    """Episodes on ``workers`` processes (1: in this process, no pool).

    Worker processes are started with ``spawn`` (the run loop may hold threads,
    e.g. the progress display, which ``fork`` would copy mid-lock).
    """

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1 (got {workers})")
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def map(self, jobs: Sequence[Job]) -> list:
        if not jobs:
            return []
        if self.workers == 1:
            return [run_job(j) for j in jobs]
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=mp.get_context("spawn"), initializer=_init_worker
            )
        return list(self._pool.map(run_job, jobs, chunksize=1))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> "LocalEvaluator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
