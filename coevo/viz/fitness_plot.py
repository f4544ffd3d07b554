"""The fitness figure of a run report: fitness per generation, and below it the
generalist score g of the validated generations with the archive additions."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from coevo.viz.style import KIND_STYLE, OTHER_STYLE, kind_of, new_figure, save_png


def _finite(values: Sequence[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)


def _phase_starts(generations: np.ndarray, phases: np.ndarray) -> list[tuple[int, int]]:
    """``(generation, phase)`` where each phase after the first begins."""
    out = []
    for k in range(1, len(phases)):
        if phases[k] != phases[k - 1]:
            out.append((int(generations[k]), int(phases[k])))
    return out


def _symlog_threshold(reference: np.ndarray, *others: np.ndarray) -> float | None:
    """A symlog threshold when the values span far more than the typical size of
    ``reference`` (a penalty of 1e6 next to returns of 10, even in a few
    generations), else None (a linear axis reads fine)."""
    ref = np.abs(reference[np.isfinite(reference)])
    allv = np.concatenate([np.abs(a[np.isfinite(a)]) for a in (reference, *others)])
    if ref.size < 1 or allv.size < 2:
        return None
    typical = max(1.0, float(np.percentile(ref, 75)))
    return 2.0 * typical if float(allv.max()) > 100.0 * typical else None


def fitness_figure(records: Sequence[Mapping[str, Any]], path: str | Path, *, title: str = "", dpi: int = 110) -> Path:
    """Plot a run's metrics records (``metrics.jsonl``, one per generation) to ``path``.

    Top: best (markers coloured and shaped by the training environment's type,
    ``KIND_STYLE``), mean and median of the population's fitness (return −
    penalty). Bottom: the generalist score g where validated, the archive
    additions (stars) and the score of the archive's last entry (the generalist
    so far). Dotted vertical lines: a new phase (after a partition). Non-finite
    values are left out; an axis turns symlog when some values are orders of
    magnitude beyond the typical best (heavy penalties).
    """
    from matplotlib.ticker import MaxNLocator

    fig = new_figure((11, 7))
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    if not records:
        top.text(0.5, 0.5, "no generation recorded yet", ha="center", va="center", transform=top.transAxes)
        return save_png(fig, path, dpi)
    gen = np.array([int(r["generation"]) for r in records])
    best = _finite([r.get("best") for r in records])
    mean = _finite([r.get("mean") for r in records])
    median = _finite([r.get("median") for r in records])
    kinds = [kind_of(r.get("train_env", "")) for r in records]
    phases = np.array([int(r.get("phase", 0)) for r in records])

    top.plot(gen, mean, color="#ff7f0e", lw=1.0, label="mean")
    top.plot(gen, median, color="#9467bd", lw=1.0, ls="--", label="median")
    top.plot(gen, best, color="#444444", lw=0.6, alpha=0.6)
    ms = 16 if len(gen) <= 200 else 5
    for kind in sorted(set(kinds), key=lambda k: (k not in KIND_STYLE, k)):
        colour, marker = KIND_STYLE.get(kind, OTHER_STYLE)
        sel = np.array([k == kind for k in kinds]) & np.isfinite(best)
        if sel.any():
            top.scatter(gen[sel], best[sel], s=ms, color=colour, marker=marker, zorder=3,
                        label=f"best, trained on {kind or '?'}")
    thr = _symlog_threshold(best, mean, median)
    if thr is not None:
        top.set_yscale("symlog", linthresh=thr)
    top.set_ylabel("fitness (return − penalty)" + (", symlog" if thr is not None else ""))
    top.legend(loc="best", fontsize="small", ncols=2)
    top.grid(alpha=0.3)
    top.set_title(title or "fitness per generation")

    g = _finite([r.get("generalist_score") for r in records])
    added = np.array([bool(r.get("archive_added")) for r in records])
    val = np.isfinite(g)
    if val.any():
        bottom.plot(gen[val], g[val], color="#1f77b4", lw=0.8, marker="." if val.sum() <= 300 else None,
                    ms=4, label="generalist score g (validated)")
        # the score of the archive's last entry so far, per phase
        held = np.full(len(gen), np.nan)
        cur = np.nan
        for k in range(len(gen)):
            if k and phases[k] != phases[k - 1]:
                cur = np.nan
            if added[k] and np.isfinite(g[k]):
                cur = g[k]
            held[k] = cur
        bottom.plot(gen, held, color="#d62728", lw=1.2, drawstyle="steps-post", label="archive's last entry")
        sel = added & val
        bottom.scatter(gen[sel], g[sel], marker="*", s=90, color="#d62728", zorder=4,
                       label=f"archive additions ({int(sel.sum())})")
        bottom.legend(loc="best", fontsize="small")
        thr = _symlog_threshold(g[added & val], g)
        if thr is not None:
            bottom.set_yscale("symlog", linthresh=thr)
    else:
        thr = None
        bottom.text(0.5, 0.5, "no generation validated yet", ha="center", va="center", transform=bottom.transAxes)
    bottom.set_ylabel("generalist score g" + (", symlog" if thr is not None else ""))
    bottom.set_xlabel("generation")
    bottom.xaxis.set_major_locator(MaxNLocator(integer=True))
    bottom.grid(alpha=0.3)
    for ax in (top, bottom):
        for start, phase in _phase_starts(gen, phases):
            ax.axvline(start, color="black", ls=":", lw=0.9)
    for start, phase in _phase_starts(gen, phases):
        bottom.annotate(f"phase {phase}", (start, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(2, -10), textcoords="offset points", fontsize="x-small")
    return save_png(fig, path, dpi)
