"""``coevo list-strategies``: every registered member of every family, coevo's own
and the installed plugins' (``coevo.plugins``), each with the package it comes from."""

from __future__ import annotations

import json

import typer

from coevo.cli._errors import user_errors


def families() -> dict[str, list[tuple[str, str, str]]]:
    """``family -> [(name, description, package)]``, the plugins loaded first;
    ``package`` is ``coevo`` or a plugin's ``<distribution> <version>``."""
    from coevo.constraints import CONSTRAINTS
    from coevo.encoders import ENCODERS
    from coevo.plugins import load_plugins, plugin_of
    from coevo.schedules import SCHEDULES
    from coevo.strategies import OPTIMIZERS
    from coevo.terrains import SUITES, TERRAINS

    plugins = load_plugins()
    regs = {
        "terrain": TERRAINS, "suite": SUITES, "encoder": ENCODERS, "constraint": CONSTRAINTS,
        "optimizer": OPTIMIZERS, "schedule": SCHEDULES,
    }

    def package(module: str | None) -> str:
        p = plugin_of(module, plugins)
        if p is None:
            return "coevo"
        return f"{p.package} {p.version}" if p.package else f"plugin {p.name}"

    return {fam: [(e.name, e.description, package(e.module)) for e in reg.entries()] for fam, reg in regs.items()}


def list_strategies(as_json: bool = typer.Option(False, "--json", help="One JSON document.")) -> None:
    """List terrain generators, suites, encoders, constraint handlers, optimizers and schedules."""
    with user_errors():  # a plugin that cannot be imported: one line naming it
        fams = families()
    if as_json:
        typer.echo(json.dumps({f: [{"name": n, "description": d, "package": p} for n, d, p in m]
                               for f, m in fams.items()}, indent=1))
        return
    from rich.console import Console
    from rich.table import Table

    t = Table("family", "name", "description", "package")
    for fam, members in fams.items():
        for name, desc, pkg in members:
            t.add_row(fam, name, desc, pkg)
    Console().print(t)
