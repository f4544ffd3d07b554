"""``hills``: a height field of Perlin noise (fractal sum of octaves).

Each octave is 2-D Perlin gradient noise (Perlin 2002: a pseudo-random unit
gradient at every lattice point, the quintic fade ``6t^5 - 15t^4 + 10t^3``,
bilinear blend of the four corner dot products). Octave ``k`` has lattice period
``scale / 2**k`` metres and weight ``0.5**k`` (6 octaves, persistence 0.5,
lacunarity 2: the study's settings). ``scale`` is therefore the size of the
largest features in metres (the study: ``scale`` pixels of a 1 m-per-pixel image,
the same thing): larger is smoother. Octaves whose period is below two grid cells
(0.8 m) are dropped, since the grid cannot represent them (they would only alias
into per-point noise); ``scale = 5`` keeps 3 octaves, ``scale = 20`` keeps 5.
The sum is rescaled linearly so that its range is exactly ``floor_height``.

The seed draws, for each octave, a permutation table (the lattice hash) and an
offset of the lattice against the grid (without it every octave would be zero
at the same points, a visible grid of mid-level spots). The same seed gives the
same pattern at every ``scale``, magnified.

Written here in vectorised numpy rather than taken from a package: the
``noise`` package (the study's) is unmaintained since 2015 and evaluates one
point per Python call; this is ~40 lines and has its own tests.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from coevo.terrains.base import TerrainData
from coevo.terrains.common import CELL, SIZE_X, SIZE_Y, grid_x, grid_y, height_field, rescale

OCTAVES = 6
"""Most octaves summed (fewer when the finest would be below two cells)."""
PERSISTENCE = 0.5
"""Weight ratio of successive octaves."""
LACUNARITY = 2.0
"""Frequency ratio of successive octaves."""
TABLE = 4096
"""Size of the lattice hash: no octave repeats within the field."""
_S = float(np.sqrt(0.5))
_GRAD_X = np.array([1.0, -1.0, 0.0, 0.0, _S, -_S, _S, -_S])
_GRAD_Y = np.array([0.0, 0.0, 1.0, -1.0, _S, _S, -_S, -_S])


class HillsConfig(BaseModel):
    """Parameters of the ``hills`` terrain."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["hills"] = "hills"
    scale: float = Field(
        10.0, ge=1, le=1000, allow_inf_nan=False,
        description="Smoothness: lattice period of the coarsest noise octave, metres "
        "(the size of the largest hills); larger is smoother. In [1, 1000].",
    )
    floor_height: float = Field(
        2.4, gt=0, le=1000, allow_inf_nan=False,
        description="Elevation range, metres: the highest point is exactly this far above "
        "the lowest. In (0, 1000] (use `flat` for a level floor).",
    )
    seed: int = Field(0, ge=0, description="Seed of the noise lattices (numpy default_rng).")


def fade(t: np.ndarray) -> np.ndarray:
    """Perlin's quintic ``6t^5 - 15t^4 + 10t^3``: 0 at 0, 1 at 1, flat at both ends."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def perlin(x: np.ndarray, y: np.ndarray, perm: np.ndarray) -> np.ndarray:
    """2-D Perlin noise on the grid ``x (n,) x y (m,)`` (lattice units, any sign),
    returned as ``(m, n)`` (row = y). Zero at integer lattice points; within
    ``[-sqrt(1/2), sqrt(1/2)]``. ``perm`` is a permutation of ``range(TABLE)``."""
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = x - x0
    fy = y - y0
    ix = x0.astype(np.int64)
    iy = y0.astype(np.int64)
    mask = TABLE - 1  # TABLE is a power of two: & is a non-negative modulo
    grad_x = _GRAD_X[perm & 7]  # the gradient that each hash value picks
    grad_y = _GRAD_Y[perm & 7]

    def corner(dx: int, dy: int) -> np.ndarray:
        h = perm[(perm[(ix + dx) & mask][None, :] + (iy + dy)[:, None]) & mask]
        return grad_x[h] * (fx - dx)[None, :] + grad_y[h] * (fy - dy)[:, None]

    u = fade(fx)[None, :]
    v = fade(fy)[:, None]
    bottom = corner(0, 0) * (1 - u) + corner(1, 0) * u
    top = corner(0, 1) * (1 - u) + corner(1, 1) * u
    return bottom * (1 - v) + top * v


def octave_periods(scale: float) -> list[float]:
    """Lattice periods (metres) of the octaves summed: ``scale / 2**k`` for
    ``k < OCTAVES`` while at least two grid cells; always the first."""
    periods = [scale / LACUNARITY**k for k in range(OCTAVES)]
    return [p for k, p in enumerate(periods) if k == 0 or p >= 2 * CELL]


def hills_heights(*, scale: float, floor_height: float, seed: int) -> np.ndarray:
    """``(NROW, NCOL)`` float64 heights, fractal Perlin noise rescaled to range
    exactly ``floor_height`` (min 0, max ``floor_height``)."""
    rng = np.random.default_rng(seed)
    x = grid_x() + SIZE_X  # metres from the field's corner, >= 0
    y = grid_y() + SIZE_Y
    total = np.zeros((y.size, x.size))
    for k, period in enumerate(octave_periods(scale)):
        perm = rng.permutation(TABLE)
        off_x, off_y = rng.random(2)
        total += PERSISTENCE**k * perlin(x / period + off_x, y / period + off_y, perm)
    return rescale(total, floor_height, "hills")


def generate(*, scale: float, floor_height: float, seed: int) -> TerrainData:
    """The hills terrain of these parameters (validated by ``HillsConfig``)."""
    config = HillsConfig(scale=scale, floor_height=floor_height, seed=seed)
    heights = hills_heights(scale=config.scale, floor_height=config.floor_height, seed=config.seed)
    return height_field(config, heights)
