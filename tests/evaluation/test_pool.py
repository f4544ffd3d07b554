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
