"""A run's checkpoint: ``checkpoint.npz``, one ``.npz`` without pickle, written to a
temp file, fsynced and renamed, so a kill at any moment leaves the previous one.

It holds the optimizer's state (its arrays as ``opt.<name>``), the archive (its
arrays as ``archive.<name>``) and one JSON document (``state_json``): the format,
the config the run was made with, the trainer's state (`TrainerState`'s fields and
the archive's counters, `ARCHIVE_COUNTERS`), the optimizer's scalars and the
archive's index. A resume continues only the run it was made with
(`check_resumable`) and keeps the metrics records of the generations before it
(`records_before`).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coevo.run.archive import Archive, npz_bytes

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
    evaluations: int = 0
    env_steps: int = 0
    wall_s: float = 0.0
    finished: bool = False
    stop_reason: str | None = None
    obs_stats: dict | None = None  # ObsStats.to_json(): observation normalisation's running sums
    restarts: int = 0  # restarts of the search so far (coevo.run.restart); its λ is the optimizer's popsize


ARCHIVE_COUNTERS = ("best_g", "since_improvement")
"""Keys of the trainer document that are the archive's: ``since_improvement``
(``Archive.since_improvement``) and ``best_g``, the current phase's best score
(``Archive.best_score``, written for readers of the format; a resume derives it from
the entries). Checkpoints of every coevo version hold both."""


@dataclass(frozen=True)
class Checkpoint:
    """What a checkpoint holds, read back (`read_checkpoint`)."""

    config: dict[str, Any]  # the run's config as JSON (what a resume is checked against)
    trainer: dict[str, Any]  # TrainerState's fields (ARCHIVE_COUNTERS are read into archive)
    optimizer: dict[str, Any]  # the optimizer's state_dict
    archive: Archive


def checkpoint_bytes(*, config: dict[str, Any], trainer: dict[str, Any], optimizer: dict[str, Any],
                     archive: Archive, param_names: list[str]) -> bytes:
    """The checkpoint file's bytes (see the module's docstring for the layout);
    ``trainer``: `TrainerState`'s fields. The trainer writes them with
    ``coevo.files.atomic_write_bytes``."""
    trainer = {**trainer, "best_g": archive.best_score(trainer["phase"]), "since_improvement": archive.since_improvement}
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
    if not isinstance(doc, dict) or not isinstance(doc.get("optimizer"), dict):
        raise ValueError(f"{path}: state_json: 'optimizer' must be an object of the optimizer's scalars")
    if not isinstance(doc.get("config"), dict):  # without it a resume could not check it continues the same run
        raise ValueError(f"{path}: state_json: 'config' must be the run's config (an object)")
    trainer = check_trainer_state(doc.get("trainer"), path)
    opt = dict(doc["optimizer"])
    opt.update({k[4:]: v for k, v in arrays.items() if k.startswith("opt.")})
    try:
        arch = Archive.from_parts(doc["archive"], {k[8:]: v for k, v in arrays.items() if k.startswith("archive.")})
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
        raise ValueError(f"{path}: state_json: the archive is corrupt ({_what(exc)})") from None
    trainer = dict(trainer)
    arch.since_improvement = trainer.pop("since_improvement", 0)
    trainer.pop("best_g", None)  # the phase's last entry's score: the archive holds it
    return Checkpoint(doc["config"], trainer, opt, arch)


MAX_COUNT = 10**15
"""The largest generation or episode count a checkpoint may claim (10⁶ × the study's)."""

_COUNTS = ("generation", "phase", "phase_generation", "since_improvement", "evaluations", "env_steps", "restarts")


def check_trainer_state(trainer: Any, path: Path) -> dict[str, Any]:
    """The checkpoint's trainer state if it is `TrainerState`'s fields and
    `ARCHIVE_COUNTERS` with values of their types (counts 0..`MAX_COUNT`), else a
    ValueError naming the file and field."""
    import math
    from dataclasses import fields

    where = f"{path}: state_json: trainer"
    if not isinstance(trainer, dict):
        raise ValueError(f"{where} must be an object (got {type(trainer).__name__})")
    known = {f.name for f in fields(TrainerState)} | set(ARCHIVE_COUNTERS)
    extra = sorted(str(k) for k in set(trainer) - known)
    if extra:
        raise ValueError(f"{where}: unknown key {extra[0][:80]!r} (a checkpoint of another coevo, or edited)")
    for key in _COUNTS:
        v = trainer.get(key, 0)
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_COUNT:
            raise ValueError(f"{where}.{key}: must be an integer 0..{MAX_COUNT} (got {_short(v)})")
    for key in ("train_envs", "val_envs"):
        v = trainer.get(key, [])
        if not isinstance(v, list) or not all(isinstance(t, str) for t in v):
            raise ValueError(f"{where}.{key}: must be a list of terrain specs (got {_short(v)})")
    for key, allowed in (("best_g", (int, float, type(None))), ("wall_s", (int, float)), ("finished", (bool,)),
                         ("stop_reason", (str, type(None))), ("obs_stats", (dict, type(None)))):
        v = trainer.get(key, None if key == "best_g" else TrainerState.__dataclass_fields__[key].default)
        if not isinstance(v, allowed) or isinstance(v, bool) and bool not in allowed:
            raise ValueError(f"{where}.{key}: wrong type (got {_short(v)})")
    if not (isinstance(trainer.get("wall_s", 0.0), (int, float)) and math.isfinite(trainer.get("wall_s", 0.0))
            and trainer.get("wall_s", 0.0) >= 0):
        raise ValueError(f"{where}.wall_s: must be a finite number of seconds >= 0")
    return trainer


def restore_optimizer(state: dict[str, Any], path: Path, dim: int) -> Any:
    """The optimizer a checkpoint's state rebuilds, checked: its genes are the run's
    ``dim`` and it samples finite genomes (a state of the wrong shapes, or NaN
    matrices, is a ValueError naming the file, not a traceback mid-run)."""
    import numpy as np

    from coevo.strategies import from_state

    try:
        opt = from_state(state)
        probe = from_state(state)  # a second copy asks once: the run's own keeps its RNG state
        sample = probe.ask() if opt.dim == dim else None
    except (AssertionError, KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError,
            np.linalg.LinAlgError) as exc:
        raise ValueError(f"{path}: the optimizer's state is corrupt ({_what(exc)})") from None
    if opt.dim != dim:
        raise ValueError(f"{path}: the optimizer has {opt.dim} genes, the run's genome {dim}")
    if not np.isfinite(sample).all():
        raise ValueError(f"{path}: the optimizer's state is corrupt (it samples non-finite genomes: NaN or inf in its arrays)")
    return opt


def _what(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:120]}" if text else type(exc).__name__


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def check_resumable(saved: dict[str, Any], now: dict[str, Any], config_file: str) -> None:
    """A resume continues the run the checkpoint was made with: any change outside
    ``budget`` is refused, and so is a budget below the checkpoint's (ConfigError
    naming the field; ``config_file`` is where ``now`` was read from)."""
    from coevo.config import ConfigError, flat_keys, resolved

    a, b = flat_keys(resolved(saved)), flat_keys(now)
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
    if os.path.lexists(metrics) and not (metrics.is_file() and not metrics.is_symlink()):
        raise ValueError(f"{metrics}: not a regular file (a directory or a link); nothing was changed")
    if metrics.is_file():
        for k, line in enumerate(metrics.read_text(errors="replace").splitlines(), 1):
            try:
                record = json.loads(line)
                gen = record["generation"] if isinstance(record, dict) else None
                if isinstance(gen, bool) or not isinstance(gen, int):
                    raise TypeError
            except (ValueError, KeyError, TypeError, RecursionError):
                bad.append(k)
                continue
            if 0 <= gen < generation and gen not in seen:
                keep.append(line)
                seen.add(gen)
    n_missing = generation - len(seen)  # seen holds generations 0 .. generation - 1 only
    if not n_missing:
        return keep, None
    first = next(g for g in range(len(seen) + 1) if g not in seen)  # at most len(seen) + 1 steps
    return keep, (f"{metrics.name}: the records of {n_missing} generation(s) before the checkpoint are missing or "
                  f"garbled (generation {first}{', ...' if n_missing > 1 else ''}"
                  f"{'; line ' + str(bad[0]) if bad else ''}); the run goes on, those records stay missing")
