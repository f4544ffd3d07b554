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
given away run again on the new one, from their start; jobs that kill
``contract.RETRIES + 1`` workers end ``map`` with a ``RuntimeError``. An exception
raised by the episode code (a bad job) is raised by ``map`` as it was raised.
"""

from __future__ import annotations

import multiprocessing as mp
from multiprocessing import connection as mp_connection
from typing import Any, Sequence

from coevo.evaluation.batch_worker import STOP, Worker, clear_caches, raise_error
from coevo.evaluation.contract import RETRIES, Job, WorkersDied, worker_count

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
        self._workers: list[Worker] = []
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
        except BaseException:  # Ctrl-C, a worker that died RETRIES + 1 times: replies may be on their way
            self._discard()
            raise
        if error is not None:
            raise_error(error)
        return results

    def clear(self) -> None:
        """Drop every worker's cached models and spawn geometry (as fresh workers start)."""
        if self._local is not None:
            clear_caches(self._local)
        elif self._workers:
            try:
                replies = [w.recv() for w in self._workers if w.send(("clear",))]
            except BaseException:
                self._discard()
                raise
            for reply in replies:
                if reply is None:  # dead: the next map replaces it, with empty caches
                    continue
                raise_error(reply)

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
                new.append(Worker(self._ctx, self.cache_size, self.steal))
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
        self._workers[w] = Worker(self._ctx, self.cache_size, self.steal)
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
                raise WorkersDied(
                    f"an evaluation worker died {self.deaths[i]} times on the same jobs (last exit code {code})"
                )
        self._free(w)
        self.pool._replace(w)
        if todo:
            self._send(w, todo)
