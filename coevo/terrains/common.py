"""What the height-field generators share: the grid, the rescaling to an exact
elevation range, and the canonical spec string that names a terrain.

The grid (one for every height field, so that ``block_size`` and ``scale`` mean
the same thing in every environment):

- Points are ``CELL = 0.4`` m apart, the spacing of the study's rough field
  (750 columns over 300 m), so a rough block of one cell is the study's
  smallest obstacle.
- Half extents ``SIZE_X = SIZE_Y = 160`` m, centred on the origin where the ant
  spawns: an ant moving up to 3 m/s in any direction for a whole 1000-step
  episode (50 s, 150 m) stays on the field with 10 m to spare, so a walker that
  drifts sideways is not cut off. An ant that leaves it ends its episode at the
  edge (``TerrainData.contains``).
- ``NROW x NCOL = 801 x 801`` points: 5.1 MB of float64 per terrain here,
  2.6 MB of float32 inside a MuJoCo model (``benchmarks/field.py`` measures
  what a worker holding the 49-environment suite costs).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel

from coevo.terrains.base import TerrainData

CELL = 0.4
"""Distance between neighbouring grid points, metres."""
SIZE_X = 160.0
"""Half extent of every height field along x, metres."""
SIZE_Y = 160.0
"""Half extent of every height field along y, metres."""
NCOL = round(2 * SIZE_X / CELL) + 1
"""Grid points along x (columns)."""
NROW = round(2 * SIZE_Y / CELL) + 1
"""Grid points along y (rows)."""


def grid_x() -> np.ndarray:
    """``(NCOL,)`` x coordinates of the grid columns, metres, increasing."""
    return -SIZE_X + 2 * SIZE_X * np.arange(NCOL) / (NCOL - 1)


def grid_y() -> np.ndarray:
    """``(NROW,)`` y coordinates of the grid rows, metres, increasing."""
    return -SIZE_Y + 2 * SIZE_Y * np.arange(NROW) / (NROW - 1)


def rescale(values: np.ndarray, floor_height: float, what: str) -> np.ndarray:
    """``values`` mapped linearly onto ``[0, floor_height]``: the minimum becomes
    exactly 0 and the maximum exactly ``floor_height`` (``t = (v - min) / (max -
    min)`` is exactly 1 at the maximum in IEEE arithmetic)."""
    lo, hi = float(values.min()), float(values.max())
    if not hi > lo:
        raise ValueError(f"terrain {what}: the generated field is constant; cannot rescale it")
    return (values - lo) / (hi - lo) * floor_height


def format_value(value: object) -> str:
    """A parameter value as it appears in a spec string: the shortest text that
    reads back as the same number (``0.4``, ``10``, ``2.5``)."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        text = repr(value)
        return text[:-2] if text.endswith(".0") else text
    return str(value)


def spec_string(config: BaseModel) -> str:
    """The canonical spec of a terrain config: its kind, then every parameter
    (seed included) sorted by name, e.g. ``"hills:floor_height=2.4,scale=10,seed=0"``;
    just the kind when it has no parameters (``"flat"``)."""
    params = config.model_dump(exclude={"kind"})
    kind = config.kind  # type: ignore[attr-defined]
    if not params:
        return kind
    return kind + ":" + ",".join(f"{k}={format_value(params[k])}" for k in sorted(params))


def height_field(config: BaseModel, heights: np.ndarray) -> TerrainData:
    """The frozen terrain data of a height-field config on the shared grid."""
    return TerrainData(
        name=spec_string(config),
        kind=config.kind,  # type: ignore[attr-defined]
        params=config.model_dump(exclude={"kind"}),
        heights=heights,
        size_x=SIZE_X,
        size_y=SIZE_Y,
    )
