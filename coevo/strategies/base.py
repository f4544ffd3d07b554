"""The shared optimizer interface: ask/tell bookkeeping and plain-data state.

Every optimizer **minimises**. ``ask()`` returns a ``(popsize, dim)`` float64
array, one candidate per row; ``tell(solutions, values)`` takes those rows, in
the same order, and a ``(popsize,)`` array of values, lower is better. A told
row may differ from the asked one (a constraint handler's repaired genome, say):
the member then learns from the row it is told (see each member's ``_tell``).
Non-finite values (NaN, +inf and -inf alike) count as the worst: before a
member sees them they are replaced by one finite value worse than every finite
value of the generation (see `nonfinite_as_worst`), so they tie among
themselves and rank last.

The base class does the bookkeeping (shape checks, counters, best-so-far,
non-finite -> worst) and calls the member's ``_ask()`` and ``_tell()``.

State is plain data: ``state_dict()`` returns ``dict[str, ndarray | float | int |
str]`` (no pickle), and ``Optimizer.from_state(state)`` rebuilds an optimizer
that continues bit for bit. State is taken between generations (after ``tell``,
before the next ``ask``). `save_state` / `load_state` write it as ``.npz`` or
``.json``.
"""

from __future__ import annotations

import json
import math
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np
from pydantic import BaseModel

State = dict[str, "np.ndarray | float | int | str"]
"""An optimizer's state: plain arrays, numbers and strings, keyed by name."""

STATE_VERSION = 1

MAX_POPSIZE = 10_000
"""The most solutions a generation may ask (λ): beyond, one generation's genomes and
episodes outgrow a machine's memory (λ = 3·10⁵ of the Ant's 744 genes was OOM-killed)."""


def nonfinite_as_worst(values: np.ndarray) -> np.ndarray:
    """Return a float64 copy of ``values`` (shape ``(n,)``) with every non-finite
    entry replaced by one finite value larger than all finite entries.

    The replacement is ``max + max(1, |max|)`` over the finite entries (or the
    next float above ``max`` where that would overflow); if no entry is finite,
    all become ``0.0`` — a generation without ranking information.

    >>> nonfinite_as_worst(np.array([1.0, np.nan, -np.inf, 3.0])).tolist()
    [1.0, 6.0, 6.0, 3.0]
    """
    v = np.array(values, dtype=np.float64, copy=True)
    bad = ~np.isfinite(v)
    if bad.any():
        if bad.all():
            v[:] = 0.0
        else:
            top = float(v[~bad].max())
            worst = top + max(1.0, abs(top))
            if not math.isfinite(worst):
                worst = float(np.nextafter(top, np.inf))
            v[bad] = worst
    return v


def standard_normal_samples(rng: np.random.Generator, popsize: int, dim: int, mirrored: bool) -> np.ndarray:
    """``(popsize, dim)`` samples s_k ~ N(0, I). With ``mirrored`` (Brockhoff et al.
    2010, "Mirrored sampling and sequential selection for evolution strategies"),
    only popsize/2 are drawn and row 2j + 1 is −(row 2j): antithetic pairs, as in
    OpenAI-ES and ARS; ``popsize`` must then be even."""
    if not mirrored:
        return rng.standard_normal((popsize, dim))
    if popsize % 2:
        raise ValueError(f"mirrored sampling needs an even popsize, got {popsize}")
    half = rng.standard_normal((popsize // 2, dim))
    out = np.empty((popsize, dim))
    out[0::2], out[1::2] = half, -half
    return out


def mirrored_popsize(popsize: int, mirrored: bool) -> int:
    """A default ``popsize`` made even for mirrored sampling (rounded up)."""
    return popsize + (popsize % 2) if mirrored else popsize


def rng_state_to_str(rng: np.random.Generator) -> str:
    """A numpy Generator's bit-generator state as a JSON string (big integers kept exact)."""
    return json.dumps(rng.bit_generator.state)


def rng_from_str(text: str) -> np.random.Generator:
    """Rebuild the Generator whose state `rng_state_to_str` wrote."""
    state = json.loads(text)
    bit_generator = getattr(np.random, state["bit_generator"])()
    bit_generator.state = state
    return np.random.Generator(bit_generator)


def normalise_state(state: Mapping[str, Any]) -> State:
    """Turn what ``np.load`` or `load_state` returns (0-d arrays, numpy scalars)
    back into the plain types ``state_dict()`` produced: 0-d arrays and numpy
    scalars become Python ``int``/``float``/``bool``/``str``, arrays stay arrays."""
    out: State = {}
    for key, value in state.items():
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value.item()
        elif isinstance(value, np.generic):
            value = value.item()
        out[str(key)] = value
    return out


class Optimizer(ABC):
    """Base class of the optimizers: a minimising ask/tell loop over float64 vectors.

    Attributes:
        dim: number of genes ``d``.
        popsize: solutions per generation ``λ``.
        generation: completed ``tell`` calls.
        evaluations: values told so far (``generation * popsize``).
        best_x: ``(dim,)`` best solution told so far (``None`` before a finite value).
        best_f: its value (``inf`` before a finite value).
    """

    kind: ClassVar[str]
    """The registered name; written into the state so `from_state` can dispatch."""
    Config: ClassVar[type[BaseModel]]
    """The member's pydantic config (with a ``kind`` literal)."""

    def __init__(self, dim: int, popsize: int) -> None:
        if dim < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        if popsize < 2:
            raise ValueError(f"popsize must be >= 2, got {popsize}")
        self.dim = int(dim)
        self.popsize = int(popsize)
        self.generation = 0
        self.evaluations = 0
        self.best_x: np.ndarray | None = None
        self.best_f = math.inf
        self._asked: np.ndarray | None = None  # the pending ask()'s rows; members may read it in _tell

    # -- what a member provides ------------------------------------------------
    @property
    @abstractmethod
    def mean(self) -> np.ndarray:
        """``(dim,)`` centre of the search distribution (a copy)."""

    @property
    @abstractmethod
    def sigma(self) -> float:
        """Overall step size."""

    @abstractmethod
    def _ask(self) -> np.ndarray:
        """Sample ``(popsize, dim)`` solutions."""

    @abstractmethod
    def _tell(self, solutions: np.ndarray, values: np.ndarray) -> None:
        """Update from the told ``(popsize, dim)`` solutions (the last ``_ask()``'s
        rows, some possibly modified) and their ``(popsize,)`` finite values."""

    @abstractmethod
    def _state(self) -> State:
        """The member's own state entries (the base adds counters and best-so-far)."""

    @classmethod
    @abstractmethod
    def _from_state(cls, state: State) -> "Optimizer":
        """Rebuild from a normalised state; the base restores counters afterwards."""

    def stop(self) -> str | None:
        """A reason to stop (the distribution cannot move any more), or ``None``."""
        if not (np.isfinite(self.mean).all() and math.isfinite(self.sigma)):
            return "non-finite distribution"
        return None

    # -- the shared loop -------------------------------------------------------
    def ask(self) -> np.ndarray:
        """Return ``(popsize, dim)`` new solutions, one per row (a fresh array)."""
        if self._asked is not None:
            raise RuntimeError("ask() called twice without tell() in between")
        solutions = np.array(self._ask(), dtype=np.float64)
        if solutions.shape != (self.popsize, self.dim):
            raise AssertionError(
                f"{self.kind}._ask returned shape {solutions.shape}, "
                f"expected {(self.popsize, self.dim)}"
            )
        self._asked = solutions
        return solutions.copy()

    def tell(self, solutions: np.ndarray, values: np.ndarray) -> None:
        """Pass the values (lower is better) of the last ``ask()``'s solutions.

        ``solutions`` is ``(popsize, dim)``: the rows ``ask()`` returned, in the
        same order, each possibly modified (e.g. repaired) but finite; ``values``
        is ``(popsize,)``. Non-finite values count as the worst.
        """
        if self._asked is None:
            raise RuntimeError("tell() without a pending ask()")
        solutions = np.array(solutions, dtype=np.float64)
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        if solutions.shape != (self.popsize, self.dim):
            raise ValueError(f"expected solutions of shape {(self.popsize, self.dim)}, got {solutions.shape}")
        if values.shape != (self.popsize,):
            raise ValueError(f"expected {self.popsize} values, got shape {values.shape}")
        if not np.isfinite(solutions).all():
            raise ValueError("tell() got non-finite solutions")
        finite = np.isfinite(values)
        if finite.any():
            i = int(np.argmin(np.where(finite, values, np.inf)))
            if values[i] < self.best_f:
                self.best_f = float(values[i])
                self.best_x = solutions[i].copy()
        self._tell(solutions, nonfinite_as_worst(values))
        self._asked = None
        self.generation += 1
        self.evaluations += self.popsize

    # -- state -----------------------------------------------------------------
    def state_dict(self) -> State:
        """Plain-data state, taken between generations; see `from_state`."""
        if self._asked is not None:
            raise RuntimeError("state_dict() between generations only (after tell, before ask)")
        state: State = {
            "kind": self.kind,
            "state_version": STATE_VERSION,
            "dim": self.dim,
            "popsize": self.popsize,
            "generation": self.generation,
            "evaluations": self.evaluations,
            "best_f": self.best_f,
            "best_x": np.full(self.dim, np.nan) if self.best_x is None else self.best_x.copy(),
        }
        for key, value in self._state().items():
            if key in state:
                raise AssertionError(f"{self.kind} state key {key!r} clashes with the base's")
            state[key] = value
        return state

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> "Optimizer":
        """Rebuild an optimizer from ``state_dict()`` output (also after an
        ``.npz``/``.json`` round trip). Called on the base class it dispatches on
        ``state["kind"]`` through the registry."""
        state = normalise_state(state)
        if state.get("state_version") != STATE_VERSION:
            raise ValueError(f"unsupported state_version {state.get('state_version')!r}")
        if cls is Optimizer or getattr(cls, "kind", None) != state["kind"]:
            from coevo.strategies import OPTIMIZERS

            target = OPTIMIZERS.get(state["kind"])
            if cls is not Optimizer and not issubclass(target, cls):
                raise ValueError(f"state of a {state['kind']!r} optimizer, not a {cls.kind!r}")
            return target.from_state(state)
        opt = cls._from_state(state)
        if (opt.dim, opt.popsize) != (state["dim"], state["popsize"]):
            raise AssertionError("restored dim/popsize disagree with the state")
        opt.generation = int(state["generation"])
        opt.evaluations = int(state["evaluations"])
        opt.best_f = float(state["best_f"])
        best_x = np.asarray(state["best_x"], dtype=np.float64)
        opt.best_x = None if np.isnan(best_x).all() else best_x.copy()
        return opt


# -- files -------------------------------------------------------------------------
def save_state(path: str | Path, state: Mapping[str, Any]) -> None:
    """Write a state to ``path``: ``.npz`` (``np.savez``, no pickle) or ``.json``
    (arrays as ``{"__ndarray__": [...], "dtype": ..., "shape": [...]}``; floats
    keep their exact value, ``inf``/``nan`` use Python's JSON extension)."""
    path = Path(path)
    if path.suffix == ".npz":
        np.savez(path, **{k: np.asarray(v) for k, v in state.items()})
    elif path.suffix == ".json":
        path.write_text(json.dumps({k: _to_json(v) for k, v in state.items()}))
    else:
        raise ValueError(f"state files are .npz or .json, got {path.name!r}")


def load_state(path: str | Path) -> State:
    """Read a state `save_state` wrote (``allow_pickle=False`` for ``.npz``)."""
    path = Path(path)
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as data:
            return normalise_state({k: data[k] for k in data.files})
    if path.suffix == ".json":
        return normalise_state({k: _from_json(v) for k, v in json.loads(path.read_text()).items()})
    raise ValueError(f"state files are .npz or .json, got {path.name!r}")


def _to_json(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        doc = {"__ndarray__": value.ravel().tolist(), "dtype": value.dtype.str, "shape": list(value.shape)}
        if value.ndim > 1 and value.flags.f_contiguous and not value.flags.c_contiguous:  # layout kept, as in .npz
            doc.update({"__ndarray__": value.ravel(order="F").tolist(), "order": "F"})
        return doc
    if isinstance(value, np.generic):
        return value.item()
    return value


def _from_json(value: Any) -> Any:
    if isinstance(value, dict) and "__ndarray__" in value:
        flat = np.array(value["__ndarray__"], dtype=np.dtype(value["dtype"]))
        return flat.reshape(value["shape"], order=value.get("order", "C"))
    return value
