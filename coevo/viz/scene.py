"""What the camera sees: a render-only copy of the ant's model, a tracking
camera, and frames of recorded states.

The render model is built by ``coevo.body.physics.build`` like the simulated one (so
bodies, joints and ``qpos`` layout are the same) with changes that touch only the
picture:

- the legs are coloured by segment: every upper leg (``*_leg_geom``)
  ``UPPER_RGBA``, every lower leg (``*_ankle_geom``) ``LOWER_RGBA`` (their
  texture material is dropped, which would hide ``geom_rgba``);
- a height field is cropped to a window around the recorded path (the study's
  field is 320 m x 320 m, 1.3 million triangles, which software OpenGL draws at a few
  frames per second; a window of a few tens of metres keeps the same ground
  where the ant goes, point for point, at a fraction of the cost);
- the ground's checker squares are grey-green instead of black (``DARK_SQUARE``:
  black hides the relief) and, on a height field, ``CHECKER`` metres wide (the
  picture gets a scale; the plane keeps ``ant.xml``'s size);
- shadows use a shadow map that fits the picture (``shadow_size``); ``fast``
  drops shadows and anti-aliasing.

Frames are rendered from recorded ``qpos`` (``mj_forward`` on the render
model), never by stepping it: the physics happened in the real environment.
Rendering needs an offscreen OpenGL backend: call ``coevo.viz.gl.setup()``
before anything imports ``mujoco``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Iterator

import numpy as np

from coevo.terrains.base import TerrainData

UPPER_RGBA = (0.85, 0.22, 0.18, 1.0)
"""Colour of the upper legs (thighs, ``*_leg_geom``): red (the torso and hip
stubs keep ``ant.xml``'s tan)."""
LOWER_RGBA = (0.15, 0.42, 0.90, 1.0)
"""Colour of the lower legs (``*_ankle_geom``): blue."""

SHADOW_SIZE = 2048
"""Largest shadow map side, texels (MuJoCo's default, 4096, costs 2-3x more per
frame on the CPU)."""

CHECKER = 1.0
"""Side of a checker square on a height field, metres."""

DARK_SQUARE = (92, 110, 92)
"""RGB of the ground checker's dark squares (``ant.xml``: black)."""

VIEW_MARGIN = 20.0
"""Ground kept around the recorded path when a height field is cropped, metres."""


def colour_legs(model: Any, upper: tuple = UPPER_RGBA, lower: tuple = LOWER_RGBA) -> None:
    """Colour the upper and lower legs of ``model`` in place (``geom_rgba``)."""
    from coevo.body.morphology import LEGS

    for leg in LEGS:
        for name, rgba in ((leg.upper_geom, upper), (leg.lower_geom, lower)):
            g = model.geom(name).id
            model.geom_matid[g] = -1
            model.geom_rgba[g] = rgba


def crop_terrain(terrain: TerrainData, window: tuple[float, float, float, float]) -> tuple[TerrainData, tuple[float, float, float]]:
    """The part of a height field inside ``window = (xmin, xmax, ymin, ymax)`` (metres,
    widened to whole grid cells, clipped to the field), and where to put it.

    Returns:
        ``(cropped, (x, y, z))``: a ``TerrainData`` centred on the origin (its
        heights start at 0) and the offset that puts it back where it was: the
        crop's centre and its lowest height. A plane is returned as it is, offset 0.
    """
    if terrain.heights is None:
        return terrain, (0.0, 0.0, 0.0)
    h = terrain.heights
    nrow, ncol = h.shape
    cell_x = 2 * terrain.size_x / (ncol - 1)
    cell_y = 2 * terrain.size_y / (nrow - 1)
    xmin, xmax, ymin, ymax = window
    j0 = max(0, int(math.floor((xmin + terrain.size_x) / cell_x)))
    j1 = min(ncol - 1, int(math.ceil((xmax + terrain.size_x) / cell_x)))
    i0 = max(0, int(math.floor((ymin + terrain.size_y) / cell_y)))
    i1 = min(nrow - 1, int(math.ceil((ymax + terrain.size_y) / cell_y)))
    j1, i1 = max(j1, j0 + 1), max(i1, i0 + 1)
    part = h[i0 : i1 + 1, j0 : j1 + 1]
    x0 = -terrain.size_x + j0 * cell_x
    x1 = -terrain.size_x + j1 * cell_x
    y0 = -terrain.size_y + i0 * cell_y
    y1 = -terrain.size_y + i1 * cell_y
    cropped = TerrainData(
        name=f"{terrain.name} (cropped)", kind=terrain.kind, params=terrain.params,
        heights=part, size_x=(x1 - x0) / 2, size_y=(y1 - y0) / 2,
    )
    return cropped, ((x0 + x1) / 2, (y0 + y1) / 2, float(part.min()))


def path_window(xy: np.ndarray, margin: float = VIEW_MARGIN) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` of the points ``xy (T, 2)`` widened by ``margin`` metres."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if xy.size == 0:
        xy = np.zeros((1, 2))
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return (float(lo[0] - margin), float(hi[0] + margin), float(lo[1] - margin), float(hi[1] + margin))


def _soften_texture(model: Any, mat: int) -> None:
    """Lift the black squares of ``ant.xml``'s checker to ``DARK_SQUARE`` (black
    hides the relief of a height field); textures are uploaded when a renderer is
    made, so this applies to renderers made afterwards."""
    import mujoco

    tex = int(model.mat_texid[mat][mujoco.mjtTextureRole.mjTEXROLE_RGB])
    if tex < 0 or model.tex_nchannel[tex] < 3:
        return
    n = int(model.tex_width[tex] * model.tex_height[tex] * model.tex_nchannel[tex])
    adr = int(model.tex_adr[tex])
    pix = model.tex_data[adr : adr + n].reshape(-1, model.tex_nchannel[tex])
    dark = np.all(pix[:, :3] == 0, axis=1)
    pix[dark, :3] = DARK_SQUARE
    model.tex_data[adr : adr + n] = pix.reshape(-1)


def shadow_size(width: int, height: int) -> int:
    """A shadow map side for a ``width x height`` picture: the power of two at or
    above 3x its longer side, at most ``SHADOW_SIZE``."""
    return int(min(SHADOW_SIZE, 2 ** math.ceil(math.log2(max(64, 3 * max(width, height))))))


def render_model(
    morphology: Any,
    terrain: Any = "flat",
    *,
    window: tuple[float, float, float, float] | None = None,
    size: tuple[int, int] = (640, 480),
    fast: bool = False,
):
    """The render-only ``MjModel`` of a body on a terrain (module docstring):
    legs coloured, a height field cropped to ``window`` (None: the whole field),
    shadows fitted to pictures of ``size = (width, height)``. ``fast``: no shadows
    and no anti-aliasing (3-5x fewer CPU cycles per frame with software OpenGL)."""
    import mujoco

    from coevo.body import physics

    terrain = physics.resolve_terrain(terrain)
    offset = (0.0, 0.0, 0.0)
    if window is not None and terrain.heights is not None:
        terrain, offset = crop_terrain(terrain, window)
    model = physics.build(morphology, terrain).model
    floor = model.geom("floor").id
    mat = int(model.geom_matid[floor])
    if terrain.heights is not None:
        model.geom_pos[floor] = offset
        # the compiler marks a geom at the origin "same frame as its body" and then
        # never reads geom_pos (MuJoCo 4.1: the crop stayed at the origin, and the
        # ground ended under a walker past the crop's half size)
        model.geom_sameframe[floor] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE
        if mat >= 0:  # a builtin checker tile holds 2 x 2 squares
            model.mat_texrepeat[mat] = (terrain.size_x / CHECKER, terrain.size_y / CHECKER)
    if mat >= 0:
        _soften_texture(model, mat)
    colour_legs(model)
    model.vis.quality.shadowsize = 0 if fast else shadow_size(*size)
    if fast:
        model.vis.quality.offsamples = 0
    return model


@dataclass
class TrackingCamera:
    """A free camera that follows the torso: it looks at a smoothed torso position
    (first-order lag of ``lag_s`` seconds, so a bumpy gait does not shake the
    picture) from ``distance`` metres at ``azimuth``/``elevation`` degrees
    (MuJoCo's convention: azimuth 90 looks along +y, so +x, the way the ant is
    rewarded to go, runs to the right; the default 60 looks from behind on the
    left, the ant walking to the right and away)."""

    distance: float = 4.0
    azimuth: float = 60.0
    elevation: float = -20.0
    lag_s: float = 0.3

    def cameras(self, torso_xyz: np.ndarray, dt: float) -> Iterator[Any]:
        """One ``mujoco.MjvCamera`` per row of ``torso_xyz (T, 3)``."""
        import mujoco

        alpha = 1.0 if self.lag_s <= 0 else 1.0 - math.exp(-dt / self.lag_s)
        look = None
        for p in np.asarray(torso_xyz, dtype=np.float64):
            if not np.all(np.isfinite(p)):
                p = look if look is not None else np.zeros(3)
            look = p.copy() if look is None else look + alpha * (p - look)
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = look
            cam.distance = self.distance
            cam.azimuth = self.azimuth
            cam.elevation = self.elevation
            yield cam


def tracking_camera(morphology: Any) -> TrackingCamera:
    """The ``TrackingCamera`` videos of ``morphology`` use: far enough for its legs' reach."""
    from coevo.body import physics

    reach = physics.build(morphology, "flat").geometry.reach
    return TrackingCamera(distance=max(3.0, 3.5 * reach))


def frames(model: Any, qpos: Iterable[np.ndarray], cameras: Iterable[Any], renderer: Any) -> Iterator[np.ndarray]:
    """RGB frames ``(height, width, 3)`` uint8 of ``model`` in each state of ``qpos``,
    seen by the matching camera, drawn with ``renderer`` (a ``mujoco.Renderer``)."""
    import mujoco

    data = mujoco.MjData(model)
    for q, cam in zip(qpos, cameras):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera=cam)
        yield renderer.render().copy()


def body_picture(morphology: Any, *, width: int = 480, height: int = 360, settle_s: float = 1.0) -> np.ndarray:
    """A still picture of a body on flat ground: two views side by side (three
    quarters from the front left, and from above), ``(height, 2 * width, 3)`` uint8.

    The body is dropped from its spawn pose with no control (joints free, motors
    off) for ``settle_s`` seconds of physics, so it rests on its legs.
    """
    import mujoco

    from coevo.body import physics
    from coevo.viz.gl import make_renderer

    ant = physics.build(morphology, "flat")
    model = render_model(morphology, "flat", size=(width, height))
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    data.qpos[2] = ant.spawn_z
    for _ in range(max(0, round(settle_s / model.opt.timestep))):
        mujoco.mj_step(model, data)
    if not np.all(np.isfinite(data.qpos)):  # a body that blows up is shown at spawn
        mujoco.mj_resetData(model, data)
        data.qpos[2] = ant.spawn_z
    mujoco.mj_forward(model, data)
    size = max(1.0, ant.geometry.reach)
    renderer = make_renderer(model, width, height)
    try:
        views = []
        for azimuth, elevation, dist in ((225.0, -25.0, 3.2 * size), (90.0, -89.0, 3.0 * size)):
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = data.qpos[:3]
            cam.distance, cam.azimuth, cam.elevation = dist, azimuth, elevation
            renderer.update_scene(data, camera=cam)
            views.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.concatenate(views, axis=1)
