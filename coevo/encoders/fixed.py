"""``fixed``: no morphology genes; every individual gets the same body.

The controller-only baseline. The body is Gymnasium's Ant (upper length 0.2·√2,
upper width 0.08, lower length 0.4·√2, lower width 0.08 for each leg, metres) or
the 16 values given in the config. ``encode`` returns zero genes (shape ``(n, 0)``):
it is trivially "invertible", so ``repair`` with ``write_back`` accepts it, but
``decode(encode(m))`` is the fixed body, not ``m``. A body outside the morphology
bounds is refused (repair would clip it to another body; a penalty would reject
every individual).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from coevo.encoders.base import DEFAULT_ANT_BODY, N_MORPH, Encoder
from coevo.body.morphology import PARAM_NAMES


class FixedConfig(BaseModel):
    """Config of the ``fixed`` encoder."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", frozen=True)

    kind: Literal["fixed"] = "fixed"
    body: tuple[float, ...] | None = Field(
        None,
        description="The 16 morphology values in metres (per leg front_left, front_right, "
        "back_left, back_right: upper_length, upper_width, lower_length, lower_width); "
        "None: Gymnasium's default Ant.",
    )

    @field_validator("body")
    @classmethod
    def _check_body(cls, v: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if v is None:
            return v
        if len(v) != N_MORPH:
            raise ValueError(f"body needs {N_MORPH} values, got {len(v)}")
        if not all(np.isfinite(x) and x > 0 for x in v):
            raise ValueError("body values must be finite and > 0 (metres)")
        return v


class FixedEncoder(Encoder):
    """Zero genes; :meth:`decode` tiles the fixed body."""

    Config = FixedConfig
    invertible = True

    def __init__(self, config: FixedConfig | None = None, lower=None, upper=None) -> None:
        super().__init__(config, lower, upper)
        body = DEFAULT_ANT_BODY if self.config.body is None else self.config.body
        self.body = np.array(body, dtype=np.float64)
        outside = np.flatnonzero((self.body < self.lower) | (self.body > self.upper))
        if outside.size:  # repair would clip it to another body, a penalty would reject every individual
            k = int(outside[0])
            raise ValueError(
                f"encoder.body: value {k} ({PARAM_NAMES[k]}) = {self.body[k]:g} m is outside the morphology "
                f"bounds [{self.lower[k]:g}, {self.upper[k]:g}] m ({outside.size} value(s) outside)"
            )
        self.body.flags.writeable = False

    @property
    def n_genes(self) -> int:
        return 0

    def _decode(self, genes: np.ndarray) -> np.ndarray:
        return np.tile(self.body, (genes.shape[0], 1))

    def _encode(self, morph: np.ndarray) -> np.ndarray:
        return np.zeros((morph.shape[0], 0))
