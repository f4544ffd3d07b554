"""``direct``: one gene per morphology parameter, on the controller weights' scale.

Each parameter's bound interval ``[lb, ub]`` maps linearly onto the gene interval
``gene_range = [lo, hi]`` (default [-0.1, 0.1], the study's), so body genes and
weights share one scale and the optimizer's single step size suits both:

    decode(g) = lb + (g - lo) / (hi - lo) * (ub - lb)
    encode(m) = lo + (m - lb) / (ub - lb) * (hi - lo)

There is no clipping: genes outside ``gene_range`` decode outside the bounds (even
to values <= 0); the constraint handler decides what that costs. A parameter whose
bounds coincide (``lb == ub``) decodes to ``lb`` for every gene and encodes to the
middle of ``gene_range``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from coevo.encoders.base import Encoder


class DirectConfig(BaseModel):
    """Config of the ``direct`` encoder."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", frozen=True)

    kind: Literal["direct"] = "direct"
    gene_range: tuple[float, float] = Field(
        (-0.1, 0.1),
        description="Gene interval [lo, hi] (gene units) onto which each parameter's bound "
        "interval [lb, ub] (metres) maps linearly; lo -> lb, hi -> ub.",
    )

    @model_validator(mode="after")
    def _check_range(self) -> "DirectConfig":
        lo, hi = self.gene_range
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"gene_range must be finite with lo < hi, got {self.gene_range}")
        return self


def direct_decode(genes: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  lo: float, hi: float) -> np.ndarray:
    """``lb + (g - lo) / (hi - lo) * (ub - lb)``, broadcast over rows; no clipping."""
    return lower + (genes - lo) / (hi - lo) * (upper - lower)


def direct_encode(morph: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  lo: float, hi: float) -> np.ndarray:
    """The inverse of :func:`direct_decode`; a zero-width bound gives the range's middle."""
    width = upper - lower
    safe = np.where(width > 0, width, 1.0)
    frac = np.where(width > 0, (morph - lower) / safe, 0.5)
    return lo + frac * (hi - lo)


class DirectEncoder(Encoder):
    """16 genes, each the affine image of one morphology parameter (see module doc)."""

    Config = DirectConfig
    invertible = True

    @property
    def n_genes(self) -> int:
        return self.lower.shape[0]

    def _decode(self, genes: np.ndarray) -> np.ndarray:
        lo, hi = self.config.gene_range
        return direct_decode(genes, self.lower, self.upper, lo, hi)

    def _encode(self, morph: np.ndarray) -> np.ndarray:
        lo, hi = self.config.gene_range
        return direct_encode(morph, self.lower, self.upper, lo, hi)

    def initial_genes(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform in ``gene_range``: bodies uniform inside the bounds. With the default
        range this is the trainer's own [-0.1, 0.1] draw."""
        lo, hi = self.config.gene_range
        return rng.uniform(lo, hi, size=(n, self.n_genes))
