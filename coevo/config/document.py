"""A run config's document before validation: the file (TOML or YAML, size- and
alias-bounded) and the ``--set a.b=value`` overrides applied to it, as nested
dicts; and the one-line errors they raise. ``coevo.config`` validates the
result into a ``RunConfig`` (and re-exports these names).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from coevo.errors import ArgumentError


class ConfigError(ValueError):
    """A bad config value; ``str()`` is one line naming the field and what is allowed."""


class ConfigArgumentError(ConfigError, ArgumentError):
    """A bad config file or override, named as the argument it came in (``config``, ``set``)."""


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML/JSON-ish literal (numbers, true/false, null, lists,
    quoted strings), else the bare string."""
    import json

    t = text.strip()
    low = t.lower()
    if low in ("null", "none"):
        return None
    if low in ("true", "false"):
        return low == "true"
    try:
        return json.loads(t)
    except ValueError:
        pass
    try:
        import tomllib

        return tomllib.loads(f"v = {t}")["v"]
    except Exception:
        return t


def flat_keys(doc: Any, prefix: str = "") -> dict[str, Any]:
    """A nested config document (``model_dump``) as ``{"section.key": value}``, the
    dotted keys ``--set`` takes."""
    if isinstance(doc, dict):
        out: dict[str, Any] = {}
        for k, v in doc.items():
            out.update(flat_keys(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: doc}


def key_path(key: str) -> list[str]:
    """``"a.b"`` of ``--set a.b=value`` as ``["a", "b"]`` (empty parts ignored)."""
    return [p for p in key.strip().split(".") if p]


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``a.b=value`` overrides to a nested dict (in place, and returned)."""
    for item in overrides:
        if "=" not in item:
            raise ConfigArgumentError("set", f"{item!r}: expected key=value, e.g. budget.generations=10")
        key, _, value = item.partition("=")
        parts = key_path(key)
        if not parts:
            raise ConfigArgumentError("set", f"{item!r}: empty key")
        node = data
        for p in parts[:-1]:
            child = node.get(p)
            if not isinstance(child, dict):
                child = {}
                node[p] = child
            node = child
        node[parts[-1]] = parse_value(value)
    return data


def read_config_file(path: Path) -> dict[str, Any]:
    """A TOML (``.toml``) or YAML (``.yaml``/``.yml``) file as a dict; a file larger
    than `MAX_CONFIG_BYTES`, YAML keys given twice or an expansion beyond
    `MAX_CONFIG_VALUES` values are refused (ConfigArgumentError, one line)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigArgumentError("config", f"{path}: a directory, not a config file")
    if not path.is_file():
        raise ConfigArgumentError("config", f"{path}: no such file")
    from coevo.config.checks import MAX_CONFIG_BYTES, MAX_CONFIG_VALUES, count_values, yaml_loader

    with open(path, "rb") as f:
        raw = f.read(MAX_CONFIG_BYTES + 1)
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigArgumentError("config", f"{path}: larger than {MAX_CONFIG_BYTES} bytes; not a config file")
    try:
        text = raw.decode("utf-8-sig")  # a UTF-8 byte-order mark is dropped
    except UnicodeDecodeError:
        raise ConfigArgumentError("config", f"{path}: not UTF-8 text (a binary or UTF-16 file?)") from None
    try:
        if path.suffix == ".toml":
            import tomllib

            data = tomllib.loads(text)
        elif path.suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.load(text, Loader=yaml_loader()) or {}  # noqa: S506 (a SafeLoader)
        else:
            raise ConfigArgumentError("config", f"{path}: expected a .toml, .yaml or .yml file")
    except ConfigError:
        raise
    except Exception as exc:  # parser errors: one line
        first = " ".join(str(exc).split())[:200] if str(exc).strip() else type(exc).__name__
        raise ConfigArgumentError("config", f"{path}: cannot parse: {first}") from None
    if not isinstance(data, dict):
        raise ConfigArgumentError("config", f"{path}: the top level must be a table of keys")
    if count_values(data, MAX_CONFIG_VALUES) > MAX_CONFIG_VALUES:
        raise ConfigArgumentError("config", f"{path}: expands to more than {MAX_CONFIG_VALUES} values "
                                  "(YAML aliases?); not a config file")
    return data
