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
    from coevo.run.schedules import SCHEDULES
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


def parameters() -> dict[str, dict[str, list[dict]]]:
    """Per family and member, its config's parameters: name, default and allowed range
    (from the pydantic model, the single source of both)."""
    from coevo.constraints import CONSTRAINTS
    from coevo.encoders import ENCODERS
    from coevo.strategies import OPTIMIZERS
    from coevo.terrains import TERRAINS

    regs = {"terrain": TERRAINS, "encoder": ENCODERS, "constraint": CONSTRAINTS, "optimizer": OPTIMIZERS}
    out: dict[str, dict[str, list[dict]]] = {}
    for fam, reg in regs.items():
        for e in reg.entries():
            model = e.config or getattr(e.member, "Config", None)
            if model is None or not hasattr(model, "model_fields"):
                continue
            out.setdefault(fam, {})[e.name] = [_param(n, f) for n, f in model.model_fields.items() if n != "kind"]
    return out


def _param(name: str, field) -> dict:
    bounds = {}
    for m in field.metadata:
        for k in ("ge", "gt", "le", "lt"):
            if getattr(m, k, None) is not None:
                bounds[k] = getattr(m, k)
    default = None if field.is_required() else field.get_default(call_default_factory=True)
    try:
        import json as _json

        _json.dumps(default)
    except TypeError:
        default = repr(default)
    return {"name": name, "default": default, **bounds}


def _text(p: dict) -> str:
    lo = f"≥ {p['ge']:g}" if "ge" in p else f"> {p['gt']:g}" if "gt" in p else ""
    hi = f"≤ {p['le']:g}" if "le" in p else f"< {p['lt']:g}" if "lt" in p else ""
    rng = f" ({', '.join(x for x in (lo, hi) if x)})" if lo or hi else ""
    return f"{p['name']}={p['default']}{rng}"


def list_strategies(as_json: bool = typer.Option(False, "--json", help="One JSON document.")) -> None:
    """List terrain generators, suites, encoders, constraint handlers, optimizers and schedules."""
    with user_errors():  # a plugin that cannot be imported: one line naming it
        fams, params = families(), parameters()
    if as_json:
        typer.echo(json.dumps({f: [{"name": n, "description": d, "package": p,
                                    **({"parameters": params[f][n]} if n in params.get(f, {}) else {})}
                                   for n, d, p in m] for f, m in fams.items()}, indent=1))
        return
    from rich.console import Console
    from rich.table import Table

    plugins = any(pkg != "coevo" for members in fams.values() for _, _, pkg in members)
    t = Table("family", "name", "description and parameters (default, range)", *(["package"] if plugins else []))
    for fam, members in fams.items():
        for name, desc, pkg in members:
            ps = params.get(fam, {}).get(name)
            t.add_row(fam, name, desc + ("\n" + ", ".join(map(_text, ps)) if ps else ""), *([pkg] if plugins else []))
    Console().print(t)
    Console(soft_wrap=True).print("a terrain spec: KIND or KIND:KEY=VALUE,... with the terrain's parameters, e.g. "
                                  "rough:block_size=2,floor_height=0.4,seed=3", markup=False)
