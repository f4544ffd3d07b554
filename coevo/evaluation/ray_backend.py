"""Episodes on Ray actors: ``coevo train --backend ray [--address ADDR]``.

``RayEvaluator`` is an ``Evaluator`` (``coevo.evaluation.contract``). Each Ray actor
holds its own inner evaluator, made in the actor by ``inner(threads)`` (the backend
registry passes its ``batch-threads`` factory when the batch path is installed,
else its ``process`` one; this module knows no backend). ``map`` cuts the jobs
into contiguous chunks, hands each idle actor the next chunk and puts the results
back in job order. An episode depends only on its job, so the results do not
depend on which actor ran which chunk, nor on how many actors there are.

Faults: when an actor dies (killed, its process crashed, its node lost) its chunk
goes to a fresh actor that replaces it; a chunk that has failed on ``max_retries + 1``
actors ends ``map`` with a ``RuntimeError``. An exception raised by the episode code
itself (a bug, a bad job) is not retried: ``map`` raises it.

Ray: without ``address`` the first ``map`` starts a local Ray instance
(``ray.init(num_cpus=..., include_dashboard=False, log_to_driver=False)``) and
``close`` shuts it down (and ``coevo.evaluation.ray_reaper`` takes it down within
seconds if this process is killed, SIGKILL included); with ``address`` it joins that cluster and ``close`` only
disconnects. A process already connected to Ray uses that connection and leaves it
open. Ray is imported when a ``RayEvaluator`` is made, never at module import; it
is an optional extra (``pip install "coevo[ray]"``).
"""

from __future__ import annotations

import logging
import os
import socket
from collections import deque
from typing import Any, Callable, Sequence

from coevo.evaluation.contract import RETRIES, EpisodeResult, Evaluator, Job, WorkersDied

INSTALL_HINT = 'the ray backend needs Ray: pip install "coevo[ray]"'


def import_ray():
    """The ``ray`` module, or an ``ImportError`` that says how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(INSTALL_HINT, name="ray") from exc
    return ray


def private_local_token() -> Callable[[], None]:
    """Before starting a local Ray instance: with token authentication (Ray's default
    from 2.61) and no token configured (``RAY_AUTH_TOKEN``, ``RAY_AUTH_TOKEN_PATH`` or
    ``~/.ray/auth_token``), Ray would generate one and write it to ``~/.ray/auth_token``;
    instead the instance gets a token of its own in ``RAY_AUTH_TOKEN``, which its
    processes inherit, and nothing is written. Returns the function that takes it back
    (after ``ray.shutdown``)."""
    import secrets
    from pathlib import Path

    configured = os.environ.get("RAY_AUTH_TOKEN") or os.environ.get("RAY_AUTH_TOKEN_PATH") or \
        (Path.home() / ".ray" / "auth_token").is_file()
    if configured or os.environ.get("RAY_AUTH_MODE", "").lower() == "disabled":
        return lambda: None
    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    return lambda: os.environ.pop("RAY_AUTH_TOKEN", None)


def split_contiguous(n: int, k: int) -> list[range]:
    """``range(n)`` cut into ``min(k, n)`` contiguous chunks, in order; sizes differ
    by at most one, the larger ones first (``n = 0``: no chunks)."""
    if k < 1:
        raise ValueError(f"k must be >= 1 (got {k})")
    k = min(k, n)
    size, extra = divmod(n, k) if k else (0, 0)
    out, start = [], 0
    for c in range(k):
        stop = start + size + (c < extra)
        out.append(range(start, stop))
        start = stop
    return out


def _reference(threads: int) -> Evaluator:
    """The default inner evaluator: the reference path on ``threads`` processes."""
    from coevo.evaluation.pool import LocalEvaluator

    return LocalEvaluator(threads)


class EpisodeActor:
    """The body of one Ray actor: its own inner evaluator, built on the first chunk."""

    def __init__(self, inner: Callable[[int], Evaluator], threads: int) -> None:
        self.inner, self.threads = inner, threads
        self._evaluator: Evaluator | None = None

    def map(self, jobs: list) -> list:
        if self._evaluator is None:
            from coevo.plugins import load_plugins

            load_plugins()  # this node's installed plugins, before any job names their members
            self._evaluator = self.inner(self.threads)
        return self._evaluator.map(jobs)

    def pid(self) -> int:
        return os.getpid()


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A ``host:port`` address must accept a TCP connection (Ray itself would retry
    for minutes before failing); ``auto``, ``ray://`` and other forms are left to Ray."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or "/" in address or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ValueError(f"Ray address {address}: no cluster answers there ({exc})") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else "(no message)"


class RayEvaluator:
    """Episodes on ``num_actors`` Ray actors, each with its own inner evaluator.

    Args:
        address: a running cluster to join (``host:port`` of its head, ``auto``,
            ``ray://host:port``); None: start a local Ray instance on first use.
        num_actors: actors to run; None: one per ``threads`` CPUs of the cluster.
        inner: makes each actor's evaluator from ``threads`` (a picklable callable,
            e.g. a registry factory); None: ``LocalEvaluator``, the reference path.
        threads: CPUs each actor reserves and passes to its inner evaluator.
        chunks_per_actor: chunks per actor and ``map`` (more than 1 balances uneven
            episodes: an actor that finishes early takes the next chunk).
        max_retries: times one chunk may be sent to a fresh actor after its actor died
            (``contract.RETRIES``, every backend's policy).
        num_cpus: CPUs of a local instance; None: ``num_actors * threads`` if
            ``num_actors`` is given, else Ray's count of this machine's CPUs.
        on_dispatch: called with the actor handles just given a chunk, after each
            round of sending (a monitoring and fault-injection hook: the tests kill
            actors from it).

    Attributes:
        restarts: actors replaced after dying, over the evaluator's life.
    """

    def __init__(
        self,
        address: str | None = None,
        num_actors: int | None = None,
        inner: Callable[[int], Evaluator] | None = None,
        *,
        threads: int = 1,
        chunks_per_actor: int = 1,
        max_retries: int = RETRIES,
        num_cpus: int | None = None,
        on_dispatch: Callable[[Sequence[Any]], None] | None = None,
    ) -> None:
        self._ray = import_ray()
        if num_actors is not None and num_actors < 1:
            raise ValueError(f"num_actors must be >= 1 (got {num_actors})")
        for name, v, lo in (("threads", threads, 1), ("chunks_per_actor", chunks_per_actor, 1), ("max_retries", max_retries, 0)):
            if v < lo:
                raise ValueError(f"{name} must be >= {lo} (got {v})")
        if address is not None:
            _check_reachable(address)
        self.address = address
        self.num_actors = num_actors
        self.inner = inner or _reference
        self.threads = threads
        self.chunks_per_actor = chunks_per_actor
        self.max_retries = max_retries
        self.num_cpus = num_cpus
        self.on_dispatch = on_dispatch
        self.restarts = 0
        self._actors: list[Any] = []
        self._actor_cls = None
        self._shutdown_on_close = False
        self._untoken: Callable[[], None] = lambda: None  # private_local_token's undo
        self._reaper = None  # coevo.evaluation.ray_reaper.Reaper of a local instance
        e = self._ray.exceptions
        # an actor (or its worker, or its node) is gone; the episode code did not fail
        self._actor_errors = tuple(
            getattr(e, n) for n in ("RayActorError", "WorkerCrashedError", "NodeDiedError", "ObjectLostError") if hasattr(e, n)
        )

    # ------------------------------------------------------------------ actors

    @property
    def actors(self) -> list[Any]:
        """The live actor handles (empty before the first ``map``)."""
        return list(self._actors)

    def start(self) -> None:
        """Connect to (or start) Ray and create the actors; ``map`` calls it."""
        if self._actors:
            return
        ray = self._ray
        if not ray.is_initialized():
            common = dict(log_to_driver=False, logging_level=logging.WARNING)
            if self.address is None:
                cpus = self.num_cpus or (self.num_actors * self.threads if self.num_actors else None)
                self._untoken = private_local_token()  # no ~/.ray/auth_token written
                from coevo.evaluation.ray_reaper import Reaper

                self._reaper = Reaper()  # the instance dies with this process, even on SIGKILL
                self._reaper.start()
                try:
                    ray.init(num_cpus=cpus, include_dashboard=False, **common)
                except BaseException:
                    self._reaper.stop()
                    self._reaper = None
                    raise
                self._reaper.watch_new_children()
            else:
                ray.init(address=self.address, **common)
            self._shutdown_on_close = True
        total = int(ray.cluster_resources().get("CPU", 0))
        n = self.num_actors or max(1, total // self.threads)
        if n * self.threads > total:
            self._disconnect()
            raise ValueError(
                f"the Ray cluster has {total} CPUs; {n} actors of {self.threads} thread(s) need {n * self.threads}"
            )
        self._actor_cls = ray.remote(EpisodeActor).options(num_cpus=self.threads, max_restarts=0)
        self._actors = [self._new_actor() for _ in range(n)]

    def _new_actor(self):
        return self._actor_cls.remote(self.inner, self.threads)

    def _replace(self, slot: int) -> None:
        try:
            self._ray.kill(self._actors[slot], no_restart=True)
        except Exception:  # already gone
            pass
        self._actors[slot] = self._new_actor()
        self.restarts += 1

    # ------------------------------------------------------------------ the interface

    def map(self, jobs: Sequence[Job]) -> list[EpisodeResult]:
        """One result per job, in job order."""
        if not jobs:
            return []
        self.start()
        ray = self._ray
        chunks = split_contiguous(len(jobs), len(self._actors) * self.chunks_per_actor)
        results: list[list | None] = [None] * len(chunks)
        failures = [0] * len(chunks)
        todo = deque(range(len(chunks)))
        idle = deque(range(len(self._actors)))
        running: dict[Any, tuple[int, int]] = {}  # result ref -> (chunk, actor slot)
        while todo or running:
            sent = []
            while todo and idle:
                c, slot = todo.popleft(), idle.popleft()
                ref = self._actors[slot].map.remote([jobs[i] for i in chunks[c]])
                running[ref] = (c, slot)
                sent.append(self._actors[slot])
            if sent and self.on_dispatch is not None:
                self.on_dispatch(sent)
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                c, slot = running.pop(ref)
                try:
                    results[c] = ray.get(ref)
                except self._actor_errors as exc:
                    failures[c] += 1
                    self._replace(slot)  # also when giving up: the evaluator stays usable
                    if failures[c] > self.max_retries:
                        r = chunks[c]
                        raise WorkersDied(
                            f"ray backend: jobs {r.start}..{r.stop - 1} failed on {failures[c]} actors in a row "
                            f"(max_retries={self.max_retries}); last error: {type(exc).__name__}: {_first_line(exc)}"
                        ) from exc
                    todo.appendleft(c)
                idle.append(slot)
        out = [r for chunk in results for r in chunk]
        if len(out) != len(jobs):
            raise RuntimeError(f"ray backend: {len(out)} results for {len(jobs)} jobs")
        return out

    def close(self) -> None:
        """Kill the actors; shut down the local instance (or the connection) if this
        evaluator made it. Safe to call twice."""
        for a in self._actors:
            try:
                self._ray.kill(a, no_restart=True)
            except Exception:
                pass
        self._actors = []
        self._disconnect()

    def _disconnect(self) -> None:
        if self._shutdown_on_close:
            self._ray.shutdown()
            self._shutdown_on_close = False
            self._untoken()
        if self._reaper is not None:
            self._reaper.stop()
            self._reaper = None

    def __enter__(self) -> "RayEvaluator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
