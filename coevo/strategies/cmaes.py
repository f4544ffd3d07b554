"""CMA-ES baseline: an adapter over pycma's ``cma.CMAEvolutionStrategy``.

Seeding. pycma's own ``seed`` option seeds numpy's *global* RandomState, and
its seed 0 means "from the clock". The adapter touches neither: our seed (an
int or a ``numpy.random.SeedSequence``) is mapped deterministically to a
nonzero 32-bit pycma seed (`pycma_seed`), which seeds a private legacy
``numpy.random.RandomState``; its ``randn`` is passed to pycma as the ``randn``
option (pycma then ignores ``seed``; we pass ``seed=nan`` so it does not warn).
``RandomState(s).randn`` is the very stream pycma draws after
``np.random.seed(s)``, so the adapter asks exactly the solutions that driving
``cma.CMAEvolutionStrategy(x0, sigma0, {"seed": s, **same options})`` directly
asks — without global state, and with an RNG state we can save. (A
``np.random.Generator`` cannot do this: its normal sampler differs from
``randn``'s, so it could only match pycma driven with that same ``randn``.)

Quiet: ``verbose=-9``, ``verb_disp=0``, ``verb_log=0`` (no output, no files).

Modified solutions (a repaired genome told instead of the asked one) are passed
to pycma as they are; pycma treats them as injected solutions (it may shorten
a step that is implausibly long under the sampling distribution).

State (no pickle). pycma has no plain-data state API, so `CMAES.state_dict`
saves, as arrays and numbers: the pycma RandomState (MT19937 key, position,
cached Gaussian); ``x0``; the ES's mean (and the previous two means), σ,
evolution paths ``pc``/``pc2``, ``countiter``/``countevals`` and a few
counters; every numeric attribute of the covariance sampler (``C``, ``B``,
``D``, the lazy eigendecomposition's counters), of the step-size adaptation
(CSA path ``ps``, ...), of the diagonal decoding, of pycma's best-so-far, of its
fitness history ``fit`` (used by its termination criteria) and of the
tolx-stagnation tracker; the finalised recombination weights; and what pycma's
``tell`` prepared for the next ``ask`` (``pop_injection_directions``: TPA's pair of
mean-shift samples — pycma's step-size adaptation from d = 300, so the Ant's
genome — selective mirrors, line samples).
`CMAES.from_state` builds a fresh ES from the same ``x0``/``sigma0``/options and
writes these back. Not restored (none affects the solutions asked): the
wall-clock timer (restarted from the saved elapsed time), pycma's solution
archives (empty between generations), and its caches of derived values
(recomputed). The tests check that a resumed run asks the same solutions bit
for bit, for the default full-covariance sampler, for ``CMA_diagonal`` and with TPA.
"""

from __future__ import annotations

import json
import math
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from coevo.strategies.base import MAX_POPSIZE, Optimizer, State

_MANAGED_OPTIONS = frozenset({"seed", "randn", "popsize", "verbose", "verb_disp", "verb_log",
                              "verb_plot", "verb_filenameprefix", "verb_append", "signals_filename"})
_WORDS = {"CMA_const_trace": {"arithm", "geom", "aeig", "geig"}, "CMA_elitist": {"initial"}}
"""The string values of options pycma takes as words; every other string it would
``eval`` (pycma's options are expressions such as ``"3 * N"``), which coevo never does
with a config's strings: give numbers or true/false instead."""

# Sub-objects of the ES whose numeric attributes make up its state (besides _ES_ATTRS).
_PARTS = ("sm", "adapt_sigma", "sigma_vec", "best", "best.last", "fit", "_stoptolxstagnation",
          "sp.weights")
_ES_ATTRS = ("mean", "mean_old", "mean_old_old", "mean_after_tell", "pc", "pc2", "pc_neg", "dC",
             "sigma", "_sigma_old", "_sigma_rescaled_by", "countiter", "countevals",
             "itereigenupdated", "count_eigen", "_isotropic_mean_shift",
             "_isotropic_mean_shift_iteration", "number_of_injections_delivered", "_mirrormethod1_done")
# Lists of (d,) vectors pycma's tell prepares for the next ask: TPA's two mean-shift samples
# (step-size adaptation by two-point evaluation, pycma's default from d = 300), selective
# mirrors, pc line samples; stored as one (k, d) array each (k may be 0).
_PENDING = ("pop_injection_directions", "pop_injection_solutions")
_CACHE_KEYS = frozenset({"sm._mueff", "sm._lam"})  # keys of the sampler's parameter cache (a dict)
_PREFIX = "cma."


class CMAESConfig(BaseModel):
    """Settings of the pycma CMA-ES baseline."""

    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", frozen=True)

    kind: Literal["cmaes"] = "cmaes"
    sigma0: float = Field(0.01, gt=0, le=1e3, description="initial step size σ, genome units")
    popsize: int | None = Field(
        None, ge=3, le=MAX_POPSIZE, description=f"λ, solutions per generation, at most {MAX_POPSIZE}; "
        "None: pycma's 4 + ⌊3 ln d⌋"
    )
    options: dict[str, bool | int | float | str] = Field(
        default_factory=dict,
        description="further pycma options by their exact names (e.g. {'CMA_diagonal': True}), numbers or "
        "true/false (strings only where pycma takes a word, e.g. CMA_const_trace = 'geom'); "
        "seeding, popsize, output and pycma's signals file are managed by the adapter",
    )

    @field_validator("options")
    @classmethod
    def _pycma_options(cls, options: dict[str, Any]) -> dict[str, Any]:
        clash = sorted(set(options) & _MANAGED_OPTIONS)
        if clash:
            raise ValueError(f"pycma options {clash} are set by the adapter, not by options")
        if options:
            import cma

            known = cma.CMAOptions()
            for key, value in options.items():
                if key not in known:
                    import difflib

                    near = difflib.get_close_matches(key, list(known), n=3)
                    raise ValueError(f"{key[:80]!r} is not a pycma option" + (f" (similar: {', '.join(near)})" if near else ""))
                if isinstance(value, str) and value not in _WORDS.get(key, ()):
                    words = _WORDS.get(key)
                    raise ValueError(f"{key}: {value[:80]!r}: pycma would evaluate this string; give a number or "
                                     f"true/false" + (f", or one of {sorted(words)}" if words else ""))
        return options


def pycma_seed(seed: int | np.random.SeedSequence) -> int:
    """Map our seed to a pycma seed in [1, 2³² − 1], deterministically (never 0,
    which pycma reads as "seed from the clock")."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return int(ss.generate_state(1, dtype=np.uint64)[0] % np.uint64(2**32 - 1)) + 1


def pycma_options(config: CMAESConfig) -> dict[str, Any]:
    """The pycma options the adapter uses, without the seeding (``seed``/``randn``):
    quiet, no files written or read, ``popsize`` if set, then ``config.options``."""
    opts: dict[str, Any] = {"verbose": -9, "verb_disp": 0, "verb_log": 0,
                            "signals_filename": ""}  # else pycma reads options from ./cma_signals.in
    if config.popsize is not None:
        opts["popsize"] = config.popsize
    opts.update(config.options)
    return opts


class CMAES(Optimizer):
    """pycma's CMA-ES behind the `Optimizer` interface.

    Args:
        x0: ``(d,)`` initial mean.
        config: `CMAESConfig` (``sigma0`` is pycma's initial σ).
        seed: an int or a ``numpy.random.SeedSequence``; see `pycma_seed`.
    """

    kind = "cmaes"
    Config = CMAESConfig

    def __init__(self, x0: np.ndarray, config: CMAESConfig | None = None, *, seed) -> None:
        self._build(x0, CMAESConfig() if config is None else config, pycma_seed(seed))

    def _build(self, x0: np.ndarray, config: CMAESConfig, cma_seed: int) -> None:
        import cma  # lazily: `coevo list-strategies` must not pay for importing pycma

        self.config = config
        self.cma_seed = cma_seed
        self.x0 = np.array(x0, dtype=np.float64).reshape(-1)
        self._random = np.random.RandomState(cma_seed)
        opts = dict(pycma_options(config), seed=math.nan, randn=self._random.randn)
        try:
            self.es = cma.CMAEvolutionStrategy(self.x0, config.sigma0, opts)
        except (ValueError, TypeError, AssertionError, ZeroDivisionError) as exc:  # e.g. CMA_mu above popsize
            first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else type(exc).__name__
            raise ValueError(f"optimizer.options: pycma refuses them ({first})") from None
        mu = getattr(self.es.sp.weights, "mu", 1)
        if not 1 <= mu <= self.es.popsize:  # pycma would refuse it only at the first tell
            raise ValueError(f"optimizer.options: CMA_mu must be 1..popsize ({self.es.popsize}), got {mu}")
        super().__init__(self.es.N, self.es.popsize)

    @property
    def mean(self) -> np.ndarray:
        return np.array(self.es.mean, dtype=np.float64)

    @property
    def sigma(self) -> float:
        return float(self.es.sigma)

    def _ask(self) -> np.ndarray:
        return np.asarray(self.es.ask())

    def _tell(self, solutions: np.ndarray, values: np.ndarray) -> None:
        self.es.tell(list(solutions), values.tolist())

    def stop(self) -> str | None:
        """pycma's termination criteria that fired (e.g. ``tolfun``), or ``None``."""
        reason = super().stop()
        if reason is None:
            fired = self.es.stop()
            reason = ", ".join(f"{k}={v}" for k, v in fired.items()) if fired else None
        return reason

    # -- state -------------------------------------------------------------------------
    def _state(self) -> State:
        rng = self._random.get_state(legacy=False)
        state: State = {
            "config": self.config.model_dump_json(),
            "cma_seed": self.cma_seed,
            "x0": self.x0.copy(),
            "rng.key": np.array(rng["state"]["key"], dtype=np.uint32),
            "rng.pos": int(rng["state"]["pos"]),
            "rng.has_gauss": int(rng["has_gauss"]),
            "rng.gauss": float(rng["gauss"]),
        }
        if hasattr(self.es, "timer"):
            state[_PREFIX + "timer.elapsed"] = float(self.es.timer.elapsed)
        es = self.es
        for name in _ES_ATTRS:
            _put(state, _PREFIX + name, getattr(es, name, None))
        for part in _PARTS:
            obj = _resolve(es, part)
            for name, value in vars(obj).items():
                if f"{part}.{name}" not in _CACHE_KEYS:
                    _put(state, f"{_PREFIX}{part}.{name}", value)
        state[_PREFIX + "sp.weights[]"] = np.array(es.sp.weights, dtype=np.float64)
        for name in _PENDING:
            state[_PREFIX + name + "[[]]"] = np.array(getattr(es, name), dtype=np.float64).reshape(-1, self.dim)
        mirrors = getattr(es, "_indices_of_selective_mirrors", None)
        if mirrors is not None:
            state[_PREFIX + "_indices_of_selective_mirrors[]"] = np.array(list(mirrors), dtype=np.float64)
        return state

    @classmethod
    def _from_state(cls, state: State) -> "CMAES":
        from cma.utilities.utils import ElapsedWCTime

        opt = cls.__new__(cls)
        config = cls.Config.model_validate(json.loads(state["config"]))
        opt._build(np.asarray(state["x0"]), config, int(state["cma_seed"]))
        opt._random.set_state({
            "bit_generator": "MT19937",
            "state": {"key": np.asarray(state["rng.key"], dtype=np.uint32), "pos": int(state["rng.pos"])},
            "has_gauss": int(state["rng.has_gauss"]),
            "gauss": float(state["rng.gauss"]),
        })
        es = opt.es
        for key, value in state.items():
            if not key.startswith(_PREFIX) or key in (_PREFIX + "sp.weights[]", _PREFIX + "timer.elapsed"):
                continue
            path, _, name = key[len(_PREFIX):].rpartition(".")
            obj = _resolve(es, path) if path else es
            if name.endswith("[[]]"):  # a list of (d,) vectors, see _PENDING
                setattr(obj, name[:-4], [np.array(row, dtype=np.float64) for row in np.asarray(value).reshape(-1, opt.dim)])
            elif name == "_indices_of_selective_mirrors[]":
                setattr(obj, name[:-2], [int(i) for i in np.atleast_1d(value)])
            elif name.endswith("[]"):  # a list of numbers, see _put
                setattr(obj, name[:-2], [float(v) for v in np.atleast_1d(value)])
            else:
                setattr(obj, name, _like(getattr(obj, name, None), value))
        es.sp.weights[:] = [float(w) for w in state[_PREFIX + "sp.weights[]"]]
        es._updateBDfromSM(es.sm)  # re-alias es.B/C/D to the restored sampler's
        if _PREFIX + "dC" in state:
            es.dC = np.array(state[_PREFIX + "dC"], dtype=np.float64)
        if _PREFIX + "timer.elapsed" in state:
            es.timer = ElapsedWCTime(time_offset=float(state[_PREFIX + "timer.elapsed"])).pause()
        return opt


# -- plain-data helpers for pycma's objects ----------------------------------------------
def _resolve(obj: Any, path: str) -> Any:
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def _put(state: State, key: str, value: Any) -> None:
    """Store ``value`` if it is plain numeric data: an array, a number, or a list of
    numbers (stored as a float array under ``key + "[]"``). Anything else (None,
    callables, caches, options) is not state and is skipped."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "biuf":  # the memory layout kept (eigh's B is Fortran-ordered, and
            state[key] = value.copy(order="K")  # BLAS rounds a product by layout); .npz keeps it too
    elif isinstance(value, (bool, int, float, np.number, np.bool_)):
        state[key] = value.item() if isinstance(value, np.generic) else value
    elif isinstance(value, list) and all(
        isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in value
    ):
        state[key + "[]"] = np.array(value, dtype=np.float64)


def _like(current: Any, value: Any) -> Any:
    """A saved value in the type of the attribute it replaces (arrays keep their
    dtype and shape, 0-d included; lists come back from ``key[]`` arrays)."""
    if isinstance(current, np.ndarray):
        return np.array(value, dtype=current.dtype).reshape(np.shape(value))
    if isinstance(value, np.ndarray) and value.ndim >= 1:
        return value.copy()
    return value
