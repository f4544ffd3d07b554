"""Batched simulation on worker processes: ``coevo train --backend batch``.

``BatchPool`` is an ``Evaluator`` (``coevo.evaluation.contract``: ``map(jobs)`` gives one
``EpisodeResult`` per job, in job order; ``close()``) with ``BatchEvaluator``'s results, bit for
bit: each of ``processes`` worker processes holds a one-thread
``BatchEvaluator`` (its own model cache), and ``map`` deals the jobs out to them
round-robin (job k to worker k mod processes, so a generation's terrains mix in
every worker), each worker runs its share as one ``map``, and the results are put
back in job order. An episode depends only on its job, so neither the number of
workers nor which worker ran a job changes a result.

Work stealing: episodes end at different steps (the study's terminations), so
one worker's share may end long before another's. A worker out of work then asks
the busiest for episodes; between two control steps that one gives away every
other running episode (its ``MjData`` state row and bookkeeping, ``BatchEvaluator``'s
``Handoff``), and the idle worker builds their models and continues them, bit
for bit (``_Map``). What it gains is measured by ``benchmarks/throughput.py``
(docs/performance.md).

Why processes and not the batch's own threads: a ``Batch`` on several threads
steps in lockstep (every running simulation one control step, then the Python
bookkeeping while its threads wait), so an odd population leaves a thread idle on
every step and the serial Python between steps idles all but one core; worker
processes each step their share on one thread, free-running, and build their
models in parallel too (``benchmarks/throughput.py`` compares the two;
docs/performance.md).

Workers are started with ``spawn`` on the first ``map`` (the caller may hold
threads, which ``fork`` would copy mid-lock), ignore Ctrl-C (the caller decides
when to stop) and exit when the caller's end of their pipe closes. A worker that
dies (killed, out of memory) is replaced and the jobs it had neither finished nor
given away run again on the new one, from their start; jobs that kill two workers
end ``map`` with a ``RuntimeError``. An exception
raised by the episode code (a bad job) is raised by ``map`` as it was raised.
"""

from __future__ import annotations

import multiprocessing as mp
from multiprocessing import connection as mp_connection
import os
import pickle
import signal
import traceback
from typing import Any, Sequence

from coevo.evaluation.contract import RETRIES, Job, worker_count
from coevo.evaluation.pool import die_with_parent, parent_token

STOP = ("stop",)
"""The message that ends a worker (as does a closed pipe)."""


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
    physics._geometry.clear()


POLL_EVERY = 4
"""A worker looks for a request for episodes every this many control steps (a
``poll`` is ~4 µs; a control step of one simulation ~250 µs)."""


class _Handoff:
    """A worker's side of work stealing (``batch.Handoff``): during a task the caller
    may send ``("steal",)``; the worker answers ``("moved", [(tag, state), ...])``
    as soon as it has episodes to give (its running batch may have none yet: one
    episode left, none with ``MIN_LEFT`` steps, a persistent batch; then it tries
    again every control step, and a batch later in the task may give them), and
    not at all if its task ends first (the caller counts the request void then)."""

    def __init__(self, conn: Any) -> None:
        self.conn = conn
        self.pending = False  # a request not answered yet
        self.steps = 0

    def new_task(self) -> None:
        """A request from an earlier task is void (the caller saw that task end)."""
        self.pending, self.steps = False, 0

    def asked(self) -> bool:
        self.steps += 1
        if self.pending or self.steps % POLL_EVERY or not self.conn.poll():
            return self.pending
        msg = self.conn.recv()  # EOFError if the caller is gone: the map ends, then the worker
        if msg != ("steal",):
            raise RuntimeError(f"an evaluation worker got {msg!r} during a map")
        self.pending = True
        return True

    def give(self, episodes: list) -> None:
        if episodes:
            self.conn.send(("moved", episodes))
            self.pending = False


def _serve(conn: Any, cache_size: int, steal: bool = True, parent: int | None = None) -> None:
    """A worker's loop: first ``("ok", None)`` once it has imported the batch path
    (or ``("error", exc, text)`` if it cannot, e.g. numba missing); then
    ``("map", jobs)`` or ``("resume", [(job, state), ...])`` -> ``("ok", results)``
    (``MOVED`` for episodes given away) or ``("error", exc, text)``, answering
    ``("steal",)`` meanwhile (``_Handoff``; not with ``steal`` False); ``("clear",)``
    drops its caches; a ``("steal",)`` that comes after its task has ended is
    dropped; ``STOP`` or a closed pipe ends it."""
    die_with_parent(parent)  # no worker outlives the process that started it
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from coevo.evaluation.batch import BatchEvaluator

        ev = BatchEvaluator(1, cache_size=cache_size)
    except Exception as exc:
        _try_send(conn, ("error", exc, traceback.format_exc()))
        return
    if not _try_send(conn, ("ok", None)):
        return
    handoff = _Handoff(conn) if steal else None
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):  # the caller is gone
            return
        if msg == STOP:
            return
        if msg == ("steal",):  # asked after this worker's map had ended: nothing to give
            continue
        try:
            if msg[0] in ("map", "resume"):
                if handoff is not None:
                    handoff.new_task()
                out = ev.map(msg[1], handoff) if msg[0] == "map" else ev.resume(msg[1], handoff)
                reply: tuple = ("ok", out)  # MOVED where an episode was given away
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
    def __init__(self, ctx: Any, cache_size: int, steal: bool = True) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child, cache_size, steal, parent_token()), daemon=True,
                                name="coevo-batch-worker")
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
            self.send(STOP)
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
        steal: a worker that has run out of work takes running episodes from a
            busy one (``_Map``); False: each runs its round-robin share alone (the
            results are the same; for comparison).
    """

    def __init__(self, processes: int = 0, *, cache_size: int = 32, steal: bool = True) -> None:
        if processes < 0:
            raise ValueError(f"processes must be >= 0 (got {processes})")
        self.processes = worker_count(int(processes))
        self.cache_size = int(cache_size)
        self.steal = bool(steal)
        self.moved = 0
        """Episodes handed from one worker to another so far."""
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
        try:
            results, error = _Map(self, jobs, k).run()
        except BaseException:  # Ctrl-C, a worker that died twice: replies may be on their way
            self._discard()
            raise
        if error is not None:
            _raise_error(error)
        return results

    def clear(self) -> None:
        """Drop every worker's cached models and spawn geometry (as fresh workers start)."""
        if self._local is not None:
            _clear(self._local)
        elif self._workers:
            try:
                replies = [w.recv() for w in self._workers if w.send(("clear",))]
            except BaseException:
                self._discard()
                raise
            for reply in replies:
                if reply is None:  # dead: the next map replaces it, with empty caches
                    continue
                _raise_error(reply)

    def close(self) -> None:
        """Stop the workers (the pool stays usable: the next ``map`` starts new ones)."""
        workers, self._workers = self._workers, []
        for w in workers:  # all asked first, so that they end together
            w.send(STOP)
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
                new.append(_Worker(self._ctx, self.cache_size, self.steal))
                self._workers.append(new[-1])
            for w in new:  # started together, waited for in turn
                w.ready()
        except BaseException:
            self._discard()
            raise

    def _discard(self) -> None:
        """Stop the workers at once, whatever they are doing."""
        workers, self._workers = self._workers, []
        for w in workers:
            w.conn.close()
            w.proc.terminate()
        for w in workers:
            w.proc.join(timeout=5)

    def _replace(self, w: int) -> None:
        """A fresh worker in place of worker ``w`` (dead), waited for."""
        self._workers[w].stop(timeout=1)
        self._workers[w] = _Worker(self._ctx, self.cache_size, self.steal)
        self._workers[w].ready()


class _Map:
    """One ``BatchPool.map``: the shares dealt out round-robin, then work stealing.

    Each busy worker runs one task, a ``("map", jobs)`` or ``("resume", episodes)``
    message over some of the map's jobs (``task[w]``: their indices, in message
    order). A worker that has finished its task asks a busy one for episodes
    (``("steal",)``; the one with the most jobs not yet returned or given away); the
    episodes that worker gives away (``("moved", ...)``, between two of its control
    steps) go to the idle one as its next task. A worker that dies is replaced and
    the jobs of its task it had not given away run again on the new one, from
    their start (an episode depends only on its job: the results are the same);
    a job in ``RETRIES + 1`` deaths ends the map with a ``RuntimeError``."""

    def __init__(self, pool: BatchPool, jobs: list, k: int) -> None:
        self.pool, self.jobs = pool, jobs
        self.results: list = [None] * len(jobs)
        self.error: tuple | None = None  # the first ("error", exc, text) reply
        self.task: dict[int, list[int]] = {}  # busy worker -> its task's job indices
        self.gone: dict[int, set[int]] = {}  # busy worker -> the indices it gave away
        self.asked: dict[int, int] = {}  # busy worker asked for episodes -> the idle worker waiting for them
        self.idle: set[int] = set()  # workers with no task, not waiting for episodes
        self.deaths = [0] * len(jobs)
        for w in range(k):
            self._send(w, list(range(w, len(jobs), k)))

    def run(self) -> tuple[list, tuple | None]:
        while self.task:
            conns = {self.pool._workers[w].conn: w for w in self.task}
            for conn in mp_connection.wait(list(conns)):
                w = conns[conn]
                if w not in self.task or self.pool._workers[w].conn is not conn:
                    continue  # replaced, or its task ended, while this batch of events was handled
                reply = self.pool._workers[w].recv()
                if reply is None:
                    self._died(w)
                elif reply[0] == "moved":
                    self._moved(w, reply[1])
                else:
                    self._done(w, reply)
            for w in sorted(self.idle):
                self._steal(w)
        if self.error is None:
            assert all(r is not None for r in self.results), "a job without a result"
        return self.results, self.error

    def _send(self, w: int, indices: list[int], states: list | None = None) -> None:
        """Give worker ``w`` the task ``indices``: from their start, or continuing ``states``."""
        self.idle.discard(w)
        self.task[w], self.gone[w] = indices, set()
        if states is None:
            msg: tuple = ("map", [self.jobs[i] for i in indices])
        else:
            msg = ("resume", [(self.jobs[i], st) for i, st in zip(indices, states)])
        if self.pool._workers[w].send(msg):
            return
        self.pool._replace(w)  # it died idle: the message never reached it, so no job is charged
        if not self.pool._workers[w].send(msg):
            self._died(w)

    def _done(self, w: int, reply: tuple) -> None:
        indices, gone = self.task.pop(w), self.gone.pop(w)
        if reply[0] == "ok":
            for i, r in zip(indices, reply[1]):
                if i not in gone:
                    self.results[i] = r
        elif self.error is None:
            self.error = reply
        self._free(w)

    def _moved(self, v: int, episodes: list) -> None:
        w = self.asked.pop(v)
        indices = [self.task[v][tag] for tag, _ in episodes]
        self.gone[v].update(indices)
        self.pool.moved += len(indices)
        self._send(w, indices, [st for _, st in episodes])

    def _free(self, w: int) -> None:
        """Worker ``w`` has no task now; an idle worker that waited for its episodes waits no more."""
        self.idle.add(w)
        waiting = self.asked.pop(w, None)  # w ended its task before it read the request: none come
        if waiting is not None:
            self.idle.add(waiting)

    def _steal(self, w: int) -> None:
        """Idle worker ``w`` asks the busy worker with the most jobs left for episodes."""
        if not self.pool.steal:
            return
        left = {v: len(t) - len(self.gone[v]) for v, t in self.task.items() if v not in self.asked}
        if not left:
            return
        v = max(left, key=lambda v: (left[v], -v))
        self.idle.discard(w)
        self.asked[v] = w
        self.pool._workers[v].send(("steal",))  # if v is dead, its recv says so

    def _died(self, w: int) -> None:
        indices, gone = self.task.pop(w, []), self.gone.pop(w, set())
        todo = [i for i in indices if i not in gone]
        code = self.pool._workers[w].proc.exitcode
        for i in todo:
            self.deaths[i] += 1
            if self.deaths[i] > RETRIES:
                raise RuntimeError(
                    f"an evaluation worker died {self.deaths[i]} times on the same jobs (last exit code {code})"
                )
        self._free(w)
        self.pool._replace(w)
        if todo:
            self._send(w, todo)


def _raise_error(reply: tuple) -> None:
    """Raise the exception of an ``("error", exc, text)`` reply, with the worker's traceback as a note."""
    if reply[0] == "error":
        exc = reply[1]
        exc.add_note(f"in an evaluation worker:\n{reply[2]}")
        raise exc
