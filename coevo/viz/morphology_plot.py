"""The morphology figure of a run report: the 16 leg parameters of the archive
entries over the generations, one panel each (rows: legs; columns: upper length,
upper width, lower length, lower width), with the bounds and Gymnasium's body."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from coevo.viz.style import new_figure, save_png


def _generations(x: float, _pos=None) -> str:
    """A generation tick: ``12500`` as ``12.5k`` from 10,000 on (long runs' labels stay apart)."""
    return f"{x / 1000:g}k" if abs(x) >= 10_000 else f"{x:g}"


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
            (``coevo.body.morphology.PARAM_NAMES``: leg-major, then upper length,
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
    fig = new_figure((12, 2.2 * rows + 1))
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
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4, integer=True))  # 4 labels fit a 3-inch panel to 6 digits
        ax.xaxis.set_major_formatter(_generations)
    if not gens.size:
        fig.suptitle("the archive is empty: no individual validated yet")
    else:
        fig.suptitle(f"leg parameters of the {len(gens)} archive entries (dashed: bounds, dotted: Gymnasium's Ant)")
    return save_png(fig, path, dpi)
