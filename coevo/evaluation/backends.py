"""Evaluation backends: where ``coevo train --backend NAME`` runs its episodes.

- ``process``: ``LocalEvaluator``, the Gymnasium environment on worker processes;
- ``batch``: ``coevo.evaluation.batch_pool.BatchPool``, batched simulation on worker
  processes, each a one-thread ``BatchEvaluator`` (the default);
- ``batch-threads``: ``coevo.evaluation.batch.BatchEvaluator``, one batch on threads of
  this process (one process's memory; slower on several cores: it steps in lockstep);
- ``ray``: ``RayEvaluator``, chunks of the population on Ray actors, locally or on a
  cluster (``address``); needs the ``ray`` extra.

Every backend gives the same results for the same jobs (``coevo.evaluation.contract``
holds the interface and the one rule for ``workers=0``: one per usable CPU). This
registry is the only place that knows the backends; each factory imports its
evaluator when called, so importing this module stays cheap.
"""

from __future__ import annotations

import functools
import importlib.util

from coevo.errors import ArgumentError
from coevo.evaluation.contract import Evaluator, worker_count
from coevo.registry import Registry

BACKENDS: Registry = Registry("backend")


class BackendUnavailable(ImportError):
    """A backend's optional dependency (or module) is missing; the message says what to do."""


@BACKENDS("process", "Worker processes on this machine (workers: processes, 0 = one per core).")
def _process(workers: int, address: str | None) -> Evaluator:
    from coevo.evaluation.pool import LocalEvaluator

    return LocalEvaluator(worker_count(workers))


BATCH_NEEDS = ("numba", "llvmlite")
"""What the batch backend imports beyond coevo's other dependencies (its compiled bookkeeping)."""


def _unavailable(exc: ModuleNotFoundError) -> BackendUnavailable:
    """What to say when the batch path cannot be imported (re-raises anything else)."""
    if exc.name in BATCH_NEEDS:  # coevo installed before numba became a dependency
        return BackendUnavailable(
            f"the batch backend needs {exc.name} (a dependency of coevo): reinstall coevo "
            f"(pip install -e .) or pip install {exc.name}; --backend process runs without it"
        )
    if exc.name != "coevo.evaluation.batch":
        raise exc
    return BackendUnavailable("the batch backend is not available in this version of coevo (no coevo.evaluation.batch)")


def _import_batch():
    """``coevo.evaluation.batch``, or ``BackendUnavailable`` saying what is missing."""
    try:
        from coevo.evaluation import batch
    except ModuleNotFoundError as exc:
        raise _unavailable(exc) from None
    return batch


@BACKENDS("batch", "Batched simulation with mujoco.batch on worker processes (workers: processes, 0 = one per core).")
def _batch(workers: int, address: str | None) -> Evaluator:
    from coevo.evaluation.batch_pool import BatchPool

    try:  # the workers import the batch path (numba and all); with 1 process, this one does
        pool = BatchPool(worker_count(workers))
        pool.start()
    except ModuleNotFoundError as exc:
        raise _unavailable(exc) from None
    return pool


@BACKENDS("batch-threads", "One mujoco.batch on threads of this process (workers: threads, 0 = one per core).")
def _batch_threads(workers: int, address: str | None) -> Evaluator:
    return _import_batch().BatchEvaluator(worker_count(workers))


@BACKENDS("ray", "Ray actors, each with its own evaluator (workers: actors, 0 = one per CPU of the cluster).")
def _ray(workers: int, address: str | None) -> Evaluator:
    from coevo.evaluation.ray_backend import RayEvaluator

    inner = functools.partial(make_evaluator, ray_inner())  # made in each actor, by this registry
    try:
        return RayEvaluator(address=address, num_actors=workers or None, inner=inner)
    except ImportError as exc:
        if exc.name != "ray":
            raise
        raise BackendUnavailable(str(exc)) from None


def ray_inner() -> str:
    """The backend each Ray actor runs: ``batch-threads`` when the batch path and what it
    needs (``BATCH_NEEDS``) are installed here, else ``process``."""
    return "batch-threads" if all(_installed(m) for m in ("coevo.evaluation.batch", *BATCH_NEEDS)) else "process"


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ValueError:  # sys.modules[module] is None: import blocked
        return False


def make_evaluator(backend: str, workers: int = 0, address: str | None = None) -> Evaluator:
    """The evaluator of a backend (``BACKENDS`` names them).

    Args:
        backend: ``"process"``, ``"batch"``, ``"batch-threads"`` or ``"ray"``.
        workers: processes, threads or actors (the backend's unit); 0: one per core
            (for ``ray``, per CPU of the cluster).
        address: ``ray`` only: the cluster to join; None starts a local Ray instance.

    Raises:
        UnknownNameError (a ``ValueError``): an unknown backend, listing the known ones.
        ValueError: negative ``workers``, or ``address`` with a backend other than ``ray``.
        BackendUnavailable (an ``ImportError``): the backend's dependency is missing.
    """
    factory = BACKENDS.get(backend)
    if workers < 0:
        raise ArgumentError("workers", f"must be >= 0 (got {workers})")
    if address is not None and backend != "ray":
        raise ArgumentError("address", f"is for the ray backend (got backend {backend})")
    return factory(workers, address)
