"""Helpers of the viz tests: the real ``coevo`` command, a tiny run config, pixels."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest
from clihelpers import TINY_TERRAIN, coevo, tiny_config  # noqa: F401 (coevo: used by the viz tests)

# MuJoCo binds its OpenGL backend at import: if another test module imported it
# before MUJOCO_GL was set, in-process rendering here cannot use EGL (the commands,
# run as subprocesses, still can).
GL_BOUND_EARLY = "mujoco" in sys.modules and not os.environ.get("MUJOCO_GL")
os.environ.setdefault("MUJOCO_GL", "egl")  # inherited by the commands

TINY = tiny_config(generations=3)
SEED = 3
TERRAIN = TINY_TERRAIN

needs_inprocess_gl = pytest.mark.skipif(
    GL_BOUND_EARLY, reason="mujoco was imported before MUJOCO_GL was set (run with MUJOCO_GL=egl)"
)


def pixel_std(img: np.ndarray) -> float:
    return float(np.asarray(img, dtype=np.float64).std())
