"""The episodes of one ``mujoco.batch.Batch``: per-simulation state as arrays,
the controller's pass, the bookkeeping after each batched step
(``kernel.advance``), and the typed hand-off of running episodes to another
batch (``MovedEpisode``: ``Episodes.give_away`` on one side, ``Episodes.load`` on
the other; the results are the same bits as had the episode stayed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import mujoco
import numpy as np
from gymnasium.utils import seeding
from mujoco import batch as mjbatch

from coevo.body import controller, physics, reward
from coevo.evaluation import kernel
from coevo.evaluation.contract import EpisodeResult

MIN_LEFT = 50
"""Fewest control steps an episode may have left (at most: it may end sooner) to be
given away: fewer cost less to finish here than a model build elsewhere (~5 ms)."""

MOVED = "moved"
"""``map``'s entry for a job whose episode was given to another evaluator."""


_TERM_KEYS = reward.REWARD_TERMS
assert _TERM_KEYS == ("reward_forward", "reward_ctrl", "reward_contact", "reward_survive")  # Episodes.terms rows



@dataclass(frozen=True, eq=False)
class MovedEpisode:
    """A running episode handed from one batch to another between control steps:
    the simulation's state row (``Batch`` without persistent data steps from it
    alone) and warning counters, and ``Episodes``'s bookkeeping for that row."""

    state: np.ndarray  # Batch.state row: the integration state, warm start included
    warning: np.ndarray  # Batch.warning row: counters since the reset
    steps: int  # control steps run
    total: float  # return so far
    terms: np.ndarray  # reward terms so far, rows in REWARD_TERMS order
    final_x: float  # the last finite torso x
    x_before: float  # the main body's x before the next step
    start_x: float  # the torso's x after the reset
    x_hist: np.ndarray  # the stall window's ring buffer
    obs: np.ndarray  # the next observation
    obs_sum: np.ndarray  # the observations given so far, summed
    obs_sq: np.ndarray  # and their squares


class Episodes:
    """The episodes of one ``Batch``, as arrays over its n simulations. A control
    step of the running simulations ``ids`` is ``act()`` (the controller's forward
    pass into ``ctrl``), ``Batch.step(ids)``, then ``advance(ids, error)`` (the
    environment's ``step`` after the physics, and ``rollout``'s sums).

    Per-step work runs serially between batched steps, so it is kept short: the
    forward pass is one numpy pass over all n rows (ended ones too: no gathers),
    and the bookkeeping is one compiled loop over the rows (``kernel.advance``) on
    views of the batch's state and outputs; the reward is ``coevo.body.reward``'s
    functions, the environment's, with its constant terms (a contact cost of
    weight 0, a survive term that is not computed) precomputed."""

    def __init__(self, b: mjbatch.Batch, ants: Sequence[Any], weights: np.ndarray, settings: Any,
                 max_steps: int) -> None:
        s = self.settings = settings
        n = self.n = len(ants)
        self.b = b
        self.ants = ants
        self.max_steps = int(max_steps)
        model0 = ants[0].model
        self.qpos, self.qvel, self.ctrl, self.xpos = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl"), b.bind("xpos")
        self.qv = state_view(b, model0)  # (n, nq + nv): qpos then qvel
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
        self.survive0 = reward.survive_reward(np.zeros(n, dtype=bool), s.healthy_reward)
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
        self.limits = kernel.Limits(self.warn_ids, self.half_x, self.half_y)
        self.rules = kernel.Rules(
            self.dt, float(s.forward_reward_weight), self.max_steps, -1 if self.window is None else int(self.window),
            float(s.stall_distance), np.nan if s.flip_threshold is None else float(s.flip_threshold),
            bool(self.any_field), bool(s.terminate_when_unhealthy), s.flip_threshold is not None,
            bool(self.exact_contacts), bool(self.need_healthy),
        )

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
        self._bind_rows()

    def load(self, moved: Sequence["MovedEpisode"]) -> None:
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
            self.b.state[i], self.b.warning[i] = st.state, st.warning
            self.steps[i], self.total[i], self.terms[:, i] = st.steps, st.total, st.terms
            self.final_x[i], self.x_before[i], self.start_x[i] = st.final_x, st.x_before, st.start_x
            self.x_hist[i], self.obs[i] = st.x_hist, st.obs
            self.obs_sum[i], self.obs_sq[i] = st.obs_sum, st.obs_sq
        self._bind_rows()

    def _bind_rows(self) -> None:
        """The kernel's view of the bookkeeping (the arrays, updated in place from here on)."""
        self.rows = kernel.Rows(self.active, self.steps, self.code, self.x_before, self.x_hist, self.total, self.terms,
                                self.final_x, self.obs)

    def give_away(self) -> list[tuple[int, "MovedEpisode"]]:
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
            out.append((int(i), MovedEpisode(
                state=self.b.state[i].copy(), warning=self.b.warning[i].copy(), steps=int(self.steps[i]),
                total=float(self.total[i]), terms=self.terms[:, i].copy(), final_x=float(self.final_x[i]),
                x_before=float(self.x_before[i]), start_x=float(self.start_x[i]), x_hist=self.x_hist[i].copy(),
                obs=self.obs[i].copy(), obs_sum=self.obs_sum[i].copy(), obs_sq=self.obs_sq[i].copy(),
            )))
        self.active[rows] = False
        self.moved[rows] = True
        return out

    def _contact_cost(self) -> np.ndarray:
        """The contact cost of ``self.cfrc``."""
        return reward.contact_cost(self.cfrc, self.settings.contact_force_range, self.settings.contact_cost_weight)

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
        self.ctrl_cost = reward.ctrl_cost(a, self.settings.ctrl_cost_weight)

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
            survive = reward.survive_reward(healthy, s.healthy_reward)
        else:
            healthy, survive = self.no_healthy, self.survive0
        if error.any():
            self.error[ids[error]] = True
        kernel.advance(
            self.rows,
            kernel.Step(self.qv, self.x_after, self.ctrl_cost, contact, survive, self.warnings, self.error, healthy),
            self.limits, self.rules,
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


def state_view(b: mjbatch.Batch, model: mujoco.MjModel) -> np.ndarray:
    """(n, nq + nv) view of each simulation's qpos then qvel (adjacent in its state row)."""
    qo, nq = b._component(mujoco.mjtState.mjSTATE_QPOS)
    vo, nv = b._component(mujoco.mjtState.mjSTATE_QVEL)
    if vo != qo + nq:  # MuJoCo's state layout (mjtState) puts qvel right after qpos
        raise RuntimeError(f"mujoco.batch state: qvel at {vo}, not right after qpos ({qo} + {nq})")
    return b.state[:, qo : qo + nq + nv]
