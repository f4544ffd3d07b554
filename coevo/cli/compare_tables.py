"""``coevo compare``'s tables: what each run is and spent, its scores and distances per
suite and terrain type, per arm of a sweep; blanks explained (``coevo.cli.tables``)."""

from __future__ import annotations

from pathlib import Path

from coevo.cli.compare_arms import is_ensemble
from coevo.cli.tables import Table, print_tables, write_csv

LABEL = {"train": "interpolation", "test": "extrapolation"}
SETUP = ("optimizer", "encoder", "constraints", "schedule", "seed")


def run_names(rows: list[dict]) -> list[str]:
    """Each run's directory name, or its whole path where two names are the same;
    `` ensemble`` after it where the row reads the run as its partition ensemble."""
    def mark(r: dict) -> str:
        return " ensemble" if is_ensemble(r) else ""

    names = [Path(r["run"]).name + mark(r) for r in rows]
    return [n if names.count(n) == 1 else r["run"] + mark(r) for n, r in zip(names, rows)]


def _groups(rows: list[dict], suites: list[str]) -> list[tuple[str, str | None]]:
    kinds = sorted({k for r in rows for s in suites for k in r["suites"][s]["by_type"]})
    return [(s, None) for s in suites] + [(s, k) for s in suites for k in kinds]


def _cell(r: dict, s: str, k: str | None) -> dict | None:
    d = r["suites"][s] if k is None else r["suites"][s]["by_type"].get(k)
    return d if d and d.get("n", 0) else None


def _head(s: str, k: str | None) -> str:
    return s if k is None else f"{s} {k}"


def print_comparison(rows: list[dict], arms: dict, suites: list[str], fmt: str, again: str = "",
                     reference: str | None = None, entry: str = "last") -> None:
    names = run_names(rows)
    groups = _groups(rows, suites)
    if fmt == "csv":
        head = ["run", "arm", *SETUP, "generations", "episodes", "env_steps"]
        for s, k in groups:
            head += [f"{_head(s, k).replace(' ', '_')}_{m}" for m in ("mean", "std", "median_distance_m")]
        out = []
        for n, r in zip(names, rows):
            line = [n, r.get("arm") or "", *(r[c] for c in SETUP), r["generations"], r["evaluations"], r["env_steps"]]
            for s, k in groups:
                d = _cell(r, s, k)
                line += ["", "", ""] if d is None else [d["mean"], d["std"], d.get("median_distance", "")]
            out.append(line)
        write_csv(head, out)
        return
    setup = [c for c in SETUP if len({r[c] for r in rows}) > 1]
    same = [f"{c} {rows[0][c]}" for c in SETUP if c not in setup]
    runs = Table("runs", ["run", *setup, "generations", "episodes", "control steps"])
    runs.rows = [[n, *(str(r[c]) for c in setup), str(r["generations"]), f"{r['evaluations']:,}",
                  f"{r['env_steps']:,}"] for n, r in zip(names, rows)]
    runs.notes = [("all runs: " if len(rows) > 1 else "setup: ") + ", ".join(same)] if same else []
    ensemble = all(map(is_ensemble, rows))  # every row; some: they say so by name
    who = "the partition ensemble" if ensemble else "the generalist"
    score = Table(f"score of {who} (mean ± std over the environments)", ["run", *(_head(s, k) for s, k in groups)])
    dist = Table("median distance walked (m)" + ", partition ensemble" * ensemble, ["run", *(_head(s, k) for s, k in groups)])
    if any(map(is_ensemble, rows)):
        runs.notes.append(("each run" if ensemble else "'... ensemble': the run")
                          + " read as an ensemble of its partition generalists, per terrain the best of them "
                          "(archive entries " + "; ".join(f"{n}: {', '.join(str(m['index']) for m in r['entry']['members'])}"
                                                          for n, r in zip(names, rows) if is_ensemble(r)) + ")")
    for n, r in zip(names, rows):
        cells = [_cell(r, s, k) for s, k in groups]
        score.rows.append([n, *("-" if d is None else f"{d['mean']:.1f} ± {d['std']:.1f}" for d in cells)])
        dist.rows.append([n, *("-" if d is None else f"{d.get('median_distance', float('nan')):.1f}" for d in cells)])
    dist.notes = [", ".join(f"{s}: {LABEL.get(s, s)}" for s in suites) + "; a type: that suite's terrains of the type"]
    dist.notes += _blanks(rows, names, again, entry)
    tables = [runs, score, dist]
    if arms:
        a = Table("per arm: mean ± std over its runs (seeds)" + ", partition ensembles" * ensemble,
                  ["arm", "runs", *(f"{s} score" for s in suites), *(f"{s} distance m" for s in suites)])
        for name, g in arms.items():
            a.rows.append([name, str(len(g["runs"])), *(_pm(g["suites"][s], "mean") for s in suites),
                           *(_pm(g["suites"][s], "median_distance") for s in suites)])
        partial = [f"{name} {s} {g['suites'][s]['evaluated']} of {len(g['runs'])}" for name, g in arms.items()
                   for s in suites if g["suites"][s]["evaluated"] < len(g["runs"])]
        a.notes = ["over the runs evaluated: " + "; ".join(partial)] if partial else []
        tables.append(a)
        tables += stats_tables(arms, suites, reference)
    print_tables(tables, fmt)


def _pm(cell: dict, key: str) -> str:
    """``mean ± std`` of an arm's suite cell (``compare_arms.group_arms``), "-" when no run was evaluated."""
    import math

    return f"{cell[key]:.1f} ± {cell[key + '_std']:.1f}" if math.isfinite(cell[key]) else "-"


def _blanks(rows: list[dict], names: list[str], again: str, entry: str = "last") -> list[str]:
    """One line per run and suite left blank (``--no-evaluate``): why, and the command
    that fills it (``again``: the options besides ``--entry``, which is each row's)."""
    out = []
    for n, r in zip(names, rows):
        row_entry = "ensemble" if is_ensemble(r) else ("last" if entry == "ensemble" else entry)
        opts = "".join(f" {o}" for o in (again, f"--entry {row_entry}" * (row_entry != "last")) if o)
        for s, why in r.get("blanks", {}).items():
            out.append(f"- {n} {s}: {why}; fill it: coevo compare {r['run']} --suite {s}{opts}")
    return out


def stats_tables(arms: dict, suites: list[str], reference: str) -> list[Table]:
    """Per suite and measure (``compare_arms.MEASURES``), one row per arm: seeds, the
    median over them, its bootstrap interval, and the test against ``reference``."""
    from coevo.cli.compare_arms import MEASURES

    out = []
    for s in suites:
        for measure, what in MEASURES.items():
            num = "{:.1f}" if measure == "median_distance" else "{:.2f}"
            t = Table(f"{s}: each run's {what}, per arm", ["arm", "seeds", "median", "95 % interval", "U", "p",
                                                         "p Holm", "δ"])
            for arm, g in arms.items():
                st = g["suites"][s]["stats"][measure]
                na = f"n/a ({st['na']})" if st["na"] else None
                ci = na if st["ci95"] is None else "[" + ", ".join(num.format(v) for v in st["ci95"]) + "]"
                row = [arm, str(st["n"]), "-" if st["median"] is None else num.format(st["median"]), ci or "-"]
                test = st["test"]
                if arm == reference:
                    row += ["reference", "", "", ""]
                elif test is None:
                    row += [na or "-", "", "", ""]
                else:
                    row += [f"{test['U']:g}", f"{test['p']:.3g}", f"{test['p_holm']:.3g}", f"{test['delta']:+.2f}"]
                t.rows.append(row)
            out.append(t)
    if out:
        out[-1].notes = [f"median over each arm's seeds, percentile bootstrap 95 % interval (9999 resamples, seeded "
                         f"from the arm's run seeds); U, p: two-sided Mann-Whitney U test against {reference}; "
                         f"p Holm: Holm-corrected over the arms tested; δ: Cliff's delta (+1: every run of the arm "
                         f"above every run of {reference})"]
    return out
