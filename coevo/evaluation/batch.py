"""Many episodes at once on ``mujoco.batch``: the fast evaluation path.

``BatchEvaluator`` is an ``Evaluator`` (``coevo.evaluation.contract``: ``map(jobs)`` gives one
``EpisodeResult`` per job, in job order; ``close()``) and gives the same
results, bit for bit, as ``coevo.evaluation.rollout.rollout`` (the Gymnasium
environment ``coevo/TerrainAnt-v0``) for the same job.

How a ``map`` runs:

1. Jobs are grouped by (settings, ``max_steps``, ``xml_file``); a group may mix
   bodies and terrains (a generation's population on one terrain, or the best
   individual on every validation terrain): a plane and a height field differ
   only in model data, so the models give ``MjData`` the same layout, which is
   all ``set_models`` needs (a group is split by those sizes, ``batch_models.DATA_SIZES``,
   should they differ, and into batches of at most ``max_batch``).
2. Each job's model is ``coevo.body.physics.build`` (the environment's own builder);
   a distinct (body, terrain, settings) is built once per ``map``, and kept
   between calls in a bounded LRU (``cache_size``).
3. One ``mujoco.batch.Batch`` per group, one caller model per simulation
   (``set_models``), on ``threads`` threads. A control step of a set of
   simulations is one batched controller forward pass, one
   ``step(ids, nstep=frame_skip)``, then the reward terms and termination
   checks of ``coevo.body.physics``, compiled over the rows (``kernel.advance``);
   ended episodes are not stepped again.
4. After a ``map``, ``malloc_trim`` gives freed heap memory back (glibc).

Why the results are the environment's, bit for bit:

- reset: ``mj_resetData`` (``Batch.reset``), then ``physics.spawn_state`` from
  ``model.qpos0`` with the Generator ``gymnasium.utils.seeding.np_random(seed)``
  builds (what ``Env.reset(seed=...)`` does), then ``mj_forward``;
- a step: ``ctrl`` = the action, ``frame_skip`` calls of ``mj_step``
  (``Batch.step`` is bit-identical to a loop over one ``MjData``); the forward
  velocity from the main body's ``xpos`` before and after (which lags one
  substep in both); the same vectorised ``physics`` functions on the same
  float64 values, sums in step order; the controller's forward pass gives each
  row the bits it gives that row alone (a test checks all of it);
- ``cfrc_ext``: ``mj_step`` does not compute it and Gymnasium calls
  ``mj_rnePostConstraint`` after stepping. With ``contact_cost_weight == 0``
  (the study's setting) the contact cost is ``0 * sum(clip(cfrc_ext)**2)``,
  0 for any finite forces, so it is computed from zeros. Otherwise the group
  runs on a persistent batch (one ``MjData`` per simulation) and each active
  simulation's ``cfrc_ext`` is computed exactly, ``mj_rnePostConstraint`` on a
  copy of its ``MjData`` (``get_data``): ~25 µs per simulation and step more
  (10-15 %);
- blow-ups: a MuJoCo instability warning since reset (the batch's per-simulation
  warning counters), a non-finite state or reward, or a ``SimulationError`` for
  some simulations (those only: the others ran to completion) end those
  episodes with ``"non_finite"``, their return and terms as before the step,
  ``final_x`` the last finite one, as the environment does.

Handing episodes over (``BatchPool``'s work stealing): with a ``Handoff``,
``map`` is asked between control steps whether another evaluator ran out of
work; it then stops every other running episode and gives away each one's
``MjData`` state row (``Batch`` without persistent data steps from those rows
alone) and its bookkeeping (``Episodes.give_away``); ``resume`` on another
evaluator, in another process, continues them, and the results are the same bits.

Fallback to the reference path (``rollout``, in this process, one by one):
jobs whose observation is not the controller's 27 values
(``include_cfrc_ext_in_observation``, positions not excluded), and any job whose
reset raises in MuJoCo; and invalid jobs (``max_steps < 1``, not 728 weights), so
that the reference raises its own error. A job's settings are typed
(``Job.settings``): nothing here validates them again.
"""

from __future__ import annotations

from typing import Any, Protocol, Sequence

import numpy as np
from mujoco import batch as mjbatch

from coevo.evaluation.batch_episodes import MIN_LEFT, MOVED, Episodes, MovedEpisode  # noqa: F401  (MIN_LEFT, MOVED: re-exported)
from coevo.evaluation.batch_models import ModelCache, Prepared, layout, models_for, prepare, trim_heap, weights_of
from coevo.evaluation.contract import Job, invalid_model_result, worker_count
from coevo.evaluation.pool import run_job

DEFAULT_MAX_BATCH = 512
"""Most simulations in one ``Batch`` (a larger group is split)."""

class Handoff(Protocol):
    """Lets a running ``map`` give episodes to another evaluator that ran out of
    work (``BatchPool``'s workers). ``asked()`` is polled between control steps;
    each time it returns True, ``give`` is called once, with ``(tag, state)`` per
    episode given away (possibly none); ``BatchEvaluator.resume`` continues them."""

    def asked(self) -> bool: ...

    def give(self, episodes: list[tuple[Any, MovedEpisode]]) -> None: ...


class BatchEvaluator:
    """Episodes on ``mujoco.batch`` with ``threads`` threads (0: every CPU of
    this process), bit-identical to ``rollout`` (module docstring). One ``map``
    at a time (it is not meant to be shared between threads).

    Args:
        threads: simulation threads (the caller's included); 0 for every CPU.
        cache_size: compiled models kept between ``map`` calls (LRU); 0: none.
            Within one ``map`` each distinct (body, terrain, settings) is built once.
        max_batch: most simulations per ``Batch``.
    """

    def __init__(
        self,
        threads: int = 0,
        *,
        cache_size: int = 32,
        max_batch: int = DEFAULT_MAX_BATCH,
    ) -> None:
        if threads < 0:
            raise ValueError(f"threads must be >= 0 (got {threads})")
        if max_batch < 1:
            raise ValueError(f"max_batch must be >= 1 (got {max_batch})")
        self.threads = worker_count(int(threads))
        self.max_batch = int(max_batch)
        self.cache = ModelCache(cache_size)
        self.fallbacks = 0
        """Jobs run on the reference path so far."""

    # ------------------------------------------------------------------ public

    def map(self, jobs: Sequence[Job], handoff: Handoff | None = None) -> list:
        """One ``EpisodeResult`` per job, in job order; with a ``handoff``,
        ``MOVED`` for the jobs whose episodes it was given (tagged with their
        index in ``jobs``)."""
        results: list = [None] * len(jobs)
        groups: dict[tuple, list[Prepared]] = {}
        for k, job in enumerate(jobs):
            p = prepare(k, job)
            if p is None:
                results[k] = None
                continue
            groups.setdefault((p.settings, p.xml_file, int(job.max_steps)), []).append(p)
        for (settings, _, max_steps), members in groups.items():
            for start in range(0, len(members), self.max_batch):
                chunk = members[start : start + self.max_batch]
                by_layout: dict[tuple, list] = {}
                for p, ant in zip(chunk, models_for(self.cache, chunk)):
                    if ant is None:  # MuJoCo cannot compile this body: it costs its fitness only
                        results[p.index] = invalid_model_result()
                        continue
                    by_layout.setdefault(layout(ant.model), []).append((p, ant))
                for pairs in by_layout.values():
                    out = run_batch(
                        [ant for _, ant in pairs],
                        weights_of([p for p, _ in pairs]),
                        [p.job.seed for p, _ in pairs],
                        settings,
                        max_steps,
                        threads=self.threads,
                        handoff=handoff,
                        tags=[p.index for p, _ in pairs],
                    )
                    for (p, _), r in zip(pairs, out):
                        results[p.index] = r
        for k, r in enumerate(results):
            if r is None:  # the reference path: unsupported settings, or a reset MuJoCo refused
                j = jobs[k]
                self.fallbacks += 1
                results[k] = run_job(j)  # rollout, with an uncompilable body costing its fitness
        trim_heap()
        return results

    def resume(self, moved: Sequence[tuple[Job, MovedEpisode]], handoff: Handoff | None = None) -> list:
        """Continue episodes another ``BatchEvaluator`` gave away: ``(job, state)``
        pairs of one ``give`` (one batch's: the same settings, ``max_steps`` and
        layout). One ``EpisodeResult`` per pair, the one the job's episode gets
        where it started, bit for bit; ``MOVED`` for those given away again
        (tagged with their index in ``moved``)."""
        if not moved:
            return []
        prepared = [prepare(k, job) for k, (job, _) in enumerate(moved)]
        if any(p is None for p in prepared):
            raise ValueError("resume: a moved episode whose job the batch path does not run")
        ants = models_for(self.cache, prepared)
        groups = {(p.settings, p.xml_file, int(p.job.max_steps)) for p in prepared}
        if any(a is None for a in ants) or len(groups) != 1 or len({layout(a.model) for a in ants}) != 1:
            raise ValueError("resume: moved episodes must come from one batch")
        p0 = prepared[0]
        out = run_batch(
            ants,
            weights_of(prepared),
            None,
            p0.settings,
            int(p0.job.max_steps),
            threads=self.threads,
            moved=[state for _, state in moved],
            handoff=handoff,
        )
        trim_heap()
        return out

    def close(self) -> None:
        """Drop the cached models (the evaluator stays usable)."""
        self.cache.clear()

    def __enter__(self) -> "BatchEvaluator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _step(b: mjbatch.Batch, ids: np.ndarray, nstep: int) -> np.ndarray:
    """``Batch.step`` of ``ids``; returns which of them raised (``SimulationError``)."""
    try:
        b.step(ids=None if ids.size == b.nsim else ids, nstep=nstep)
    except mjbatch.SimulationError as e:
        return np.isin(ids, e.ids)
    return np.zeros(ids.size, dtype=bool)


def run_batch(
    ants: Sequence[Any],
    weights: np.ndarray,
    seeds: Sequence[int] | None,
    settings: Any,
    max_steps: int,
    *,
    threads: int = 0,
    moved: Sequence[MovedEpisode] | None = None,
    handoff: Handoff | None = None,
    tags: Sequence[Any] | None = None,
) -> list:
    """Episodes of ``ants[i]`` (``physics.AntModel``) driven by ``weights[i]``
    (``(n, 728)``), reset with ``seeds[i]``, all with ``settings`` and
    ``max_steps``, on one ``Batch`` of ``threads`` threads (0: every CPU).

    ``moved``: instead of a reset, simulation i continues the episode
    ``moved[i]`` another batch gave away (``seeds`` unused). ``handoff``: asked
    between control steps whether another evaluator wants episodes; if so it is
    given ``(tags[row], state)`` for the episodes given away (``Episodes.give_away``).

    Returns an ``EpisodeResult`` per simulation, ``None`` where MuJoCo refused
    the reset (the caller runs those on the reference path), ``MOVED`` for an
    episode given away.
    """
    n = len(ants)
    if n == 0:
        return []
    models = [a.model for a in ants]
    b = mjbatch.Batch(models[0], n, threads, persistent=settings.contact_cost_weight != 0)
    b.set_models(models)
    ep = Episodes(b, ants, np.asarray(weights, dtype=np.float64), settings, max_steps)
    if moved is None:
        ep.start(seeds)
    else:
        ep.load(moved)
    tags = list(range(n)) if tags is None else tags
    nstep = int(settings.frame_skip)
    while (ids := np.flatnonzero(ep.active)).size:
        if handoff is not None and handoff.asked():
            handoff.give([(tags[i], state) for i, state in ep.give_away()])
            ids = np.flatnonzero(ep.active)
        ep.act(ids)
        ep.advance(ids, _step(b, ids, nstep))
    return ep.results()
