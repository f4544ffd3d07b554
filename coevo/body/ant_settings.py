"""Ant-v5's reward and termination settings as one pydantic model: the single
declaration of its coefficients and their defaults (the terrain environment's
keywords, the batch path and the run config's notes all read them here). Pure
pydantic: importing it loads no MuJoCo.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

ANT_V5_HEALTHY_Z_RANGE = (0.2, 1.0)
"""Ant-v5's default healthy z range, metres."""

def _pair(v: Any) -> tuple[float, float] | None:
    return None if v is None else (float(v[0]), float(v[1]))


class AntSettings(BaseModel):
    """Reward and termination settings; defaults are Ant-v5's except the 27-D
    observation (``include_cfrc_ext_in_observation=False``). The environment's
    keywords of the same names map onto these fields one to one."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    frame_skip: int = Field(5, ge=1, description="MuJoCo steps (0.01 s, RK4) per control step")
    forward_reward_weight: float = Field(1.0, description="reward per m/s of torso x velocity")
    ctrl_cost_weight: float = Field(0.5, description="cost per unit of sum(action**2)")
    contact_cost_weight: float = Field(
        5e-4, description="cost per N² of sum(clip(cfrc_ext)**2) over all bodies"
    )
    contact_force_range: tuple[float, float] = Field(
        (-1.0, 1.0), description="clip range of cfrc_ext for the contact cost, N (and N m)"
    )
    healthy_reward: float = Field(1.0, description="reward per control step while healthy")
    main_body: int | str = Field(1, description="body whose xpos gives the forward velocity")
    terminate_when_unhealthy: bool = Field(True, description="end the episode when unhealthy")
    healthy_z_range: tuple[float, float] | None = Field(
        None,
        description="torso height above the ground under it, m; None: Ant-v5's (0.2, 1.0), "
        "widened with the body when terminate_when_unhealthy is False",
    )
    reset_noise_scale: float = Field(
        0.1, ge=0, description="uniform qpos noise bound (m, rad) and qvel noise std (m/s, rad/s)"
    )
    exclude_current_positions_from_observation: bool = Field(
        True, description="drop the torso's x, y from the observation"
    )
    include_cfrc_ext_in_observation: bool = Field(
        False, description="append clipped cfrc_ext (13 bodies x 6) to the observation"
    )
    stall_window: int | None = Field(
        None, ge=1, description="control steps of the stall test; None: no stall termination"
    )
    stall_distance: float = Field(
        0.01, ge=0, description="least x progress over stall_window, m"
    )
    flip_threshold: float | None = Field(
        None,
        ge=-1,
        le=1,
        description="end when the z component of the torso's up axis is below this; None: off",
    )
    spawn_margin: float = Field(
        0.02, ge=0, description="clearance between the body's lowest bound and the ground, m"
    )

    @field_validator("contact_force_range", "healthy_z_range")
    @classmethod
    def _range(cls, r: tuple[float, float] | None) -> tuple[float, float] | None:
        if r is not None and not r[0] <= r[1]:
            raise ValueError(f"must be (low, high) with low <= high, got {r}")
        return r
