"""``stairs``: a staircase climbing away from the spawn point along ±x.

Within ``landing`` m of the spawn point (along x) the ground is level; beyond it
the ground rises by one step every ``step_length`` m, in both directions along x
(so a walker that turns round climbs too). Step ``k`` (k = 1, 2, ...) rises by
``step_height · (1 + jitter · u_k)``, ``u_k`` uniform in [-1, 1] from
``numpy.random.default_rng(seed)``: ``jitter = 0`` gives equal steps. Heights are
those of the shared grid (``coevo.terrains.common``: points 0.4 m apart), so a
step edge is a 0.4 m ramp in MuJoCo's triangulation, as a rough block's is.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from coevo.terrains.base import TerrainData
from coevo.terrains.common import CELL, NCOL, NROW, SIZE_X, height_field


class StairsConfig(BaseModel):
    """Parameters of the ``stairs`` terrain."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["stairs"] = "stairs"
    step_height: float = Field(0.05, gt=0, le=0.5, allow_inf_nan=False, description="Rise of a step, m.")
    step_length: float = Field(1.2, ge=CELL, le=40, allow_inf_nan=False,
                               description="Run of a step along x, m (at least one grid cell, 0.4 m).")
    landing: float = Field(2.0, ge=0, le=100, allow_inf_nan=False,
                           description="Half length of the level landing around the spawn point, m.")
    jitter: float = Field(0.0, ge=0, le=1, description="Relative random spread of each step's rise (0: equal steps).")
    seed: int = Field(0, ge=0, description="Seed of the jitter (numpy default_rng).")


def stairs_profile(*, step_height: float, step_length: float, landing: float, jitter: float, seed: int) -> np.ndarray:
    """``(NCOL,)`` heights along x, m: 0 on the landing, then the cumulative rises."""
    n_steps = int(np.ceil((SIZE_X - landing) / step_length)) + 1
    u = np.random.default_rng(seed).uniform(-1.0, 1.0, n_steps)
    rises = step_height * (1.0 + jitter * u)  # step k rises step_height (1 + jitter u_k)
    top = np.concatenate([[0.0], np.cumsum(rises)])  # the height after k steps
    distance = np.abs(np.arange(NCOL) - NCOL // 2) * CELL  # |x| of each column, m, mirror-exact
    k = np.ceil(np.maximum(distance - landing, 0.0) / step_length).astype(int)  # steps climbed at |x|
    return top[np.minimum(k, n_steps)]


def generate(*, step_height: float, step_length: float, landing: float, jitter: float, seed: int) -> TerrainData:
    """The stairs of these parameters (validated by `StairsConfig`)."""
    c = StairsConfig(step_height=step_height, step_length=step_length, landing=landing, jitter=jitter, seed=seed)
    profile = stairs_profile(step_height=c.step_height, step_length=c.step_length, landing=c.landing,
                             jitter=c.jitter, seed=c.seed)
    return height_field(c, np.tile(profile, (NROW, 1)))
