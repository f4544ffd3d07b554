"""The Ant's body: 16 leg parameters and how they edit Gymnasium's ``ant.xml``.

Each of the four legs has an upper leg (the thigh capsule after the hip joint,
``*_leg_geom`` in ``ant.xml``) and a lower leg (the capsule after the ankle joint,
``*_ankle_geom``), each with

- a **length**: the capsule segment's true length in metres, the distance between
  the two points of its MJCF ``fromto`` (the rounded caps add one radius at each
  end on top of it);
- a **width**: the capsule radius in metres (MJCF ``size``).

The hip stub (``aux_*_geom``) and the torso are left as they are. Each segment
keeps its direction from ``ant.xml``; the body after a segment (the knee body,
holding the ankle joint) moves with the segment's end, so every joint sits at the
end of the segment before it.

``PARAM_NAMES`` order (leg-major; within a leg: upper length, upper width, lower
length, lower width), with the leg names of Gymnasium's Ant-v5 action table::

     0- 3  front_left   hip_1 / ankle_1, body aux_1, towards (+x, +y)
     4- 7  front_right  hip_2 / ankle_2, body aux_2, towards (-x, +y)
     8-11  back_left    hip_3 / ankle_3, body aux_3, towards (-x, -y)
    12-15  back_right   hip_4 / ankle_4, body aux_4, towards (+x, -y)

(Gymnasium's names do not follow one compass; the ant is rewarded for moving
towards +x. The MJCF names of each leg are in ``LEGS``.)

A morphology is a read-only float64 array of shape ``(16,)`` in that order;
``as_morphology`` turns a mapping by name or 16 numbers into one and rejects
non-physical values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator


@dataclass(frozen=True)
class Leg:
    """MJCF names of one leg in ``ant.xml``."""

    name: str
    hip_body: str  # the body after the hip stub, holding the hip joint
    hip_joint: str
    ankle_joint: str
    upper_geom: str
    lower_geom: str


LEGS: tuple[Leg, ...] = (
    Leg("front_left", "aux_1", "hip_1", "ankle_1", "left_leg_geom", "left_ankle_geom"),
    Leg("front_right", "aux_2", "hip_2", "ankle_2", "right_leg_geom", "right_ankle_geom"),
    Leg("back_left", "aux_3", "hip_3", "ankle_3", "back_leg_geom", "third_ankle_geom"),
    Leg("back_right", "aux_4", "hip_4", "ankle_4", "rightback_leg_geom", "fourth_ankle_geom"),
)
"""The four legs, in ``PARAM_NAMES`` order."""

_FIELDS = ("upper_length", "upper_width", "lower_length", "lower_width")

PARAM_NAMES: tuple[str, ...] = tuple(f"{leg.name}_{f}" for leg in LEGS for f in _FIELDS)
"""The 16 parameter names, in the order of a morphology array."""

N_PARAMS = len(PARAM_NAMES)

IS_LENGTH = np.array([n.endswith("_length") for n in PARAM_NAMES])
"""Boolean mask ``(16,)``: True for lengths, False for widths."""

DEFAULT_UPPER_LENGTH = 0.2 * math.sqrt(2.0)
DEFAULT_LOWER_LENGTH = 0.4 * math.sqrt(2.0)
DEFAULT_WIDTH = 0.08

DEFAULT_MORPHOLOGY = np.array(
    [DEFAULT_UPPER_LENGTH, DEFAULT_WIDTH, DEFAULT_LOWER_LENGTH, DEFAULT_WIDTH] * len(LEGS)
)
"""Gymnasium's Ant: upper length 0.2·√2 m, lower length 0.4·√2 m, radius 0.08 m."""
DEFAULT_MORPHOLOGY.flags.writeable = False


class MorphologyBounds(BaseModel):
    """Box bounds of the 16 parameters (the study's constraint set).

    Lengths and widths each share one interval; ``lower``/``upper`` expand them to
    ``(16,)`` arrays in ``PARAM_NAMES`` order.
    """

    model_config = ConfigDict(allow_inf_nan=False, frozen=True, extra="forbid")

    length: tuple[float, float] = Field((0.1, 1.5), description="segment length bounds, metres")
    width: tuple[float, float] = Field((0.08, 0.2), description="capsule radius bounds, metres")

    @model_validator(mode="after")
    def _ordered(self) -> "MorphologyBounds":
        for name in ("length", "width"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise ValueError(f"bounds: {name} must satisfy 0 < low <= high, got {(lo, hi)}")
        return self

    @property
    def lower(self) -> np.ndarray:
        return np.where(IS_LENGTH, self.length[0], self.width[0])

    @property
    def upper(self) -> np.ndarray:
        return np.where(IS_LENGTH, self.length[1], self.width[1])

    def contains(self, morphology: Any) -> bool:
        m = as_morphology(morphology)
        return bool(np.all((self.lower <= m) & (m <= self.upper)))

    def clip(self, morphology: Any) -> np.ndarray:
        return _frozen(np.clip(as_morphology(morphology), self.lower, self.upper))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A morphology drawn uniformly within the bounds."""
        return _frozen(rng.uniform(self.lower, self.upper))


DEFAULT_BOUNDS = MorphologyBounds()


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.flags.writeable = False
    return a


def as_morphology(value: Any = None, *, what: str = "morphology") -> np.ndarray:
    """A validated, read-only ``(16,)`` float64 morphology.

    Args:
        value: ``None`` (Gymnasium's default body); a mapping from ``PARAM_NAMES``
            to metres (names left out keep their default; an unknown name is an
            error); or 16 numbers in ``PARAM_NAMES`` order.
        what: how error messages name the argument.

    Raises:
        ValueError: a wrong shape, an unknown name, or a non-physical value (≤ 0,
            NaN, inf), naming the parameter.
    """
    if value is None:
        return DEFAULT_MORPHOLOGY
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in PARAM_NAMES]
        if unknown:
            raise ValueError(
                f"{what}: unknown parameter(s) {', '.join(map(repr, unknown))}; "
                f"known: {', '.join(PARAM_NAMES)}"
            )
        arr = np.array(DEFAULT_MORPHOLOGY)
        for k, v in value.items():
            arr[PARAM_NAMES.index(k)] = _number(v, f"{what}: {k}")
    else:
        if isinstance(value, (str, bytes)):
            raise ValueError(f"{what}: expected a mapping or {N_PARAMS} numbers, got {value!r}")
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{what}: expected a mapping or {N_PARAMS} numbers ({exc})") from None
        if arr.shape != (N_PARAMS,):
            raise ValueError(
                f"{what}: expected {N_PARAMS} numbers in PARAM_NAMES order, got shape {arr.shape}"
            )
    for name, v in zip(PARAM_NAMES, arr):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{what}: {name} must be > 0 and finite (got {float(v)!r})")
    return _frozen(arr)


def _number(v: Any, what: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number (got {v!r})") from None


def to_dict(morphology: Any) -> dict[str, float]:
    """The morphology as ``{name: metres}`` in ``PARAM_NAMES`` order."""
    return dict(zip(PARAM_NAMES, map(float, as_morphology(morphology))))


def is_default(morphology: Any) -> bool:
    """True for Gymnasium's body, bit for bit."""
    return bool(np.array_equal(as_morphology(morphology), DEFAULT_MORPHOLOGY))


def apply_to_spec(spec: Any, morphology: Any) -> None:
    """Edit an ``ant.xml`` ``mujoco.MjSpec`` in place to the given body.

    Each leg capsule keeps its start point and direction; its end moves to
    ``start + direction * length`` and its radius becomes the width. The knee body
    moves with the upper segment's end. A length equal to the file's leaves the
    numbers bit-identical (the scale factor is exactly 1), so the default body
    compiles to the same model as ``ant.xml``.
    """
    m = as_morphology(morphology)
    for k, leg in enumerate(LEGS):
        upper_len, upper_w, lower_len, lower_w = m[4 * k : 4 * k + 4]
        upper = spec.geom(leg.upper_geom)
        lower = spec.geom(leg.lower_geom)
        if upper is None or lower is None:
            raise ValueError(f"model has no geoms {leg.upper_geom!r}/{leg.lower_geom!r}")
        old_end = np.array(upper.fromto[3:])
        new_end = _set_segment(upper, upper_len, upper_w, leg.upper_geom)
        knee = lower.parent
        if knee.parent.name != leg.hip_body:
            raise ValueError(f"{leg.lower_geom!r} is not in a child body of {leg.hip_body!r}")
        # the knee body sits at the upper segment's end; keep any offset it had from it
        knee.pos = np.array(knee.pos) + (new_end - old_end)
        _set_segment(lower, lower_len, lower_w, leg.lower_geom)


def _set_segment(geom: Any, length: float, width: float, name: str) -> np.ndarray:
    fromto = np.array(geom.fromto, dtype=np.float64)
    if not np.all(np.isfinite(fromto)):
        raise ValueError(f"geom {name!r} has no fromto")
    start, end = fromto[:3], fromto[3:]
    old = float(np.linalg.norm(end - start))
    scale = length / old
    new_end = end if scale == 1.0 else start + (end - start) * scale
    geom.fromto = np.concatenate([start, new_end])
    size = np.array(geom.size)
    size[0] = width
    geom.size = size
    return new_end
