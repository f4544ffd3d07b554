"""Helpers of the plugin tests: a plugin "installed" by its path, without pip.

A directory on ``PYTHONPATH`` holding ``<name>-<version>.dist-info/`` (``METADATA``
and ``entry_points.txt``) is an installed distribution to ``importlib.metadata``, in
this process's children, their worker processes and the Ray nodes started with that
environment alike. `example_site` makes one from ``examples/plugin/pyproject.toml``'s
own name, version and entry points, so the test installs what the package declares."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "plugin"


def dist_site(site: Path, package: str, version: str, entry_points: dict[str, str]) -> Path:
    """``site`` holding the metadata of ``package`` ``version`` with ``coevo.plugins``
    entry points ``{name: module}``."""
    dist = site / f"{package.replace('-', '_')}-{version}.dist-info"
    dist.mkdir(parents=True, exist_ok=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {package}\nVersion: {version}\n")
    lines = "".join(f"{k} = {v}\n" for k, v in entry_points.items())
    (dist / "entry_points.txt").write_text(f"[coevo.plugins]\n{lines}")
    return site


def example_site(tmp: Path) -> list[Path]:
    """``PYTHONPATH`` entries that install ``examples/plugin`` (its metadata and its source)."""
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    eps = project["entry-points"]["coevo.plugins"]
    return [dist_site(tmp / "site", project["name"], project["version"], eps), EXAMPLE / "src"]


def with_path(paths: list[Path], base: dict | None = None) -> dict:
    """The environment ``base`` (default: this process's) with ``paths`` first on ``PYTHONPATH``."""
    env = dict(os.environ if base is None else base)
    env["PYTHONPATH"] = os.pathsep.join([*map(str, paths), *([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])])
    return env


def plugin_config(tmp: Path, generations: int = 3, seed: int = 3) -> Path:
    """A tiny run with both of the example's members: PGPE on flat ground and stairs."""
    p = tmp / "plugin.toml"
    p.write_text(f"""
seed = {seed}
[budget]
generations = {generations}
[optimizer]
kind = "pgpe"
sigma0 = 0.05
popsize = 6
[constraints]
kind = "repair"
[env]
episode_steps = 20
stall_window = 10
[training]
terrains = ["flat", "stairs:step_height=0.05"]
""")
    return p
