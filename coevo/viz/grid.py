"""One archive entry on several terrains at a glance: ``coevo render --grid`` and the
report's still.

Each tile is one episode, recorded as ``coevo.viz.video.record`` records it (the
rollout's episode: same reset seed, same return and distance as ``coevo evaluate``
with that seed) and drawn on its own render model and tracking camera. Tiles are
labelled with the terrain and the distance walked so far; an episode that ended
before the longest one stays on its last state, labelled with its ending. The
frames go to ``video.write_video`` (``.mp4`` or ``.gif``); ``still`` draws each
tile's last state once (the picture ``coevo report`` embeds).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

from coevo.errors import ArgumentError

TILE = (320, 240)
"""Default tile size, pixels (the video is ``cols * 320`` by ``rows * 240``)."""
MAX_SIDE = 8
"""Most tiles per row or column."""
BACKGROUND = (24, 24, 24)
"""RGB of the frame around and between tiles, and of empty tiles."""

ENDINGS = {"time_limit": "time limit", "flipped": "flipped", "stalled": "stalled", "edge": "left the field",
           "non_finite": "blew up", "unhealthy": "unhealthy"}


def parse_grid(text: str) -> tuple[int, int]:
    """``"3x3"`` -> ``(cols, rows)``; ``ArgumentError`` naming ``grid`` otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    cols, rows = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
    if not (1 <= cols <= MAX_SIDE and 1 <= rows <= MAX_SIDE):
        raise ArgumentError("grid", f"must be COLSxROWS with each 1..{MAX_SIDE}, e.g. 3x3 (got {text!r})")
    return cols, rows


def fit_grid(n: int) -> tuple[int, int]:
    """The squarest ``(cols, rows)`` holding ``n`` tiles (cols >= rows)."""
    cols = max(1, int(np.ceil(np.sqrt(n))))
    return cols, max(1, int(np.ceil(n / cols)))


def ending(reason: str) -> str:
    return ENDINGS.get(reason, reason)


@dataclass(frozen=True)
class Tile:
    """One tile's episode: the terrain's name and its ``video.Recording``."""

    name: str
    recording: Any


def record_tiles(morphology: Any, weights: np.ndarray, terrains: Sequence[Any], *, seed: int,
                 env_kwargs: Any, max_steps: int) -> list[Tile]:
    """Record one episode per terrain (``TerrainData``), each with reset ``seed``."""
    from coevo.viz.video import record

    return [Tile(t.name, record(morphology, weights, t, seed=seed, env_kwargs=env_kwargs, max_steps=max_steps))
            for t in terrains]


def label(frame: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """``frame`` with ``lines`` written top left on a dark band (pillow)."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img, "RGBA")
    size = max(10, min(16, frame.shape[0] // 16))
    font = ImageFont.load_default(size=size)
    pad, step = 4, size + 3
    draw.rectangle((0, 0, frame.shape[1], pad * 2 + step * len(lines)), fill=(0, 0, 0, 150))
    for k, text in enumerate(lines):
        draw.text((pad, pad + k * step), text, fill=(255, 255, 255, 255), font=font)
    return np.asarray(img)


def tile_lines(tile: Tile, t: int) -> list[str]:
    """The label of ``tile`` at frame ``t``: the terrain, the distance walked by then and,
    once the episode is over, how it ended."""
    rec = tile.recording
    last = t >= rec.steps - 1
    walked = rec.distance if last else float(rec.qpos[t, 0] - rec.start_x)
    state = f"{walked:.1f} m"
    if last:
        state += f" in {rec.steps} steps, {ending(rec.reason)}"
    return [tile.name, state]


class _Drawer:
    """The render model, camera path and renderer of each tile."""

    def __init__(self, morphology: Any, tiles: Sequence[Tile], terrains: Sequence[Any], size: tuple[int, int],
                 fast: bool) -> None:
        from coevo.viz import scene
        from coevo.viz.gl import make_renderer

        self.tiles = list(tiles)
        camera = scene.tracking_camera(morphology)
        self.models, self.cams, self.renderers = [], [], []
        try:
            for tile, terrain in zip(self.tiles, terrains):
                q = tile.recording.qpos
                model = scene.render_model(morphology, terrain, window=scene.path_window(q[:, :2]), size=size,
                                           fast=fast)
                self.models.append(model)
                self.cams.append(list(camera.cameras(q[:, :3], tile.recording.dt)))
                self.renderers.append(make_renderer(model, *size))
        except BaseException:
            self.close()
            raise

    def frames(self, k: int, steps: Iterable[int]) -> Iterator[np.ndarray]:
        """Tile ``k``'s labelled frames at the control steps ``steps`` (past the end of its
        episode: its last state)."""
        from coevo.viz import scene

        rec = self.tiles[k].recording
        at = [min(t, rec.steps - 1) for t in steps]
        shown = scene.frames(self.models[k], (rec.qpos[i] for i in at), (self.cams[k][i] for i in at),
                             self.renderers[k])
        for i, img in zip(at, shown):
            yield label(img, tile_lines(self.tiles[k], i))

    def close(self) -> None:
        for r in self.renderers:
            r.close()
        self.renderers = []


def compose(tiles: Sequence[np.ndarray], cols: int, rows: int, width: int, height: int) -> np.ndarray:
    """The tiles (row by row) in a ``height x width`` frame, centred, on ``BACKGROUND``."""
    frame = np.empty((height, width, 3), np.uint8)
    frame[:] = BACKGROUND
    if not tiles:
        return frame
    th, tw = tiles[0].shape[:2]
    x0, y0 = (width - cols * tw) // 2, (height - rows * th) // 2
    for k, img in enumerate(tiles):
        r, c = divmod(k, cols)
        frame[y0 + r * th:y0 + (r + 1) * th, x0 + c * tw:x0 + (c + 1) * tw] = img
    return frame


def tile_size(cols: int, rows: int, width: int, height: int) -> tuple[int, int]:
    """Each tile's ``(width, height)`` in a ``width x height`` frame (even, at least 16)."""
    tw, th = (width // cols) // 2 * 2, (height // rows) // 2 * 2
    if tw < 16 or th < 16:
        raise ArgumentError("width", f"and height leave tiles under 16 pixels for a {cols}x{rows} grid "
                                     f"(got {width}x{height})")
    return tw, th


@dataclass(frozen=True)
class GridSummary:
    path: Path
    frames: int
    fps: float
    width: int
    height: int
    tiles: list[Tile]
    render_s: float

    @property
    def seconds(self) -> float:
        return self.frames / self.fps


def render_grid(morphology: Any, weights: np.ndarray, terrains: Sequence[Any], path: str | Path, *, seed: int,
                grid: tuple[int, int], env_kwargs: Any = None, max_steps: int = 1000,
                seconds: float | None = None, width: int | None = None, height: int | None = None,
                fast: bool = False, progress: Callable[[int, int], None] | None = None) -> GridSummary:
    """Record the entry on each terrain and write the tiled video (module docstring).

    ``grid = (cols, rows)`` must hold the terrains; ``width``/``height`` are the
    video's (default ``TILE`` per tile); ``seconds`` cuts it (default: the longest
    episode)."""
    from coevo.body import physics
    from coevo.viz import video

    cols, rows = grid
    terrains = [physics.resolve_terrain(t) for t in terrains]
    if not 1 <= len(terrains) <= cols * rows:
        raise ArgumentError("grid", f"{cols}x{rows} holds {cols * rows} tiles, not {len(terrains)} terrains")
    width, height = width or cols * TILE[0], height or rows * TILE[1]
    path = video.check_video_path(path, width, height)
    size = tile_size(cols, rows, width, height)
    tiles = record_tiles(morphology, weights, terrains, seed=seed, env_kwargs=env_kwargs, max_steps=max_steps)
    fps = 1.0 / tiles[0].recording.dt
    longest = max(t.recording.steps for t in tiles)
    n = longest if seconds is None else min(longest, max(1, round(seconds * fps)))
    t0 = time.perf_counter()
    drawer = _Drawer(morphology, tiles, terrains, size, fast)
    try:
        def frames() -> Iterator[np.ndarray]:
            streams = [drawer.frames(k, range(n)) for k in range(len(tiles))]
            for t in range(n):
                yield compose([next(s) for s in streams], cols, rows, width, height)
                if progress is not None:
                    progress(t + 1, n)

        written = video.write_video(frames(), path, fps)
    finally:
        drawer.close()
    return GridSummary(path, written, fps, width, height, tiles, time.perf_counter() - t0)


def still(morphology: Any, weights: np.ndarray, terrains: Sequence[Any], *, seed: int,
          env_kwargs: Any = None, max_steps: int = 1000, grid: tuple[int, int] | None = None,
          tile: tuple[int, int] = TILE, fast: bool = False) -> tuple[np.ndarray, list[Tile]]:
    """Each episode's last state, tiled and labelled with its distance and ending:
    ``(picture, tiles)``."""
    from coevo.body import physics

    terrains = [physics.resolve_terrain(t) for t in terrains]
    tiles = record_tiles(morphology, weights, terrains, seed=seed, env_kwargs=env_kwargs, max_steps=max_steps)
    return draw_still(morphology, tiles, terrains, grid=grid, tile=tile, fast=fast), tiles


def draw_still(morphology: Any, tiles: Sequence[Tile], terrains: Sequence[Any], *,
               grid: tuple[int, int] | None = None, tile: tuple[int, int] = TILE, fast: bool = False) -> np.ndarray:
    """``still``'s picture of episodes already recorded (``record_tiles``, or a
    ``GridSummary``'s ``tiles``) on ``terrains`` (``TerrainData``)."""
    cols, rows = grid or fit_grid(len(tiles))
    drawer = _Drawer(morphology, tiles, terrains, tile, fast)
    try:
        images = [next(drawer.frames(k, [t.recording.steps - 1])) for k, t in enumerate(tiles)]
    finally:
        drawer.close()
    return compose(images, cols, rows, cols * tile[0], rows * tile[1])
