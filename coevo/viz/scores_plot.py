"""The per-environment score heatmaps of a run report: ``score_grids`` arranges a
suite's scores over its terrain types' two parameters (``GRID_AXES``),
``scores_figure`` draws the suites side by side, flat alongside."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from coevo.viz.style import kind_of, new_figure, save_png

GRID_AXES: dict[str, tuple[str, str]] = {
    "rough": ("block_size", "floor_height"),
    "hills": ("scale", "floor_height"),
}
"""The two parameters a terrain type's heatmap spans: ``(x axis, y axis)``."""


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
    fig = new_figure((sum(widths) + 1.5, 2.9 * nrows + 0.8))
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
    return save_png(fig, path, dpi)


def _cell_borders(ax, nx: int, ny: int) -> None:
    """Thin grey lines between heatmap cells, so a blank cell reads as a cell."""
    ax.set_xticks(np.arange(nx + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(ny + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="#cccccc", lw=0.6)
    ax.tick_params(which="minor", length=0)


def _hatch(j: int, i: int):
    from matplotlib.patches import Rectangle

    return Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", edgecolor="#bbbbbb", lw=0)
