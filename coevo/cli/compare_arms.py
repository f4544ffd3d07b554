"""``coevo compare``'s arms: a sweep's runs grouped by arm, with the mean and std
over the seeds (`group_arms`), on two measures per suite the statistics of
``coevo.evaluation.statistics`` (`arm_statistics`), and the panels of ``--plot``'s
terrain × arm figure (`plot_panels`, drawn by ``coevo.viz.arms_plot``).

The measures (`MEASURES`) are each run's value on a suite: its median distance
over the suite's terrains and its share of terrains walked ≥ 10 m. Per arm: the
median over its seeds with a percentile bootstrap 95 % interval; per arm other
than the reference: a two-sided Mann–Whitney U test against the reference arm,
its p-value Holm-corrected over the arms tested (per suite and measure), and
Cliff's δ. The bootstrap draws from a ``SeedSequence`` of the arm's run seeds
(``coevo.run.seeding.BOOTSTRAP``), so the same runs give the same interval.
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path

MEASURES = {"median_distance": "median distance (m)", "walks": "share of terrains ≥ 10 m"}
"""Each run's value the statistics are on: its suite summary's key, and what it is."""


def is_ensemble(row: dict) -> bool:
    """Whether a compare row reads its run as the ensemble of its partition generalists."""
    return "reading" in row.get("entry", {})


def group_arms(rows: list[dict], suites: list[str]) -> dict[str, dict]:
    """Per arm of the sweeps among ``rows`` (in their order): its runs and, per
    suite, the mean and std over them of each run's score mean and median distance,
    over the runs evaluated (``evaluated``: how many; NaN when none is)."""
    import numpy as np

    def mean_std(values: list[float]) -> tuple[float, float]:
        x = np.array([v for v in values if math.isfinite(v)], dtype=float)
        return (float(np.mean(x)), float(np.std(x))) if x.size else (math.nan, math.nan)

    groups: dict[str, list[dict]] = {}
    for r in rows:
        if r.get("arm") is not None:
            groups.setdefault(r["arm"], []).append(r)
    out = {}
    for arm, rs in groups.items():
        per = {}
        for s in suites:
            means = [float(r["suites"][s]["mean"]) for r in rs]
            (m, m_std), (d, d_std) = mean_std(means), mean_std([r["suites"][s].get("median_distance", math.nan) for r in rs])
            per[s] = {"mean": m, "mean_std": m_std, "median_distance": d, "median_distance_std": d_std,
                      "evaluated": sum(map(math.isfinite, means))}
        out[arm] = {"runs": [Path(r["run"]).name for r in rs], "seeds": [r["seed"] for r in rs], "suites": per}
    return out


def check_reference(arms: dict[str, dict], reference: str | None) -> str | None:
    """The reference arm: ``reference``, or the first arm; ValueError naming
    ``--reference`` for an arm the sweeps lack, or when there are no arms."""
    if reference is None:
        return next(iter(arms), None)
    if not arms:
        raise ValueError(f"--reference {reference!r}: only with a sweep directory (it names one of its arms)")
    if reference not in arms:
        raise ValueError(f"--reference {reference!r}: not an arm of the sweep; arms: {', '.join(arms)}")
    return reference


def arm_statistics(rows: list[dict], arms: dict[str, dict], suites: list[str], reference: str) -> None:
    """Add ``stats`` to each arm's suites in ``arms`` (`group_arms`): per measure of
    `MEASURES`, ``values`` (one per run, None: not evaluated), ``n`` (the finite
    ones), ``median``, ``ci95`` (``[low, high]``), ``test`` against ``reference``
    (``U``, ``p``, ``p_holm``, ``delta``) and ``na`` (why a number is missing, e.g.
    ``1 seed``); None where there is no number."""
    import numpy as np

    from coevo.evaluation.statistics import MIN_SEEDS, holm, median_interval, rank_test
    from coevo.run.seeding import BOOTSTRAP, child_seed

    by_arm: dict[str, list[dict]] = {}
    for r in rows:
        if r.get("arm") in arms:
            by_arm.setdefault(r["arm"], []).append(r)
    for s in suites:
        for k, measure in enumerate(MEASURES):
            finite = {}
            for arm, rs in by_arm.items():
                values = [r["suites"][s].get(measure, math.nan) for r in rs]
                x = [v for v in values if math.isfinite(v)]
                root = np.random.SeedSequence([int(r["seed"]) for r in rs])
                rng = np.random.default_rng(child_seed(root, BOOTSTRAP, k, zlib.crc32(s.encode())))
                ci = median_interval(x, rng)
                finite[arm] = x
                arms[arm]["suites"][s].setdefault("stats", {})[measure] = {
                    "values": [v if math.isfinite(v) else None for v in values], "n": len(x),
                    "median": float(np.median(x)) if x else None, "ci95": None if ci is None else list(ci),
                    "test": None, "na": None if len(x) >= MIN_SEEDS else f"{len(x)} seed{'s' * (len(x) != 1)}",
                }
            tests = {arm: rank_test(x, finite[reference]) for arm, x in finite.items() if arm != reference}
            done = [arm for arm, t in tests.items() if t is not None]
            for arm, p in zip(done, holm([tests[a]["p"] for a in done])):
                arms[arm]["suites"][s]["stats"][measure]["test"] = {**tests[arm], "p_holm": p}
            few = len(finite[reference]) < MIN_SEEDS
            for arm in tests:
                st = arms[arm]["suites"][s]["stats"][measure]
                if tests[arm] is None and st["na"] is None and few:
                    st["na"] = f"reference: {len(finite[reference])} seed{'s' * (len(finite[reference]) != 1)}"


METHODS = {
    "interval": "percentile bootstrap 95 % interval of the median over the seeds (scipy.stats.bootstrap, "
                "9999 resamples, seeded from the arm's run seeds)",
    "test": "two-sided Mann-Whitney U test against the reference arm (scipy.stats.mannwhitneyu, method auto); "
            "U counts the pairs where the arm is above the reference, ties half",
    "correction": "Holm's step-down over the arms tested, per suite and measure",
    "effect": "Cliff's delta = 2U/(n1 n2) - 1 (the rank-biserial correlation): +1 when every run of the arm "
              "is above every run of the reference",
    "measures": dict(MEASURES),
}
"""What the JSON's ``statistics`` says of each number."""


def plot_panels(rows: list[dict], suites: list[str], names: list[str], what: dict[str, str]) -> list:
    """``--plot``'s panels (``coevo.viz.arms_plot.Panel``), one per suite (``what``
    it is, by name): per arm (a run outside a sweep is its own, by its name in
    ``names``) and terrain, the median of its runs' distances."""
    import numpy as np

    from coevo.cli.tables import terrain_labels
    from coevo.evaluation.cache import suite_terrains
    from coevo.viz.arms_plot import Panel, difficulty_order

    groups: dict[str, list[dict]] = {}
    for r, name in zip(rows, names):
        groups.setdefault(r.get("arm") or name, []).append(r)
    panels = []
    for s in suites:
        terrains = difficulty_order(suite_terrains(s))
        labels, legend = terrain_labels(terrains)
        values = []
        for rs in groups.values():
            line = []
            for t in terrains:
                d = [x for r in rs if math.isfinite(x := r["_distances"][s].get(t, math.nan))]
                line.append(float(np.median(d)) if d else math.nan)
            values.append(line)
        title = f"{s} ({what.get(s, s)}), {len(terrains)} terrains"
        title += "".join(f"; {x.removeprefix('terrains: ')}" for x in legend)  # what the labels' values are
        if all(map(is_ensemble, rows)):
            title += "; each run read as the ensemble of its partition generalists"
        elif any(map(is_ensemble, rows)):
            title += "; '... ensemble': per terrain the best of the runs' partition generalists"
        panels.append(Panel(title, list(groups), terrains, [labels[t] for t in terrains], values))
    return panels
