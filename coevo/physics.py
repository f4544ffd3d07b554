"""The terrain Ant's physics set-up, in one place.

Everything the environment (``coevo.envs.terrain_ant``) and a batched evaluator
need to give the same results bit for bit:

- ``AntSettings``: every reward and termination coefficient, with Ant-v5's defaults;
- ``build``: the ``MjModel`` of a body on a terrain (from Gymnasium's installed
  ``ant.xml`` through ``mujoco.MjSpec``), with its spawn height and healthy z range;
- ``spawn_state``: the reset state, in Ant-v5's exact draw order;
- ``observation``, ``reward_terms``, ``is_healthy`` and the termination checks:
  pure functions over arrays with a leading batch dimension ``n``.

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

**Terminations**, in priority order (``TERMINATION_REASONS``): ``non_finite``
(NaN/inf in qpos, qvel or the reward, a MuJoCo instability warning, or a MuJoCo
error), ``edge`` (height field only: the torso centre left the field,
``|x| > size_x`` or ``|y| > size_y``), ``unhealthy`` (only with
``terminate_when_unhealthy``), ``flipped`` (the z component of the torso's up axis
below ``flip_threshold``), ``stalled`` (``|x_t - x_(t-W)| < stall_distance``
after ``t >= W = stall_window`` control steps, ``x`` the torso's ``qpos[0]``,
``x_0`` its spawn value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from coevo import morphology as morph
from coevo.lru import Lru
from coevo.terrains.base import TerrainData



def _drop_mujoco_warning(message: str) -> None:
    """MuJoCo's run-time warnings (an unstable simulation, a full contact buffer)
    are read from each ``MjData.warning`` counter, which ends the episode as
    ``non_finite``; the default handler would also print each and append it to
    ``MUJOCO_LOG.TXT`` in the user's working directory, a file nothing reads."""


mujoco.set_mju_user_warning(_drop_mujoco_warning)  # every process that simulates imports this module

ANT_V5_HEALTHY_Z_RANGE = (0.2, 1.0)
"""Ant-v5's default healthy z range, metres."""

TERMINATION_REASONS = ("non_finite", "edge", "unhealthy", "flipped", "stalled")
"""Termination reasons, highest priority first (one step can trigger several)."""

TIME_LIMIT = "time_limit"
"""The reason reported when an episode is truncated by its step limit."""

INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)
"""MuJoCo warnings that mean the simulation blew up (MuJoCo then resets the state
or zeroes the controls on its own, so the episode must end)."""

TERRAIN_HFIELD = "terrain"
"""Name of the height field asset (the ground geom keeps ``ant.xml``'s name ``floor``)."""

HFIELD_BASE = 1.0
"""Depth of a height field's base below its lowest point, metres."""


def _pair(v: Any) -> tuple[float, float] | None:
    return None if v is None else (float(v[0]), float(v[1]))


class AntSettings(BaseModel):
    """Reward and termination settings; defaults are Ant-v5's except the 27-D
    observation (``include_cfrc_ext_in_observation=False``). The environment's
    keywords of the same names map onto these fields one to one."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    frame_skip: int = Field(5, ge=1, description="MuJoCo steps (0.01 s, RK4) per control step")
    forward_reward_weight: float = Field(1.0, description="reward per m/s of torso x velocity")
    ctrl_cost_weight: float = Field(0.5, description="cost per unit of sum(action**2)")
    contact_cost_weight: float = Field(
        5e-4, description="cost per N² of sum(clip(cfrc_ext)**2) over all bodies"
    )
    contact_force_range: tuple[float, float] = Field(
        (-1.0, 1.0), description="clip range of cfrc_ext for the contact cost, N (and N m)"
    )
    healthy_reward: float = Field(1.0, description="reward per control step while healthy")
    main_body: int | str = Field(1, description="body whose xpos gives the forward velocity")
    terminate_when_unhealthy: bool = Field(True, description="end the episode when unhealthy")
    healthy_z_range: tuple[float, float] | None = Field(
        None,
        description="torso height above the ground under it, m; None: Ant-v5's (0.2, 1.0), "
        "widened with the body when terminate_when_unhealthy is False",
    )
    reset_noise_scale: float = Field(
        0.1, ge=0, description="uniform qpos noise bound (m, rad) and qvel noise std (m/s, rad/s)"
    )
    exclude_current_positions_from_observation: bool = Field(
        True, description="drop the torso's x, y from the observation"
    )
    include_cfrc_ext_in_observation: bool = Field(
        False, description="append clipped cfrc_ext (13 bodies x 6) to the observation"
    )
    stall_window: int | None = Field(
        None, ge=1, description="control steps of the stall test; None: no stall termination"
    )
    stall_distance: float = Field(
        0.01, ge=0, description="least x progress over stall_window, m"
    )
    flip_threshold: float | None = Field(
        None,
        ge=-1,
        le=1,
        description="end when the z component of the torso's up axis is below this; None: off",
    )
    spawn_margin: float = Field(
        0.02, ge=0, description="clearance between the body's lowest bound and the ground, m"
    )

    @model_validator(mode="after")
    def _ranges(self) -> "AntSettings":
        for name in ("contact_force_range", "healthy_z_range"):
            r = getattr(self, name)
            if r is not None and not (r[0] <= r[1]):
                raise ValueError(f"{name} must be (low, high) with low <= high, got {r}")
        return self


# ---------------------------------------------------------------- model building


def ant_xml_path(xml_file: str = "ant.xml") -> str:
    """The installed Gymnasium asset (or a path, resolved as Gymnasium does)."""
    from gymnasium.envs.mujoco.mujoco_env import expand_model_path

    return expand_model_path(xml_file)


def resolve_terrain(terrain: Any) -> TerrainData:
    """``TerrainData`` as is; a spec string, config or mapping through
    ``coevo.terrains.make_terrain``. Errors are ValueErrors starting with ``terrain:``."""
    if isinstance(terrain, TerrainData):
        return terrain
    if terrain is None:
        terrain = "flat"
    try:
        from coevo.terrains import make_terrain
    except ImportError:
        if terrain == "flat":  # the terrain family has not landed: the plane still works
            return TerrainData(name="flat", kind="flat")
        raise ValueError(
            f"terrain: cannot build {terrain!r}: coevo.terrains.make_terrain is unavailable"
        ) from None
    try:
        out = make_terrain(terrain)
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith("terrain") else f"terrain: {msg}") from exc
    except TypeError as exc:
        raise ValueError(f"terrain: {exc}") from exc
    if not isinstance(out, TerrainData):
        raise ValueError(f"terrain: make_terrain returned {type(out).__name__}, not TerrainData")
    return out


@dataclass(frozen=True, eq=False)
class BodyGeometry:
    """Where a body's points can be relative to its torso centre, metres.

    ``lowest``: bound (< 0) on the lowest body point at spawn, reset noise included;
    ``reach``: the farthest body point (xy noise not included);
    ``standing_height``: torso height upright on its lowest points, joints at the
    range ends that lower them most.
    """

    lowest: float
    reach: float
    standing_height: float


@dataclass(frozen=True, eq=False)
class AntModel:
    """A compiled body on a terrain, with what the per-step functions need."""

    model: mujoco.MjModel
    morphology: np.ndarray
    terrain: TerrainData
    settings: AntSettings
    spawn_z: float
    healthy_z_range: tuple[float, float]
    geometry: BodyGeometry

    @property
    def half_size(self) -> tuple[float, float] | None:
        """The field's half extents (x, y) for the edge test; None on a plane."""
        t = self.terrain
        return None if t.is_plane else (float(t.size_x), float(t.size_y))


def build(
    morphology: Any = None,
    terrain: Any = "flat",
    settings: AntSettings | None = None,
    xml_file: str = "ant.xml",
) -> AntModel:
    """Compile a body on a terrain.

    Raises:
        ValueError: a bad morphology (``morphology: <name> ...``) or terrain (``terrain: ...``).
    """
    settings = settings or AntSettings()
    m = morph.as_morphology(morphology)
    terrain = resolve_terrain(terrain)
    path = ant_xml_path(xml_file)
    spec = _terrain_spec(path, terrain).copy()
    morph.apply_to_spec(spec, m)
    model = spec.compile()  # torso at ant.xml's height; moved to its spawn height below
    noise = float(settings.reset_noise_scale)
    key = (path, m.tobytes(), noise)
    geometry = _geometry.get(key)
    data = None
    if geometry is None:
        # the body's kinematics do not involve the ground: the same bits as the body compiled alone
        data = mujoco.MjData(model)
        geometry = _geometry.put(key, body_geometry(model, noise, data=data))
    torso = _free_body(spec)
    if morph.is_default(m) and terrain.is_plane:
        spawn_z = float(torso.pos[2])  # ant.xml's 0.75: Ant-v5's spawn, kept for parity
    else:
        spawn_z = spawn_height(geometry, terrain, settings)
        if _movable(spec, model):
            _move_torso(model, spawn_z, data)
        else:  # a file whose compile depends on the spawn in ways _move_torso does not redo
            torso.pos = [*torso.pos[:2], spawn_z]
            model = spec.compile()
    z_range = healthy_z_range(settings, geometry.standing_height, _default_standing_height(path))
    return AntModel(model, m, terrain, settings, spawn_z, z_range, geometry)


def _move_torso(model: mujoco.MjModel, z: float, data: mujoco.MjData | None = None) -> None:
    """Make ``model`` what compiling it with its free body at height ``z`` gives:
    that body's position, its free joint's ``qpos0`` and ``qpos_spring``, then
    ``mj_setConst`` for what the compiler derives from them (inverse weights and the
    like) and ``_set_box`` for the bounding box, which only the compiler sets. Every
    field is tested equal to a fresh compile, ``stat.meaninertia`` and
    ``stat.meansize`` included: the compiler computes them from the mass matrix and
    from distances within the body, so moving it changes them only by rounding, and
    only at heights far beyond any terrain's (seen at 10^8 m; the physics does not read
    them). It saves a compile per body: the spawn height needs the body's geometry,
    which needs a model. Only for files ``_movable`` accepts."""
    j = _free_joint(model)
    a = int(model.jnt_qposadr[j])
    model.body_pos[model.jnt_bodyid[j], 2] = z
    model.qpos0[a + 2] = z
    model.qpos_spring[a + 2] = z
    data = mujoco.MjData(model) if data is None else data
    mujoco.mj_setConst(model, data)
    _set_box(model, data)


def _movable(spec: mujoco.MjSpec, model: mujoco.MjModel) -> bool:
    """Whether ``_move_torso`` gives what a compile at the new height would. Only
    for files like ``ant.xml``: no keyframes (the compiler fills their ``qpos``
    from ``qpos0``), no tendons (it measures unset spring lengths there), no
    statistics of their own (``_set_box`` would replace them), and only plain
    motors (fixed gain, no bias: no damping ratio, muscle or length range found by
    simulating from ``qpos0``, unless ``lengthrange`` mode is "all")."""
    own_stat = not np.isnan([spec.stat.extent, spec.stat.meaninertia, spec.stat.meanmass,
                             spec.stat.meansize, spec.stat.center[0]]).all()
    motors = bool(np.all((model.actuator_gaintype == mujoco.mjtGain.mjGAIN_FIXED)
                         & (model.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE)))
    lengthrange = model.nu > 0 and int(spec.compiler.LRopt.mode) == int(mujoco.mjtLRMode.mjLRMODE_ALL)
    return not (model.nkey or model.ntendon or own_stat or not motors or lengthrange)


def _set_box(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """``stat.center`` and ``stat.extent`` as MuJoCo's compiler computes them
    (``setStat``, which ``mj_setConst`` does not run): the box of the body frames
    and centres of mass, joint anchors, sites, and geoms grown by their bounding
    radius (a plane by a tenth of its larger half size, 0.01 if infinite; a height
    field by a tenth of its largest size), at ``qpos0``. They only scale rendering;
    the physics does not read them."""
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    r = np.where(model.geom_rbound > 0, model.geom_rbound, 0.0)
    for g in np.flatnonzero(model.geom_rbound <= 0):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            half = model.geom_size[g, :2]
            r[g] = max(half[0], half[1]) * 0.1 if (half[0] or half[1]) else 0.01
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD:
            r[g] = model.hfield_size[model.geom_dataid[g]].max() * 0.1
    points = np.concatenate([data.xpos[1:], data.xipos[1:], data.xanchor, data.site_xpos])
    lo = np.minimum(points.min(axis=0), (data.geom_xpos - r[:, None]).min(axis=0))
    hi = np.maximum(points.max(axis=0), (data.geom_xpos + r[:, None]).max(axis=0))
    model.stat.center[:] = (lo + hi) * 0.5
    if hi[0] > lo[0]:
        model.stat.extent = max(1e-5, float((hi - lo).max()))
    model.stat.extent = max(float(model.stat.extent), 2 * float(model.stat.meansize))


# What ``build`` caches (each a pure function of its key; specs are copied before any edit):
# parsing the file, a terrain's height field (its ``userdata`` assignment alone takes
# ~30 ms for an 801 x 801 field, a spec copy ~1 ms; ~2.6 MB each, 64 kept: more than
# a suite's 49 environments) and a body's spawn geometry (50 kinematics passes, below).
# The key's ``TerrainData`` hashes by identity.


@lru_cache(maxsize=8)
def _ant_spec(path: str) -> mujoco.MjSpec:
    """The parsed file, never edited (``build`` edits copies)."""
    return mujoco.MjSpec.from_file(path)


@lru_cache(maxsize=64)
def _terrain_spec(path: str, terrain: TerrainData) -> mujoco.MjSpec:
    """The file with ``terrain`` as its ground, never edited."""
    spec = _ant_spec(path).copy()
    _add_terrain(spec, terrain)
    return spec


_geometry = Lru(256)
"""``body_geometry`` by (file, body's float64 bytes, noise scale): the same on every
terrain (validation builds one body on every terrain); filled by ``build``."""


def _free_joint(model: mujoco.MjModel) -> int:
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1:
        raise ValueError("the ant model needs exactly one free joint")
    return free[0]


def _free_body(spec: mujoco.MjSpec):
    for joint in spec.joints:
        if joint.type == mujoco.mjtJoint.mjJNT_FREE:
            return joint.parent
    raise ValueError("model has no free joint")


def _add_terrain(spec: mujoco.MjSpec, terrain: TerrainData) -> None:
    """A height field replaces ``ant.xml``'s plane (geom ``floor``); a plane keeps it."""
    if terrain.is_plane:
        return
    h = terrain.heights
    top = terrain.elevation if terrain.elevation > 0 else 1.0
    hfield = spec.add_hfield(
        name=TERRAIN_HFIELD,
        nrow=h.shape[0],
        ncol=h.shape[1],
        size=[terrain.size_x, terrain.size_y, top, HFIELD_BASE],
    )
    hfield.userdata = (h / top).ravel()
    floor = spec.geom("floor")
    floor.type = mujoco.mjtGeom.mjGEOM_HFIELD
    floor.hfieldname = TERRAIN_HFIELD
    floor.pos = [0.0, 0.0, 0.0]


# ---------------------------------------------------------------- spawn geometry


def max_tilt(noise_scale: float) -> float:
    """Largest angle (rad) between the torso's up axis and vertical after Ant-v5's
    quaternion noise ``(1, 0, 0, 0) + U(-s, s)⁴``: ``1 - 2(x²+y²)/|q|²`` is least at
    ``x² + y² = 2s²``, ``w = 1 - s``, ``z = 0``."""
    s = float(noise_scale)
    w2 = max(0.0, 1.0 - s) ** 2
    a = 2.0 * s * s
    if w2 + a == 0.0:
        return 0.0
    return math.acos(min(1.0, max(-1.0, 1.0 - 2.0 * a / (w2 + a))))


def _joint_interval(model: mujoco.MjModel, j: int, s: float, *, in_range: bool) -> tuple[float, float]:
    q0 = float(model.qpos0[model.jnt_qposadr[j]])
    if in_range:
        if not model.jnt_limited[j]:
            return (q0 - s, q0 + s)
        lo, hi = map(float, model.jnt_range[j])
        return (lo, hi)
    lo, hi = q0 - s, q0 + s
    if model.jnt_limited[j]:  # the limits push the joint into its range at once
        rlo, rhi = map(float, model.jnt_range[j])
        lo, hi = min(lo, min(max(lo, rlo), rhi)), max(hi, max(min(hi, rhi), rlo))
    return (lo, hi)


def _body_points(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray):
    """Capsule end points / sphere centres of the ant's geoms in the torso frame, and
    their radii, for each configuration ``qpos`` (k, nq): points (k, 2g, 3), radii
    and geom ids (2g,)."""
    ids = np.flatnonzero(model.geom_bodyid != 0)
    pos = np.empty((len(qpos), ids.size, 3))
    axis = np.empty((len(qpos), ids.size, 3))
    for k, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pos[k] = data.geom_xpos[ids]
        axis[k] = data.geom_xmat[ids].reshape(-1, 3, 3)[:, :, 2]
    size = model.geom_size[ids]
    gtype = model.geom_type[ids]
    capsule = gtype == mujoco.mjtGeom.mjGEOM_CAPSULE
    sphere = gtype == mujoco.mjtGeom.mjGEOM_SPHERE
    half = np.where(capsule, size[:, 1], 0.0)[:, None]
    radius = np.where(capsule | sphere, size[:, 0], model.geom_rbound[ids])
    pts = np.concatenate([pos + axis * half, pos - axis * half], axis=1)
    return pts, np.concatenate([radius, radius]), np.concatenate([ids, ids])


def body_geometry(model: mujoco.MjModel, noise_scale: float, samples: int = 5,
                  data: mujoco.MjData | None = None) -> BodyGeometry:
    """Spawn bounds of a compiled body (see the module docstring), whatever its
    torso's position and ground; ``data``: scratch ``MjData`` of ``model``."""
    s = float(noise_scale)
    data = mujoco.MjData(model) if data is None else data
    base = model.qpos0.copy()
    a = model.jnt_qposadr[_free_joint(model)]
    base[a : a + 7] = [0, 0, 0, 1, 0, 0, 0]
    hips = [model.joint(leg.hip_joint).id for leg in morph.LEGS]
    ankles = [model.joint(leg.ankle_joint).id for leg in morph.LEGS]
    lower_geoms = [model.geom(leg.lower_geom).id for leg in morph.LEGS]
    theta = max_tilt(s)

    def grid(in_range: bool) -> np.ndarray:
        """(samples², nq): hips and ankles swept over their intervals."""
        joints = [(hips, _intervals(hips, in_range)), (ankles, _intervals(ankles, in_range))]
        t = np.linspace(0.0, 1.0, samples)
        out = []
        for th in t:
            for ta in t:
                q = base.copy()
                for (group, (lo, hi)), frac in zip(joints, (th, ta)):
                    q[model.jnt_qposadr[group]] = lo + (hi - lo) * frac
                out.append(q)
        return np.array(out)

    def _intervals(group, in_range):
        lo, hi = np.array([_joint_interval(model, j, s, in_range=in_range) for j in group]).T
        return lo, hi

    pts, r, _ = _body_points(model, data, grid(in_range=False))
    norm = np.linalg.norm(pts, axis=2)
    alpha = np.arccos(np.clip(np.divide(pts[..., 2], norm, out=np.ones_like(norm), where=norm > 0), -1, 1))
    low = norm * np.cos(np.minimum(np.pi, alpha + theta)) - r
    lowest = min(0.0, float(low.min()))
    reach = max(0.0, float((norm + r).max()))
    pts, r, ids = _body_points(model, data, grid(in_range=True))
    legs = np.isin(ids, lower_geoms)
    standing = max(0.0, float(-(pts[:, legs, 2] - r[legs]).min()))
    return BodyGeometry(lowest=lowest, reach=reach, standing_height=standing)


def spawn_height(geometry: BodyGeometry, terrain: TerrainData, settings: AntSettings) -> float:
    """Torso z (absolute, metres) that keeps the noisy body just above the ground."""
    s = settings.reset_noise_scale
    ground = terrain.max_height_within(0.0, 0.0, geometry.reach + s * math.sqrt(2.0))
    return float(ground + settings.spawn_margin - geometry.lowest + s)


@lru_cache(maxsize=8)
def _default_standing_height(xml_path: str) -> float:
    return body_geometry(_ant_spec(xml_path).copy().compile(), 0.0).standing_height


def healthy_z_range(
    settings: AntSettings, standing_height: float, default_standing_height: float
) -> tuple[float, float]:
    """The healthy range of the torso's height above the local ground (module docstring)."""
    if settings.healthy_z_range is not None:
        return _pair(settings.healthy_z_range)
    lo, hi = ANT_V5_HEALTHY_Z_RANGE
    if settings.terminate_when_unhealthy:
        return (lo, hi)
    return (lo, hi + max(0.0, standing_height - default_standing_height))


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
# Shapes: n simulations; qpos (n, nq), qvel (n, nv), cfrc_ext (n, nbody, 6),
# action (n, nu), xy (n, 2). Each mirrors Ant-v5's arithmetic operation for
# operation, so results match it bit for bit.


def contact_forces(cfrc_ext: np.ndarray, settings: AntSettings) -> np.ndarray:
    lo, hi = settings.contact_force_range
    return np.clip(cfrc_ext, lo, hi)


def observation(
    qpos: np.ndarray, qvel: np.ndarray, cfrc_ext: np.ndarray | None, settings: AntSettings
) -> np.ndarray:
    """(n, 27) by default: qpos without x, y, then qvel (then clipped cfrc_ext[1:]
    if ``include_cfrc_ext_in_observation``)."""
    position = qpos[:, 2:] if settings.exclude_current_positions_from_observation else qpos
    parts = [position, qvel]
    if settings.include_cfrc_ext_in_observation:
        f = contact_forces(cfrc_ext, settings)[:, 1:]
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
    finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
    return finite & (lo <= z) & (z <= hi)


def reward_terms(
    xy_before: np.ndarray,
    xy_after: np.ndarray,
    action: np.ndarray,
    cfrc_ext: np.ndarray,
    healthy: np.ndarray,
    *,
    dt: float,
    settings: AntSettings,
) -> dict[str, np.ndarray]:
    """Ant-v5's reward and its terms, each (n,).

    Keys: ``reward``, ``x_velocity``, ``y_velocity``, ``reward_forward``,
    ``reward_ctrl`` (≤ 0), ``reward_contact`` (≤ 0), ``reward_survive``.
    ``action`` keeps its dtype, as in Ant-v5 (float32 actions give a float32 ctrl cost).
    """
    xy_velocity = (xy_after - xy_before) / dt
    forward = xy_velocity[:, 0] * settings.forward_reward_weight
    survive = healthy * settings.healthy_reward
    rewards = forward + survive
    ctrl_cost = settings.ctrl_cost_weight * np.sum(np.square(action), axis=1)
    f = contact_forces(cfrc_ext, settings)
    contact_cost = settings.contact_cost_weight * np.sum(
        np.square(f).reshape(f.shape[0], -1), axis=1
    )
    costs = ctrl_cost + contact_cost
    return {
        "reward": rewards - costs,
        "x_velocity": xy_velocity[:, 0],
        "y_velocity": xy_velocity[:, 1],
        "reward_forward": forward,
        "reward_ctrl": -ctrl_cost,
        "reward_contact": -contact_cost,
        "reward_survive": survive,
    }


REWARD_TERMS = ("reward_forward", "reward_ctrl", "reward_contact", "reward_survive")
"""The reward terms reported in ``info``; they sum to the reward."""


def up_z(qpos: np.ndarray) -> np.ndarray:
    """(n,) z component of the torso's up axis, from the free joint's quaternion
    ``(w, x, y, z) = qpos[:, 3:7]``: ``1 - 2 (x² + y²) / (w² + x² + y² + z²)``
    (the sums left to right)."""
    sq = np.square(qpos[:, 3:7])
    return 1.0 - 2.0 * (sq[:, 1] + sq[:, 2]) / np.add.reduce(sq, axis=1)


def non_finite(
    qpos: np.ndarray, qvel: np.ndarray, reward: np.ndarray, unstable: np.ndarray
) -> np.ndarray:
    """(n,) bool: a blow-up (non-finite state or reward, or an instability warning)."""
    return ~(np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1) & np.isfinite(reward)) | unstable


def instability(warning_counts: np.ndarray) -> np.ndarray:
    """(n,) bool from the counts ``(n, len(INSTABILITY_WARNINGS))`` since reset."""
    return (np.asarray(warning_counts) > 0).any(axis=1)


def off_edge(qpos: np.ndarray, half_size: tuple[float, float] | None) -> np.ndarray:
    """(n,) bool: the torso centre is outside the height field (never on a plane)."""
    if half_size is None:
        return np.zeros(qpos.shape[0], dtype=bool)
    return (np.abs(qpos[:, 0]) > half_size[0]) | (np.abs(qpos[:, 1]) > half_size[1])


def flipped(qpos: np.ndarray, settings: AntSettings) -> np.ndarray:
    """(n,) bool: torso up axis z below ``flip_threshold`` (never when it is None)."""
    if settings.flip_threshold is None:
        return np.zeros(qpos.shape[0], dtype=bool)
    return up_z(qpos) < settings.flip_threshold


def stalled(
    x_now: np.ndarray, x_then: np.ndarray, steps: np.ndarray, settings: AntSettings
) -> np.ndarray:
    """(n,) bool: after ``steps >= stall_window`` control steps, the torso's x moved
    less than ``stall_distance`` since ``x_then`` (its x ``stall_window`` steps ago)."""
    if settings.stall_window is None:
        return np.zeros(np.shape(x_now), dtype=bool)
    return (np.asarray(steps) >= settings.stall_window) & (
        np.abs(x_now - x_then) < settings.stall_distance
    )


def termination_reason(flags: Mapping[str, np.ndarray]) -> np.ndarray:
    """(n,) str: the highest-priority reason whose flag is set, ``""`` where none.

    ``flags`` maps some of ``TERMINATION_REASONS`` to (n,) bool arrays."""
    n = len(next(iter(flags.values())))
    out = np.full(n, "", dtype=object)
    for reason in reversed(TERMINATION_REASONS):
        if reason in flags:
            out[np.asarray(flags[reason], dtype=bool)] = reason
    return out
