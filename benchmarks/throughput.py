"""Evaluation throughput: the batched evaluator against the physics limit and
against Gymnasium episodes on joblib processes (how the study's code evaluates).

    python benchmarks/throughput.py [--population 23] [--steps 1000] [--terrain flat]
                                    [--threads 0] [--reps 5] [--scaling-steps 300]
                                    [--no-scaling | --scaling-only]

One run on one machine, printed as markdown tables (``--reps`` interleaved
repetitions; rates are medians, and each ratio is the median of the ratios taken
within one repetition, with their range: a virtual machine's speed drifts by
±20 % within minutes):

- **physics limit**: the raw ``mujoco.mj_step`` rate of the same models, one
  thread, replaying the very controls of the evaluated episodes (so the same
  contacts), × the cores used; beside it, ``cores`` processes replaying at the
  same time in each repetition, what the cores actually deliver together (on a
  virtual machine the second core may deliver less), and each batched rate
  against it, paired;
- **batched**: for one generation (a population of random bodies and brains on
  one terrain), MuJoCo steps per second (``sum(steps) * frame_skip`` over the
  wall time, policy included), on the ``batch`` backend (``BatchPool``: ``cores``
  worker processes, each a one-thread batch of its share, a worker out of work
  taking running episodes from a busy one; *no stealing*: each runs its share
  alone, ``BatchPool(steal=False)``, warm) and on ``batch-threads``
  (``BatchEvaluator(cores)``: one batch on ``cores`` threads, in lockstep);
  *cold*: a fresh evaluator, which builds every model inside ``map`` (a
  trainer's generation: new bodies, so ``physics.build``'s spawn-geometry cache is
  cleared first, in the workers too; its terrain cache stays, as in a run; the pool's
  workers are started before timing, as in a run after its first generation);
  *warm*: the models are in its cache (the stepping loop alone);
- **what the batch's ratio is made of**: one worker's batch alone on one core
  (``BatchEvaluator(1)`` in this process, cold and warm) against raw ``mj_step``
  in one thread, paired; the share of the wall time the pool's workers were on a
  CPU (their CPU time from ``/proc`` over workers x wall: 1 minus what they idled,
  waiting for work or for the parent); and their product with what the cores
  delivered together. That product is what the pool's ratio to the limit comes to
  if nothing else is lost: a shortfall shows which factor it is in;
- **joblib + Gymnasium**: ``rollout`` (the Gymnasium environment and the same
  controller) per job on ``joblib.Parallel(n_jobs=cores)`` processes, workers
  started before timing; it builds each model too, so compare it with *cold*.

Episodes run to ``--steps`` (terminations off) so every row does the same
physics; the second block runs the study's terminations (stall 300, flip -0.75),
where episodes end at different steps; the third is a trainer's generation, the
population on two environments (flat, rough) in one ``map``, study terminations.
Each block ends with the bounds its episode lengths set: ``shares_bound`` for the
workers' shares without stealing (the largest share's steps against the mean share's) and
``lockstep_bound`` for one batch on threads (the steps where an odd or small number
of episodes still runs leave a thread idle). Then the scaling with workers (1, then
processes and threads) and population (8, 23, 49: a validation, 96), warm,
``--scaling-steps`` long.

Not a test (wall times are never asserted); about ten minutes with ``--reps 5``. Needs
``joblib`` (not a dependency of coevo).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import mujoco
import numpy as np
from gymnasium.utils import seeding

from coevo.body import ant_model, controller, physics
from coevo.body import morphology as M
from coevo.evaluation.batch import BatchEvaluator
from coevo.evaluation.contract import usable_cpus
from coevo.evaluation.batch_pool import BatchPool
from coevo.evaluation.contract import Job
from coevo.evaluation.pool import run_job

STUDY = physics.AntSettings(contact_cost_weight=0.0, healthy_reward=0.0, terminate_when_unhealthy=False)
NO_TERMINATIONS = STUDY.model_copy(update={"stall_window": None, "flip_threshold": None})
STUDY_TERMINATIONS = STUDY.model_copy(update={"stall_window": 300, "flip_threshold": -0.75})


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def make_jobs(n: int, terrain: str, steps: int, settings: physics.AntSettings, seed: int = 0) -> list[Job]:
    rng = np.random.default_rng(seed)
    return [
        Job(M.DEFAULT_BOUNDS.sample(rng), rng.normal(0, 0.1, controller.N_PARAMS), terrain, int(rng.integers(2**31)),
            settings, steps)
        for _ in range(n)
    ]


def physics_steps(results, frame_skip: int = 5) -> int:
    return sum(r.steps for r in results) * frame_skip


class RawReplay:
    """The raw single-thread ``mj_step`` rate on the jobs' models: each episode's
    controls are recorded once (untimed) from the same closed loop the evaluator
    runs, then replayed, timed, with nothing but ``mj_step``."""

    def __init__(self, jobs: list[Job], lengths: list[int] | None = None) -> None:
        self.settings = settings = jobs[0].settings
        self.episodes = []
        for k, job in enumerate(jobs):
            steps = job.max_steps if lengths is None else lengths[k]
            m = physics.build(job.morphology, job.terrain, settings).model
            d = mujoco.MjData(m)
            brain = controller.unpack(job.weights)
            self._reset(m, d, job.seed)
            controls = np.empty((steps, m.nu))
            for t in range(steps):
                obs = physics.observation(d.qpos[None], d.qvel[None], None, settings)
                controls[t] = controller.forward_unpacked(brain, obs)[0]
                d.ctrl[:] = controls[t]
                mujoco.mj_step(m, d, nstep=settings.frame_skip)
            self.episodes.append((m, d, job.seed, controls))

    def _reset(self, m, d, seed: int) -> None:
        mujoco.mj_resetData(m, d)
        rng, _ = seeding.np_random(seed)
        d.qpos[:], d.qvel[:] = physics.spawn_state(m.qpos0, np.zeros(m.nv), rng, self.settings.reset_noise_scale)
        mujoco.mj_forward(m, d)

    @property
    def count(self) -> int:
        """MuJoCo steps of one replay."""
        return sum(len(c) for *_, c in self.episodes) * self.settings.frame_skip

    def rate(self) -> float:
        fs = self.settings.frame_skip
        elapsed, count = 0.0, 0
        for m, d, seed, controls in self.episodes:
            self._reset(m, d, seed)
            t0 = time.perf_counter()
            for u in controls:
                d.ctrl[:] = u
                mujoco.mj_step(m, d, nstep=fs)
            elapsed += time.perf_counter() - t0
            count += len(controls) * fs
        return count / elapsed


WAIT_S = 900
"""Longest wait for a replay process (a repetition's replay takes seconds): a worker
that died, or an error here, ends the run instead of hanging it."""


def _concurrent_worker(jobs, lengths, barrier, out, reps) -> None:
    from threading import BrokenBarrierError

    raw = RawReplay(jobs, lengths)
    try:
        barrier.wait(WAIT_S)  # ready (recorded): the first timed call finds the other rows quiet
        for _ in range(reps):
            barrier.wait(WAIT_S)
            t0 = time.perf_counter()
            raw.rate()
            out.put((raw.count, time.perf_counter() - t0))  # (steps, wall)
    except BrokenBarrierError:  # the main process gave up (an error, or it timed out)
        return


class ConcurrentRaw:
    """``cores`` processes replaying the same episodes at the same time, ``reps``
    times, each time when ``rate()`` is called (so that it pairs with the rows
    measured just before it): what the cores deliver at once, which on a shared or
    virtual machine can be less (or, with turbo, more) than cores x one thread.
    The processes wait at a barrier between calls, idle; a context manager, whose
    exit (also on an error) releases and ends them."""

    def __init__(self, jobs: list[Job], cores: int, reps: int, lengths: list[int] | None = None) -> None:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        self.cores = cores
        self.barrier, self.out = ctx.Barrier(cores + 1), ctx.Queue()  # the workers and this process
        self.procs = [ctx.Process(target=_concurrent_worker, args=(jobs, lengths, self.barrier, self.out, reps),
                                  daemon=True) for _ in range(cores)]
        for p in self.procs:
            p.start()
        try:
            self.barrier.wait(WAIT_S)  # every worker has recorded its episodes
        except BaseException:
            self.close()
            raise

    def rate(self) -> float:
        self.barrier.wait(WAIT_S)  # all start together: their steps over the longest wall
        done = [self.out.get(timeout=WAIT_S) for _ in range(self.cores)]
        return sum(n for n, _ in done) / max(w for _, w in done)

    def close(self) -> None:
        self.barrier.abort()  # workers still waiting return; finished ones have exited
        for p in self.procs:
            p.join(timeout=10)
            if p.is_alive():
                p.terminate()
                p.join()

    def __enter__(self) -> "ConcurrentRaw":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def lockstep_bound(lengths: list[int], cores: int) -> float:
    """The best a lockstep batch on ``cores`` threads can do with these episode
    lengths, as a fraction of the physics limit: at control step k the running
    episodes r_k take ceil(r_k / cores) rounds (one episode's step is sequential),
    so at most sum(r_k) / (cores * sum(ceil(r_k / cores))) (equal cost per step)."""
    lengths_arr = np.asarray(lengths)
    running = np.array([(lengths_arr > k).sum() for k in range(int(lengths_arr.max()))])
    return float(running.sum() / (cores * np.ceil(running / cores).sum()))


def shares_bound(lengths: list[int], cores: int) -> float:
    """The best the ``batch`` backend's workers can do with these episode lengths:
    job k goes to worker k mod cores, each runs its share on its own, so at most
    sum / (cores * the largest share's sum) of the physics limit (equal cost per step)."""
    sums = [sum(lengths[w::cores]) for w in range(cores)]
    return float(sum(sums) / (cores * max(sums)))


def joblib_rate(jobs: list[Job], cores: int) -> float | None:
    try:
        from joblib import Parallel, delayed
    except ImportError:
        return None
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)  # fresh workers: no physics.build caches from an earlier repetition
    with Parallel(n_jobs=cores, backend="loky") as par:
        par(delayed(run_job)(j) for j in make_jobs(cores, jobs[0].terrain, 5, jobs[0].settings, seed=99))
        t0 = time.perf_counter()
        results = par(delayed(run_job)(j) for j in jobs)
        wall = time.perf_counter() - t0
    return physics_steps(results) / wall


def cpu_seconds(pids: list[int]) -> float | None:
    """User + system CPU time of these processes so far (Linux ``/proc``; None elsewhere)."""
    try:
        total = 0
        for pid in pids:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])  # utime, stime (fields 14 and 15 of stat)
        return total / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def pool_rate(jobs: list[Job], pool: BatchPool, cold: bool = False) -> tuple[float, list, float | None]:
    """``batched_rate`` on ``pool``, and the share of the wall time its workers
    spent on a CPU (their CPU time / (workers x wall)): 1 minus what they idled."""
    if cold:
        pool.clear()
    pids = pool.pids()
    c0 = cpu_seconds(pids)
    t0 = time.perf_counter()
    results = pool.map(jobs)
    wall = time.perf_counter() - t0
    c1 = cpu_seconds(pids) if pool.pids() == pids else None  # a replaced worker: not measured
    busy = None if c0 is None or c1 is None else (c1 - c0) / (len(pids) * wall)
    return physics_steps(results) / wall, results, busy


def batched_rate(jobs: list[Job], threads: int, ev: BatchEvaluator | BatchPool | None = None,
                 cold: bool = False) -> tuple[float, list]:
    """Physics steps per second of one ``map`` and its results: on ``ev`` (warm
    if it has seen the jobs; ``cold``: its caches dropped first, so it builds every
    model), else on a fresh ``BatchEvaluator(threads)`` (cold)."""
    own = ev is None
    if own:  # a trainer's generation builds new bodies: no spawn geometry cached from an earlier run
        ant_model._geometry.clear()
    elif cold:
        ev.clear()
    ev = ev or BatchEvaluator(threads)
    try:
        t0 = time.perf_counter()
        results = ev.map(jobs)
        wall = time.perf_counter() - t0
    finally:
        if own:
            ev.close()
    return physics_steps(results) / wall, results


def median_rates(jobs: list[Job], cores: int, reps: int, lengths: list[int] | None = None,
                 with_joblib: bool = True, also: tuple[int, ...] = ()) -> dict:
    """Rates over ``reps`` interleaved repetitions, and each repetition's ratios.

    A virtual machine's speed drifts by ±20 % within minutes, so every ratio is
    taken within one repetition (its rows run one after the other), and the table
    gives the median of those paired ratios and their range."""
    raw = RawReplay(jobs, lengths)
    rows = ("cold", "warm", "pool_cold", "pool_warm", "alone_warm", *(f"pool{p}_warm" for p in also))
    single = ("one_cold", "one_warm")  # one worker's batch alone on one core, against raw mj_step on one
    rates: dict[str, list[float]] = {k: [] for k in ("raw", *rows, *single, "joblib", "concurrent",
                                                       "busy_cold", "busy_warm")}
    extra = {p: BatchPool(p, cache_size=2 * len(jobs)) for p in also}  # more processes than cores
    with ConcurrentRaw(jobs, cores, reps, lengths) as together, \
            BatchEvaluator(cores, cache_size=2 * len(jobs)) as warm_ev, \
            BatchPool(cores, cache_size=2 * len(jobs)) as pool, \
            BatchPool(cores, cache_size=2 * len(jobs), steal=False) as no_steal, \
            BatchEvaluator(1, cache_size=2 * len(jobs)) as one:
        _, first = batched_rate(jobs, cores, warm_ev)
        for ev in (pool, no_steal, one, *extra.values()):
            assert batched_rate(jobs, cores, ev)[1] == first  # starts the workers, fills their caches
        for _ in range(reps):
            rates["raw"].append(raw.rate())
            for p, ev in extra.items():
                rates[f"pool{p}_warm"].append(batched_rate(jobs, cores, ev)[0])
            w, _, busy = pool_rate(jobs, pool, cold=True)
            rates["pool_cold"].append(w)
            if busy is not None:
                rates["busy_cold"].append(busy)
            w, again, busy = pool_rate(jobs, pool)
            assert again == first
            rates["pool_warm"].append(w)
            if busy is not None:
                rates["busy_warm"].append(busy)
            rates["one_cold"].append(batched_rate(jobs, 1)[0])
            w, again = batched_rate(jobs, 1, one)
            assert again == first
            rates["one_warm"].append(w)
            w, again = batched_rate(jobs, cores, no_steal)
            assert again == first
            rates["alone_warm"].append(w)
            rates["cold"].append(batched_rate(jobs, cores)[0])
            w, again = batched_rate(jobs, cores, warm_ev)
            assert again == first
            rates["warm"].append(w)
            g = joblib_rate(jobs, cores) if with_joblib else None
            if g is not None:
                rates["joblib"].append(g)
            rates["concurrent"].append(together.rate())
        moved_per_map = pool.moved / (1 + 2 * reps)  # its maps: the first, then a cold and a warm per repetition
    for ev in extra.values():
        ev.close()
    arr = {k: np.array(v) for k, v in rates.items() if v}
    limit = arr["raw"] * cores
    ratios = {f"{k}/limit": arr[k] / limit for k in (*rows, "concurrent")}
    ratios.update({f"{k}/concurrent": arr[k] / arr["concurrent"] for k in rows})
    ratios.update({f"{k}/raw": arr[k] / arr["raw"] for k in single})
    for kind in ("cold", "warm"):  # what the pool's ratio is made of: one worker's, its idling, the cores' together
        if f"busy_{kind}" in arr:
            ratios[f"busy_{kind}"] = arr[f"busy_{kind}"]
            ratios[f"product_{kind}"] = arr[f"one_{kind}"] / arr["raw"] * arr[f"busy_{kind}"] * ratios["concurrent/limit"]
    if "joblib" in arr:
        ratios.update({f"{k}/joblib": arr[k] / arr["joblib"] for k in rows})
        ratios["joblib/limit"] = arr["joblib"] / limit
    out = {k: float(np.median(v)) for k, v in arr.items()}
    out["ratios"] = ratios
    out["bound"] = lockstep_bound([r.steps for r in first], cores)
    out["shares_bound"] = shares_bound([r.steps for r in first], cores)
    out["mean_steps"] = float(np.mean([r.steps for r in first]))
    out["moved_per_map"] = moved_per_map
    return out


def _ratio(values: np.ndarray | None) -> str:
    """Median of paired ratios, and their range."""
    if values is None:
        return "n/a"
    return f"{np.median(values):.2f} ({values.min():.2f}–{values.max():.2f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--population", type=int, default=23)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--terrain", default="flat")
    ap.add_argument("--threads", type=int, default=0, help="0: every CPU of this process")
    ap.add_argument("--scaling-steps", type=int, default=300)
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--scaling-only", action="store_true")
    ap.add_argument("--reps", type=int, default=5, help="interleaved repetitions (medians are printed)")
    ap.add_argument("--also-processes", type=int, nargs="*", default=[],
                    help="also the batch backend with these numbers of processes (warm), e.g. 2 per core")
    args = ap.parse_args()
    cores = args.threads or usable_cpus()

    print("## Machine\n")
    print("| | |\n|---|---|")
    print(f"| CPU | {cpu_model()} |")
    print(f"| cores used | {cores} (of {os.cpu_count()}) |")
    print(f"| MuJoCo | {mujoco.__version__} |")
    print(f"| load average at start | {' '.join(f'{x:.2f}' for x in os.getloadavg())} |")
    print(f"| workload | population {args.population}, {args.steps} control steps (x5 MuJoCo steps), "
          f"terrain `{args.terrain}`, random bodies, brains N(0, 0.1) |\n")

    if not args.scaling_only:
        throughput_tables(args, cores)
    if not args.no_scaling:
        scaling_table(args, cores)
    print(f"\nload average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          "(other processes on the machine make the multi-thread rows unreliable)")


def throughput_tables(args, cores: int) -> None:
    blocks = []
    jobs = make_jobs(args.population, args.terrain, args.steps, NO_TERMINATIONS)
    blocks.append((f"{args.steps} steps, no terminations", median_rates(jobs, cores, args.reps, also=tuple(args.also_processes))))
    study_jobs = make_jobs(args.population, args.terrain, args.steps, STUDY_TERMINATIONS)
    lengths = [res.steps for res in BatchEvaluator(cores).map(study_jobs)]
    sr = median_rates(study_jobs, cores, args.reps, lengths, also=tuple(args.also_processes))
    blocks.append((f"study terminations (mean {sr['mean_steps']:.0f} steps)", sr))
    # a trainer's generation: the population on each of its environments, one map
    gen_jobs = [j for terrain in ("flat", "rough") for j in
                make_jobs(args.population, terrain, args.steps, STUDY_TERMINATIONS, seed=7)]
    lengths = [res.steps for res in BatchEvaluator(cores).map(gen_jobs)]
    gr = median_rates(gen_jobs, cores, args.reps, lengths, also=tuple(args.also_processes))
    blocks.append((f"generation: {args.population} x (flat, rough), study terminations "
                   f"(mean {gr['mean_steps']:.0f} steps)", gr))

    print(f"## Throughput (MuJoCo steps per second, policy included; {args.reps} interleaved repetitions)\n")
    print("Rates are medians; ratios are medians of the ratios within each repetition, (min–max). "
          f"*× {cores} at once*: against raw mj_step in {cores} processes at the same time, measured in the "
          "same repetition (what the cores delivered together just then).\n")
    print(f"| episodes | path | steps/s | × physics limit | × {cores} at once | × joblib+Gymnasium |")
    print("|---|---|---:|---:|---:|---:|")
    for label, rr in blocks:
        limit = rr["raw"] * cores
        q = rr["ratios"]
        print(f"| {label} | raw mj_step, 1 thread | {rr['raw']:,.0f} | {1 / cores:.2f} | | |")
        print(f"| {label} | physics limit (1 thread × {cores}) | {limit:,.0f} | 1.00 | | |")
        print(f"| {label} | raw mj_step, {cores} processes at once | {rr['concurrent']:,.0f} "
              f"| {_ratio(q['concurrent/limit'])} | 1.00 | |")
        if "joblib" not in rr:
            print(f"| {label} | joblib + Gymnasium | (joblib not installed) | | | |")
        else:
            print(f"| {label} | joblib + Gymnasium, {cores} processes | {rr['joblib']:,.0f} "
                  f"| {_ratio(q['joblib/limit'])} | | 1.00 |")
        for kind, path in (("pool_cold", f"batch: {cores} processes, cold (builds the models)"),
                           ("pool_warm", f"batch: {cores} processes, warm (cached models)"),
                           ("alone_warm", f"batch: {cores} processes, no stealing, warm"),
                           ("cold", f"batch-threads: {cores} threads, cold"),
                           ("warm", f"batch-threads: {cores} threads, warm"),
                           *((f"pool{p}_warm", f"batch --workers {p}: {p} processes on {cores} cores, warm")
                             for p in args.also_processes)):
            print(f"| {label} | {path} | {rr[kind]:,.0f} "
                  f"| {_ratio(q[f'{kind}/limit'])} | {_ratio(q[f'{kind}/concurrent'])} "
                  f"| {_ratio(q.get(f'{kind}/joblib'))} |")
        print(f"| {label} | what the batch's ratio is made of (cold / warm): one worker alone on one core, "
              f"× raw mj_step in 1 thread | {rr['one_cold']:,.0f} / {rr['one_warm']:,.0f} "
              f"| {_ratio(q['one_cold/raw'])} / {_ratio(q['one_warm/raw'])} | | |")
        if "busy_cold" in q:
            print(f"| {label} | × the share of the wall time the {cores} workers were on a CPU (1 − idle) | "
                  f"| {_ratio(q['busy_cold'])} / {_ratio(q['busy_warm'])} | | |")
            print(f"| {label} | × what the cores delivered together ({cores} at once × limit) = | "
                  f"| {_ratio(q['product_cold'])} / {_ratio(q['product_warm'])} | | |")
        print(f"| {label} | bound of these episode lengths: {cores} worker shares without stealing / lockstep on {cores} threads | "
              f"| {rr['shares_bound']:.2f} / {rr['bound']:.2f} | | |")
        print(f"| {label} | episodes the batch's workers handed over, per map | {rr['moved_per_map']:.1f} | | | |")
    print()


def scaling_table(args, cores: int) -> None:
    print(f"## Scaling (warm, {args.scaling_steps} control steps, terminations off)\n")
    counts = sorted({2, cores} - {1})
    print("| population | 1 worker, steps/s | " + " | ".join(f"{c} processes (batch) | {c} threads (batch-threads)" for c in counts)
          + f" | speed-up, {counts[-1]} processes | × physics limit ({counts[-1]} cores): processes / threads |")
    print("|---:|---:|" + "---:|" * (2 * len(counts) + 2))
    for pop in (8, 23, 49, 96):
        pj = make_jobs(pop, args.terrain, args.scaling_steps, NO_TERMINATIONS, seed=pop)
        kinds = {"1": BatchEvaluator(1, cache_size=2 * pop)}
        for c in counts:
            kinds[f"p{c}"] = BatchPool(c, cache_size=2 * pop)
            kinds[f"t{c}"] = BatchEvaluator(c, cache_size=2 * pop)
        for ev in kinds.values():
            ev.map(pj)
        raw = RawReplay(pj)
        runs: dict[str, list[float]] = {k: [] for k in kinds}
        raws = []
        for _ in range(args.reps):
            raws.append(raw.rate())
            for k, ev in kinds.items():
                runs[k].append(batched_rate(pj, 1, ev)[0])
        for ev in kinds.values():
            ev.close()
        rates = {k: float(np.median(v)) for k, v in runs.items()}
        top = counts[-1]
        lim = float(np.median(raws)) * top
        print(f"| {pop} | {rates['1']:,.0f} | " + " | ".join(f"{rates[f'p{c}']:,.0f} | {rates[f't{c}']:,.0f}" for c in counts)
              + f" | {rates[f'p{top}'] / rates['1']:.2f} | {rates[f'p{top}'] / lim:.2f} / {rates[f't{top}'] / lim:.2f} |")


if __name__ == "__main__":
    main()
