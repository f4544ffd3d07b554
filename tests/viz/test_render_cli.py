"""``coevo render`` through the real entry point: files of the right kind, length and look."""

from __future__ import annotations

import ctypes.util
import json

import imageio.v3 as iio
import numpy as np
import pytest

from vizhelpers import SEED, TERRAIN, coevo, pixel_std

pytestmark = pytest.mark.slow  # end to end: real coevo runs through the entry point


def _episode_steps(run, terrain: str, seed: int) -> int:
    """Control steps of the same episode by the reference rollout."""
    from coevo.run.archive import load_archive
    from coevo.config import load_config, read_config_file
    from coevo.evaluation.rollout import rollout

    arch, _, run_dir = load_archive(run)
    e = arch.select("last")
    cfg = load_config(base=read_config_file(run_dir / "config.yaml"))
    return rollout(e.morphology, e.weights, terrain, seed=seed, env_kwargs=cfg.env.settings(),
                   max_steps=cfg.validation_episode_steps).steps


def _seed() -> int:
    from coevo.viz.report import episode_seeds

    return episode_seeds(SEED, 1)[0]


def test_mp4_has_one_frame_per_control_step(tiny_run, tmp_path):
    out = tmp_path / "ant.mp4"
    p = coevo("render", "--archive", str(tiny_run), "--terrain", TERRAIN, "--out", str(out),
              "--seconds", "1", "--width", "160", "--height", "120", "-q")
    assert out.is_file() and out.stat().st_size > 2_000
    frames = np.stack(list(iio.imiter(out)))
    expected = min(20, _episode_steps(tiny_run, TERRAIN, _seed()))  # 1 s at 20 fps, or the episode
    assert frames.shape == (expected, 120, 160, 3)
    assert pixel_std(frames[0]) > 20  # not blank: ground, sky and the ant
    assert pixel_std(frames[-1]) > 20
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1  # the ant moved / the camera followed
    assert f"{expected} frames 160x120" in p.stdout
    assert not list(tmp_path.glob(".*partial*"))  # no half file left


def test_without_out_it_writes_render_mp4_in_the_working_directory(tiny_run, tmp_path):
    coevo("render", "-a", str(tiny_run), "--seconds", "1", "--width", "96", "--height", "64", "--fast", "-q", cwd=tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["render.mp4"]
    assert np.stack(list(iio.imiter(tmp_path / "render.mp4"))).shape[1:3] == (64, 96)


def test_gif_plays_the_whole_episode_by_default(tiny_run, tmp_path):
    out = tmp_path / "ant.gif"
    coevo("render", "-a", str(tiny_run), "-t", "flat", "-o", str(out), "--width", "96", "--height", "64", "--fast", "-q")
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == _episode_steps(tiny_run, "flat", _seed())
    assert frames.shape[1:3] == (64, 96)
    assert pixel_std(frames[0][..., :3]) > 20


def test_bad_input_is_one_line_exit_2(tiny_run, tmp_path):
    for args, text in [
        (["-o", str(tmp_path / "x.avi")], ".mp4 or .gif"),
        (["-o", str(tmp_path / "x.mp4"), "--width", "161"], "even"),
        (["-o", str(tmp_path / "x.mp4"), "--entry", "7"], "--entry"),
        (["-o", str(tmp_path / "x.mp4"), "-t", "rough:foo=1"], "unknown parameter foo"),
        (["-o", str(tmp_path / "x.mp4"), "--seconds", "0"], "--seconds"),
    ]:
        p = coevo("render", "-a", str(tiny_run), *args, check=False)
        assert p.returncode == 2, (args, p.stderr)
        assert p.stderr.strip().count("\n") == 0 and text in p.stderr, (args, p.stderr)
    assert not list(tmp_path.iterdir())


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None, reason="OSMesa is installed here")
def test_missing_backend_says_what_is_missing(tiny_run, tmp_path):
    p = coevo("render", "-a", str(tiny_run), "-o", str(tmp_path / "x.mp4"), check=False, extra_env={"MUJOCO_GL": "osmesa"})
    assert p.returncode == 3
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "libOSMesa not found" in lines[0] and "MUJOCO_GL" in lines[0]
    assert not (tmp_path / "x.mp4").exists()


def test_grid_tiles_show_each_terrain_with_the_distance_evaluate_measures(tiny_run, tmp_path):
    out = tmp_path / "grid.mp4"
    p = coevo("render", "-a", str(tiny_run), "-t", "flat", "-t", TERRAIN, "-t", "hills:floor_height=2,scale=10",
              "--grid", "2x2", "--steps", "30", "--fast", "-o", str(out), "-q")
    frames = np.stack(list(iio.imiter(out)))
    assert frames.shape[1:] == (480, 640, 3)  # 2 x 2 tiles of 320 x 240
    tiles = [frames[-1, r * 240:(r + 1) * 240, c * 320:(c + 1) * 320] for r in range(2) for c in range(2)]
    assert all(pixel_std(t) > 20 for t in tiles[:3]) and pixel_std(tiles[3]) < 1  # three episodes, one empty tile
    assert np.abs(tiles[0].astype(int) - tiles[1].astype(int)).mean() > 5  # different ground
    # each tile's episode is coevo evaluate's (its first seed, the same length)
    args = [a for t in ("flat", TERRAIN, "hills:floor_height=2,scale=10") for a in ("--terrain", t)]
    ev = json.loads(coevo("evaluate", "--archive", str(tiny_run), *args, "--steps", "30", "--json", "--workers", "1").stdout)
    listed = {line.split(": ")[0].strip(): line for line in p.stdout.splitlines() if line.startswith("  ")}
    for s in ev["groups"]["terrains"]["scores"]:
        assert f": {s['distances'][0]:.1f} m in {s['steps'][0]} control steps" in listed[s["terrain"]], (s, listed)
    assert len(frames) == max(s["steps"][0] for s in ev["groups"]["terrains"]["scores"])


def test_a_suite_grid_spreads_over_the_suite(tiny_run, tmp_path):
    out = tmp_path / "g.gif"
    p = coevo("render", "-a", str(tiny_run), "--suite", "test", "--grid", "2x1", "--steps", "5", "--fast",
              "-o", str(out), "-q")
    frames = iio.imread(out, index=None)
    assert frames.shape[1:3] == (240, 640)
    names = [line.split(": ")[0].strip() for line in p.stdout.splitlines() if line.startswith("  ")]
    from coevo.evaluation.cache import suite_terrains

    test = suite_terrains("test")
    assert names == [test[0], test[-1]]  # the suite's ends: evenly spread


def test_bad_grid_input_is_one_line_exit_2(tiny_run, tmp_path):
    for args, text in [
        (["--grid", "0x3"], "--grid"),
        (["--grid", "3by3"], "--grid"),
        (["-t", "flat", "-t", "flat", "-t", "flat", "--grid", "2x1"], "--grid"),
        (["--suite", "test", "-t", "flat"], "--suite"),
        (["--suite", "nope"], "nope"),
        (["--grid", "8x8", "--width", "100", "--height", "100"], "--width"),
        (["--steps", "0"], "--steps"),
    ]:
        p = coevo("render", "-a", str(tiny_run), *args, "-o", str(tmp_path / "x.mp4"), check=False)
        assert p.returncode == 2, (args, p.stderr)
        assert p.stderr.strip().count("\n") == 0 and text in p.stderr, (args, p.stderr)
    assert not list(tmp_path.iterdir())
