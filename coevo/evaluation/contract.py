"""What every evaluation backend shares: the job, the result, the evaluator's
interface and the one rule for how many workers "0" means.

An ``Evaluator`` runs ``map(jobs)`` and returns one ``EpisodeResult`` per job in job
order; each result depends only on its job, so the same jobs give the same results
on every backend and for every number of workers. ``close()`` stops whatever the
evaluator started (processes, threads, actors); it may be called more than once.
The trainer, ``coevo evaluate``/``compare``/``report`` and the benchmarks talk to
evaluators through this interface only; ``coevo.evaluation.backends`` makes them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from coevo.body.ant_settings import AntSettings

CONTROL_DT = 0.05
"""Seconds per control step: Ant-v5's timestep 0.01 × frame_skip 5."""


@dataclass(frozen=True)
class Job:
    """One episode to simulate.

    Attributes:
        morphology: ``(16,)`` leg parameters in ``PARAM_NAMES`` order, metres.
        weights: ``(728,)`` controller parameters.
        terrain: a terrain spec string (``TerrainData.name``).
        seed: the episode's reset seed.
        settings: the reward and termination settings (frozen; a run's are
            ``config.env.settings()``).
        max_steps: control steps before truncation.
        xml_file: the Ant model file ``physics.build`` starts from.
    """

    morphology: np.ndarray
    weights: np.ndarray
    terrain: str
    seed: int
    settings: AntSettings = field(default_factory=AntSettings)
    max_steps: int = 1000
    xml_file: str = "ant.xml"


@dataclass(frozen=True)
class EpisodeResult:
    """The outcome of one episode.

    Attributes:
        total_return: sum of the step rewards.
        steps: control steps run (each ``frame_skip`` MuJoCo steps).
        reason: a termination reason (``coevo.body.physics.TERMINATION_REASONS``),
            ``"time_limit"`` if it ran to ``max_steps``, or ``INVALID_MODEL``.
        reward_terms: each reward term (``reward_forward``, ``reward_ctrl``,
            ``reward_contact``, ``reward_survive``) summed over the episode.
        final_x: the torso's x position at the end, metres.
        start_x: the torso's x position after the reset, metres.
        obs_sum, obs_sq: per observation component (27), the sum and the sum of
            squares of the observations the controller was given, one per step
            (what observation normalisation's statistics are made of); empty for
            an episode that was not simulated.
    """

    total_return: float
    steps: int
    reason: str
    reward_terms: dict[str, float] = field(default_factory=dict)
    final_x: float = 0.0
    start_x: float = 0.0
    obs_sum: tuple[float, ...] = ()
    obs_sq: tuple[float, ...] = ()

    @property
    def distance(self) -> float:
        """Forward distance walked: ``final_x - start_x``, metres."""
        return self.final_x - self.start_x

    @property
    def speed(self) -> float:
        """Mean forward speed over the episode, m/s (``CONTROL_DT`` per control step)."""
        return self.distance / (self.steps * CONTROL_DT) if self.steps else 0.0


INVALID_MODEL = "invalid_model"
"""The reason of an episode whose body MuJoCo cannot compile (e.g. a segment so thin
that its mass is below ``mjMINVAL``): it is not simulated and its return is -inf, the
worst, so it costs that individual its fitness and never the run."""


def invalid_model_result() -> EpisodeResult:
    """The result of an episode whose body MuJoCo cannot compile."""
    return EpisodeResult(total_return=-np.inf, steps=0, reason=INVALID_MODEL, reward_terms={}, final_x=0.0)


class WorkersDied(RuntimeError):
    """Evaluation workers died more often than `RETRIES` allows on the same jobs (or one
    died while starting): the message is one line, which the CLI prints as it is."""


RETRIES = 2
"""The one retry policy: the jobs a worker (process or Ray actor) had not returned
when it died are run again, from their start, on a fresh one, at most this many
times; one more death ends the map with a RuntimeError. (An error raised by the
episode code itself is never retried: the map raises it.)"""


@runtime_checkable
class Evaluator(Protocol):
    """Runs episodes: ``map`` in job order, ``close`` to stop its workers."""

    def map(self, jobs: Sequence[Job]) -> list[EpisodeResult]: ...

    def close(self) -> None: ...


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def capped_workers(workers: int) -> tuple[int, str | None]:
    """``workers`` capped at the usable CPUs (more local workers only contend), and the
    line that says so when it was capped (None otherwise); 0 stays 0 (one per CPU)."""
    cpus = usable_cpus()
    if workers > cpus:
        return cpus, f"--workers {workers}: capped at {cpus}, the CPUs this process may run on"
    return workers, None


def worker_count(workers: int) -> int:
    """The one rule for local backends: ``workers`` as given, 0 = one per usable CPU."""
    if workers < 0:
        raise ValueError(f"workers must be >= 0 (got {workers})")
    return int(workers) or usable_cpus()
