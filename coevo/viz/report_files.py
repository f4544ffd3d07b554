"""The files of a run's report directory (``coevo report``), named once."""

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
