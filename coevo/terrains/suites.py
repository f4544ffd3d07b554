"""The study's two suites of environments.

- ``train`` (49; also the validation set): flat; rough block size {1, 2, 3, 4}
  x floor height {0.2, 0.3, 0.4, 0.7, 0.8, 0.9}; hills scale {5, 10, 15, 20} x
  floor height {2.2, 2.4, 2.6, 3.4, 3.6, 3.8}.
- ``test`` (36): rough {1, 2, 3, 4} x {0.1, 0.5, 0.6, 1.0}; hills {5, 10, 15, 20}
  x {2.0, 2.8, 3.0, 3.2, 4.0}.

Order (the study's, which the incremental schedule walks): flat, then rough by
block size then floor height, then hills by scale then floor height.

Seeds are fixed: the environments are part of the benchmark, identical across
runs and run seeds. Every train member has seed ``TRAIN_SEED`` and every test
member ``TEST_SEED``: within a suite, two members differ only in their
parameters (same layout, scaled or magnified), and the test layouts are ones
training never saw.
"""

from __future__ import annotations

from coevo.registry import Registry
from coevo.terrains.flat import FlatConfig
from coevo.terrains.hills import HillsConfig
from coevo.terrains.rough import RoughConfig
from coevo.terrains.spec import TerrainConfig

TRAIN_SEED = 0
TEST_SEED = 1
BLOCK_SIZES = (1, 2, 3, 4)
HILL_SCALES = (5, 10, 15, 20)


def _suite(
    rough_heights: tuple[float, ...], hill_heights: tuple[float, ...], seed: int, flat: bool
) -> tuple[TerrainConfig, ...]:
    members: list[TerrainConfig] = [FlatConfig()] if flat else []
    members += [
        RoughConfig(block_size=b, floor_height=h, seed=seed)
        for b in BLOCK_SIZES
        for h in rough_heights
    ]
    members += [
        HillsConfig(scale=s, floor_height=h, seed=seed) for s in HILL_SCALES for h in hill_heights
    ]
    return tuple(members)


SUITES: Registry[tuple[TerrainConfig, ...]] = Registry("terrain suite")
SUITES.register(
    "train",
    _suite((0.2, 0.3, 0.4, 0.7, 0.8, 0.9), (2.2, 2.4, 2.6, 3.4, 3.6, 3.8), TRAIN_SEED, flat=True),
    "the study's 49 training/validation environments (interpolation)",
)
SUITES.register(
    "test",
    _suite((0.1, 0.5, 0.6, 1.0), (2.0, 2.8, 3.0, 3.2, 4.0), TEST_SEED, flat=False),
    "the study's 36 held-out environments (extrapolation)",
)


def get_suite(name: str) -> tuple[TerrainConfig, ...]:
    """The configs of a registered suite, in order; an unknown name lists the known ones."""
    return SUITES.get(name)


def terrain_list(suite: str | None, terrains: list[str] | None) -> list[str]:
    """Canonical terrain names of an explicit list of specs, else of a suite."""
    from coevo.terrains.spec import make_terrain

    specs = list(terrains) if terrains else list(get_suite(suite))
    return [make_terrain(s).name for s in specs]
