"""A run's checkpoint: ``checkpoint.npz``, one ``.npz`` without pickle, written to a
temp file, fsynced and renamed, so a kill at any moment leaves the previous one.

It holds the optimizer's state (its arrays as ``opt.<name>``), the archive (its
arrays as ``archive.<name>``) and one JSON document (``state_json``): the format,
the config the run was made with, the trainer's state, the optimizer's scalars and
the archive's index. A resume continues only the run it was made with
(`check_resumable`) and keeps the metrics records of the generations before it
(`records_before`).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coevo.archive import Archive, npz_bytes

CHECKPOINT_FORMAT = "coevo-checkpoint/1"

RESUMABLE = "budget."
"""The one part of a run's config a resume may change (to extend the run)."""


def resumable_override(override: str) -> bool:
    """Whether a ``key=value`` override may go with a resume."""
    return override.strip().startswith(RESUMABLE)


@dataclass
class TrainerState:
    """Everything besides the optimizer and the archive that a resume needs."""

    generation: int = 0
    phase: int = 0
    phase_generation: int = 0
    train_envs: list[str] = field(default_factory=list)
    val_envs: list[str] = field(default_factory=list)
    best_g: float | None = None
    since_improvement: int = 0
    evaluations: int = 0
    env_steps: int = 0
    wall_s: float = 0.0
    finished: bool = False
    stop_reason: str | None = None
    obs_stats: dict | None = None  # ObsStats.to_json(): observation normalisation's running sums


@dataclass(frozen=True)
class Checkpoint:
    """What a checkpoint holds, read back (`read_checkpoint`)."""

    config: dict[str, Any] | None  # the run's config as JSON (None: written before configs were kept)
    trainer: dict[str, Any]  # TrainerState's fields
    optimizer: dict[str, Any]  # the optimizer's state_dict
    archive: Archive


def checkpoint_bytes(*, config: dict[str, Any], trainer: dict[str, Any], optimizer: dict[str, Any],
                     archive: Archive, param_names: list[str]) -> bytes:
    """The checkpoint file's bytes (see the module's docstring for the layout); the
    trainer writes them with ``archive.atomic_write_bytes``."""
    arrays: dict[str, np.ndarray] = {}
    scalars: dict[str, Any] = {}
    for k, v in optimizer.items():
        if isinstance(v, np.ndarray):
            arrays[f"opt.{k}"] = v
        else:
            scalars[k] = v
    for k, v in archive.arrays().items():
        arrays[f"archive.{k}"] = v
    doc = {"format": CHECKPOINT_FORMAT, "config": config, "trainer": trainer, "optimizer": scalars,
           "archive": archive.to_json(param_names)}
    arrays["state_json"] = np.array(json.dumps(doc, allow_nan=True))
    return npz_bytes(arrays)


def read_checkpoint(path: Path) -> Checkpoint:
    """The checkpoint at ``path``; a cut or foreign file is one line (ValueError)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        doc = json.loads(str(arrays.pop("state_json")))
        if doc.get("format") != CHECKPOINT_FORMAT:
            raise ValueError("not a coevo checkpoint")
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: cannot read the checkpoint ({type(exc).__name__}); the file is cut or corrupt") from None
    opt = dict(doc["optimizer"])
    opt.update({k[4:]: v for k, v in arrays.items() if k.startswith("opt.")})
    arch = Archive.from_parts(doc["archive"], {k[8:]: v for k, v in arrays.items() if k.startswith("archive.")})
    return Checkpoint(doc.get("config"), doc["trainer"], opt, arch)


def check_resumable(saved: dict[str, Any], now: dict[str, Any], config_file: str) -> None:
    """A resume continues the run the checkpoint was made with: any change outside
    ``budget`` is refused, and so is a budget below the checkpoint's (ConfigError
    naming the field; ``config_file`` is where ``now`` was read from)."""
    from coevo.config import ConfigError, flat_keys

    a, b = flat_keys(saved), flat_keys(now)
    for key in sorted(set(a) | set(b)):
        if key.startswith(RESUMABLE):
            old, new = a.get(key), b.get(key)
            if old is not None and new is not None and new < old or old is None and new is not None:
                raise ConfigError(f"{key}: a resume may only extend the budget ({old} -> {new}); nothing was changed")
        elif a.get(key) != b.get(key):
            raise ConfigError(f"{key}: {config_file} says {b.get(key)!r} but the checkpoint was made with "
                              f"{a.get(key)!r}; a resume continues the same run (only budget.* may change)")


def records_before(metrics: Path, generation: int) -> tuple[list[str], str | None]:
    """The metrics lines of generations ``0 .. generation - 1`` (one each, in file
    order; later ones belong to generations a resume re-runs), and a one-line note
    when some of them are missing or garbled (a line cut by a kill)."""
    keep, seen, bad = [], set(), []
    if metrics.is_file():
        for k, line in enumerate(metrics.read_text(errors="replace").splitlines(), 1):
            try:
                gen = int(json.loads(line)["generation"])
            except (ValueError, KeyError, TypeError):
                bad.append(k)
                continue
            if gen < generation and gen not in seen:
                keep.append(line)
                seen.add(gen)
    missing = sorted(set(range(generation)) - seen)
    if not missing:
        return keep, None
    return keep, (f"{metrics.name}: the records of {len(missing)} generation(s) before the checkpoint are missing or "
                  f"garbled (generation {missing[0]}{', ...' if len(missing) > 1 else ''}"
                  f"{'; line ' + str(bad[0]) if bad else ''}); the run goes on, those records stay missing")
