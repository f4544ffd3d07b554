"""The checks a config file and document pass before pydantic sees them (used by
``coevo.config``'s loading functions): bounded size and expansion, YAML without
duplicate keys, booleans not taken for numbers, terrain specs that parse, and
error lines that quote at most `QUOTE_LIMIT` characters of a value. Each raises
ValueError (``coevo.config`` makes it a ConfigError) or returns a count."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

QUOTE_LIMIT = 80
"""Characters of a bad value an error line quotes at most."""


def quoted(value: Any) -> str:
    """``repr(value)`` cut to `QUOTE_LIMIT` characters (a huge value never fills the
    terminal; the repr of a deep or self-similar value is not even built whole)."""
    import reprlib

    r = reprlib.Repr()
    r.maxstring = r.maxother = QUOTE_LIMIT
    r.maxlist = r.maxtuple = r.maxdict = 8
    r.maxlevel = 3
    text = r.repr(value)
    return text if len(text) <= QUOTE_LIMIT else text[: QUOTE_LIMIT - 3] + "..."


MAX_CONFIG_BYTES = 1_000_000
"""The largest config file read (the study's whole config is under 1 kB)."""
MAX_CONFIG_VALUES = 100_000
"""The most values (keys, list items, scalars) a config may expand to: a YAML alias
bomb of a few hundred bytes expands to billions, which nothing may walk."""


def count_values(doc: Any, limit: int) -> int:
    """How many values ``doc`` holds counting shared (aliased) parts every time they
    occur, up to ``limit + 1`` (so the walk is bounded however large the expansion)."""
    count, stack = 0, [doc]
    while stack:
        node = stack.pop()
        count += 1
        if count > limit:
            break
        if isinstance(node, dict):
            stack.extend(node.values())
            count += len(node)
        elif isinstance(node, (list, tuple)):
            stack.extend(node)
    return count


def yaml_loader() -> type:
    """PyYAML's safe loader that also refuses a mapping with the same key twice (the
    second would silently win) and more than 100 aliases."""
    import yaml

    class Loader(yaml.SafeLoader):
        aliases = 0

        def compose_node(self, parent, index):  # noqa: ANN001
            if self.check_event(yaml.AliasEvent):
                self.aliases += 1
                if self.aliases > 100:
                    raise yaml.YAMLError("more than 100 aliases (*name): not a config file")
            return super().compose_node(parent, index)

        def construct_mapping(self, node, deep=False):  # noqa: ANN001
            seen: set = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                    seen.add(key)
                except TypeError:  # an unhashable key: the constructor refuses it
                    continue
                if duplicate:
                    raise yaml.YAMLError(f"key {quoted(key)} given twice (line {key_node.start_mark.line + 1})")
            return super().construct_mapping(node, deep)

    return Loader


def _numeric(annotation: Any) -> bool:
    """Whether a field's annotation takes numbers only (``int``, ``float``, optional)."""
    import typing

    if annotation in (int, float):
        return True
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) is typing.Annotated:
        return _numeric(args[0])
    if typing.get_origin(annotation) in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return bool(args) and all(_numeric(a) for a in args)
    return False


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in _models_in(a)]


def bool_for_number(data: Any, model: type[BaseModel], path: str = "") -> None:
    """pydantic reads ``true`` as 1 for a number; a config's ``generations = true`` (or
    YAML's ``yes``) is a mistake, refused here naming the field (ValueError)."""
    import typing

    if not isinstance(data, dict):
        return
    for key, value in data.items():
        field = model.model_fields.get(key) if isinstance(key, str) else None
        if field is None:
            continue
        where, ann = f"{path}{key}", field.annotation
        items = list(enumerate(value)) if isinstance(value, (list, tuple)) else []
        args = typing.get_args(ann)
        if isinstance(value, bool) and _numeric(ann):
            raise ValueError(f"{where}: expected a number, not {str(value).lower()} (true/false, yes/no are booleans)")
        for k, item in items:  # tuple[float, float], list[int]: each item
            inner = args[min(k, len(args) - 1)] if args and typing.get_origin(ann) in (tuple, list) else None
            if isinstance(item, bool) and inner is not None and _numeric(inner):
                raise ValueError(f"{where}[{k}]: expected a number, not {str(item).lower()}")
        models = _models_in(ann)
        if isinstance(value, dict) and models:
            chosen = [m for m in models if "kind" in m.model_fields and m.model_fields["kind"].default == value.get("kind")]
            bool_for_number(value, (chosen or models)[0] if len(models) == 1 or chosen else models[0],
                                      where + ".")


def check_terrains(training: Any) -> None:
    """Every terrain spec and suite name of a ``TrainingConfig`` parses (ValueError
    naming the field), checked without generating a height field, so a bad spec is
    refused before any run directory, worker or model exists."""
    from coevo.terrains.spec import to_config
    from coevo.terrains.suites import get_suite

    t = training
    for field, suite, specs in (("", t.suite, t.terrains), ("validation_", t.validation_suite, t.validation_terrains)):
        try:
            if suite is not None:
                where = f"training.{field}suite"
                get_suite(suite)
            for k, spec in enumerate(specs or []):
                where = f"training.{field}terrains[{k}]"
                to_config(spec)
        except (ValueError, KeyError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            raise ValueError(f"{where}: {' '.join(str(msg).split())[:300]}") from None


def check_encoder(config: Any) -> None:
    """The run's encoder builds with the run's morphology bounds (e.g. a ``fixed`` body
    inside them), and ``genome.body_start`` is a body in the bounds that the encoder
    gives back from its own genes: their ValueError, naming the field, comes before any
    run directory."""
    import numpy as np

    from coevo.encoders import build_encoder

    encoder = build_encoder(config.encoder, config.morphology.lower, config.morphology.upper)
    start = config.genome.body_start
    if start is None:
        return
    m = config.morphology
    if not m.contains(start):
        raise ValueError(f"genome.body_start: outside the morphology bounds (length {m.length}, width {m.width} m)")
    body = np.array([start], dtype=np.float64)
    try:
        encodes = bool(np.allclose(encoder.decode(encoder.encode(body)), body, rtol=0, atol=1e-9))
    except NotImplementedError:  # not invertible (cppn)
        encodes = False
    if not encodes:  # fixed: no genes, its own body back
        raise ValueError(f"genome.body_start: encoder {config.encoder.kind!r} cannot start from a given body (direct can)")
