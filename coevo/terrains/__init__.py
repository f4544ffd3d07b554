"""Terrains: pure, seeded generators of frozen terrain data.

Each member is one module with a pydantic config (``kind`` literal, bounds,
defaults, units) and a pure ``generate(**params) -> TerrainData``: the same
parameters and seed give the same heights bit for bit.

Members (``TERRAINS``):

- ``flat``: Ant-v5's floor, a plane (``flat.py``).
- ``rough``: random square blocks; ``block_size`` in grid cells,
  ``floor_height`` = elevation range in metres (``rough.py``).
- ``hills``: fractal Perlin noise; ``scale`` = feature size in metres (larger is
  smoother), ``floor_height`` = elevation range in metres (``hills.py``).

Every height field shares one grid (``common.py``): points 0.4 m apart over
320 m x 320 m centred on the spawn point, so an ant moving up to 3 m/s in any
direction for a whole 1000-step episode stays on it; leaving it ends the
episode at the edge (``TerrainData.contains``).

Use a spec string (``"rough:block_size=2,floor_height=0.4"``), a config or a
mapping with ``kind``; ``make_terrain`` builds (``TERRAINS.build(config)``, the
family's one way) and caches the data, whose ``name`` is the canonical spec. ``SUITES`` holds the study's ``train`` (49) and
``test`` (36) suites (``suites.py``).

>>> make_terrain("rough:floor_height=0.4,block_size=2").name
'rough:block_size=2,floor_height=0.4,seed=0'
"""

from __future__ import annotations

from typing import Any, Callable

from coevo.registry import Registry
from coevo.terrains import flat, hills, rough
from coevo.terrains.base import TerrainData


def _make(generate: Callable[..., TerrainData], config: Any) -> TerrainData:
    """How the family builds a member: ``generate(**params)`` with the config's fields."""
    return generate(**config.model_dump(exclude={"kind"}))


TERRAINS: Registry[Callable[..., TerrainData]] = Registry("terrain", _make)
TERRAINS.register("flat", flat.generate, "Ant-v5's level floor: a plane at height 0", flat.FlatConfig)
TERRAINS.register(
    "rough", rough.generate, "random square blocks of block_size cells, elevation range floor_height m",
    rough.RoughConfig,
)
TERRAINS.register(
    "hills", hills.generate, "fractal Perlin noise, feature size scale m, elevation range floor_height m",
    hills.HillsConfig,
)

from coevo.terrains.common import CELL, SIZE_X, SIZE_Y  # noqa: E402
from coevo.terrains.flat import FlatConfig  # noqa: E402
from coevo.terrains.hills import HillsConfig  # noqa: E402
from coevo.terrains.rough import RoughConfig  # noqa: E402
from coevo.terrains.spec import (  # noqa: E402
    TerrainConfig,
    canonical_spec,
    make_terrain,
    parse_terrain_spec,
    to_config,
)
from coevo.terrains.suites import SUITES, get_suite, terrain_list  # noqa: E402

__all__ = [
    "CELL",
    "SIZE_X",
    "SIZE_Y",
    "SUITES",
    "TERRAINS",
    "FlatConfig",
    "HillsConfig",
    "RoughConfig",
    "TerrainConfig",
    "TerrainData",
    "canonical_spec",
    "get_suite",
    "make_terrain",
    "parse_terrain_spec",
    "terrain_list",
    "to_config",
]
