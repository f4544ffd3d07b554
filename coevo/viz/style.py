"""What the report's figures share: each terrain type's colour and marker, and the
Agg canvas a figure is drawn on and saved from.

matplotlib is imported inside, through its object API and the Agg canvas only (no
pyplot, no global backend switch), as in ``coevo.terrains.render``.
"""

from __future__ import annotations

from pathlib import Path

KIND_STYLE: dict[str, tuple[str, str]] = {
    "flat": ("#2ca02c", "o"),
    "rough": ("#8c564b", "s"),
    "hills": ("#1f77b4", "^"),
}
"""Colour and marker of each terrain type (others: grey diamonds)."""

OTHER_STYLE: tuple[str, str] = ("#7f7f7f", "D")
"""Colour and marker of a terrain type not in ``KIND_STYLE``."""

MARKER_SYMBOLS = {"o": "●", "s": "■", "^": "▲", "D": "◆"}
"""Each marker as a text symbol, for captions that name them."""


def kind_of(terrain: str) -> str:
    """The terrain type of a spec string (``"rough:block_size=2,..."`` -> ``"rough"``)."""
    return str(terrain).split(":", 1)[0].strip()


def new_figure(size: tuple[float, float]):
    """A matplotlib ``Figure`` of ``size`` inches, constrained layout, on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


FIGURE_FORMATS = ("png", "svg", "pdf")
"""The file types a figure is saved as, by the path's extension (`save_figure`)."""


def save_png(fig, path: str | Path, dpi: int) -> Path:
    """Write ``fig`` as a PNG to ``path`` (its folder made if missing), atomically; returns the path."""
    return save_figure(fig, path, dpi, "png")


def save_figure(fig, path: str | Path, dpi: int, fmt: str | None = None) -> Path:
    """Write ``fig`` to ``path`` (its folder made if missing), atomically, as ``fmt``
    (default: the extension, one of `FIGURE_FORMATS`); returns the path."""
    import io

    from coevo.files import atomic_write_bytes

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt or path.suffix.lower().lstrip("."), dpi=dpi)
    atomic_write_bytes(path, buf.getvalue())  # a link at path is replaced, never written through
    return path
