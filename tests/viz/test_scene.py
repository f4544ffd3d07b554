"""The render model, the camera, the recorded episode and the GL backend choice."""

from __future__ import annotations

import ctypes.util
import os
import sys

import numpy as np
import pytest

from vizhelpers import SEED, TERRAIN, needs_inprocess_gl, pixel_std


def test_crop_keeps_the_ground_where_it_was():
    from coevo.terrains import make_terrain
    from coevo.viz.scene import crop_terrain

    full = make_terrain("hills:scale=5,floor_height=3")
    part, (cx, cy, cz) = crop_terrain(full, (3.3, 17.9, -6.1, 4.2))
    assert part.heights.shape[0] < full.heights.shape[0] and part.heights.shape[1] < full.heights.shape[1]
    assert part.heights.min() == 0.0
    rng = np.random.default_rng(0)
    x = rng.uniform(3.3, 17.9, 200)
    y = rng.uniform(-6.1, 4.2, 200)
    np.testing.assert_allclose(part.height_at(x - cx, y - cy) + cz, full.height_at(x, y), atol=1e-12)
    # the window is covered, cell for cell
    assert cx - part.size_x <= 3.3 and cx + part.size_x >= 17.9
    assert cy - part.size_y <= -6.1 and cy + part.size_y >= 4.2
    plane, off = crop_terrain(make_terrain("flat"), (0, 1, 0, 1))
    assert plane.is_plane and off == (0.0, 0.0, 0.0)


def test_render_model_colours_legs_and_crops_the_field():
    import mujoco

    from coevo.body import physics
    from coevo.body.morphology import LEGS
    from coevo.viz import scene

    model = scene.render_model(None, TERRAIN, window=(-10, 10, -5, 5), size=(160, 120))
    sim = physics.build(None, TERRAIN).model
    assert model.nq == sim.nq and model.nbody == sim.nbody
    assert model.hfield_nrow[0] * model.hfield_ncol[0] < sim.hfield_nrow[0] * sim.hfield_ncol[0] / 50
    for leg in LEGS:
        up, low = model.geom(leg.upper_geom).id, model.geom(leg.lower_geom).id
        np.testing.assert_allclose(model.geom_rgba[up], scene.UPPER_RGBA)
        np.testing.assert_allclose(model.geom_rgba[low], scene.LOWER_RGBA)
        assert model.geom_matid[up] == -1 and model.geom_matid[low] == -1
    assert model.vis.quality.shadowsize == scene.shadow_size(160, 120) < 4096
    draft = scene.render_model(None, "flat", fast=True)
    assert draft.vis.quality.shadowsize == 0 and draft.vis.quality.offsamples == 0
    # the same state puts the body at the same place in both models
    d1, d2 = mujoco.MjData(model), mujoco.MjData(sim)
    q = sim.qpos0.copy()
    q[:3] = (1.5, -0.5, 1.2)
    d1.qpos[:], d2.qpos[:] = q, q
    mujoco.mj_kinematics(model, d1)
    mujoco.mj_kinematics(sim, d2)
    np.testing.assert_allclose(d1.xpos, d2.xpos)


def test_a_cropped_field_is_drawn_where_the_walker_is():
    """The crop's ground sits where the field was: under a walker 60 m out, not at the
    origin (MuJoCo 4.1 ignores geom_pos of a geom compiled at its body's frame)."""
    import mujoco

    from coevo.body import physics
    from coevo.viz import scene

    model = scene.render_model(None, TERRAIN, window=(50, 70, -5, 5), size=(160, 120))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    floor = model.geom("floor").id
    assert 55 < data.geom_xpos[floor][0] < 65
    _, offset = scene.crop_terrain(physics.resolve_terrain(TERRAIN), (50, 70, -5, 5))
    np.testing.assert_allclose(data.geom_xpos[floor], offset)


def test_tracking_camera_follows_with_a_lag():
    from coevo.viz.scene import TrackingCamera

    path = np.zeros((40, 3))
    path[10:, 0] = 2.0  # the torso jumps 2 m forward at step 10
    looks = np.array([c.lookat.copy() for c in TrackingCamera(lag_s=0.3).cameras(path, 0.05)])
    assert np.all(looks[:10, 0] == 0)
    assert 0 < looks[10, 0] < 1.0  # not all at once
    assert np.all(np.diff(looks[10:, 0]) > 0) and looks[-1, 0] > 1.9  # converging on it
    exact = np.array([c.lookat.copy() for c in TrackingCamera(lag_s=0).cameras(path, 0.05)])
    np.testing.assert_array_equal(exact, path)


def test_recorded_episode_is_the_rollout(tiny_run):
    from coevo.run.archive import load_archive
    from coevo.config import load_config, read_config_file
    from coevo.evaluation.rollout import rollout
    from coevo.viz.video import record

    arch, _, run_dir = load_archive(tiny_run)
    e = arch.select("last")
    cfg = load_config(base=read_config_file(run_dir / "config.yaml"))
    kw = dict(seed=SEED, env_kwargs=cfg.env.settings(), max_steps=cfg.env.episode_steps)
    rec = record(e.morphology, e.weights, TERRAIN, **kw)
    ref = rollout(e.morphology, e.weights, TERRAIN, **kw)
    assert rec.total_return == ref.total_return  # bit for bit
    assert rec.steps == ref.steps and rec.reason == ref.reason
    assert rec.qpos.shape == (ref.steps, 15)
    assert rec.qpos[-1, 0] == pytest.approx(ref.final_x)


@needs_inprocess_gl
def test_body_picture_shows_both_leg_colours():
    from coevo.viz import gl

    gl.setup()
    from coevo.viz.scene import body_picture

    img = body_picture(None, width=160, height=120)
    assert img.shape == (120, 320, 3) and img.dtype == np.uint8
    assert pixel_std(img) > 20
    rgb = img.astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    red = (r > 120) & (r > g + 60) & (r > b + 60)
    blue = (b > 120) & (b > r + 60) & (b > g + 20)
    assert red.sum() > 30 and blue.sum() > 30  # upper legs red, lower legs blue, in both views
    for half in (img[:, :160], img[:, 160:]):
        h = half.astype(int)
        assert ((h[..., 2] > 120) & (h[..., 2] > h[..., 0] + 60)).sum() > 10


def test_no_backend_is_one_clear_error(monkeypatch):
    from coevo.viz import gl

    monkeypatch.delitem(sys.modules, "mujoco", raising=False)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setitem(gl._PROBES, "egl", lambda: "libEGL not found")
    monkeypatch.setitem(gl._PROBES, "osmesa", lambda: "libOSMesa not found")
    with pytest.raises(gl.NoOffscreenGL) as err:
        gl.choose_backend()
    msg = str(err.value)
    assert "\n" not in msg and "libEGL not found" in msg and "libOSMesa not found" in msg
    # the first backend that works is chosen and exported
    monkeypatch.setitem(gl._PROBES, "osmesa", lambda: None)
    assert gl.choose_backend() == "osmesa"
    assert os.environ["MUJOCO_GL"] == "osmesa"


@needs_inprocess_gl
@pytest.mark.skipif(ctypes.util.find_library("EGL") is None, reason="no libEGL here")
def test_egl_probe_agrees_with_mujoco():
    """Where libEGL is installed (Mesa here), the ctypes probe finds a display and
    MuJoCo renders with it."""
    import mujoco

    from coevo.viz import gl

    assert gl._probe_egl() is None
    if gl.setup() == "egl":
        model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="1"/></worldbody></mujoco>')
        r = gl.make_renderer(model, 32, 24)
        try:
            assert r.render().shape == (24, 32, 3)
        finally:
            r.close()
