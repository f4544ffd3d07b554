"""The Ant's reward and its terminations, written once.

Plain functions of one simulation's numbers (no numba here): the Gymnasium
environment (``coevo.envs.terrain_ant``, hence the reference ``rollout``) calls
them in Python, and the batched evaluator's kernel (``coevo.evaluation.kernel``)
compiles these same functions with numba, so both paths run one arithmetic and
give the same bits. The three costs over arrays (``ctrl_cost``,
``contact_cost``, ``survive_reward``) are numpy, shared the same way.

One control step's reward, Ant-v5's, operation for operation::

    x_velocity = (x_after - x_before) / dt          # main body's xpos
    forward    = x_velocity * forward_reward_weight
    survive    = healthy * healthy_reward
    ctrl       = ctrl_cost_weight * sum(action**2)
    contact    = contact_cost_weight * sum(clip(cfrc_ext, contact_force_range)**2)
    reward     = (forward + survive) - (ctrl + contact)

**Terminations**, in priority order (``TERMINATION_REASONS``; ``end_code``):
``non_finite`` (NaN/inf in qpos, qvel or the reward, a MuJoCo instability
warning, or a MuJoCo error), ``edge`` (height field only: the torso centre left
the field, ``|x| > size_x`` or ``|y| > size_y``), ``unhealthy`` (only with
``terminate_when_unhealthy``), ``flipped`` (the z component of the torso's up
axis below ``flip_threshold``), ``stalled`` (``|x_t - x_(t-W)| < stall_distance``
after ``t >= W = stall_window`` control steps, ``x`` the torso's ``qpos[0]``,
``x_0`` its spawn value). A blown-up step adds nothing to the return.
"""

from __future__ import annotations

import math

import numpy as np

TERMINATION_REASONS = ("non_finite", "edge", "unhealthy", "flipped", "stalled")
"""Termination reasons, highest priority first (one step can trigger several)."""

TIME_LIMIT = "time_limit"
"""The reason reported when an episode is truncated by its step limit."""

REWARD_TERMS = ("reward_forward", "reward_ctrl", "reward_contact", "reward_survive")
"""The reward terms reported in ``info``; they sum to the reward."""

REASONS = ("",) + TERMINATION_REASONS + (TIME_LIMIT,)
"""An end code -> its reason: 0 running, 1.. in ``TERMINATION_REASONS``'s order, then the time limit."""
RUNNING, NON_FINITE, EDGE, UNHEALTHY, FLIPPED, STALLED, TIME_LIMIT_CODE = range(7)


# ---------------------------------------------------------------- arrays (numpy), rows = simulations


def clipped_forces(cfrc_ext: np.ndarray, force_range: tuple[float, float]) -> np.ndarray:
    """``cfrc_ext`` ``(n, nbody, 6)`` clipped into ``contact_force_range``."""
    return np.clip(cfrc_ext, force_range[0], force_range[1])


def ctrl_cost(action: np.ndarray, weight: float) -> np.ndarray:
    """``(n,)`` ``weight * sum(action**2)`` over each row of ``action`` ``(n, nu)``;
    ``action`` keeps its dtype, as in Ant-v5 (float32 actions give a float32 cost)."""
    return weight * np.sum(np.square(action), axis=1)


def contact_cost(cfrc_ext: np.ndarray, force_range: tuple[float, float], weight: float) -> np.ndarray:
    """``(n,)`` ``weight * sum(clip(cfrc_ext)**2)`` over each simulation's bodies."""
    f = clipped_forces(cfrc_ext, force_range)
    return weight * np.sum(np.square(f).reshape(f.shape[0], -1), axis=1)


def survive_reward(healthy: np.ndarray, weight: float) -> np.ndarray:
    """``(n,)`` ``healthy * healthy_reward`` (``healthy``: bool)."""
    return healthy * weight


# ---------------------------------------------------------------- one simulation (Python or numba)


def velocity(before: float, after: float, dt: float) -> float:
    """Velocity of a coordinate over one control step, m/s."""
    return (after - before) / dt


def forward_reward(x_velocity: float, weight: float) -> float:
    return x_velocity * weight


def total_reward(forward: float, survive: float, ctrl: float, contact: float) -> float:
    """The step's reward: rewards minus costs, each pair summed first (Ant-v5's order)."""
    return (forward + survive) - (ctrl + contact)


def blown(state_finite: bool, reward: float, unstable: bool) -> bool:
    """A blow-up: a non-finite state or reward, an instability warning or a MuJoCo error."""
    return unstable or not (state_finite and math.isfinite(reward))


def off_edge(x: float, y: float, half_x: float, half_y: float) -> bool:
    """The torso centre is outside the height field (half sizes ``inf``: a plane, never)."""
    return abs(x) > half_x or abs(y) > half_y


def up_z(w: float, x: float, y: float, z: float) -> float:
    """z component of the torso's up axis from the free joint's quaternion ``qpos[3:7]``:
    ``1 - 2 (x² + y²) / (w² + x² + y² + z²)``, the sums left to right."""
    w2, x2, y2, z2 = w * w, x * x, y * y, z * z
    return 1.0 - 2.0 * (x2 + y2) / (((w2 + x2) + y2) + z2)


def flipped(up: float, threshold: float) -> bool:
    """Up axis z below ``flip_threshold`` (NaN, the threshold when it is off: never)."""
    return up < threshold


def stalled(x_now: float, x_then: float, steps: int, window: int, distance: float) -> bool:
    """After ``steps >= window`` control steps, x moved less than ``distance`` since
    ``x_then``, its value ``window`` steps ago (the caller checks only with a window)."""
    return steps >= window and abs(x_now - x_then) < distance


def end_code(is_blown: bool, edge: bool, unhealthy: bool, flip: bool, stall: bool) -> int:
    """The ``REASONS`` index of the highest-priority reason that holds; ``RUNNING`` if none."""
    if is_blown:
        return NON_FINITE
    if edge:
        return EDGE
    if unhealthy:
        return UNHEALTHY
    if flip:
        return FLIPPED
    if stall:
        return STALLED
    return RUNNING
