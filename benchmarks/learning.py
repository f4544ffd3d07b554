"""How far the generalists of several recipes walk, at the same control-step budget.

    python benchmarks/learning.py --recipe walker=examples/walker.toml@1.5e6 \\
        --recipe quickstart=examples/quickstart.toml@5e5 --seeds 0 1 2 \\
        --milestones 2.5e5 5e5 1e6 1.5e6 --out runs/learning [--parallel 2]

Each (recipe, seed) is a normal ``coevo train`` run (``--workers 1``, ``--parallel``
of them at once) with ``budget.env_steps`` set to the recipe's budget (``NAME=CONFIG@STEPS``, else
``--budget``) and no generation limit, in ``OUT/<recipe>-s<seed>``; a run already there is resumed, a finished one
kept, and a finished run's committed files (no checkpoint) are measured as they are. Then, at each milestone, the generalist the run had at that many control
steps (the last archive entry added by then) is replayed on the 36 test terrains
for ``--steps`` (1000: the study's yardstick) control steps with the run's env
settings (``coevo evaluate --suite test``), and the median distance over the
terrains is reported: per run, and per recipe the median over seeds. Each run is
measured as soon as it ends and ``OUT/learning.json`` rewritten then, so a cut
invocation keeps what it measured; an invocation adds its runs to the ones an
earlier invocation with the same ``--out`` wrote there (a (recipe, seed) measured
again replaces its row). Prints the table of every run in ``OUT/learning.json``,
and plots it to ``OUT/learning.png``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore", "All-NaN slice", RuntimeWarning)  # milestones past a recipe's budget

COEVO = [sys.executable, "-m", "coevo.cli"]


def train(recipe: str, config: str, seed: int, budget: int, out: Path) -> Path:
    run = out / f"{recipe}-s{seed}"
    if not (run / "checkpoint.npz").is_file() and reached(run) >= budget:
        return run  # a finished run's committed files (no checkpoint): measured as they are
    if (run / "checkpoint.npz").is_file():  # continue it, to a larger budget if asked
        cmd = [*COEVO, "train", "--resume", str(run), "--set", f"budget.env_steps={budget}", "--workers", "1"]
    else:
        cmd = [*COEVO, "train", "-c", config, "--seed", str(seed), "--set", f"budget.env_steps={budget}",
               "--set", "budget.generations=null", "--out", str(run), "--workers", "1"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return run


def reached(run: Path) -> int:
    """Control steps a run has spent (0: no run there)."""
    if not (run / "metrics.jsonl").is_file():
        return 0
    lines = (run / "metrics.jsonl").read_text().splitlines()
    return json.loads(lines[-1])["total_env_steps"] if lines else 0


def minutes(run: Path) -> float:
    """Wall-clock minutes the run's generations took (resumes included, start-up not)."""
    return sum(json.loads(line)["wall_s"] for line in (run / "metrics.jsonl").read_text().splitlines()) / 60


def entry_at(run: Path, steps: float) -> int | None:
    """Index of the last archive entry added within ``steps`` control steps."""
    total = {}
    for line in (run / "metrics.jsonl").read_text().splitlines():
        rec = json.loads(line)
        total[rec["generation"]] = rec["total_env_steps"]
    doc = json.loads((run / "archive.json").read_text())
    ok = [e["index"] for e in doc["entries"] if total.get(e["generation"], np.inf) <= steps]
    return ok[-1] if ok else None


def distance(run: Path, entry: int, steps: int) -> dict:
    out = subprocess.run([*COEVO, "evaluate", "--archive", str(run), "--entry", str(entry), "--suite", "test",
                          "--steps", str(steps), "--json"], check=True, capture_output=True, text=True).stdout
    s = json.loads(out)["groups"]["test"]["summary"]
    return {"median_distance": s["median_distance"], "mean_distance": s["mean_distance"], "walks": s["walks"],
            "reasons": s["reasons"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipe", action="append", required=True, help="NAME=CONFIG.toml[@BUDGET] (repeatable)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--budget", type=float, default=2e6, help="control steps per run")
    ap.add_argument("--milestones", type=float, nargs="+", default=[5e5, 1e6, 2e6])
    ap.add_argument("--steps", type=int, default=1000, help="control steps of each test episode")
    ap.add_argument("--parallel", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("runs/learning"))
    args = ap.parse_args()
    recipes, budgets = {}, {}
    for r in args.recipe:
        name, _, spec = r.partition("=")
        cfg, _, budget = spec.partition("@")
        recipes[name], budgets[name] = cfg, int(float(budget or args.budget))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "learning.json"
    doc = json.loads(path.read_text()) if path.is_file() else {"budgets": {}, "recipes": {}, "results": {}}
    if doc.get("steps", args.steps) != args.steps:
        sys.exit(f"error: {path} holds {doc['steps']}-step distances; use --steps {doc['steps']} or another --out")
    doc["steps"] = args.steps
    doc["budgets"].update(budgets)
    doc["recipes"].update(recipes)
    milestones = sorted({*map(float, doc.get("milestones", [])), *args.milestones})
    doc["milestones"] = milestones
    lock = threading.Lock()

    def measure(name: str, cfg: str, seed: int) -> None:
        run = train(name, cfg, seed, budgets[name], args.out)
        rows = {}
        for m in milestones:
            k = entry_at(run, m) if m <= budgets[name] else None
            rows[f"{m:g}"] = {"entry": k, **(distance(run, k, args.steps) if k is not None
                                            else {"median_distance": float("nan")})}
        with lock:  # one writer at a time; the file is replaced whole
            by_m = doc["results"].setdefault(name, {})
            for m, row in rows.items():
                by_m.setdefault(m, {})[str(seed)] = row
            by_m.setdefault("minutes", {})[str(seed)] = round(minutes(run), 1)
            tmp = path.with_suffix(".json.tmp")
            tmp.write_text(json.dumps(doc, indent=1, allow_nan=True))
            tmp.replace(path)

    # the largest budgets first, so that the longest runs start together
    todo = sorted(((name, cfg, seed) for name, cfg in recipes.items() for seed in args.seeds),
                  key=lambda t: -budgets[t[0]])
    with ThreadPoolExecutor(args.parallel) as pool:
        list(pool.map(lambda t: measure(*t), todo))
    table = doc["results"]
    print(f"median distance on the 36 test terrains, {args.steps}-step episodes (m): per seed; median over seeds")
    print("recipe".ljust(14) + "".join(f"{m:>26g}" for m in milestones))
    for name, by_m in table.items():
        seeds, d = distances(by_m, milestones)
        cells = [f"{' / '.join(f'{x:.1f}' for x in row)} ({np.nanmedian(row):.1f})".rjust(26) for row in d]
        print(name.ljust(14) + "".join(cells))
        print(f"  seeds {' / '.join(seeds)}; minutes per run: "
              + " / ".join(f"{by_m['minutes'][s]:.0f}" for s in seeds))
    plot(table, milestones, args)


def distances(by_m: dict, milestones: list[float]) -> tuple[list[str], np.ndarray]:
    """A recipe's seeds (those with a run measured) and their median distances, one row
    per milestone (NaN where a run has none there)."""
    seeds = sorted(by_m["minutes"], key=int)
    return seeds, np.array([[by_m.get(f"{m:g}", {}).get(s, {}).get("median_distance", np.nan) for s in seeds]
                            for m in milestones], dtype=float)


def plot(table: dict, milestones: list[float], args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, by_m in table.items():
        ms = np.array(milestones)
        _, d = distances(by_m, milestones)
        line, = ax.plot(ms, np.nanmedian(d, axis=1), marker="o", label=name)
        for j in range(d.shape[1]):
            ax.scatter(ms, d[:, j], color=line.get_color(), alpha=0.4, s=12)
    ax.set_xlabel("control steps")
    ax.set_ylabel(f"median distance on the test suite, m ({args.steps} steps)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out / "learning.png", dpi=120)


if __name__ == "__main__":
    main()
