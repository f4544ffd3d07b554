"""Resident memory of the batched evaluator over a long run.

    python benchmarks/memory.py [--generations 200] [--population 23] [--steps 50]

Runs the batch backend's ``map`` (``BatchPool``: worker processes, each a
one-thread batch; ``--threads-backend``: ``BatchEvaluator``, one process) for
``--generations`` "generations": each a new
population of random bodies and brains (so every model is built anew and the
model cache churns), on terrains cycling through flat, rough and hills, the
study's terminations on, plus one validation batch of the generation's first
individual on all three terrains every 10 generations. Prints the resident set
size (psutil; this process plus its workers) after generation 20 and after the
last, and their ratio (the goal: within 10 %). Not a test; a few minutes.
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
import psutil

from coevo.body import controller
from coevo.body import morphology as M
from coevo.body.ant_settings import AntSettings
from coevo.evaluation.batch_pool import BatchPool
from coevo.evaluation.contract import Job

TERRAINS = ["flat", "rough:block_size=2,floor_height=0.4", "hills:scale=10,floor_height=2.4"]
ENV = AntSettings(contact_cost_weight=0.0, healthy_reward=0.0, terminate_when_unhealthy=False,
                  stall_window=30, flip_threshold=-0.75)


def rss_mb(pids: list[int]) -> tuple[float, list[float]]:
    """This process's resident size and each worker's, MiB."""
    me = psutil.Process().memory_info().rss / 2**20
    return me, [psutil.Process(p).memory_info().rss / 2**20 for p in pids]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--generations", type=int, default=200)
    ap.add_argument("--population", type=int, default=23)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--workers", type=int, default=0, help="processes (threads with --threads-backend); 0: one per core")
    ap.add_argument("--threads-backend", action="store_true", help="BatchEvaluator on threads, in this process")
    ap.add_argument("--checkpoint", type=int, default=20, help="the early generation to compare with")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    marks: dict[int, float] = {}
    episodes = 0
    t0 = time.perf_counter()
    if args.threads_backend:
        from coevo.evaluation.batch import BatchEvaluator

        ev = BatchEvaluator(args.workers)
    else:  # as coevo train: this process never imports the batch path (numba) itself
        ev = BatchPool(args.workers)
    with ev:
        for g in range(1, args.generations + 1):
            bodies = [M.DEFAULT_BOUNDS.sample(rng) for _ in range(args.population)]
            brains = rng.normal(0, 0.1, (args.population, controller.N_PARAMS))
            terrain = TERRAINS[g % len(TERRAINS)]
            jobs = [Job(b, w, terrain, g, ENV, args.steps) for b, w in zip(bodies, brains)]
            if g % 10 == 0:
                jobs += [Job(bodies[0], brains[0], t, 1000 + k, ENV, args.steps) for k, t in enumerate(TERRAINS)]
            episodes += len(ev.map(jobs))
            if g in (args.checkpoint, args.generations):
                gc.collect()
                me, workers = rss_mb(ev.pids() if isinstance(ev, BatchPool) else [])
                marks[g] = me + sum(workers)
                print(f"generation {g}: RSS {marks[g]:.1f} MiB (this process {me:.1f}, workers "
                      f"{', '.join(f'{w:.1f}' for w in workers) or 'none'}; {episodes} episodes, "
                      f"{time.perf_counter() - t0:.0f} s)", flush=True)
    early, late = marks[args.checkpoint], marks[args.generations]
    if isinstance(ev, BatchPool):
        print(f"episodes handed from one worker to another: {ev.moved}")
    print()
    print("| after generation | RSS (MiB) |\n|---:|---:|")
    print(f"| {args.checkpoint} | {early:.1f} |\n| {args.generations} | {late:.1f} |")
    print(f"\nratio {late / early:.3f} ({(late / early - 1) * 100:+.1f} %)")


if __name__ == "__main__":
    main()
