"""``rough``: a height field of random square blocks.

The grid (``common``: points 0.4 m apart) is cut into blocks of
``block_size x block_size`` points starting at the field's ``(-x, -y)`` corner
(blocks at the far edges are cropped). Each block gets one height drawn
uniformly at random, and the field is then rescaled linearly so that its lowest
point is 0 and its highest exactly ``floor_height``: the elevation range is
``floor_height`` to the last bit. MuJoCo joins neighbouring points by
triangles, so a block is a flat top of ``block_size - 1`` cells with one-cell
slopes to its neighbours (``block_size = 1``: a field of random spikes).

Difference from the study's code: it drew integer levels (steps of 0.1 m, so a
0.2 m field had three levels); here heights are continuous.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from coevo.terrains.base import TerrainData
from coevo.terrains.common import NCOL, NROW, height_field, rescale


class RoughConfig(BaseModel):
    """Parameters of the ``rough`` terrain."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["rough"] = "rough"
    block_size: int = Field(
        2, ge=1, le=100,
        description="Side of a block, in grid cells (0.4 m each): 1 = 0.4 m blocks; "
        "at most 100 (40 m), so that the field holds several blocks.",
    )
    floor_height: float = Field(
        0.4, gt=0, le=1000, allow_inf_nan=False,
        description="Elevation range, metres: the highest block is exactly this far above "
        "the lowest. In (0, 1000] (use `flat` for a level floor).",
    )
    seed: int = Field(0, ge=0, description="Seed of the block heights (numpy default_rng).")


def rough_heights(*, block_size: int, floor_height: float, seed: int) -> np.ndarray:
    """``(NROW, NCOL)`` float64 heights in ``[0, floor_height]``, constant on each
    ``block_size x block_size`` block, min exactly 0 and max exactly ``floor_height``."""
    rng = np.random.default_rng(seed)
    blocks = rng.random((-(-NROW // block_size), -(-NCOL // block_size)))
    field = np.repeat(np.repeat(blocks, block_size, axis=0), block_size, axis=1)[:NROW, :NCOL]
    return rescale(field, floor_height, "rough")


def generate(*, block_size: int, floor_height: float, seed: int) -> TerrainData:
    """The rough terrain of these parameters (validated by ``RoughConfig``)."""
    config = RoughConfig(block_size=block_size, floor_height=floor_height, seed=seed)
    heights = rough_heights(
        block_size=config.block_size, floor_height=config.floor_height, seed=config.seed
    )
    return height_field(config, heights)
