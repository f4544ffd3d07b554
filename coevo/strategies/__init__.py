"""Optimizers: minimising ask/tell evolution strategies over float64 genomes.

Members (registry `OPTIMIZERS`, one module each):

- ``"xnes"`` — `coevo.strategies.xnes.XNES`: exponential natural evolution
  strategy (Glasmachers et al. 2010; Wierstra et al. 2014) with a full ``B``
  updated by a matrix exponential. The study's optimizer.
- ``"cmaes"`` — `coevo.strategies.cmaes.CMAES`: pycma's CMA-ES behind the same
  interface, seeded reproducibly and quiet. The baseline.
- ``"snes"`` — `coevo.strategies.snes.SNES`: separable NES (Schaul et al. 2011),
  a step size per gene, O(dλ) per generation; made for high dimensions.

xNES and SNES take ``mirrored = true`` for antithetic samples ±s.

Every member subclasses `coevo.strategies.base.Optimizer`:

- ``ask() -> ndarray (popsize, dim)``, ``tell(solutions, values)`` with
  ``values`` of shape ``(popsize,)``, **lower is better** (the trainer negates
  returns, in one place); non-finite values count as the worst;
- ``mean`` ``(dim,)``, ``sigma``, ``popsize``, ``dim``, ``generation``,
  ``evaluations``, ``best_x``, ``best_f``, ``stop() -> str | None``;
- ``state_dict()`` -> plain arrays/numbers/strings (no pickle), and
  `from_state` rebuilds an optimizer that continues bit for bit;
  `save_state`/`load_state` write and read ``.npz`` or ``.json``.

Build one from a config (or a ``{"kind": ...}`` mapping, or a name) with
``OPTIMIZERS.build(config, x0, seed=seed)`` (`from_config`), or by name with
keyword options with `make_optimizer` (`OptimizerConfig` is the discriminated union
of the members registered now, a plugin's too, for the run config). Importing this
package does not import pycma.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from coevo.registry import Registry
from coevo.strategies.base import Optimizer, State, load_state, save_state
from coevo.strategies.cmaes import CMAES, CMAESConfig
from coevo.strategies.snes import SNES, SNESConfig
from coevo.strategies.xnes import XNES, XNESConfig


def _make(cls: type[Optimizer], config: Any, x0: np.ndarray, *, seed) -> Optimizer:
    """How the family builds a member: ``cls(x0, config, seed=seed)``."""
    return cls(x0, config, seed=seed)


OPTIMIZERS: Registry[type[Optimizer]] = Registry("optimizer", _make)
OPTIMIZERS.register("xnes", XNES, "xNES: natural gradient on mean, step size and a full B (matrix exponential)")
OPTIMIZERS.register("cmaes", CMAES, "CMA-ES from pycma, seeded reproducibly, quiet, no files")
OPTIMIZERS.register("snes", SNES, "SNES: separable NES, a step size per gene (Schaul et al. 2011)")


def __getattr__(name: str) -> Any:
    if name == "OptimizerConfig":  # any member's config, told apart by its kind, as registered now
        return OPTIMIZERS.config_union()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_optimizer(
    name: str | type[Optimizer],
    x0: np.ndarray,
    sigma0: float,
    *,
    seed: int | np.random.SeedSequence,
    popsize: int | None = None,
    **options,
) -> Optimizer:
    """Build the optimizer registered as ``name`` (or the class itself).

    Args:
        name: ``"xnes"``, ``"cmaes"``, ... (an unknown name lists the known ones).
        x0: ``(dim,)`` initial mean.
        sigma0: initial step size, genome units.
        seed: an int or a ``numpy.random.SeedSequence``.
        popsize: λ; ``None`` for the member's default.
        **options: further fields of the member's config (e.g. ``eta_B`` for xNES,
            ``options={"CMA_diagonal": True}`` for CMA-ES); validated by it.
    """
    cls = OPTIMIZERS.resolve(name)
    return cls(x0, cls.Config(sigma0=sigma0, popsize=popsize, **options), seed=seed)


def from_config(config: Any, x0: np.ndarray, *, seed) -> Optimizer:
    """Build the optimizer a config describes (its ``kind`` picks the member):
    ``OPTIMIZERS.build(config, x0, seed=seed)``."""
    return OPTIMIZERS.build(config, x0, seed=seed)


def from_state(state) -> Optimizer:
    """Rebuild any optimizer from its ``state_dict()`` (or `load_state` of a file)."""
    return Optimizer.from_state(state)


__all__ = [
    "CMAES", "CMAESConfig", "OPTIMIZERS", "Optimizer", "OptimizerConfig", "SNES", "SNESConfig", "State", "XNES",
    "XNESConfig", "from_config", "from_state", "load_state", "make_optimizer", "save_state",
]
