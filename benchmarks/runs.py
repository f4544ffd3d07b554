"""End-to-end scaling of whole training runs: 1 worker against all cores.

    python benchmarks/runs.py [--setting quickstart study walker] [--generations 40 20 40]
                              [--workers 1 2] [--reps 2] [--backend batch] [--no-phases]
                              [--set KEY=VALUE ...]
                              [--code before=/path/to/old/python --code after=/path/to/new/python]

Each repetition runs every setting once per worker count, alternated (1, 2, 1, 2,
...: a virtual machine's speed drifts by ±20 % within minutes), each a real
``coevo train`` subprocess in a fresh directory with ``--set budget.generations=N``:

- ``quickstart``: ``coevo train`` with no config (the README's main job);
- ``study``: ``benchmarks/study-validating.toml`` (the study's settings, validating
  every 10 generations from generation 0 on its 49 environments);
- ``walker``: ``examples/walker.toml`` (no control-step limit).

``--set KEY=VALUE`` (repeatable) is passed to every run, to see how a change of
settings (say ``training.envs_per_generation=2``) scales.

For each it prints the generation time (the sum of metrics.jsonl's ``wall_s``:
the run loop, without start-up) and the whole command's wall time, as medians,
generations per hour, and the speedup of each worker count over 1 worker (the
median of the ratios within one repetition, with their range), and whether every
run of a setting wrote the same archive and metrics (``wall_s`` aside) as
``--workers 1``: the results must not depend on the workers.

Then, unless ``--no-phases``, where the time of one run goes (in this process,
the same Trainer and backend): the parent's time inside ``map`` for training and
for validation episodes, and outside it (the optimizer, decoding, metrics,
checkpoints); and the workers' busy share over the run (their CPU time from
``/proc`` over workers × wall). Not a test: wall times are never asserted.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from coevo.evaluation.contract import usable_cpus

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = {
    "quickstart": [],
    "study": ["--config", str(ROOT / "benchmarks" / "study-validating.toml")],
    "walker": ["--config", str(ROOT / "examples" / "walker.toml"), "--set", "budget.env_steps=null"],
}


def run_digest(run: Path) -> str:
    """A digest of what a run produced: its archive and its metrics without wall times."""
    h = hashlib.sha256()
    for name in ("archive.npz", "archive.json"):
        h.update((run / name).read_bytes())
    for line in (run / "metrics.jsonl").read_text().splitlines():
        rec = json.loads(line)
        rec.pop("wall_s", None)
        h.update(json.dumps(rec, sort_keys=True).encode())
    return h.hexdigest()[:16]


def one_run(setting: str, generations: int, workers: int, backend: str, tmp: Path, python: str = sys.executable,
            sets: list[str] = ()) -> dict:
    out = tmp / f"{setting}-w{workers}-{time.monotonic_ns()}"
    cmd = [python, "-m", "coevo.cli", "train", *SETTINGS[setting], *[a for o in sets for a in ("--set", o)],
           "--set", f"budget.generations={generations}", "--out", str(out), "--workers", str(workers), "--backend", backend, "-q"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    recs = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    return {"wall": wall, "gen_s": sum(r["wall_s"] for r in recs), "generations": len(recs),
            "digest": run_digest(out)}


def scaling(args) -> None:
    rows: dict[tuple[str, str, int], list[dict]] = {}
    codes = dict(c.split("=", 1) for c in args.code) if args.code else {"this": sys.executable}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.reps):
            for setting, gens in zip(args.setting, args.generations):
                for code, python in codes.items():
                    for w in args.workers:
                        r = one_run(setting, gens, w, args.backend, Path(tmp), python, args.set)
                        rows.setdefault((code, setting, w), []).append(r)
                        print(f"  rep {rep} {code} {setting} workers={w}: {r['gen_s']:.1f} s of generations, "
                              f"{r['wall']:.1f} s in all", file=sys.stderr, flush=True)
    base = args.workers[0]
    first = next(iter(codes))
    print(f"\n### Whole runs, {args.backend} backend, {args.reps} repetition(s), alternated\n")
    print("| code | setting | generations | workers | generation time (s) | command (s) | generations / hour | "
          f"speedup over {base} worker(s) (range) | × {first}'s time, same workers | same results as {base} |")
    print("|---|---|---:|---:|---:|---:|---:|---|---|---|")
    for setting, gens in zip(args.setting, args.generations):
        for code in codes:
            ref = rows[(code, setting, base)]
            for w in args.workers:
                rs = rows[(code, setting, w)]
                g = np.median([r["gen_s"] for r in rs])
                ratios = [a["gen_s"] / b["gen_s"] for a, b in zip(ref, rs)]
                vs = [a["gen_s"] / b["gen_s"] for a, b in zip(rows[(first, setting, w)], rs)]
                same = all(r["digest"] == ref[0]["digest"] for r in rs)
                print(f"| {code} | {setting} | {gens} | {w} | {g:.1f} | {np.median([r['wall'] for r in rs]):.1f} | "
                      f"{3600 * gens / g:.0f} | {np.median(ratios):.2f} ({min(ratios):.2f}–{max(ratios):.2f}) | "
                      f"{np.median(vs):.2f} ({min(vs):.2f}–{max(vs):.2f}) | {'yes' if same else 'NO'} |")


def phases(args) -> None:
    """One in-process run per setting and worker count, its time split by where it goes."""
    from coevo.config import load_config, read_config_file
    from coevo.evaluation.backends import BACKENDS
    from coevo.run.trainer import Trainer
    from throughput import cpu_seconds  # benchmarks/throughput.py: this script's folder is on the path

    print(f"\n### Where a run's time goes ({args.backend} backend)\n")
    print("| setting | workers | run (s) | in map (s) | maps | outside map (s) | workers busy | "
          "planned beside a validation / dropped |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for setting, gens in zip(args.setting, args.generations):
        for w in args.workers:
            over = [*args.set, f"budget.generations={gens}"]
            sa = SETTINGS[setting]
            if "--config" in sa:
                over += [sa[i + 1] for i, a in enumerate(sa) if a == "--set"]
                cfg = load_config(base=read_config_file(Path(sa[sa.index("--config") + 1])), overrides=over)
            else:
                cfg = load_config(overrides=over)
            ev = BACKENDS.get(args.backend)(w, None)
            spent = []
            inner = ev.map

            def timed(jobs, inner=inner):
                t0 = time.perf_counter()
                res = inner(jobs)
                spent.append(time.perf_counter() - t0)
                return res

            ev.map = timed
            with tempfile.TemporaryDirectory() as tmp:
                tr = Trainer(cfg, Path(tmp) / "run", evaluator=ev)
                tr.start()
                pids = ev.pids() if hasattr(ev, "pids") else []
                cpu0 = cpu_seconds(pids) if pids else None
                t0 = time.perf_counter()
                tr.run()
                wall = time.perf_counter() - t0
                busy = (cpu_seconds(pids) - cpu0) / (len(pids) * wall) if pids else None
            ev.close()
            overlap = getattr(tr, "overlap", None)
            shown = "–" if overlap is None else f"{overlap['planned']} / {overlap['dropped']}"
            busy_s = "–" if busy is None else f"{busy:.0%}"
            print(f"| {setting} | {w} | {wall:.1f} | {sum(spent):.1f} | {len(spent)} | {wall - sum(spent):.1f} | "
                  f"{busy_s} | {shown} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--setting", nargs="+", default=["quickstart", "study", "walker"], choices=list(SETTINGS))
    ap.add_argument("--generations", type=int, nargs="+", default=None,
                    help="per setting (default: quickstart 40, study 20, walker 40)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, usable_cpus()])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--backend", default="batch")
    ap.add_argument("--code", action="append", default=[],
                    help="NAME=PYTHON: also alternate the runs over other installs of coevo (e.g. before and after a "
                         "change); the first is the reference")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override for every run")
    ap.add_argument("--no-phases", action="store_true")
    ap.add_argument("--phases-only", action="store_true")
    args = ap.parse_args()
    default = {"quickstart": 40, "study": 20, "walker": 40}
    args.generations = args.generations or [default[s] for s in args.setting]
    if len(args.generations) != len(args.setting):
        ap.error("--generations needs one number per --setting")
    print(f"{os.cpu_count()} CPUs, {usable_cpus()} usable; python {sys.version.split()[0]}")
    if not args.phases_only:
        scaling(args)
    if not args.no_phases:
        phases(args)


if __name__ == "__main__":
    main()
