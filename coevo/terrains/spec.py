"""Terrain specs: the config union, the spec strings users type, and the cached
factory.

A spec string is a terrain kind, optionally followed by ``:`` and
comma-separated ``name=value`` parameters: ``"flat"``,
``"rough:block_size=2,floor_height=0.4"``, ``"hills:scale=10,floor_height=2.4,seed=3"``.
Parameters left out take the defaults of the kind's config model. The canonical
spec (``spec_string``) lists every parameter, seed included, sorted by name; it
is the terrain's name, and reads back to the same config.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Mapping

from pydantic import TypeAdapter, ValidationError

from coevo.terrains.base import TerrainData
from coevo.terrains.common import format_value, spec_string

def _terrains():
    from coevo.terrains import TERRAINS  # the package registers its members before importing this

    return TERRAINS


TerrainConfig = _terrains().config_union()
"""Any terrain's config, told apart by its ``kind``: derived from ``TERRAINS``
(each member registered with its config model), so a new generator is its module
plus one registration."""


def _configs() -> dict[str, type]:
    """``kind`` -> config model, as registered now."""
    return {e.name: e.config for e in _terrains().entries()}


@lru_cache(maxsize=8)
def _adapter(kinds: tuple[str, ...]) -> TypeAdapter:
    return TypeAdapter(_terrains().config_union())


def _known_fields(kind: str) -> list[str]:
    cls = _configs().get(kind)
    return sorted(f for f in cls.model_fields if f != "kind") if cls is not None else []


def _describe(error: Mapping[str, Any]) -> str:
    """One pydantic error as ``"<field> must be ... (got ...)"``."""
    field = ".".join(str(p) for p in error["loc"]) or "value"
    kind = error["type"]
    ctx = error.get("ctx") or {}
    got = error.get("input")
    shown = got if isinstance(got, str) else format_value(got)
    if kind == "greater_than":
        rule = f"must be > {format_value(ctx['gt'])}"
    elif kind == "greater_than_equal":
        rule = f"must be >= {format_value(ctx['ge'])}"
    elif kind == "less_than":
        rule = f"must be < {format_value(ctx['lt'])}"
    elif kind == "less_than_equal":
        rule = f"must be <= {format_value(ctx['le'])}"
    elif kind in ("int_parsing", "int_from_float", "int_type"):
        rule = "must be an integer"
    elif kind in ("float_parsing", "float_type"):
        rule = "must be a number"
    elif kind == "finite_number":
        rule = "must be a finite number"
    else:
        msg = str(error["msg"])
        rule = "must be " + msg[len("Input should be "):] if msg.startswith("Input should be ") else msg
    return f"{field} {rule} (got {shown})"


def _validate(kind: str, params: Mapping[str, Any]) -> TerrainConfig:
    """The config of ``kind`` with ``params``; a ValueError of one line otherwise."""
    terrains = _terrains()
    if kind not in terrains:
        terrains.get(kind)  # raises UnknownNameError (a ValueError) listing the known kinds
    known = _known_fields(kind)
    unknown = sorted(set(params) - set(known))
    if unknown:
        names = ", ".join(known) or "(none)"
        raise ValueError(
            f"terrain {kind}: unknown parameter {', '.join(unknown)}; known: {names}"
        )
    try:
        return _adapter(tuple(_terrains())).validate_python({"kind": kind, **params})
    except ValidationError as e:
        errors = []
        for err in e.errors(include_url=False):
            loc = tuple(p for p in err["loc"] if p != kind)  # drop the union tag
            errors.append(_describe({**err, "loc": loc}))
        raise ValueError(f"terrain {kind}: " + "; ".join(errors)) from None


def parse_terrain_spec(text: str) -> TerrainConfig:
    """The config that a spec string describes.

    ``"rough:block_size=2,floor_height=0.4"`` -> ``RoughConfig(block_size=2,
    floor_height=0.4, seed=0)``. Raises ``ValueError`` with one line naming the
    offending part: an unknown kind (listing the known ones), an unknown or
    repeated parameter (listing the known ones), a malformed item, or a value out
    of bounds (``"terrain rough: floor_height must be > 0 (got -1)"``).
    """
    if not isinstance(text, str):
        raise ValueError(f"terrain spec must be a string, got {type(text).__name__}")
    kind, _, rest = text.strip().partition(":")
    kind = kind.strip()
    if not kind:
        raise ValueError(f"terrain spec {text!r}: missing the kind; known: {', '.join(sorted(_terrains()))}")
    params: dict[str, str] = {}
    for item in rest.split(","):
        item = item.strip()
        if not item:
            continue
        name, eq, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not eq or not name or not value:
            raise ValueError(f"terrain {kind}: expected name=value, got {item!r}")
        if name == "kind":
            raise ValueError(f"terrain {kind}: the kind goes before ':', not as a parameter")
        if name in params:
            raise ValueError(f"terrain {kind}: parameter {name} given twice")
        params[name] = value
    return _validate(kind, params)


def to_config(spec: str | TerrainConfig | Mapping[str, Any]) -> TerrainConfig:
    """A spec string, a config, or a mapping with a ``kind`` (as in a run config
    file), as a validated config."""
    if isinstance(spec, tuple(_configs().values())):
        return spec
    if isinstance(spec, str):
        return parse_terrain_spec(spec)
    if isinstance(spec, Mapping):
        params = dict(spec)
        kind = params.pop("kind", None)
        if not isinstance(kind, str):
            raise ValueError(
                f"terrain config needs a 'kind'; known: {', '.join(sorted(_terrains()))}"
            )
        return _validate(kind, params)
    raise ValueError(
        f"a terrain is a spec string, a config or a mapping, got {type(spec).__name__}"
    )


def canonical_spec(spec: str | TerrainConfig | Mapping[str, Any]) -> str:
    """The canonical spec string: kind, then every parameter sorted, seed included."""
    return spec_string(to_config(spec))


def make_terrain(spec: str | TerrainConfig | Mapping[str, Any] | TerrainData) -> TerrainData:
    """The terrain of a spec string, config or mapping (``TerrainData`` is
    returned as is). Generated once per canonical spec and cached (the data is
    frozen), so a suite is not regenerated every generation."""
    if isinstance(spec, TerrainData):
        return spec
    return _make_cached(canonical_spec(spec))


@lru_cache(maxsize=128)
def _make_cached(canonical: str) -> TerrainData:
    return _terrains().build(parse_terrain_spec(canonical))
