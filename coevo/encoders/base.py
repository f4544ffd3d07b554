"""What every encoder shares: the morphology layout, default bounds, the interface.

Layout of a morphology vector (16 values, metres), to be reconciled with
``coevo.body.morphology.PARAM_NAMES``: for each leg in :data:`LEGS` order, the four
values ``[upper_length, upper_width, lower_length, lower_width]``; parameter
``4 * leg + 2 * segment + {0: length, 1: width}`` with ``segment`` 0 for the upper
leg (thigh, ``*_leg_geom``) and 1 for the lower leg (``*_ankle_geom``). A width is
the capsule radius.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from coevo.body.morphology import DEFAULT_BOUNDS, DEFAULT_MORPHOLOGY

LEGS: tuple[str, ...] = ("front_left", "front_right", "back_left", "back_right")
"""Leg order (``back_left`` is ant.xml's ``back_leg``, ``back_right`` its ``right_back_leg``)."""

LEG_DIRECTIONS: tuple[tuple[float, float], ...] = ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))
"""Direction ``(x, y)`` of each leg from the torso in ant.xml."""
LEG_ANGLES: tuple[float, ...] = tuple(math.atan2(y, x) for x, y in LEG_DIRECTIONS)
"""Angle of each leg around the torso, radians from +x towards +y (45°, 135°, -135°, -45°)."""

SEGMENT_FIELDS: tuple[str, ...] = ("upper_length", "upper_width", "lower_length", "lower_width")
N_MORPH = len(LEGS) * len(SEGMENT_FIELDS)  # 16

DEFAULT_ANT_BODY: tuple[float, ...] = tuple(float(v) for v in DEFAULT_MORPHOLOGY)
"""Gymnasium's Ant (``coevo.body.morphology.DEFAULT_MORPHOLOGY``), metres."""


def default_bounds(
    length: tuple[float, float] | None = None, width: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)``, each ``(16,)`` float64 metres: ``coevo.body.morphology.DEFAULT_BOUNDS``
    (``length``/``width`` replace its intervals)."""
    b = DEFAULT_BOUNDS.model_copy(
        update={k: v for k, v in (("length", length), ("width", width)) if v is not None}
    )
    return check_bounds(b.lower, b.upper)


def check_bounds(lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validated copies of the bounds: ``(16,)`` float64, finite, ``0 < lower <= upper``."""
    lo = np.array(lower, dtype=np.float64, copy=True).reshape(-1)
    up = np.array(upper, dtype=np.float64, copy=True).reshape(-1)
    if lo.shape != (N_MORPH,) or up.shape != (N_MORPH,):
        raise ValueError(f"bounds must have {N_MORPH} values each, got {lo.shape} and {up.shape}")
    if not (np.isfinite(lo).all() and np.isfinite(up).all()):
        raise ValueError("bounds must be finite")
    if not (lo > 0).all():
        raise ValueError("lower bounds must be > 0 (a segment needs a positive length and width)")
    if not (lo <= up).all():
        raise ValueError("each lower bound must be <= its upper bound")
    lo.flags.writeable = False
    up.flags.writeable = False
    return lo, up


def as_batch(x: Any, width: int, what: str) -> tuple[np.ndarray, bool]:
    """``x`` as a float64 ``(n, width)`` array, and whether it came as one row ``(width,)``."""
    a = np.asarray(x, dtype=np.float64)
    single = a.ndim == 1
    if single:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{what} must have shape (n, {width}) or ({width},), got {np.shape(x)}")
    return a, single


class Encoder(ABC):
    """Maps morphology genes (the genome after the controller weights) to a body.

    Build one from ``(config, lower, upper)``; ``lower`` and ``upper`` are ``(16,)``
    metres (``None``: :func:`default_bounds`).

    Attributes:
        config: the member's pydantic config.
        lower, upper: read-only ``(16,)`` bounds, metres.
        n_genes: how many morphology genes the encoder adds to the genome.
        invertible: whether :meth:`encode` exists (needed by ``repair`` with write-back).
    """

    Config: ClassVar[type[BaseModel]]
    invertible: ClassVar[bool]

    def __init__(self, config: BaseModel | None = None, lower: Any = None, upper: Any = None) -> None:
        if config is None:
            config = self.Config()
        if not isinstance(config, self.Config):
            raise TypeError(f"{type(self).__name__} needs a {self.Config.__name__}, got {type(config).__name__}")
        if (lower is None) != (upper is None):
            raise ValueError("give both lower and upper bounds, or neither")
        self.config = config
        self.lower, self.upper = default_bounds() if lower is None else check_bounds(lower, upper)

    @property
    @abstractmethod
    def n_genes(self) -> int: ...

    @abstractmethod
    def _decode(self, genes: np.ndarray) -> np.ndarray: ...

    def _encode(self, morph: np.ndarray) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__} cannot encode a morphology")

    def decode(self, genes: Any) -> np.ndarray:
        """Genes ``(n, n_genes)`` (or one row ``(n_genes,)``) -> morphology ``(n, 16)``
        (or ``(16,)``), metres, in the layout of :mod:`coevo.encoders.base`."""
        g, single = as_batch(genes, self.n_genes, "genes")
        m = self._decode(g)
        return m[0] if single else m

    def encode(self, morph: Any) -> np.ndarray:
        """Morphology ``(n, 16)`` (or ``(16,)``) -> genes ``(n, n_genes)`` (or ``(n_genes,)``),
        the inverse of :meth:`decode`; raises ``NotImplementedError`` if not :attr:`invertible`."""
        m, single = as_batch(morph, N_MORPH, "morphology")
        g = self._encode(m)
        return g[0] if single else g

    def initial_genes(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, n_genes)`` starting genes the encoder would like; by default uniform in
        [-0.1, 0.1], what the trainer draws for the whole genome anyway."""
        return rng.uniform(-0.1, 0.1, size=(n, self.n_genes))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.config!r})"
