"""``report.html``: the report's Markdown page as one self-contained HTML file.

The page is converted by markdown-it-py (CommonMark with tables; rich, a coevo
dependency, already depends on it) and every image it shows is embedded as a
``data:`` URI, so the file can be mailed or moved alone; links (the grid video)
stay relative to the report directory.
"""

from __future__ import annotations

import base64
import html
import mimetypes
import re
from pathlib import Path

from coevo.files import atomic_write_bytes

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; }
img { max-width: 100%; height: auto; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; }
td:nth-child(n+2) { font-variant-numeric: tabular-nums; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""

_IMG = re.compile(r'(<img\b[^>]*?\bsrc=")([^"]+)(")')


def data_uri(path: Path) -> str:
    """``path``'s bytes as a ``data:`` URI (its type from the file name)."""
    kind = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
    return f"data:{kind};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def to_html(markdown_text: str, base: Path, *, title: str) -> str:
    """The page as HTML, images under ``base`` embedded (a missing image keeps its
    relative ``src``, which a browser shows as broken)."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(markdown_text)

    def embed(m: re.Match) -> str:
        src = html.unescape(m.group(2))
        f = base / src
        if "://" in src or src.startswith("data:") or not f.is_file():
            return m.group(0)
        return m.group(1) + data_uri(f) + m.group(3)

    body = _IMG.sub(embed, body)
    return (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}</body>\n</html>\n")


def write_html(markdown_text: str, base: Path, path: Path, *, title: str) -> Path:
    """Write ``to_html`` to ``path`` atomically; returns ``path``."""
    atomic_write_bytes(path, to_html(markdown_text, base, title=title).encode("utf-8"))
    return path
