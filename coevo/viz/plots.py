"""The figures of a run report, as PNG files.

Each ``*_figure`` function takes plain data (metrics records, archive entries,
score grids) and writes one PNG; matplotlib is imported inside, through its
object API and the Agg canvas only (no pyplot, no global backend switch), as in
``coevo.terrains.render``.

- ``fitness_figure`` (``fitness_plot.py``): best, mean and median fitness per
  generation, the best marked by the training environment's type; below, the
  generalist score g of the validated generations with the archive additions.
- ``morphology_figure`` (``morphology_plot.py``): the 16 leg parameters of the
  archive entries over the generations, one panel each (rows: legs; columns:
  upper length, upper width, lower length, lower width), with the bounds and
  Gymnasium's body.
- ``scores_figure`` (``scores_plot.py``): per-environment scores as heatmaps over
  the terrain parameters (``score_grids``, ``Grid``, ``SuiteScores``,
  ``GRID_AXES``), suites side by side, flat alongside.
- ``KIND_STYLE`` and ``kind_of`` (``style.py``): each terrain type's colour and
  marker (the fitness figure's markers, named in ``report.md``), and the Agg
  canvas every figure is drawn on.

This module gathers them, so callers import every figure from one place.
"""

from __future__ import annotations

# _symlog_threshold, private, stays importable here: tests/viz/test_plots.py checks the
# fitness figure's axis rule through this module.
from coevo.viz.fitness_plot import _symlog_threshold, fitness_figure
from coevo.viz.morphology_plot import morphology_figure
from coevo.viz.scores_plot import GRID_AXES, Grid, SuiteScores, score_grids, scores_figure
from coevo.viz.style import KIND_STYLE, kind_of

__all__ = [
    "GRID_AXES",
    "KIND_STYLE",
    "Grid",
    "SuiteScores",
    "fitness_figure",
    "kind_of",
    "morphology_figure",
    "score_grids",
    "scores_figure",
]
