"""The files of a run's report directory (``coevo report``), named once, and the
`Report` that lists what was written (``coevo.viz.report`` builds it,
``coevo.viz.report_page`` reads it)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


CACHE_FILE = "evaluation.json"
REPORT_FILE = "report.md"
HTML_FILE = "report.html"
FIGURES = {"fitness": "fitness.png", "morphology": "morphology.png", "scores": "scores.png",
           "distances": "distances.png", "body": "body.png", "grid": "grid.png"}
GRID_VIDEO = "grid.mp4"
"""The tiled video ``coevo report --video`` renders (``coevo render --suite test --grid 3x3``)."""
SUITE_NAMES = ("train", "test")
GRID_SUITE = "test"
"""The suite the report's still and video show (evenly spread over it)."""
GRID = (3, 3)


@dataclass
class Report:
    """What ``build_report`` wrote (paths in ``out_dir``) and noticed."""

    out_dir: Path
    page: Path
    figures: dict[str, Path] = field(default_factory=dict)
    scores: dict[str, dict[str, float]] = field(default_factory=dict)  # suite -> terrain -> score
    distances: dict[str, dict[str, float]] = field(default_factory=dict)  # suite -> terrain -> distance walked, m
    sources: dict[str, str] = field(default_factory=dict)  # terrain -> "validation" | "evaluated"
    notes: list[str] = field(default_factory=list)
    evaluated: int = 0
    html: Path | None = None
    video: Path | None = None
    steps: int = 0  # control steps of the episodes evaluated and shown
