"""A ``BatchPool`` worker process: the loop it serves (``_serve``: a one-thread
``BatchEvaluator`` answering ``map``/``resume``/``clear`` messages and, during a
task, requests for episodes, ``_Handoff``) and the caller's handle on it
(``Worker``). The messages are tuples over a ``multiprocessing`` pipe; ``STOP`` or
a closed pipe ends the worker, which also dies with its parent.
"""

from __future__ import annotations

import os
import pickle
import traceback
from typing import Any

from coevo.evaluation.contract import WorkersDied
from coevo.evaluation.pool import die_with_parent, ignore_sigint, parent_token, sigint_held


STOP = ("stop",)
"""The message that ends a worker (as does a closed pipe)."""


def _try_send(conn: Any, msg: Any) -> bool:
    try:
        conn.send(msg)
        return True
    except OSError:  # the caller is gone, or gave up on this worker
        return False


def clear_caches(ev: Any) -> None:
    """Drop a ``BatchEvaluator``'s cached models and this process's spawn geometry."""
    from coevo.body import ant_model

    ev.close()
    ant_model._geometry.clear()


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
    ignore_sigint()
    try:
        from coevo.evaluation.batch import BatchEvaluator
        from coevo.plugins import load_plugins

        load_plugins()  # the plugins' members (a terrain kind) run here as in the parent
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
                clear_caches(ev)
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


class Worker:
    """The caller's handle on one worker process (``_serve``): its pipe and process."""

    def __init__(self, ctx: Any, cache_size: int, steal: bool = True) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child, cache_size, steal, parent_token()), daemon=True,
                                name="coevo-batch-worker")
        before = os.environ.get("OMP_NUM_THREADS")
        os.environ.setdefault("OMP_NUM_THREADS", "1")  # the worker's (spawn copies the environment): one BLAS thread
        try:
            with sigint_held():  # a Ctrl-C while it starts is not its to report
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
            raise WorkersDied(f"an evaluation worker died while starting (exit code {self.proc.exitcode}){hint}")
        raise_error(reply)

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


def raise_error(reply: tuple) -> None:
    """Raise the exception of an ``("error", exc, text)`` reply, with the worker's traceback as a note."""
    if reply[0] == "error":
        exc = reply[1]
        exc.add_note(f"in an evaluation worker:\n{reply[2]}")
        raise exc
