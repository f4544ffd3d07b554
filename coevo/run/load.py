"""A finished or running run, loaded: `load_run_config` (its resolved config, once
the plugins it was made with are found installed) and `load_run` (an entry of its
archive, with that config), which ``evaluate``, ``render``, ``compare``, ``report``,
a resume and ``coevo.load_walker`` start from.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coevo.run.rundir import CONFIG_FILE

if TYPE_CHECKING:
    from coevo.config import RunConfig


def load_run_config(run_dir: Path, overrides: list[str] | None = None, what: str = "") -> "RunConfig":
    """The resolved config a run saved (``config.yaml`` in ``run_dir``), with
    ``overrides`` (``key=value``); ``what`` (the caller's name for the argument,
    e.g. a CLI flag) starts the error (a ConfigError) when it is not a run."""
    from coevo.config import ConfigError, load_config, read_config_file
    from coevo.run.provenance import check_run_plugins

    cfg_path = Path(run_dir) / CONFIG_FILE
    if not cfg_path.is_file():
        raise ConfigError(f"{what + ' ' if what else ''}{run_dir}: not a run directory (no {CONFIG_FILE})")
    check_run_plugins(run_dir, what)  # a plugin the run was made with and is missing: one line
    saved = read_config_file(cfg_path)
    if not saved:  # an emptied file would silently mean every default: not this run's config
        raise ConfigError(f"{what + ' ' if what else ''}{cfg_path}: empty; a run's {CONFIG_FILE} holds its whole config")
    return load_config(base=saved, overrides=overrides)


@dataclass(frozen=True)
class LoadedRun:
    """An archive entry and the run it came from (``load_run``)."""

    archive: Any  # coevo.run.archive.Archive
    entry: Any  # its selected ArchiveEntry
    param_names: list[str]
    run_dir: Path
    config: "RunConfig"
    members: list = field(default_factory=list)  # what is scored: [entry], or the ensemble's partition generalists


def load_run(path: Path, entry: str | int = "last", what: str = "", *, ensemble: bool = False) -> LoadedRun:
    """An archive entry (``last``: the generalist, ``best`` or an index) and its run,
    from a run directory or its ``archive.json``; ``what`` starts the errors. With
    ``ensemble``, ``entry`` may also be ``ensemble`` (``coevo.evaluation.ensemble``):
    ``members`` are then the partition generalists (a partitioning run with no partition
    yet: its last entry, the generalist of the environments it holds) and ``entry`` the last entry."""
    from coevo.evaluation.ensemble import ENSEMBLE
    from coevo.run.archive import load_archive
    from coevo.run.partition import generalists

    arch, names, run_dir = load_archive(Path(path))
    config = load_run_config(run_dir, what=what)
    if ensemble and entry == ENSEMBLE:
        last = arch.select("last")
        members = [last] if config.training.partition.enabled and not arch.partitions else generalists(arch, str(path))
        return LoadedRun(arch, last, names, run_dir, config, members)
    chosen = arch.select(entry, others=(ENSEMBLE,) * ensemble)
    return LoadedRun(arch, chosen, names, run_dir, config, [chosen])
