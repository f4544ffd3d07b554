"""Plugins: members of coevo's families that live in other packages.

An installed package extends coevo by declaring an entry point in the group
``coevo.plugins``, e.g. in its ``pyproject.toml``::

    [project.entry-points."coevo.plugins"]
    stairs = "coevo_stairs"          # NAME = "module"

`load_plugins` imports each such module; importing it registers its members with the
families' registries (``TERRAINS``, ``ENCODERS``, ``CONSTRAINTS``, ``OPTIMIZERS``,
``SCHEDULES``), exactly as coevo's own packages register theirs. coevo calls it before
it parses a config: in the CLI's commands, in every worker process of every backend
and in the library's entry points (``coevo.train``, ``coevo.load_walker``, ``Trainer``
via ``coevo.run.load``). A module that fails to import is a `PluginError`, one line
naming the plugin. A run directory records the plugins it was made with
(``provenance.json``); ``coevo.run.provenance.check_run_plugins`` refuses, in one
line, a run whose plugin is not installed. This module imports no other part of
coevo (the registries import it, to load the plugins for a name they do not hold).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Iterable

GROUP = "coevo.plugins"
"""The entry-point group coevo reads."""


class PluginError(ValueError):
    """A plugin cannot be imported, or a run needs one that is not installed (one line)."""


@dataclass(frozen=True)
class Plugin:
    """One ``coevo.plugins`` entry point: ``name = "module"`` of ``package`` (its
    distribution) at ``version``."""

    name: str
    module: str
    package: str | None
    version: str | None

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "module": self.module, "package": self.package, "version": self.version}


def installed() -> list[Plugin]:
    """The installed ``coevo.plugins`` entry points, sorted by name (nothing is imported)."""
    from importlib import metadata

    out = {}
    for ep in metadata.entry_points(group=GROUP):
        dist = getattr(ep, "dist", None)
        package = dist.metadata["Name"] if dist is not None else None
        out.setdefault(ep.name, Plugin(ep.name, ep.value.split(":")[0].strip(), package,
                                       dist.version if dist is not None else None))
    return [out[k] for k in sorted(out)]


def load_plugins() -> list[Plugin]:
    """Import every installed plugin's module (a second call imports nothing new) and
    return them. Raises `PluginError` naming the first that fails to import."""
    plugins = installed()
    for p in plugins:
        try:
            importlib.import_module(p.module)
        except Exception as exc:  # a plugin's own bug or missing dependency: one line
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            raise PluginError(f"plugin {p.name} ({_from(p)}): cannot import {p.module}: "
                              f"{type(exc).__name__}{': ' + first if first else ''}") from None
    return plugins


def _from(p: Plugin) -> str:
    return f"package {p.package} {p.version}" if p.package else "no package"


def plugin_of(module: str | None, plugins: Iterable[Plugin] | None = None) -> Plugin | None:
    """The plugin whose module (or a submodule of it) is ``module``, or None (coevo's own)."""
    if not module:
        return None
    for p in installed() if plugins is None else plugins:
        if module == p.module or module.startswith(p.module + "."):
            return p
    return None


def missing(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The plugins named in ``records`` (a run's provenance records) that are not
    installed now, by name, in the order first recorded."""
    have = {p.name for p in installed()}
    out: dict[str, dict[str, Any]] = {}
    for rec in records:
        for p in rec.get("plugins") or []:
            if isinstance(p, dict) and p.get("name") not in have:
                out.setdefault(str(p.get("name")), p)
    return list(out.values())


