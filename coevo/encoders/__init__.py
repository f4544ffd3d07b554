"""Morphology encoders: morphology genes -> a body (16 values, metres).

The genome is the 728 controller weights followed by ``encoder.n_genes`` morphology
genes. The optimizer never sees a body: the trainer decodes the genes, hands the
body to a constraint handler (:mod:`coevo.constraints`), and simulates.

Members (registry :data:`ENCODERS`, name -> encoder class; each class's ``Config``
is its pydantic model, the only source of its defaults):

- ``direct`` (:mod:`.direct`): 16 genes; each parameter's bound interval maps
  linearly onto ``gene_range`` (default [-0.1, 0.1], the weights' scale). No
  clipping: decoded values can leave the bounds or be <= 0. Invertible.
- ``cppn`` (:mod:`.cppn`): 62 genes, the weights of a fixed 4-10-2 CPPN queried
  per leg segment (angle as sin/cos, upper/lower, bias); outputs squashed into the
  bounds, so every gene vector gives an in-bounds body; mirror symmetry is a
  low-dimensional choice (or imposed with ``symmetry``). Not invertible.
- ``fixed`` (:mod:`.fixed`): 0 genes; Gymnasium's Ant or a configured body.
  Controller-only baseline.

Every encoder has ``n_genes``, ``invertible``, ``lower``/``upper`` and
``decode(genes (n, n_genes)) -> (n, 16)``, ``encode(morph (n, 16)) -> (n, n_genes)``
(``NotImplementedError`` if not invertible), ``initial_genes(rng, n)``; see
:class:`~coevo.encoders.base.Encoder`. Layout, default bounds and the default Ant
body are in :mod:`.base`.

Build one with ``ENCODERS.build(spec, lower, upper)`` (or :func:`build_encoder`)
from a config, a ``{"kind": ...}`` mapping or a registered name; a run config holds
an :data:`EncoderConfig`, the union of the members registered now (a plugin's too).
"""

from __future__ import annotations

from typing import Any, Mapping

from pydantic import BaseModel

from coevo.encoders.base import (
    DEFAULT_ANT_BODY,
    LEG_ANGLES,
    LEG_DIRECTIONS,
    LEGS,
    N_MORPH,
    SEGMENT_FIELDS,
    Encoder,
    check_bounds,
    default_bounds,
)
from coevo.encoders.cppn import CPPNConfig, CPPNEncoder
from coevo.encoders.direct import DirectConfig, DirectEncoder
from coevo.encoders.fixed import FixedConfig, FixedEncoder
from coevo.registry import Registry

ENCODERS: Registry[type[Encoder]] = Registry("encoder")  # make: Member(config, lower, upper)
ENCODERS.register("direct", DirectEncoder, "one gene per parameter, bounds mapped linearly onto [-0.1, 0.1]")
ENCODERS.register("cppn", CPPNEncoder, "a fixed 62-weight CPPN draws each leg segment, always in bounds")
ENCODERS.register("fixed", FixedEncoder, "no genes: the default Ant (or a configured body), controller only")



def __getattr__(name: str) -> Any:
    if name == "EncoderConfig":  # the discriminated union a run config holds, as registered now
        return ENCODERS.config_union()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def encoder_config(spec: BaseModel | Mapping[str, Any] | str) -> BaseModel:
    """A config model from a model, a mapping with ``kind``, or a registered name (defaults)."""
    return ENCODERS.config(spec)


def build_encoder(spec: BaseModel | Mapping[str, Any] | str = "direct", lower: Any = None,
                  upper: Any = None) -> Encoder:
    """The encoder for ``spec`` with bounds ``lower``, ``upper`` (``(16,)`` metres each;
    ``None``: :func:`default_bounds`): ``ENCODERS.build(spec, lower, upper)``."""
    return ENCODERS.build(spec, lower, upper)


__all__ = [
    "ENCODERS", "EncoderConfig", "Encoder", "build_encoder", "encoder_config",
    "DirectConfig", "DirectEncoder", "CPPNConfig", "CPPNEncoder", "FixedConfig", "FixedEncoder",
    "default_bounds", "check_bounds", "LEGS", "LEG_ANGLES", "LEG_DIRECTIONS", "SEGMENT_FIELDS", "N_MORPH",
    "DEFAULT_ANT_BODY",
]
