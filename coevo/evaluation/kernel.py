"""The per-control-step bookkeeping of ``BatchEvaluator``, compiled (numba).

Between two batched ``mujoco.batch`` steps the evaluator computes each running
simulation's reward terms and termination checks and its next observation.
Written as numpy calls over the rows that is ~50 µs of Python per control step
whatever the number of simulations: as much as the physics of one simulation
on a fast core, so it set the pace whenever few episodes were still running
(the tail of a generation with terminations). ``advance`` does the same in one
compiled loop over the rows (~4 µs a call for 23, ~6 µs through the grouped
entry point).

The reward and the end checks are ``coevo.body.reward``'s functions, the ones the
Gymnasium environment calls, compiled here (no fast-math: IEEE results, no fused
multiply-adds; numpy's error model: a division by zero gives inf or nan, as in
numpy, not an exception), so the results are the same bits as the environment's;
the tests against ``rollout`` (tests/evaluation/test_batch.py,
tests/evaluation/test_settings_parity.py) and against the functions run in Python
(tests/evaluation/test_kernel.py) would fail if the two drifted apart.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from coevo.body import reward

REASONS = reward.REASONS
"""``code`` -> the episode's end reason (``coevo.body.reward.REASONS``; 0: still running)."""
RUNNING, TIME_LIMIT = reward.RUNNING, reward.TIME_LIMIT_CODE


def _compiled(func):
    """``numba.njit``: IEEE arithmetic (no fast-math), numpy's error model, no GIL
    held; cached on disk (next to this file, else numba's user-wide cache) unless no
    cache location is writable, then compiled once per process (~1 s)."""
    options = {"nogil": True, "error_model": "numpy"}
    try:
        return numba.njit(cache=True, **options)(func)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return numba.njit(**options)(func)


# coevo.body.reward's functions of one simulation, compiled for _advance
velocity = _compiled(reward.velocity)
forward_reward = _compiled(reward.forward_reward)
total_reward = _compiled(reward.total_reward)
blown = _compiled(reward.blown)
off_edge = _compiled(reward.off_edge)
up_z = _compiled(reward.up_z)
flipped = _compiled(reward.flipped)
stalled = _compiled(reward.stalled)
end_code = _compiled(reward.end_code)


class Rows(NamedTuple):
    """Each simulation's running bookkeeping, updated in place (arrays over the n rows)."""

    active: np.ndarray  # (n,) bool: still running
    steps: np.ndarray  # (n,) int64: control steps run (each row's own count)
    code: np.ndarray  # (n,) int8: the ``REASONS`` index of an ended row
    x_before: np.ndarray  # (n,) the main body's x before the step
    x_hist: np.ndarray  # (n, window + 1) the stall window's ring buffer
    total: np.ndarray  # (n,) return so far
    terms: np.ndarray  # (4, n) reward terms so far, rows ``reward.REWARD_TERMS``
    final_x: np.ndarray  # (n,) the last finite torso x
    obs: np.ndarray  # (n, 27) the next observation


class Step(NamedTuple):
    """What the step just taken produced (read only)."""

    qv: np.ndarray  # (n, nq + nv) qpos then qvel
    x_after: np.ndarray  # (n,) the main body's x after the step
    ctrl_cost: np.ndarray  # (n,)
    contact: np.ndarray  # (n,) contact cost
    survive: np.ndarray  # (n,) survive reward
    warnings: np.ndarray  # (n, warnings) MuJoCo's counts since the reset
    error: np.ndarray  # (n,) bool: a SimulationError in this step
    healthy: np.ndarray  # (n,) bool


class Limits(NamedTuple):
    """Per-simulation constants of the batch."""

    warn_ids: np.ndarray  # the instability warnings (``coevo.body.physics.INSTABILITY_WARNINGS``)
    half_x: np.ndarray  # (n,) the field's half size (inf on a plane)
    half_y: np.ndarray  # (n,)


class Rules(NamedTuple):
    """The episode settings the bookkeeping applies (scalars)."""

    dt: float  # seconds per control step
    forward_weight: float
    max_steps: int
    window: int  # the stall window, steps (< 0: no stall check)
    stall_distance: float
    flip_threshold: float  # NaN when flips are off
    edges: bool  # check the field's edge
    unhealthy: bool  # end unhealthy episodes
    flips: bool  # end flipped episodes
    exact_contacts: bool  # sum the contact term
    survive_term: bool  # sum the survive term


def advance(rows: Rows, step: Step, limits: Limits, rules: Rules) -> int:
    """One control step's bookkeeping for the ``rows.active`` rows, just stepped; returns how many ended.

    Per running row ``i`` (the environment's ``step`` after the physics, then
    ``rollout``'s sums): ``steps[i] += 1``; the reward ``(forward + survive) -
    (ctrl_cost + contact)`` with ``forward = (x_after - x_before) / dt *
    forward_weight``; a blow-up (a non-finite state or reward, an instability
    warning, i.e. a count ``warnings[i, w] > 0`` for a ``w`` in ``warn_ids``, or
    ``error[i]``) adds nothing and keeps the last finite x; else the reward and its terms are summed into ``total``/``terms``
    (rows ``reward.REWARD_TERMS``; the contact row only if ``exact_contacts``,
    the survive row only if ``survive_term``) and ``obs`` is the new state but x, y.
    The end checks (each only where enabled: ``edges``, ``unhealthy`` from
    ``~healthy``, ``flips`` below ``flip_threshold``, a stall after ``window``
    steps (``window < 0``: none) of ring buffer ``x_hist``) give ``code[i]`` the
    first reason in ``REASONS`` order, else ``TIME_LIMIT`` at step ``max_steps``;
    an ended row is no longer ``active``. Each row's own count ``steps[i]`` is its
    step number (rows may have started at different times: episodes handed from
    one batch to another carry theirs)."""
    return _advance(*rows, *step, *limits, *rules)


@_compiled
def _advance(
    active, steps, code, x_before, x_hist, total, terms, final_x, obs,
    qv, x_after, ctrl_cost, contact, survive, warnings, error, healthy,
    warn_ids, half_x, half_y,
    dt, forward_weight, max_steps, window, stall_distance, flip_threshold,
    edges, unhealthy, flips, exact_contacts, survive_term,
):
    """``advance`` on the groups' fields, in their order. Compiled functions take
    plain arguments: numba's dispatch on named tuples costs ~13 µs a call against
    ~4 µs (measured, 23 rows), which the tail of a generation (a few episodes left)
    would feel."""
    n = active.shape[0]
    w1 = window + 1
    ended = 0
    for i in range(n):
        if not active[i]:
            continue
        steps[i] += 1
        k = steps[i]
        xa = x_after[i]
        forward = forward_reward(velocity(x_before[i], xa, dt), forward_weight)
        r = total_reward(forward, survive[i], ctrl_cost[i], contact[i])
        finite = True
        for j in range(qv.shape[1]):
            if not np.isfinite(qv[i, j]):
                finite = False
        unstable = error[i]
        for w in warn_ids:
            if warnings[i, w] != 0:
                unstable = True
        x = qv[i, 0]
        stall = False
        if window >= 0:
            x_hist[i, k % w1] = x
            stall = stalled(x, x_hist[i, (k + 1) % w1], k, window, stall_distance)
        is_blown = blown(finite, r, unstable)
        c = end_code(
            is_blown,
            edges and off_edge(x, qv[i, 1], half_x[i], half_y[i]),
            unhealthy and not healthy[i],
            flips and flipped(up_z(qv[i, 3], qv[i, 4], qv[i, 5], qv[i, 6]), flip_threshold),
            stall,
        )
        x_before[i] = xa
        if not is_blown:
            total[i] += r
            terms[0, i] += forward
            terms[1, i] -= ctrl_cost[i]
            if exact_contacts:
                terms[2, i] -= contact[i]
            if survive_term:
                terms[3, i] += survive[i]
            final_x[i] = x
            for j in range(obs.shape[1]):
                obs[i, j] = qv[i, j + 2]
        if c == RUNNING and k >= max_steps:
            c = TIME_LIMIT
        if c != RUNNING:
            code[i] = c
            active[i] = False
            ended += 1
    return ended
