"""A local Ray instance dies with the command that started it, even on SIGKILL.

Ray's own reaper takes the GCS and the raylet down when the driver dies, but the
raylet's agents (``ray::DashboardAgent``, ``ray::RuntimeEnvAgent``) then try to
report the raylet's death to the dead GCS and linger for about a minute. So
``Reaper`` starts a watchdog process (in a session of its own, out of reach of the
signals Ray's reaper sends to the driver's process group) and, once ``ray.init``
has started the instance, tells it the pids of the processes ``ray.init`` started.
The watchdog follows those processes and their descendants (the agents, the
workers) once a second. When its pipe from the driver closes (``stop`` after
``ray.shutdown``, or the driver died) it kills every one of them still running,
and exits. (The processes' environments cannot mark them: Ray's process titles
overwrite them.)

Run as ``python -m coevo.evaluation.ray_reaper`` (by ``Reaper`` only).
"""

from __future__ import annotations

import select
import subprocess
import sys

import psutil

POLL_S = 1.0
"""How often the watchdog looks for new descendants of the instance's processes, s."""


class Reaper:
    """The watchdog of one local Ray instance: ``start`` before ``ray.init``,
    ``watch(new_children())`` after it, ``stop`` after ``ray.shutdown``."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen | None = None
        self._before: set[int] = set()

    def start(self) -> None:
        """Start the watchdog and note this process's children so far."""
        self._before = {c.pid for c in psutil.Process().children()}
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "coevo.evaluation.ray_reaper"],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, close_fds=True, start_new_session=True,
        )

    def watch_new_children(self) -> None:
        """Hand the watchdog this process's children started since ``start`` (Ray's)."""
        new = [c.pid for c in psutil.Process().children() if c.pid not in self._before and c.pid != self._proc.pid]
        self._proc.stdin.write((" ".join(map(str, new)) + "\n").encode())
        self._proc.stdin.flush()

    def stop(self) -> None:
        """Close the pipe: the watchdog kills what is left of the instance and exits."""
        if self._proc is not None:
            try:
                self._proc.stdin.close()
                self._proc.wait(30)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()
            self._proc = None


def kill_all(procs: list[psutil.Process], grace_s: float = 2.0) -> None:
    """SIGTERM ``procs``, SIGKILL those left after ``grace_s`` (psutil checks each
    process's start time, so a reused pid is left alone)."""
    for p in procs:
        try:
            p.terminate()
        except psutil.Error:
            pass
    _, alive = psutil.wait_procs(procs, timeout=grace_s)
    for p in alive:
        try:
            p.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(alive, timeout=grace_s)


def main() -> None:
    followed: dict[int, psutil.Process] = {}
    stdin = sys.stdin.buffer
    while True:
        ready, _, _ = select.select([stdin], [], [], POLL_S)
        if ready:
            line = stdin.readline()
            if not line:  # the driver closed the pipe, or died
                break
            for pid in line.split():
                try:
                    followed.setdefault(int(pid), psutil.Process(int(pid)))
                except (ValueError, psutil.Error):
                    pass
        for p in list(followed.values()):
            try:
                for c in p.children(recursive=True):
                    followed.setdefault(c.pid, c)
            except psutil.Error:
                pass
    kill_all(list(followed.values()))


if __name__ == "__main__":
    main()
