"""What made a run and what it needs: `provenance` (coevo and its git commit when run
from a checkout, Python, the packages whose releases change results, the CPU, the
command line, the start time); `record_provenance` appends one record per start or
resume to ``<run>/provenance.json``, with the plugins its config uses (`run_plugins`,
from `of_config`); `check_run_plugins` refuses a run whose plugin is missing;
`version_changes` compares a run's first record with this process.

``coevo.plugins`` finds and imports the plugins and knows nothing of runs or
families; what a run's plugins are (`of_config` reads the families' registries)
lives here, above it, so neither ``coevo.plugins`` nor ``coevo.registry`` imports
back.
"""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from coevo.files import atomic_write_bytes
from coevo.plugins import Plugin, PluginError, installed, load_plugins, missing, plugin_of
from coevo.run.rundir import CONFIG_FILE, PROVENANCE_FILE


BIT_PACKAGES = ("mujoco", "numpy", "gymnasium", "cma")
"""Packages whose releases change a run's numbers (physics, linear algebra, RNG)."""


def package_versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in ("coevo", *BIT_PACKAGES):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit() -> str | None:
    """The checkout's commit when coevo runs from a git work tree (``+dirty`` with changes)."""
    import subprocess

    root = Path(__file__).resolve().parents[2]  # coevo/run/provenance.py -> the checkout
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return (head + ("+dirty" if dirty else "")) or None


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance(argv: list[str] | None = None) -> dict[str, Any]:
    """What makes this process's runs: versions, commit, machine, command line, time."""
    return {
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": list(sys.argv if argv is None else argv),
        "versions": {**package_versions(), "python": platform.python_version()},
        "git_commit": git_commit(),
        "cpu": cpu_model(),
        "cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "platform": platform.platform(),
    }


def read_provenance(run_dir: Path) -> list[dict[str, Any]]:
    """The records of ``run_dir/provenance.json`` (first: the start), [] if none or
    unreadable; a document that is not a list of records with ``versions`` is a
    ValueError naming the file."""
    path = Path(run_dir) / PROVENANCE_FILE
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):
        return []
    if not isinstance(doc, list) or not all(isinstance(r, dict) and isinstance(r.get("versions"), dict) for r in doc):
        raise ValueError(f"{path}: not a list of provenance records (objects with 'versions'); "
                         "move it away to continue without the record")
    return doc


def record_provenance(run_dir: Path, argv: list[str] | None = None) -> dict[str, Any]:
    """Append this process's `provenance` to ``run_dir/provenance.json``, with the
    plugins (``coevo.plugins``) owning a member its ``config.yaml`` names; returns it."""
    rec = provenance(argv)
    rec["plugins"] = [p.to_json() for p in run_plugins(run_dir)]
    records = read_provenance(run_dir) + [rec]
    atomic_write_bytes(Path(run_dir) / PROVENANCE_FILE, json.dumps(records, indent=1).encode())
    return rec


def run_plugins(run_dir: Path) -> list:
    """The installed plugins (``coevo.plugins.Plugin``) that own a member the run's
    ``config.yaml`` names ([] without one)."""
    from coevo.config import read_config_file

    path = Path(run_dir) / CONFIG_FILE
    return of_config(read_config_file(path)) if path.is_file() else []


def version_changes(run_dir: Path) -> dict[str, tuple[str | None, str | None]]:
    """``{package: (the run's version, this process's)}`` for the `BIT_PACKAGES` whose
    version differs from the run's first record (empty: none, or no record)."""
    records = read_provenance(run_dir)
    if not records:
        return {}
    then = records[0].get("versions", {})
    now = package_versions()
    return {p: (then.get(p), now.get(p)) for p in BIT_PACKAGES if then.get(p) != now.get(p)}


def check_run_plugins(run_dir: Any, what: str = "") -> None:
    """Load the plugins, then refuse (`PluginError`, one line) a run directory made
    with a plugin that is not installed; ``what`` starts the message."""
    load_plugins()
    gone = missing(read_provenance(run_dir))
    if gone:
        p = gone[0]
        pkg = p.get("package")
        more = f" (and {len(gone) - 1} more)" if len(gone) > 1 else ""
        raise PluginError(
            f"{what + ' ' if what else ''}{run_dir}: made with plugin {p.get('name')} "
            f"({'package ' + str(pkg) + ' ' + str(p.get('version')) if pkg else 'module ' + str(p.get('module'))})"
            f", which is not installed{more}" + (f": pip install {pkg}" if pkg else "")
        )


def of_config(doc: dict[str, Any]) -> list[Plugin]:
    """The installed plugins that own a member a run config names (``doc``: the
    config as a mapping, e.g. ``config.yaml``): its optimizer, encoder, constraint
    handler, schedule, and the kinds of its training and validation terrains and
    suites. Names no registry holds are left out (validation reports them)."""
    from coevo.constraints import CONSTRAINTS
    from coevo.encoders import ENCODERS
    from coevo.registry import UnknownNameError
    from coevo.run.schedules import SCHEDULES
    from coevo.strategies import OPTIMIZERS
    from coevo.terrains import SUITES, TERRAINS

    def section(name: str) -> dict[str, Any]:
        value = doc.get(name)
        return value if isinstance(value, dict) else {}

    training = section("training")
    named = [(OPTIMIZERS, section("optimizer").get("kind")), (ENCODERS, section("encoder").get("kind")),
             (CONSTRAINTS, section("constraints").get("kind")), (SCHEDULES, training.get("schedule"))]
    for key in ("suite", "validation_suite"):
        named.append((SUITES, training.get(key)))
        if isinstance(training.get(key), str) and training[key] in SUITES:
            named += [(TERRAINS, c.kind) for c in SUITES.get(training[key])]
    for key in ("terrains", "validation_terrains"):
        for spec in training.get(key) or []:
            named.append((TERRAINS, spec.split(":")[0].strip() if isinstance(spec, str) else None))
    plugins = installed()
    out: dict[str, Plugin] = {}
    for registry, name in named:
        if not isinstance(name, str):
            continue
        try:
            module = registry.entry(name).module
        except UnknownNameError:
            continue
        p = plugin_of(module, plugins)
        if p is not None:
            out.setdefault(p.name, p)
    return [out[k] for k in sorted(out)]
