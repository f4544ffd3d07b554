"""A body on a terrain, compiled: ``build`` gives the ``MjModel`` (from Gymnasium's
installed ``ant.xml`` through ``mujoco.MjSpec``) with its spawn height and healthy z
range, and the spawn geometry that decides them (``body_geometry``,
``spawn_height``, ``healthy_z_range``). The rules are ``coevo.body.physics``'s module
docstring ("Spawn rule", "Healthy z"); ``physics`` re-exports everything here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import mujoco
import numpy as np

from coevo.body import morphology as morph
from coevo.body.ant_settings import ANT_V5_HEALTHY_Z_RANGE, AntSettings, _pair
from coevo.lru import Lru
from coevo.terrains.base import TerrainData

TERRAIN_HFIELD = "terrain"
"""Name of the height field asset (the ground geom keeps ``ant.xml``'s name ``floor``)."""

HFIELD_BASE = 1.0
"""Depth of a height field's base below its lowest point, metres."""


def ant_xml_path(xml_file: str = "ant.xml") -> str:
    """The installed Gymnasium asset (or a path), resolved as ``mujoco_env.expand_model_path``
    does. Its package is located, not imported: it imports glfw, whose import runs a
    ``python -c`` probe that a Ctrl-C while ``coevo train`` starts would interrupt."""
    import importlib.util
    import os

    path = os.path.expanduser(xml_file) if xml_file.startswith("~") else xml_file
    if not xml_file.startswith((".", "/", "~")):
        path = os.path.join(importlib.util.find_spec("gymnasium.envs.mujoco").submodule_search_locations[0],
                            "assets", xml_file)
    if not os.path.exists(path):
        raise OSError(f"File {path} does not exist")  # Gymnasium's error
    return path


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
        t = np.linspace(0.0, 1.0, samples)
        out = np.tile(base, (samples * samples, 1))
        # row i * samples + j: hips at t[i] of their intervals, ankles at t[j]
        for group, frac in ((hips, np.repeat(t, samples)), (ankles, np.tile(t, samples))):
            lo, hi = _intervals(group, in_range)
            out[:, model.jnt_qposadr[group]] = lo + (hi - lo) * frac[:, None]
        return out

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


def check_smallest_body_builds(bounds: morph.MorphologyBounds, encoder: str) -> None:
    """Refuse bounds whose smallest body MuJoCo cannot build: its neighbourhood
    would never be simulated and the archive would stay empty (ValueError). With
    the ``fixed`` encoder (``encoder``: the run's ``encoder.kind``) the body ignores
    the bounds: nothing to check."""
    if encoder == "fixed":
        return
    from coevo.terrains import make_terrain

    try:
        build(bounds.lower, make_terrain("flat"))
    except ValueError as exc:
        why = str(exc).removeprefix("Error: ").splitlines()[0]
        raise ValueError(
            f"morphology: the smallest body in the bounds (length {bounds.length[0]:g} m, width {bounds.width[0]:g} m) "
            f"does not build in MuJoCo ({why}); raise morphology.length or morphology.width's lower bound"
        ) from None
