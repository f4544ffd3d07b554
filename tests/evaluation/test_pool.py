from __future__ import annotations

import os
import subprocess
import sys


def test_process_workers_run_one_blas_thread():
    """LocalEvaluator's worker initializer limits BLAS to one thread in a process
    that has already imported numpy (as a spawned worker has)."""
    code = (
        "import numpy\n"
        "from threadpoolctl import threadpool_info\n"
        "from coevo.evaluation.pool import _init_worker\n"
        "before = max(i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas')\n"
        "_init_worker()\n"
        "after = max(i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas')\n"
        "print(before, after)\n"
    )
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    before, after = map(int, out.stdout.split())
    assert after == 1
    assert before == 1 or before > after  # a multi-core machine: the limit took effect


def _kill_workers(ev, times: int, stop) -> list[int]:
    """SIGKILL ``times`` of ``ev``'s pool workers, one at a time, each while it simulates."""
    import signal
    import time

    killed: list[int] = []
    while len(killed) < times and not stop.is_set():
        procs = getattr(ev._pool, "_processes", None) or {}
        alive = [p for p in list(procs) if p not in killed]
        if alive:
            time.sleep(0.3)  # into the episodes
            try:
                os.kill(alive[0], signal.SIGKILL)
                killed.append(alive[0])
            except ProcessLookupError:
                pass
        time.sleep(0.02)
    return killed


def test_a_killed_process_worker_costs_nothing_and_too_many_deaths_end_the_map():
    """The process backend keeps the one retry policy (``contract.RETRIES``): the jobs
    of a map whose worker died run again on a fresh pool, with the same results;
    RETRIES + 1 deaths end the map with one clear error."""
    import threading

    import numpy as np
    import pytest

    from coevo.body.ant_settings import AntSettings
    from coevo.evaluation.contract import RETRIES, Job
    from coevo.evaluation.pool import LocalEvaluator, run_job
    from coevo.body.morphology import DEFAULT_MORPHOLOGY

    w = np.random.default_rng(0).normal(0, 0.1, 728)
    jobs = [Job(DEFAULT_MORPHOLOGY, w, "flat", seed=k, settings=AntSettings(stall_window=None), max_steps=300)
            for k in range(6)]
    want = [run_job(j) for j in jobs]
    for times, fails in ((1, False), (RETRIES + 1, True)):
        ev, stop, killed = LocalEvaluator(2), threading.Event(), []
        t = threading.Thread(target=lambda: killed.extend(_kill_workers(ev, times, stop)))
        t.start()
        try:
            if fails:
                with pytest.raises(RuntimeError, match=f"died {RETRIES + 1} times"):
                    ev.map(jobs)
            else:
                assert ev.map(jobs) == want
        finally:
            stop.set()
            t.join()
            ev.close()
        assert len(killed) == times
