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
   all ``set_models`` needs (a group is split by those sizes, ``_DATA_SIZES``,
   should they differ, and into batches of at most ``max_batch``).
2. Each job's model is ``coevo.physics.build`` (the environment's own builder);
   a distinct (body, terrain, settings) is built once per ``map``, and kept
   between calls in a bounded LRU (``cache_size``).
3. One ``mujoco.batch.Batch`` per group, one caller model per simulation
   (``set_models``), on ``threads`` threads. A control step of a set of
   simulations is one batched controller forward pass, one
   ``step(ids, nstep=frame_skip)``, then the reward terms and termination
   checks of ``coevo.physics``, compiled over the rows (``kernel.advance``);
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
alone) and its bookkeeping (``_Episodes.give_away``); ``resume`` on another
evaluator, in another process, continues them, and the results are the same bits.

Fallback to the reference path (``rollout``, in this process, one by one):
jobs whose ``env_kwargs`` hold keywords that are not ``AntSettings`` fields or
``xml_file``, whose observation is not the controller's 27 values
(``include_cfrc_ext_in_observation``, positions not excluded), and any job whose
reset raises in MuJoCo; and invalid jobs (bad settings, ``max_steps < 1``, not
728 weights), so that the reference raises its own error.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Protocol, Sequence

import mujoco
import numpy as np
from gymnasium.utils import seeding
from mujoco import batch as mjbatch

from coevo import controller, physics
from coevo import morphology as morph
from coevo.evaluation import kernel
from coevo.evaluation.contract import EpisodeResult, Job, invalid_model_result, worker_count
from coevo.evaluation.pool import run_job
from coevo.lru import Lru

DEFAULT_MAX_BATCH = 512
"""Most simulations in one ``Batch`` (a larger group is split)."""

MIN_LEFT = 50
"""Fewest control steps an episode may have left (at most: it may end sooner) to be
given away: fewer cost less to finish here than a model build elsewhere (~5 ms)."""

MOVED = "moved"
"""``map``'s entry for a job whose episode was given to another evaluator."""


_TERM_KEYS = physics.REWARD_TERMS
assert _TERM_KEYS == ("reward_forward", "reward_ctrl", "reward_contact", "reward_survive")  # _Episodes.terms rows


class Handoff(Protocol):
    """Lets a running ``map`` give episodes to another evaluator that ran out of
    work (``BatchPool``'s workers). ``asked()`` is polled between control steps;
    each time it returns True, ``give`` is called once, with ``(tag, state)`` per
    episode given away (possibly none); ``BatchEvaluator.resume`` continues them."""

    def asked(self) -> bool: ...

    def give(self, episodes: list[tuple[Any, dict]]) -> None: ...


@dataclass(frozen=True, eq=False)
class _Prepared:
    """A job the batch path can run: its settings and ``xml_file``."""

    index: int
    job: Job
    settings: Any  # physics.AntSettings
    xml_file: str


class _ModelCache(Lru):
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
        self.cache = _ModelCache(cache_size)
        self.fallbacks = 0
        """Jobs run on the reference path so far."""

    # ------------------------------------------------------------------ public

    def map(self, jobs: Sequence[Job], handoff: Handoff | None = None) -> list:
        """One ``EpisodeResult`` per job, in job order; with a ``handoff``,
        ``MOVED`` for the jobs whose episodes it was given (tagged with their
        index in ``jobs``)."""
        results: list = [None] * len(jobs)
        groups: dict[tuple, list[_Prepared]] = {}
        for k, job in enumerate(jobs):
            p = _prepare(k, job)
            if p is None:
                results[k] = None
                continue
            groups.setdefault((p.settings, p.xml_file, int(job.max_steps)), []).append(p)
        for (settings, _, max_steps), members in groups.items():
            for start in range(0, len(members), self.max_batch):
                chunk = members[start : start + self.max_batch]
                by_layout: dict[tuple, list] = {}
                for p, ant in zip(chunk, self._models(chunk)):
                    if ant is None:  # MuJoCo cannot compile this body: it costs its fitness only
                        results[p.index] = invalid_model_result()
                        continue
                    by_layout.setdefault(_layout(ant.model), []).append((p, ant))
                for pairs in by_layout.values():
                    out = run_batch(
                        [ant for _, ant in pairs],
                        _weights([p for p, _ in pairs]),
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
        _trim_heap()
        return results

    def resume(self, moved: Sequence[tuple[Job, dict]], handoff: Handoff | None = None) -> list:
        """Continue episodes another ``BatchEvaluator`` gave away: ``(job, state)``
        pairs of one ``give`` (one batch's: the same settings, ``max_steps`` and
        layout). One ``EpisodeResult`` per pair, the one the job's episode gets
        where it started, bit for bit; ``MOVED`` for those given away again
        (tagged with their index in ``moved``)."""
        if not moved:
            return []
        prepared = [_prepare(k, job) for k, (job, _) in enumerate(moved)]
        if any(p is None for p in prepared):
            raise ValueError("resume: a moved episode whose job the batch path does not run")
        ants = self._models(prepared)
        groups = {(p.settings, p.xml_file, int(p.job.max_steps)) for p in prepared}
        if any(a is None for a in ants) or len(groups) != 1 or len({_layout(a.model) for a in ants}) != 1:
            raise ValueError("resume: moved episodes must come from one batch")
        p0 = prepared[0]
        out = run_batch(
            ants,
            _weights(prepared),
            None,
            p0.settings,
            int(p0.job.max_steps),
            threads=self.threads,
            moved=[state for _, state in moved],
            handoff=handoff,
        )
        _trim_heap()
        return out

    def close(self) -> None:
        """Drop the cached models (the evaluator stays usable)."""
        self.cache.clear()

    def __enter__(self) -> "BatchEvaluator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ models

    def _models(self, members: list[_Prepared]) -> list:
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
            ant = self.cache.get(key)
            if ant is None:
                todo[key] = (m, terrain, p.settings, p.xml_file)
            else:
                have[key] = ant
        # built in this thread: the build is mostly Python (MjSpec edits, spawn geometry),
        # so build threads only contend for the GIL (measured slower than one)
        for key, args in todo.items():
            ant = have[key] = _build_or_none(*args)
            if ant is not None:
                self.cache.put(key, ant)
        return [have[k] for k in keys]


def _build_or_none(*args: Any):
    """``physics.build``, or None where MuJoCo's compiler refuses the body (a segment
    too thin or short: ``Error: mass and inertia ...``, ``fromto points too close``)."""
    try:
        return physics.build(*args)
    except ValueError as exc:
        if str(exc).startswith("Error:"):
            return None
        raise


_DATA_SIZES = (
    "nq", "nv", "nu", "na", "nbody", "nbvh", "nbvhdynamic", "njnt", "ngeom", "nsite", "ncam", "nlight",
    "nflex", "nflexvert", "nflexedge", "ntendon", "nwrap", "nsensordata", "nmocap", "nuserdata", "neq",
    "nplugin", "npluginstate", "nhistory", "narena", "nJmom", "nD", "nB", "nC", "ntree",
)
"""``MjModel`` sizes that shape ``MjData``: models agreeing on them share a ``Batch``."""


def _layout(model: mujoco.MjModel) -> tuple:
    return tuple(getattr(model, k, None) for k in _DATA_SIZES)


def _trim_heap() -> None:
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


def _weights(prepared: Sequence[_Prepared]) -> np.ndarray:
    """The jobs' controller parameters, one float64 row each: ``(n, 728)``."""
    return np.stack([np.asarray(p.job.weights, dtype=np.float64).reshape(-1) for p in prepared])


def _prepare(index: int, job: Job) -> _Prepared | None:
    """The job's settings if the batch path reproduces it, else None (reference path)."""
    kwargs = dict(job.env_kwargs or {})
    xml_file = kwargs.pop("xml_file", "ant.xml")
    if not isinstance(xml_file, str) or set(kwargs) - set(physics.AntSettings.model_fields):
        return None
    try:
        settings = physics.AntSettings(**kwargs)
    except ValueError:  # pydantic's ValidationError: the reference raises its own
        return None
    if settings.include_cfrc_ext_in_observation or not settings.exclude_current_positions_from_observation:
        return None  # not the controller's 27 observations: the reference raises or runs as it does
    if int(job.max_steps) < 1 or np.size(job.weights) != controller.N_PARAMS:
        return None
    return _Prepared(index, job, settings, xml_file)


# ---------------------------------------------------------------------- the batch


class _Episodes:
    """The episodes of one ``Batch``, as arrays over its n simulations. A control
    step of the running simulations ``ids`` is ``act()`` (the controller's forward
    pass into ``ctrl``), ``Batch.step(ids)``, then ``advance(ids, error)`` (the
    environment's ``step`` after the physics, and ``rollout``'s sums).

    Per-step work runs serially between batched steps, so it is kept short: the
    forward pass is one numpy pass over all n rows (ended ones too: no gathers),
    and the bookkeeping is one compiled loop over the rows (``kernel.advance``) on
    views of the batch's state and outputs; the reward is ``physics.reward_terms``'s
    arithmetic, operation for operation, with its constant terms (a contact cost
    of weight 0, a survive term that is not computed) precomputed."""

    def __init__(self, b: mjbatch.Batch, ants: Sequence[Any], weights: np.ndarray, settings: Any,
                 max_steps: int) -> None:
        s = self.settings = settings
        n = self.n = len(ants)
        self.b = b
        self.ants = ants
        self.max_steps = int(max_steps)
        model0 = ants[0].model
        self.qpos, self.qvel, self.ctrl, self.xpos = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl"), b.bind("xpos")
        self.qv = _state_view(b, model0)  # (n, nq + nv): qpos then qvel
        self.warnings = b.warning[:, :, 1]  # a view: each simulation's warning counts since reset
        self.warn_ids = np.array(sorted(int(w) for w in physics.INSTABILITY_WARNINGS))
        self.main = model0.body(s.main_body).id if isinstance(s.main_body, str) else int(s.main_body)
        self.dt = model0.opt.timestep * s.frame_skip  # MujocoEnv.dt
        self.brain = controller.unpack(weights)

        # per-simulation constants: the edge (only on height fields), the healthy range, the terrain
        self.any_field = any(a.half_size is not None for a in ants)  # else no edge test
        self.half_x = np.array([np.inf if a.half_size is None else a.half_size[0] for a in ants])
        self.half_y = np.array([np.inf if a.half_size is None else a.half_size[1] for a in ants])
        self.z_lo = np.array([a.healthy_z_range[0] for a in ants])
        self.z_hi = np.array([a.healthy_z_range[1] for a in ants])
        # the survive term is healthy * healthy_reward: with a 0 weight and no unhealthy
        # termination, healthy changes nothing and is not computed (all False, as before)
        self.need_healthy = bool(s.terminate_when_unhealthy or s.healthy_reward != 0)
        self.survive0 = np.zeros(n, dtype=bool) * s.healthy_reward
        index: dict[int, int] = {}  # id(TerrainData) -> its index in self.terrains
        self.terrains: list[Any] = []
        self.terrain_of = np.empty(n, dtype=np.int64)
        for i, a in enumerate(ants):
            if id(a.terrain) not in index:
                index[id(a.terrain)] = len(self.terrains)
                self.terrains.append(a.terrain)
            self.terrain_of[i] = index[id(a.terrain)]
        # cfrc_ext: zeros when its weight is 0 (the cost is 0 * finite), else exact (module docstring)
        self.exact_contacts = s.contact_cost_weight != 0
        self.cfrc = np.zeros((n, model0.nbody if self.exact_contacts else 1, 6))  # zeros: a cost of 0
        self._scratch = mujoco.MjData(model0) if self.exact_contacts else None
        self.contact0 = self._contact_cost()  # the cost of zero forces (0 with weight 0)

        self.ok = np.ones(n, dtype=bool)  # False: MuJoCo refused the reset (the reference path runs it)
        self.moved = np.zeros(n, dtype=bool)  # handed to another evaluator (give_away)
        self.steps = np.zeros(n, dtype=np.int64)  # each episode's control steps (its own: see load)
        self.total = np.zeros(n)
        self.terms = np.zeros((len(_TERM_KEYS), n))  # rows in _TERM_KEYS order
        self.code = np.zeros(n, dtype=np.int8)  # kernel.REASONS index: why each episode ended
        self.error = np.zeros(n, dtype=bool)  # a SimulationError in the last step
        self.no_healthy = np.ones(n, dtype=bool)  # healthy when it is not computed (unused then)
        self.x_after = self.xpos[:, self.main, 0]  # a view: the main body's x after each step
        self.ctrl_cost = np.zeros(n)
        self.window = s.stall_window
        self.x_hist = np.zeros((n, (self.window or 0) + 1))  # ring buffer of x, x_t at step t mod (W + 1)
        self.obs_sum = np.zeros((n, controller.N_OBS))  # the observations the controller was given, summed
        self.obs_sq = np.zeros((n, controller.N_OBS))  # and their squares

    def start(self, seeds: Sequence[int]) -> None:
        """Reset every simulation as ``Env.reset(seed=seeds[i])`` does: seeding,
        ``mj_resetData``, ``reset_model`` (``spawn_state``, ``set_state``: ``mj_forward``)."""
        b, s = self.b, self.settings
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        for i, (a, seed) in enumerate(zip(self.ants, seeds)):
            rng, _ = seeding.np_random(int(seed))
            self.qpos[i], self.qvel[i] = physics.spawn_state(
                a.model.qpos0, np.zeros(a.model.nv), rng, s.reset_noise_scale
            )
        try:
            b.forward()
        except mjbatch.SimulationError as e:
            self.ok[e.ids] = False
        self.active = self.ok.copy()
        self.final_x = self.qpos[:, 0].copy()
        self.start_x = self.final_x.copy()
        self.x_before = self.x_after.copy()
        self.obs = physics.observation(self.qpos, self.qvel, None, s)
        self.x_hist[:, 0] = self.final_x

    def load(self, moved: Sequence[dict]) -> None:
        """Continue episodes another batch gave away (``give_away``), simulation i
        from ``moved[i]``: a ``Batch`` without persistent data steps from its state
        rows alone (the integration state, warm start included), so the episode goes
        on bit for bit as it would have where it was."""
        self.b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        n = self.n
        self.active = np.ones(n, dtype=bool)
        self.final_x, self.x_before, self.start_x = np.empty(n), np.empty(n), np.empty(n)
        self.obs = np.empty((n, controller.N_OBS))
        for i, st in enumerate(moved):
            self.b.state[i], self.b.warning[i] = st["state"], st["warning"]
            self.steps[i], self.total[i], self.terms[:, i] = st["steps"], st["total"], st["terms"]
            self.final_x[i], self.x_before[i], self.start_x[i] = st["final_x"], st["x_before"], st["start_x"]
            self.x_hist[i], self.obs[i] = st["x_hist"], st["obs"]
            self.obs_sum[i], self.obs_sq[i] = st["obs_sum"], st["obs_sq"]

    def give_away(self) -> list[tuple[int, dict]]:
        """Stop every other running episode with at least ``MIN_LEFT`` control steps
        possibly left (none of one running alone, or of a persistent batch, whose
        data the state rows do not hold), and return ``(row, state)`` for each, the
        ``state`` that ``load`` continues from. Called between control steps."""
        running = np.flatnonzero(self.active)
        if self.b.persistent or running.size < 2:
            return []
        rows = running[self.max_steps - self.steps[running] >= MIN_LEFT][1::2]
        out = []
        for i in rows:
            out.append((int(i), {
                "state": self.b.state[i].copy(), "warning": self.b.warning[i].copy(), "steps": int(self.steps[i]),
                "total": float(self.total[i]), "terms": self.terms[:, i].copy(), "final_x": float(self.final_x[i]),
                "x_before": float(self.x_before[i]), "x_hist": self.x_hist[i].copy(), "obs": self.obs[i].copy(),
                "start_x": float(self.start_x[i]), "obs_sum": self.obs_sum[i].copy(), "obs_sq": self.obs_sq[i].copy(),
            }))
        self.active[rows] = False
        self.moved[rows] = True
        return out

    def _contact_cost(self) -> np.ndarray:
        """``reward_terms``'s contact cost of ``self.cfrc``."""
        s = self.settings
        f = physics.contact_forces(self.cfrc, s)
        return s.contact_cost_weight * np.sum(np.square(f).reshape(f.shape[0], -1), axis=1)

    def act(self, ids: np.ndarray) -> None:
        """One batched forward pass; the controls (and ctrl cost) of the running rows
        ``ids``, whose observations are added to their sums.

        The pass runs over all n rows, ended ones too: cheaper than gathering the
        running ones, each row's result is the same bits, and an ended simulation
        is not stepped again, so its controls and ctrl cost are never used."""
        seen = self.obs[ids]
        self.obs_sum[ids] += seen
        self.obs_sq[ids] += np.square(seen)
        a = controller.forward_unpacked(self.brain, self.obs)
        self.ctrl[:] = a
        # reward_terms's ctrl cost
        self.ctrl_cost = self.settings.ctrl_cost_weight * np.sum(np.square(a), axis=1)

    def advance(self, ids: np.ndarray, error: np.ndarray) -> None:
        """After ``Batch.step`` of ``ids``, which must be every running simulation
        (``flatnonzero(active)``; ``error``: which of them raised): rewards,
        terminations and the next observations (``kernel.advance``)."""
        if ids.size != np.count_nonzero(self.active):
            raise ValueError("advance: ids must be every running simulation")
        s = self.settings
        if self.exact_contacts:
            for i in ids[~error]:
                self.b.get_data(int(i), self._scratch)
                mujoco.mj_rnePostConstraint(self.ants[i].model, self._scratch)
                self.cfrc[i] = self._scratch.cfrc_ext
            contact = self._contact_cost()
        else:
            contact = self.contact0
        if self.need_healthy:
            healthy = self._healthy()
            survive = healthy * s.healthy_reward
        else:
            healthy, survive = self.no_healthy, self.survive0
        if error.any():
            self.error[ids[error]] = True
        kernel.advance(
            self.active, self.steps, self.code, self.qv, self.x_after, self.x_before, self.ctrl_cost, contact,
            survive, self.warnings, self.warn_ids, self.error, healthy, self.half_x, self.half_y, self.x_hist, self.total, self.terms,
            self.final_x, self.obs,
            self.dt, s.forward_reward_weight, self.max_steps,
            -1 if self.window is None else self.window, s.stall_distance,
            np.nan if s.flip_threshold is None else s.flip_threshold,
            self.any_field, s.terminate_when_unhealthy, s.flip_threshold is not None, self.exact_contacts,
            self.need_healthy,
        )

    def _healthy(self) -> np.ndarray:
        q, v = self.qpos, self.qvel
        ground = np.zeros(self.n)
        for k, terrain in enumerate(self.terrains):
            if not terrain.is_plane:
                on = self.terrain_of == k
                ground[on] = physics.ground_height(terrain, q[on, 0], q[on, 1])
        return physics.is_healthy(q, v, ground, (self.z_lo, self.z_hi))

    def results(self) -> list:
        out: list = []
        for i in range(self.n):
            if self.moved[i]:
                out.append(MOVED)
                continue
            if not self.ok[i]:
                out.append(None)
                continue
            terms = {k: float(self.terms[c, i]) for c, k in enumerate(_TERM_KEYS)}
            out.append(EpisodeResult(float(self.total[i]), int(self.steps[i]), kernel.REASONS[self.code[i]], terms,
                                     float(self.final_x[i]), float(self.start_x[i]),
                                     tuple(self.obs_sum[i].tolist()), tuple(self.obs_sq[i].tolist())))
        return out


def _state_view(b: mjbatch.Batch, model: mujoco.MjModel) -> np.ndarray:
    """(n, nq + nv) view of each simulation's qpos then qvel (adjacent in its state row)."""
    qo, nq = b._component(mujoco.mjtState.mjSTATE_QPOS)
    vo, nv = b._component(mujoco.mjtState.mjSTATE_QVEL)
    if vo != qo + nq:  # MuJoCo's state layout (mjtState) puts qvel right after qpos
        raise RuntimeError(f"mujoco.batch state: qvel at {vo}, not right after qpos ({qo} + {nq})")
    return b.state[:, qo : qo + nq + nv]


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
    moved: Sequence[dict] | None = None,
    handoff: Handoff | None = None,
    tags: Sequence[Any] | None = None,
) -> list:
    """Episodes of ``ants[i]`` (``physics.AntModel``) driven by ``weights[i]``
    (``(n, 728)``), reset with ``seeds[i]``, all with ``settings`` and
    ``max_steps``, on one ``Batch`` of ``threads`` threads (0: every CPU).

    ``moved``: instead of a reset, simulation i continues the episode
    ``moved[i]`` another batch gave away (``seeds`` unused). ``handoff``: asked
    between control steps whether another evaluator wants episodes; if so it is
    given ``(tags[row], state)`` for the episodes given away (``_Episodes.give_away``).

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
    ep = _Episodes(b, ants, np.asarray(weights, dtype=np.float64), settings, max_steps)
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
