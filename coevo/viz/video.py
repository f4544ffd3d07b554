"""Videos of an archive entry's episode (``coevo render``).

``record`` runs one episode exactly as ``coevo.evaluation.rollout`` does (the
registered ``coevo/TerrainAnt-v0``, reset with the seed, controller actions,
``TimeLimit`` at ``max_steps``) and keeps the state after every control step;
its ``total_return`` is the rollout's. ``render_video`` then draws those states
with a tracking camera on the render model of ``coevo.viz.scene`` and writes
them with imageio: ``.mp4`` (H.264 through imageio-ffmpeg, streamed) or ``.gif``
(pillow; frames held in memory, for short clips). One frame per control step, at
``1 / dt`` frames per second (20 for Ant-v5's 0.05 s step): real time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from coevo.errors import ArgumentError
from coevo.files import atomic_write_bytes

FORMATS = (".mp4", ".gif")


@dataclass(frozen=True)
class Recording:
    """One recorded episode.

    Attributes:
        qpos: ``(T, nq)`` the state after each of the ``T`` control steps.
        rewards: ``(T,)`` the step rewards.
        reason: why it ended (``coevo.body.physics.TERMINATION_REASONS`` or ``"time_limit"``).
        dt: seconds per control step.
        distance: the forward distance the episode walked, m (the rollout's).
        start_x: the torso's x at the reset, m (``qpos[t, 0] - start_x``: walked by step t).
    """

    qpos: np.ndarray
    rewards: np.ndarray
    reason: str
    dt: float
    distance: float
    start_x: float

    @property
    def steps(self) -> int:
        return int(self.rewards.size)

    @property
    def total_return(self) -> float:
        total = 0.0
        for r in self.rewards:  # summed in step order as the rollout does
            total += float(r)
        return total


def record(
    morphology: Any,
    weights: np.ndarray,
    terrain: Any,
    *,
    seed: int,
    env_kwargs: Any = None,
    max_steps: int = 1000,
) -> Recording:
    """Run one episode (``rollout``'s, through its ``on_step`` hook) and keep its states."""
    from coevo.evaluation.rollout import rollout

    states: list[np.ndarray] = []
    rewards: list[float] = []
    last: list[np.ndarray] = []
    dt: list[float] = []

    def keep(env: Any, reward: float | None) -> None:
        q = env.data.qpos.copy()
        if reward is None:  # the reset
            last.append(q)
            dt.append(float(env.dt))
            return
        if np.all(np.isfinite(q)):
            last[0] = q
        states.append(last[0])  # a blow-up shows the last finite state
        rewards.append(reward)

    result = rollout(morphology, weights, terrain, seed=seed, env_kwargs=env_kwargs, max_steps=max_steps,
                     on_step=keep)
    return Recording(np.array(states), np.array(rewards), result.reason, dt[0], float(result.distance),
                     float(result.start_x))


MAX_SIZE = 4096
"""Largest frame side, pixels (MuJoCo's offscreen buffer is allocated at that size)."""


def check_video_path(path: str | Path, width: int, height: int) -> Path:
    """The output path, if its format and size can be written (ValueError otherwise)."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise ArgumentError("out", f"{path}: the file must end in {' or '.join(FORMATS)}")
    if not (16 <= width <= MAX_SIZE and 16 <= height <= MAX_SIZE):
        raise ArgumentError("width", f"and height must be 16..{MAX_SIZE} pixels (got {width}x{height})")
    if path.suffix.lower() == ".mp4" and (width % 2 or height % 2):
        raise ArgumentError("width", f"and height must be even for .mp4 (H.264) (got {width}x{height})")
    return path


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float) -> int:
    """Write ``frames`` (``(H, W, 3)`` uint8) to ``path`` (``.mp4`` or ``.gif``); returns
    the number written. The file is written next to its final name and renamed
    when complete, so an interrupted render leaves no half file."""
    import os

    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    empty = ArgumentError("out", f"{path}: the episode has no frame to write")
    if path.suffix.lower() == ".gif":
        import imageio.v3 as iio

        stack = [np.asarray(f) for f in frames]
        if not stack:
            raise empty
        # encoded in memory, then written atomically: a failed write (a full disk) is one OSError
        atomic_write_bytes(path, iio.imwrite("<bytes>", np.stack(stack), extension=".gif", duration=1000.0 / fps, loop=0))
        return len(stack)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    if tmp.is_symlink():  # coevo's own temp name: a link there is removed, never written through
        tmp.unlink()
    n = 0
    try:
        writer = imageio.get_writer(
            tmp, format="FFMPEG", fps=fps, codec="libx264", pixelformat="yuv420p",
            quality=7, macro_block_size=2, ffmpeg_log_level="error",
        )
        try:
            for f in frames:
                writer.append_data(np.asarray(f))
                n += 1
        finally:
            writer.close()
        if n == 0:
            raise empty
        _check_complete(tmp, path, n)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return n


def _check_complete(tmp: Path, path: Path, n: int) -> None:
    """imageio does not look at ffmpeg's exit status: a video cut short (a full disk, a
    file-size limit) would be renamed into place as if whole. Its frames are counted."""
    import imageio_ffmpeg

    try:
        frames, _ = imageio_ffmpeg.count_frames_and_secs(str(tmp))
    except RuntimeError:  # ffmpeg cannot read it at all
        frames = 0
    if frames != n:
        raise OSError(f"{path}: ffmpeg wrote {frames} of {n} frames (is the disk full?)")


@dataclass(frozen=True)
class VideoSummary:
    path: Path
    frames: int
    fps: float
    width: int
    height: int
    recording: Recording
    render_s: float

    @property
    def seconds(self) -> float:
        return self.frames / self.fps


def render_video(
    morphology: Any,
    weights: np.ndarray,
    terrain: Any,
    path: str | Path,
    *,
    seed: int,
    env_kwargs: Any = None,
    max_steps: int = 1000,
    seconds: float | None = None,
    width: int = 640,
    height: int = 480,
    camera: Any = None,
    fast: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> VideoSummary:
    """Record an episode and write its video (module docstring).

    Args:
        seconds: the video's length; None (or more than the episode lasts): the
            whole episode.
        camera: a ``coevo.viz.scene.TrackingCamera`` (None: one at a distance
            that fits the body).
        fast: no shadows and no anti-aliasing (``scene.render_model``).
        progress: called as ``progress(done, total)`` after each frame.
    """
    import time

    from coevo.body import physics
    from coevo.viz import scene
    from coevo.viz.gl import make_renderer

    path = check_video_path(path, width, height)
    terrain = physics.resolve_terrain(terrain)
    rec = record(morphology, weights, terrain, seed=seed, env_kwargs=env_kwargs, max_steps=max_steps)
    fps = 1.0 / rec.dt
    n = rec.steps if seconds is None else min(rec.steps, max(1, round(seconds * fps)))
    qpos = rec.qpos[:n]
    model = scene.render_model(morphology, terrain, window=scene.path_window(qpos[:, :2]), size=(width, height),
                                fast=fast)
    if camera is None:
        camera = scene.tracking_camera(morphology)
    t0 = time.perf_counter()
    renderer = make_renderer(model, width, height)
    try:
        def counted():
            for k, f in enumerate(scene.frames(model, qpos, camera.cameras(qpos[:, :3], rec.dt), renderer), 1):
                yield f
                if progress is not None:
                    progress(k, n)

        written = write_video(counted(), path, fps)
    finally:
        renderer.close()
    return VideoSummary(path, written, fps, width, height, rec, time.perf_counter() - t0)
