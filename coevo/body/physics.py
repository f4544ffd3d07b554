"""The terrain Ant's physics set-up, in one place.

Everything the environment (``coevo.envs.terrain_ant``) and a batched evaluator
need to give the same results bit for bit:

- ``AntSettings`` (``coevo.body.ant_settings``): every reward and termination
  coefficient, with Ant-v5's defaults;
- ``build`` (``coevo.body.ant_model``): the ``MjModel`` of a body on a terrain (from
  Gymnasium's installed ``ant.xml`` through ``mujoco.MjSpec``), with its spawn
  height and healthy z range;
- ``spawn_state``: the reset state, in Ant-v5's exact draw order;
- ``observation``, ``is_healthy``: pure functions over arrays with a leading
  batch dimension ``n``; the reward and the terminations are ``coevo.body.reward``'s.

Stepping is not here: one control step is ``frame_skip`` calls of ``mj_step``
followed by ``mj_rnePostConstraint`` (as Gymnasium does; ``cfrc_ext``, hence the
contact cost, needs it). The forward velocity uses the main body's ``xpos`` before
and after that (``xpos`` after ``mj_step`` lags one substep, as in Ant-v5).

**Spawn rule.** The torso starts at ``(0, 0, spawn_z)``, upright, joints at 0 (as
in ``ant.xml``); Ant-v5's reset noise is added on top. For Gymnasium's body on a
plane, ``spawn_z`` is ``ant.xml``'s 0.75 m (parity with Ant-v5). Otherwise::

    spawn_z = ground_max + spawn_margin - lowest + s

- ``s`` is ``reset_noise_scale`` (the bound of the z noise);
- ``lowest`` (< 0) bounds the lowest point of the body below the torso centre
  (capsule radii included) over: each hip and ankle angle anywhere between its
  noisy start ``0 ± s`` and that start clamped into the joint's range, and
  every torso tilt the quaternion noise allows (its up axis within
  ``acos(1 - 4s²/((1-s)² + 2s²))`` of vertical, 17.8° for s = 0.1). The clamp
  matters: ``ant.xml``'s ankles start at 0° (legs level) outside their 30-70°
  range, and the lower legs swing down within two control steps; spawned for
  level legs only, an ant with 1.5 m shins drives its feet into the ground and
  is thrown about 2 m up, while with the clamp it settles (measured);
- ``ground_max`` is ``TerrainData.max_height_within(0, 0, reach + s·√2)``, the
  highest ground point under the body's footprint (``reach``: the farthest body
  point from the torso centre, xy noise included);
- ``spawn_margin`` (default 0.02 m) keeps the body clear of MuJoCo's contact
  margin (0.01 m in ``ant.xml``), so there is no contact at spawn.

**Healthy z.** The healthy test uses the torso's height above the ground under
it, ``qpos[2] - terrain.height_at(x, y)`` (on a plane: ``qpos[2]``, Ant-v5's
test). The range is ``healthy_z_range`` when given. When it is not: with
``terminate_when_unhealthy`` Ant-v5's ``(0.2, 1.0)``; without, it follows the
body: ``(0.2, 1.0 + max(0, S - S0))`` where ``S`` is the body's standing height
(the torso height, upright, on its lowest points with every joint at the end of
its range that lowers them most; 0.61 m for Gymnasium's body, ``S0``), so a body
that can hold its torso higher gets a range widened by exactly that much, and
Gymnasium's body keeps Ant-v5's range.

**Reward and terminations**: ``coevo.body.reward``, written once for the environment
and the batched kernel (``TERMINATION_REASONS``, ``TIME_LIMIT`` and
``REWARD_TERMS`` are re-exported here).
"""

from __future__ import annotations

import mujoco
import numpy as np

from coevo.body import reward
from coevo.body.ant_model import (  # noqa: F401  (the build half of physics, re-exported)
    HFIELD_BASE, TERRAIN_HFIELD, AntModel, BodyGeometry, ant_xml_path,
    body_geometry, build, healthy_z_range, max_tilt, resolve_terrain, spawn_height,
)
from coevo.body.ant_settings import ANT_V5_HEALTHY_Z_RANGE, AntSettings  # noqa: F401  (re-exported)
from coevo.body.reward import REWARD_TERMS, TERMINATION_REASONS, TIME_LIMIT  # noqa: F401  (re-exported)
from coevo.terrains.base import TerrainData



def _drop_mujoco_warning(message: str) -> None:
    """MuJoCo's run-time warnings (an unstable simulation, a full contact buffer)
    are read from each ``MjData.warning`` counter, which ends the episode as
    ``non_finite``; the default handler would also print each and append it to
    ``MUJOCO_LOG.TXT`` in the user's working directory, a file nothing reads."""


mujoco.set_mju_user_warning(_drop_mujoco_warning)  # every process that simulates imports this module

INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)
"""MuJoCo warnings that mean the simulation blew up (MuJoCo then resets the state
or zeroes the controls on its own, so the episode must end)."""

def spawn_state(
    init_qpos: np.ndarray, init_qvel: np.ndarray, rng: np.random.Generator, noise_scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """Ant-v5's reset: ``qpos = init_qpos + U(-s, s)^nq``, then
    ``qvel = init_qvel + s * N(0, 1)^nv``, in that draw order from ``rng``."""
    s = noise_scale
    qpos = init_qpos + rng.uniform(low=-s, high=s, size=init_qpos.size)
    qvel = init_qvel + s * rng.standard_normal(init_qvel.size)
    return qpos, qvel


# ---------------------------------------------------------------- per-step functions
# Shapes: n simulations; qpos (n, nq), qvel (n, nv), cfrc_ext (n, nbody, 6).
# The reward and the terminations are ``coevo.body.reward``'s (both paths call them).


def observation(
    qpos: np.ndarray, qvel: np.ndarray, cfrc_ext: np.ndarray | None, settings: AntSettings
) -> np.ndarray:
    """(n, 27) by default: qpos without x, y, then qvel (then clipped cfrc_ext[1:]
    if ``include_cfrc_ext_in_observation``)."""
    position = qpos[:, 2:] if settings.exclude_current_positions_from_observation else qpos
    parts = [position, qvel]
    if settings.include_cfrc_ext_in_observation:
        f = reward.clipped_forces(cfrc_ext, settings.contact_force_range)[:, 1:]
        parts.append(f.reshape(f.shape[0], -1))
    return np.concatenate(parts, axis=1)


def ground_height(terrain: TerrainData, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Ground z under (x, y), metres (0 on a plane)."""
    return terrain.height_at(x, y)


def is_healthy(
    qpos: np.ndarray, qvel: np.ndarray, ground_z: np.ndarray, z_range: tuple[float, float]
) -> np.ndarray:
    """(n,) bool: finite state and torso height above the local ground within z_range."""
    lo, hi = z_range
    z = qpos[:, 2] - ground_z
    return state_finite(qpos, qvel) & (lo <= z) & (z <= hi)


def state_finite(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """(n,) bool: every qpos and qvel entry finite."""
    return np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)


def instability(warning_counts: np.ndarray) -> np.ndarray:
    """(n,) bool from the counts ``(n, len(INSTABILITY_WARNINGS))`` since reset."""
    return (np.asarray(warning_counts) > 0).any(axis=1)
