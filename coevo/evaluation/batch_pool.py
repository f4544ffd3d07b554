"""Batched simulation on worker processes: ``coevo train --backend batch``.

``BatchPool`` has ``BatchEvaluator``'s interface (``map(jobs)`` gives one
``EpisodeResult`` per job, in job order; ``close()``) and its results, bit for
bit: each of ``processes`` worker processes holds a one-thread
``BatchEvaluator`` (its own model cache), and ``map`` deals the jobs out to them
round-robin (job k to worker k mod processes, so a generation's terrains mix in
every worker), each worker runs its share as one ``map``, and the results are put
back in job order. An episode depends only on its job, so neither the number of
workers nor which worker ran a job changes a result.

Why processes and not the batch's own threads: a ``Batch`` on several threads
steps in lockstep (every running simulation one control step, then the Python
bookkeeping while its threads wait), so an odd population leaves a thread idle on
every step and the serial Python between steps idles all but one core; worker
processes each step their share on one thread, free-running, and build their
models in parallel too. Measured on the 2-core machine of the README's Speed
section: 0.95-0.99 of the rate of raw ``mj_step`` in 2 processes at once, against
0.84-0.87 for one batch on 2 threads (``benchmarks/throughput.py``).

Workers are started with ``spawn`` on the first ``map`` (the caller may hold
threads, which ``fork`` would copy mid-lock), ignore Ctrl-C (the caller decides
when to stop) and exit when the caller's end of their pipe closes. A worker that
dies (killed, out of memory) is replaced and its share run again on the new one;
a share that kills two workers ends ``map`` with a ``RuntimeError``. An exception
raised by the episode code (a bad job) is raised by ``map`` as it was raised.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import signal
import traceback
from typing import Any, Sequence

from coevo.evaluation.pool import Job, default_threads

RETRIES = 1
"""How many times a share whose worker died is run again on a fresh worker."""


def _try_send(conn: Any, msg: Any) -> bool:
    try:
        conn.send(msg)
        return True
    except OSError:  # the caller is gone, or gave up on this worker
        return False


def _clear(ev: Any) -> None:
    """Drop a ``BatchEvaluator``'s cached models and this process's spawn geometry."""
    from coevo import physics

    ev.close()
    physics._geometry.cache_clear()


def _serve(conn: Any, cache_size: int) -> None:
    """A worker's loop: first ``("ok", None)`` once it has imported the batch path
    (or ``("error", exc, text)`` if it cannot, e.g. numba missing); then
    ``("map", jobs)`` -> ``("ok", results)`` or ``("error", exc, text)``;
    ``("clear",)`` drops its caches; ``None`` or a closed pipe ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from coevo.evaluation.batch import BatchEvaluator

        ev = BatchEvaluator(1, cache_size=cache_size)
    except Exception as exc:
        _try_send(conn, ("error", exc, traceback.format_exc()))
        return
    if not _try_send(conn, ("ok", None)):
        return
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):  # the caller is gone
            return
        if msg is None:
            return
        try:
            if msg[0] == "map":
                reply: tuple = ("ok", ev.map(msg[1]))
            elif msg[0] == "clear":
                _clear(ev)
                reply = ("ok", None)
            else:
                raise ValueError(f"unknown command {msg[0]!r}")
        except Exception as exc:  # the episode code's own error: the caller raises it
            text = traceback.format_exc()
            try:  # the caller must be able to unpickle it too
                pickle.loads(pickle.dumps(exc))
            except Exception:
                exc = RuntimeError(f"{type(exc).__name__}: {exc}")
            reply = ("error", exc, text)
        try:
            conn.send(reply)
        except OSError:  # the caller is gone (killed mid-map)
            return
        except Exception as exc:  # a reply that does not pickle: its text
            if not _try_send(conn, ("error", RuntimeError(f"{type(exc).__name__}: {exc}"), str(reply[-1]))):
                return


class _Worker:
    def __init__(self, ctx: Any, cache_size: int) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child, cache_size), daemon=True, name="coevo-batch-worker")
        before = os.environ.get("OMP_NUM_THREADS")
        os.environ.setdefault("OMP_NUM_THREADS", "1")  # the worker's (spawn copies the environment): one BLAS thread
        try:
            self.proc.start()
        except BaseException:
            self.conn.close()
            raise
        finally:  # this process's own environment is left as it was
            if before is None:
                del os.environ["OMP_NUM_THREADS"]
            child.close()  # only the worker holds that end: its death is an EOF here

    def send(self, msg: Any) -> bool:
        return _try_send(self.conn, msg)

    def ready(self) -> None:
        """Wait for the worker's first message: it has imported the batch path."""
        reply = self.recv()
        if reply is None:
            hint = ("; a script that evaluates on worker processes must guard its top level with "
                    "if __name__ == '__main__': (spawned workers import it)") if self.proc.exitcode == 1 else ""
            raise RuntimeError(f"an evaluation worker died while starting (exit code {self.proc.exitcode}){hint}")
        _raise_error(reply)

    def recv(self) -> tuple | None:
        """The reply, or None if the worker died."""
        try:
            return self.conn.recv()
        except (EOFError, ConnectionResetError, OSError):
            self.proc.join(timeout=5)
            return None

    def stop(self, timeout: float = 5.0) -> None:
        """Ask the worker to end (if it was not asked already), then wait; terminate it after ``timeout``."""
        if not self.conn.closed:
            self.send(None)
            self.conn.close()
        self.proc.join(timeout)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join()


class BatchPool:
    """Episodes on ``processes`` worker processes, each a one-thread ``BatchEvaluator``
    (module docstring); 1: one ``BatchEvaluator`` in this process, no workers.

    Args:
        processes: worker processes; 0 for one per CPU of this process.
        cache_size: compiled models each worker keeps between ``map`` calls.
    """

    def __init__(self, processes: int = 0, *, cache_size: int = 32) -> None:
        if processes < 0:
            raise ValueError(f"processes must be >= 0 (got {processes})")
        self.processes = int(processes) or default_threads()
        self.cache_size = int(cache_size)
        self._local = None
        if self.processes == 1:
            from coevo.evaluation.batch import BatchEvaluator

            self._local = BatchEvaluator(1, cache_size=cache_size)
        self._workers: list[_Worker] = []
        self._ctx = mp.get_context("spawn")

    @property
    def threads(self) -> int:
        """Simulation threads in all (one per worker)."""
        return self.processes

    def pids(self) -> list[int]:
        """The worker processes' ids (started ones)."""
        return [w.proc.pid for w in self._workers]

    def map(self, jobs: Sequence[Job]) -> list:
        """One ``EpisodeResult`` per job, in job order."""
        if self._local is not None:
            return self._local.map(jobs)
        jobs = list(jobs)
        if not jobs:
            return []
        k = min(self.processes, len(jobs))
        self.start(k)
        shares = [jobs[w::k] for w in range(k)]
        replies = self._run([("map", share) for share in shares])
        results: list = [None] * len(jobs)
        for w, reply in enumerate(replies):
            results[w::k] = reply
        return results

    def clear(self) -> None:
        """Drop every worker's cached models and spawn geometry (as fresh workers start)."""
        if self._local is not None:
            _clear(self._local)
        elif self._workers:
            self._run([("clear",)] * len(self._workers))

    def close(self) -> None:
        """Stop the workers (the pool stays usable: the next ``map`` starts new ones)."""
        workers, self._workers = self._workers, []
        for w in workers:  # all asked first, so that they end together
            w.send(None)
            w.conn.close()
        for w in workers:
            w.stop()
        if self._local is not None:
            self._local.close()

    def __enter__(self) -> "BatchPool":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ workers

    def start(self, k: int | None = None) -> None:
        """Start ``k`` workers (default: all) and wait until they have imported the batch
        path; raises what a worker raised doing so (``ModuleNotFoundError`` for a
        missing numba). ``map`` starts the workers it needs itself."""
        if self._local is not None:
            return
        k = self.processes if k is None else k
        try:
            new = []
            while len(self._workers) < k:
                new.append(_Worker(self._ctx, self.cache_size))
                self._workers.append(new[-1])
            for w in new:  # started together, waited for in turn
                w.ready()
        except BaseException:
            self._discard()
            raise

    def _run(self, messages: list[tuple]) -> list:
        """Send ``messages[w]`` to worker w and gather the replies; raise the first
        episode error (after every reply is in, so the pool stays usable). Anything
        else that interrupts the gathering (Ctrl-C, a worker that died twice) leaves
        replies on their way: those workers are discarded, the next map starts new ones."""
        try:
            replies = self._gather(messages)
        except BaseException:
            self._discard()
            raise
        for reply in replies:
            _raise_error(reply)
        return [reply[1] for reply in replies]

    def _discard(self) -> None:
        """Stop the workers at once, whatever they are doing."""
        workers, self._workers = self._workers, []
        for w in workers:
            w.conn.close()
            w.proc.terminate()
        for w in workers:
            w.proc.join(timeout=5)

    def _gather(self, messages: list[tuple]) -> list:
        """Send ``messages[w]`` to worker w, gather the replies; replace dead workers
        and run their message again (``RETRIES``)."""
        attempts = [0] * len(messages)
        pending = list(range(len(messages)))
        replies: list = [None] * len(messages)
        while pending:
            for w in pending:
                self._workers[w].send(messages[w])
            died = []
            for w in pending:
                reply = self._workers[w].recv()
                if reply is None:
                    died.append(w)
                else:
                    replies[w] = reply
            for w in died:
                code = self._workers[w].proc.exitcode
                attempts[w] += 1
                if attempts[w] > RETRIES:
                    raise RuntimeError(
                        f"an evaluation worker died {attempts[w]} times on the same jobs (last exit code {code})"
                    )
                self._workers[w].stop(timeout=1)
                self._workers[w] = _Worker(self._ctx, self.cache_size)
                self._workers[w].ready()
            pending = died
        return replies


def _raise_error(reply: tuple) -> None:
    """Raise the exception of an ``("error", exc, text)`` reply, with the worker's traceback as a note."""
    if reply[0] == "error":
        exc = reply[1]
        exc.add_note(f"in an evaluation worker:\n{reply[2]}")
        raise exc
