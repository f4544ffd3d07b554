"""Tables of ``coevo evaluate`` and ``coevo compare`` in four formats, each name whole.

A ``Table`` is a title, column headers, rows of strings and notes (legend lines).
``table`` format prints it with Rich, split into several tables that each repeat
the first (label) column when it is wider than the terminal (80 columns piped), so no
cell wraps and no header or name is cut; ``markdown`` is one pipe table per table;
``csv`` and ``json`` are the commands' own flat documents (``write_csv``).

``terrain_labels`` gives terrains short, distinct labels (``rough 2/0.4``: the spec's
values without their keys) and the legend lines saying what the values are.
"""

from __future__ import annotations

import csv
import sys
from dataclasses import dataclass, field
from typing import Iterable, Sequence

FORMATS = ("table", "markdown", "csv", "json")
EMPTY = ("", "-")


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    optional: set[str] = field(default_factory=set)
    """Columns dropped when the same in every row (of several); empty columns always are."""

    def pruned(self) -> "Table":
        """Without the columns empty in every row and the ``optional`` ones constant over the rows."""
        keep = []
        for i, c in enumerate(self.columns):
            vals = [r[i] for r in self.rows]
            if i > 0 and vals and all(v in EMPTY for v in vals):
                continue
            if c in self.optional and len(vals) > 1 and len(set(vals)) == 1:
                continue
            keep.append(i)
        return Table(self.title, [self.columns[i] for i in keep], [[r[i] for i in keep] for r in self.rows],
                     list(self.notes))


def check_format(fmt: str, as_json: bool) -> str:
    """The chosen format (``--json`` is ``--format json``); ValueError for an unknown one."""
    if as_json:
        return "json"
    if fmt not in FORMATS:
        raise ValueError(f"--format {fmt!r}: one of {', '.join(FORMATS)}")
    return fmt


def print_tables(tables: Sequence[Table], fmt: str, lines: Iterable[str] = ()) -> None:
    """``lines`` (text before the tables), then the tables in ``fmt`` (table or markdown)."""
    tables = [t.pruned() for t in tables]
    if fmt == "markdown":
        out = [*lines]
        for t in tables:
            out += [""] * bool(out) + [f"### {t.title}", "", _md_row(t.columns), _md_row(["---"] * len(t.columns)),
                    *(_md_row(r) for r in t.rows)]
            out += ["", *t.notes] if t.notes else []
        sys.stdout.write("\n".join(out) + "\n")
        return
    from rich.console import Console

    c = Console(soft_wrap=True, highlight=False)  # prose lines stay one line piped
    for line in lines:
        c.print(line, markup=False)
    for t in tables:
        for part in _split(t, c.width):
            c.print(_rich(part), soft_wrap=False)
        for n in t.notes:
            c.print(n, markup=False)


def write_csv(header: list[str], rows: list[list]) -> None:
    w = csv.writer(sys.stdout, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def _rich(t: Table):
    from rich import box
    from rich.table import Table as RichTable

    rt = RichTable(title=t.title, box=box.SIMPLE_HEAD, pad_edge=False, show_edge=False, collapse_padding=True,
                   title_justify="left")
    for i, c in enumerate(t.columns):
        rt.add_column(c, no_wrap=True, justify="left" if i == 0 else "right")
    for r in t.rows:
        rt.add_row(*r)
    return rt


def width(t: Table) -> int:
    """Characters the Rich table of ``t`` takes on one line per row (Rich's own measure)."""
    from rich.console import Console

    return Console(width=100_000).measure(_rich(t)).maximum


def _split(t: Table, limit: int) -> list[Table]:
    """``t`` as tables of at most ``limit`` characters, each starting with ``t``'s first column."""
    if width(t) <= limit or len(t.columns) <= 2:
        return [t]
    parts, cols = [], [0]
    for i in range(1, len(t.columns)):
        trial = Table(t.title, [t.columns[j] for j in cols + [i]], [[r[j] for j in cols + [i]] for r in t.rows])
        if len(cols) > 1 and width(trial) > limit:
            parts.append(cols)
            cols = [0]
        cols.append(i)
    parts.append(cols)
    n = len(parts)
    return [Table(f"{t.title} ({k + 1}/{n})", [t.columns[j] for j in p], [[r[j] for j in p] for r in t.rows])
            for k, p in enumerate(parts)]


# --------------------------------------------------------------------------- terrain labels


def _parse(name: str) -> tuple[str, dict[str, str]]:
    """A canonical terrain spec as its kind and parameters (values as the spec writes
    them), in the order of the kind's config fields."""
    from coevo.terrains import parse_terrain_spec

    kind, _, rest = name.partition(":")
    written = dict(p.split("=", 1) for p in rest.split(",") if "=" in p)
    order = [k for k in parse_terrain_spec(name).model_dump() if k in written]
    return kind, {k: written[k] for k in order + sorted(set(written) - set(order))}


def terrain_labels(names: Sequence[str]) -> tuple[dict[str, str], list[str]]:
    """Short labels of the terrains ``names`` (canonical specs), distinct for distinct
    terrains: the kind, then the values of the parameters that differ between the
    terrains of that kind (all but the seed when only one), without their keys; and a
    legend line per kind with parameters: what the values are and what all share."""
    by_kind: dict[str, list[dict[str, str]]] = {}
    for n in dict.fromkeys(names):
        kind, params = _parse(n)
        by_kind.setdefault(kind, []).append(params)
    keys_of: dict[str, list[str]] = {}
    legend = []
    for kind, plist in by_kind.items():
        keys = list(dict.fromkeys(k for p in plist for k in p))
        varying = [k for k in keys if len({p.get(k) for p in plist}) > 1]
        shown = varying or [k for k in keys if k != "seed"]
        keys_of[kind] = shown
        if not keys:
            continue
        same = [f"{k}={plist[0].get(k)}" for k in keys if k not in shown]
        legend.append(f"{kind} {'/'.join(shown)}" + (f" ({', '.join(same)})" if same else "") if shown
                      else f"{kind}: {', '.join(same)}")
    labels = {}
    for n in names:
        kind, params = _parse(n)
        vals = [params.get(k, "-") for k in keys_of[kind]]
        labels[n] = f"{kind} {'/'.join(vals)}" if vals else kind
    return labels, (["terrains: " + "; ".join(legend)] if legend else [])
