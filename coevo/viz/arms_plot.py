"""The terrain × arm figure of ``coevo compare --plot``: per arm (a row) and terrain
(a column), the median over the arm's seeds of the distance walked, one panel per
suite, one colour bar in metres shared by the panels.

Terrains are ordered by difficulty as their parameters say (`difficulty_order`): by
type (flat, rough, hills, then any other), then by floor height (the elevation range,
m) ascending, then by the type's other parameters in its config's order (rough: block
size; hills: scale) and the seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from coevo.viz.style import kind_of, new_figure, save_figure

KIND_ORDER = ("flat", "rough", "hills")
"""Terrain types, easiest first; others follow, by name."""
DPI = 150


@dataclass(frozen=True)
class Panel:
    """One suite's grid: ``values[i][j]`` is arm ``arms[i]``'s median distance (m) on
    ``terrains[j]`` (NaN: no run of the arm has it), ``labels[j]`` its tick label."""

    title: str
    arms: list[str]
    terrains: list[str]
    labels: list[str]
    values: list[list[float]]


def difficulty_order(terrains: Sequence[str]) -> list[str]:
    """``terrains`` (canonical specs) in the order of the module docstring."""
    from coevo.terrains import parse_terrain_spec

    def key(t: str):
        kind = kind_of(t)
        params = parse_terrain_spec(t).model_dump()
        rest = [float(v) for k, v in params.items()
                if k not in ("kind", "floor_height") and isinstance(v, (int, float)) and not isinstance(v, bool)]
        rank = KIND_ORDER.index(kind) if kind in KIND_ORDER else len(KIND_ORDER)
        return rank, kind, float(params.get("floor_height", 0.0)), rest

    return sorted(terrains, key=key)


def arms_figure(panels: Sequence[Panel]):
    """The figure: a heatmap per panel, stacked, arms as rows, terrains as columns."""
    import numpy as np
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    finite = [v for p in panels for row in p.values for v in row if math.isfinite(v)]
    norm = Normalize(vmin=min([0.0, *finite]), vmax=max([1.0, *finite]))
    cmap = colormaps["viridis"].with_extremes(bad="lightgrey")
    n_cols = max(len(p.terrains) for p in panels)
    heights = [0.35 * len(p.arms) + 1.4 for p in panels]
    fig = new_figure((max(6.0, 0.2 * n_cols + 2.5), sum(heights) + 0.3))
    axes = fig.subplots(len(panels), 1, squeeze=False, height_ratios=heights)[:, 0]
    image = None
    for ax, p in zip(axes, panels):
        image = ax.imshow(np.array(p.values, dtype=float), cmap=cmap, norm=norm, aspect="auto",
                          interpolation="nearest")
        ax.set_title(p.title, fontsize=9, loc="left")
        ax.set_yticks(range(len(p.arms)), p.arms, fontsize=8)
        ax.set_xticks(range(len(p.terrains)), p.labels, fontsize=6, rotation=90)
    bar = fig.colorbar(image, ax=list(axes), shrink=0.9, pad=0.01)
    bar.set_label("distance walked, median over seeds (m)", fontsize=8)
    return fig


def save_arms_figure(panels: Sequence[Panel], path: Path) -> Path:
    """Draw `arms_figure` and write it atomically to ``path`` (``.png``, ``.svg`` or
    ``.pdf``: ``coevo.viz.style.save_figure``); an SVG keeps its text as text."""
    from matplotlib import rc_context

    fig = arms_figure(panels)
    with rc_context({"svg.fonttype": "none"}):
        return save_figure(fig, path, DPI)
