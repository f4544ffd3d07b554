"""Run many episodes, in this process or on a pool of worker processes.

The order of results is the order of jobs, and each episode depends only on its
job (morphology, weights, terrain, seed, settings), so the same jobs give the same
results whatever the number of workers.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Sequence

from coevo.procs import dies_with
from coevo.evaluation.contract import RETRIES, EpisodeResult, Job, WorkersDied, invalid_model_result


def run_job(job: Job) -> EpisodeResult:
    """The reference path: the Gymnasium environment (``rollout``); a body MuJoCo cannot
    compile gives ``invalid_model_result()``."""
    from coevo.evaluation.rollout import rollout

    try:
        return rollout(
            job.morphology, job.weights, job.terrain, seed=job.seed, env_kwargs=job.settings, max_steps=job.max_steps,
            xml_file=job.xml_file,
        )
    except ValueError as exc:
        if not str(exc).startswith("Error:"):  # MuJoCo compiler errors; anything else is a bug
            raise
        return invalid_model_result()


@contextlib.contextmanager
def sigint_held():
    """Ctrl-C waits while this thread spawns workers. A child inherits the signal mask
    of the thread that starts it, so SIGINT is blocked here: one that reaches a worker
    during its start-up waits and is then dropped (``ignore_sigint``) instead of being a
    KeyboardInterrupt traceback. On the main thread, this process's own Ctrl-C is
    deferred to the end of the block too, so that a worker is never left half started
    (its start-up data unsent: an ``EOFError`` traceback in the worker)."""
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()  # started inside the block, it would unblock SIGINT (bpo-33613)
    main = threading.current_thread() is threading.main_thread()
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum)) if main else None
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        if main:
            signal.signal(signal.SIGINT, previous)
            if caught and callable(previous):
                previous(signal.SIGINT, None)  # coevo.cli.signals' handler, or Python's KeyboardInterrupt
            elif caught and previous == signal.SIG_DFL:
                os.kill(os.getpid(), signal.SIGINT)


def ignore_sigint() -> None:
    """In a worker: Ctrl-C is the command's to handle (``coevo.cli.signals``); one that
    came while it started (``sigint_held``) is dropped."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def die_with_parent(parent_pid: int | None) -> None:
    """In a worker process: be killed (SIGKILL) when the process that started it ends,
    however it ends (Linux ``prctl(PR_SET_PDEATHSIG)``), and end now if it has already
    gone (it may die before this runs). ``None``: the worker was started from a thread
    other than the main one, whose end would fire the signal too early: nothing is set."""
    if parent_pid is not None:
        dies_with(parent_pid)()


def parent_token() -> int | None:
    """What a worker passes to `die_with_parent`: this process's pid when called from
    the main thread (the thread whose end the kernel watches), else None."""
    return os.getpid() if threading.current_thread() is threading.main_thread() else None


def _init_worker(parent_pid: int | None = None) -> None:
    """Die with the parent (`die_with_parent`); one BLAS thread per worker: the
    parallelism is across processes. (numpy is imported by then, so setting
    ``OMP_NUM_THREADS`` here would have no effect.) The installed plugins are
    imported, so their members run here as in the parent."""
    die_with_parent(parent_pid)
    ignore_sigint()
    from threadpoolctl import threadpool_limits

    from coevo.plugins import load_plugins

    threadpool_limits(limits=1, user_api="blas")
    load_plugins()


class LocalEvaluator:
    """Episodes on ``workers`` processes (1: in this process, no pool).

    Worker processes are started with ``spawn`` (the run loop may hold threads,
    e.g. the progress display, which ``fork`` would copy mid-lock).
    """

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1 (got {workers})")
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def map(self, jobs: Sequence[Job]) -> list[EpisodeResult]:
        if not jobs:
            return []
        if self.workers == 1:
            return [run_job(j) for j in jobs]
        for attempt in range(RETRIES + 1):
            if self._pool is None:
                self._pool = ProcessPoolExecutor(
                    max_workers=self.workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                    initargs=(parent_token(),),
                )
            try:
                with sigint_held():  # Executor.map submits every job now, which spawns the workers
                    results = self._pool.map(run_job, jobs, chunksize=1)
                return list(results)
            except BrokenProcessPool as exc:  # a worker died (killed, out of memory): a fresh pool, every job again
                self.close()
                if attempt == RETRIES:
                    raise WorkersDied(f"an evaluation worker died {RETRIES + 1} times on the same jobs") from exc
        raise AssertionError("unreachable")

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> "LocalEvaluator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
