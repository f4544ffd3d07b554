"""The figures of a run report, as PNG files.

Each ``*_figure`` function takes plain data (metrics records, archive entries,
score grids) and writes one PNG; matplotlib is imported inside, through its
object API and the Agg canvas only (no pyplot, no global backend switch), as in
``coevo.terrains.render``.

- ``fitness_figure``: best, mean and median fitness per generation, the best
  marked by the training environment's type; below, the generalist score g of the
  validated generations with the archive additions.
- ``morphology_figure``: the 16 leg parameters of the archive entries over the
  generations, one panel each (rows: legs; columns: upper length, upper width,
  lower length, lower width), with the bounds and Gymnasium's body.
- ``scores_figure``: per-environment scores as heatmaps over the terrain
  parameters (``score_grids``), suites side by side, flat alongside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

KIND_STYLE: dict[str, tuple[str, str]] = {
    "flat": ("#2ca02c", "o"),
    "rough": ("#8c564b", "s"),
    "hills": ("#1f77b4", "^"),
}
"""Colour and marker of each terrain type (others: grey diamonds)."""

GRID_AXES: dict[str, tuple[str, str]] = {
    "rough": ("block_size", "floor_height"),
    "hills": ("scale", "floor_height"),
}
"""The two parameters a terrain type's heatmap spans: ``(x axis, y axis)``."""

_OTHER_STYLE = ("#7f7f7f", "D")


def kind_of(terrain: str) -> str:
    """The terrain type of a spec string (``"rough:block_size=2,..."`` -> ``"rough"``)."""
    return str(terrain).split(":", 1)[0].strip()


def _finite(values: Sequence[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)


def _new_figure(size: tuple[float, float]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: str | Path, dpi: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=dpi)
    return path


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


# --------------------------------------------------------------------------- fitness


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

    fig = _new_figure((11, 7))
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    if not records:
        top.text(0.5, 0.5, "no generation recorded yet", ha="center", va="center", transform=top.transAxes)
        return _save(fig, path, dpi)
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
        colour, marker = KIND_STYLE.get(kind, _OTHER_STYLE)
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
    return _save(fig, path, dpi)


# --------------------------------------------------------------------------- morphology


def morphology_figure(
    generations: Sequence[int],
    morphologies: np.ndarray,
    param_names: Sequence[str],
    path: str | Path,
    *,
    last_generation: int | None = None,
    phases: Sequence[int] | None = None,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    default: np.ndarray | None = None,
    dpi: int = 110,
) -> Path:
    """The archive entries' leg parameters over the generations, to ``path``.

    Args:
        generations: ``(k,)`` the generation of each entry, in archive order.
        morphologies: ``(k, 16)`` metres, in ``param_names`` order
            (``coevo.morphology.PARAM_NAMES``: leg-major, then upper length,
            upper width, lower length, lower width).
        last_generation: where the last entry's line ends (the run's last generation).
        phases: ``(k,)`` each entry's phase; a new phase starts a new line.
        lower, upper: ``(16,)`` the bounds, drawn as dashed lines.
        default: ``(16,)`` Gymnasium's body, drawn dotted.
    """
    names = list(param_names)
    m = np.asarray(morphologies, dtype=np.float64).reshape(-1, len(names))
    gens = np.asarray(generations, dtype=np.float64)
    ph = np.zeros(len(gens), dtype=int) if phases is None else np.asarray(phases, dtype=int)
    cols = 4
    rows = max(1, math.ceil(len(names) / cols))
    fig = _new_figure((12, 2.2 * rows + 1))
    axes = np.atleast_2d(fig.subplots(rows, cols, sharex=True, squeeze=False))
    end = float(last_generation) if last_generation is not None else (float(gens.max()) if gens.size else 0.0)
    for k, name in enumerate(names):
        ax = axes[k // cols, k % cols]
        if k < cols * rows:
            leg, _, field = name.rpartition("_")
            leg, _, part = leg.rpartition("_")
            ax.set_title(f"{leg}: {part} {field}", fontsize="small")
        if gens.size:
            for phase in np.unique(ph):
                sel = ph == phase
                x = np.append(gens[sel], end if phase == ph[-1] else gens[np.flatnonzero(ph > phase)[0]])
                y = np.append(m[sel, k], m[sel, k][-1])
                ax.step(x, y, where="post", color="#1f77b4", lw=1.2)
                ax.plot(gens[sel], m[sel, k], ".", color="#1f77b4", ms=5)
        for b in (lower, upper):
            if b is not None:
                ax.axhline(float(b[k]), color="#7f7f7f", ls="--", lw=0.8)
        if default is not None:
            ax.axhline(float(default[k]), color="#2ca02c", ls=":", lw=1.0)
        ax.grid(alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel("m")
    from matplotlib.ticker import MaxNLocator

    for ax in axes[-1]:
        ax.set_xlabel("generation")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if not gens.size:
        fig.suptitle("the archive is empty: no individual validated yet")
    else:
        fig.suptitle(f"leg parameters of the {len(gens)} archive entries (dashed: bounds, dotted: Gymnasium's Ant)")
    return _save(fig, path, dpi)


# --------------------------------------------------------------------------- score heatmaps


@dataclass(frozen=True)
class Grid:
    """Scores of one terrain type of one suite over its two parameters.

    Attributes:
        kind: the terrain type (``rough``, ``hills``).
        x_name, y_name: the parameters on the axes (``GRID_AXES``).
        x, y: the parameter values, ascending.
        values: ``(len(y), len(x))`` scores; NaN where the suite has no such
            environment or it has no score.
        present: ``(len(y), len(x))`` whether the suite has the environment.
    """

    kind: str
    x_name: str
    y_name: str
    x: tuple[float, ...]
    y: tuple[float, ...]
    values: np.ndarray
    present: np.ndarray


@dataclass(frozen=True)
class SuiteScores:
    """A suite's scores arranged for ``scores_figure``: a ``Grid`` per terrain type
    with two parameters, and the environments that are not on a grid (flat, ...)
    by name (NaN: no score)."""

    name: str
    grids: dict[str, Grid]
    singles: dict[str, float]

    @property
    def n_scored(self) -> int:
        n = sum(int(np.sum(np.isfinite(g.values))) for g in self.grids.values())
        return n + sum(1 for v in self.singles.values() if np.isfinite(v))


def score_grids(name: str, terrains: Sequence[str], scores: Mapping[str, float]) -> SuiteScores:
    """Arrange ``scores`` (by canonical terrain name) of the suite ``terrains``
    (canonical names) on the grids of ``GRID_AXES``; a terrain without a score
    gets NaN."""
    from coevo.terrains import to_config

    cells: dict[str, dict[tuple[float, float], float]] = {}
    singles: dict[str, float] = {}
    for t in terrains:
        cfg = to_config(t)
        value = float(scores[t]) if t in scores and scores[t] is not None else float("nan")
        axes = GRID_AXES.get(cfg.kind)
        if axes is None:
            singles[t] = value
            continue
        key = (float(getattr(cfg, axes[0])), float(getattr(cfg, axes[1])))
        cells.setdefault(cfg.kind, {})[key] = value
    grids = {}
    for kind, c in cells.items():
        xs = tuple(sorted({k[0] for k in c}))
        ys = tuple(sorted({k[1] for k in c}))
        values = np.full((len(ys), len(xs)), np.nan)
        present = np.zeros((len(ys), len(xs)), dtype=bool)
        for (x, y), v in c.items():
            i, j = ys.index(y), xs.index(x)
            values[i, j] = v
            present[i, j] = True
        grids[kind] = Grid(kind, GRID_AXES[kind][0], GRID_AXES[kind][1], xs, ys, values, present)
    return SuiteScores(name, grids, singles)


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "−∞" if v < 0 else ("∞" if v > 0 else "")
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.2e}"


def scores_figure(suites: Sequence[SuiteScores], path: str | Path, *, title: str = "", dpi: int = 110,
                  label: str = "score (mean return − penalty)") -> Path:
    """Heatmaps of per-environment scores to ``path``: one row per terrain type
    (``rough``: block_size x floor_height, ``hills``: scale x floor_height), one
    column per suite, side by side; environments off the grids (``flat``) in a
    last column, one cell per suite. One colour scale for every panel; each cell
    shows its value; blank cells have no score (not evaluated); hatched cells are
    not in that suite."""
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    kinds = [k for k in GRID_AXES if any(k in s.grids for s in suites)]
    kinds += sorted({k for s in suites for k in s.grids} - set(kinds))
    single_names = list(dict.fromkeys(n for s in suites for n in s.singles))
    allv = [g.values[np.isfinite(g.values)] for s in suites for g in s.grids.values()]
    allv += [np.array([v for v in s.singles.values() if np.isfinite(v)]) for s in suites]
    finite = np.concatenate(allv) if allv else np.zeros(0)
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if lo == hi:
        lo, hi = lo - 1.0, hi + 1.0
    norm = Normalize(lo, hi)
    cmap = colormaps["viridis"].with_extremes(bad="white")

    nrows = max(1, len(kinds))
    ncols = len(suites) + (1 if single_names else 0)
    widths = [3.0] * len(suites) + ([0.9 * len(suites)] if single_names else [])
    fig = _new_figure((sum(widths) + 1.5, 2.9 * nrows + 0.8))
    gs = fig.add_gridspec(nrows, ncols, width_ratios=widths)
    image = None

    def cell_text(ax, j: float, i: float, v: float, shown: bool) -> None:
        if not shown:
            return
        colour = "white" if math.isfinite(v) and norm(v) < 0.5 else "black"
        ax.text(j, i, _fmt(v), ha="center", va="center", fontsize="x-small", color=colour)

    for r, kind in enumerate(kinds):
        for c, suite in enumerate(suites):
            ax = fig.add_subplot(gs[r, c])
            grid = suite.grids.get(kind)
            if grid is None:
                ax.axis("off")
                ax.text(0.5, 0.5, f"no {kind} in {suite.name}", ha="center", va="center",
                        transform=ax.transAxes, fontsize="small")
                continue
            vals = np.where(np.isfinite(grid.values), grid.values, np.nan)
            image = ax.imshow(vals, origin="lower", cmap=cmap, norm=norm, aspect="auto")
            for i in range(len(grid.y)):
                for j in range(len(grid.x)):
                    if not grid.present[i, j]:
                        ax.add_patch(_hatch(j, i))
                    cell_text(ax, j, i, grid.values[i, j], grid.present[i, j] and not np.isnan(grid.values[i, j]))
            ax.set_xticks(range(len(grid.x)), [f"{v:g}" for v in grid.x])
            ax.set_yticks(range(len(grid.y)), [f"{v:g}" for v in grid.y])
            _cell_borders(ax, len(grid.x), len(grid.y))
            ax.set_xlabel(grid.x_name)
            ax.set_ylabel(grid.y_name)
            n = int(np.sum(np.isfinite(grid.values)))
            ax.set_title(f"{suite.name}: {kind} ({n}/{int(grid.present.sum())} scored)", fontsize="small")
    if single_names:
        ax = fig.add_subplot(gs[0, ncols - 1])
        vals = np.full((len(single_names), len(suites)), np.nan)
        present = np.zeros_like(vals, dtype=bool)
        for j, suite in enumerate(suites):
            for i, n in enumerate(single_names):
                if n in suite.singles:
                    vals[i, j] = suite.singles[n]
                    present[i, j] = True
        image = ax.imshow(np.where(np.isfinite(vals), vals, np.nan), origin="lower", cmap=cmap, norm=norm,
                          aspect="equal")
        for i in range(vals.shape[0]):
            for j in range(vals.shape[1]):
                if not present[i, j]:
                    ax.add_patch(_hatch(j, i))
                cell_text(ax, j, i, vals[i, j], present[i, j] and not np.isnan(vals[i, j]))
        ax.set_xticks(range(len(suites)), [s.name for s in suites])
        ax.set_yticks(range(len(single_names)), [kind_of(n) if kind_of(n) == n else n for n in single_names])
        _cell_borders(ax, len(suites), len(single_names))
        ax.set_title("off the grids", fontsize="small")
        for r in range(1, nrows):
            fig.add_subplot(gs[r, ncols - 1]).axis("off")
    if image is not None:
        fig.colorbar(image, ax=fig.axes, shrink=0.8, label=label)
    fig.suptitle(title or "score per environment (blank: no score; hatched: not in the suite)")
    return _save(fig, path, dpi)


def _cell_borders(ax, nx: int, ny: int) -> None:
    """Thin grey lines between heatmap cells, so a blank cell reads as a cell."""
    ax.set_xticks(np.arange(nx + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(ny + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="#cccccc", lw=0.6)
    ax.tick_params(which="minor", length=0)


def _hatch(j: int, i: int):
    from matplotlib.patches import Rectangle

    return Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", edgecolor="#bbbbbb", lw=0)
