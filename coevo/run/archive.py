"""The generalist archive: G (the entries the generalist score improved on) and the
partitions, saved as JSON (``archive.json``) plus ``.npz`` (``archive.npz``, the
controller weights and genomes at full precision). Never pickle.

``archive.json`` layout::

    {"format": "coevo-archive/1",
     "entries": [Entry...],            # every G entry of every phase, in order
     "partitions": [{"phase": 0, "terrains": [...], "entry": k}, ...],
     "param_names": [...16 names...]}

An entry: ``index``, ``phase``, ``generation``, ``score`` (the generalist score g:
mean over V of return − penalty), ``scores`` (per environment), ``distances`` (the
forward distance walked per validation environment, m), ``morphology``
(decoded, by name, as simulated), ``penalty`` and the names of its arrays in the
``.npz`` (``weights_<index>``, ``genome_<index>``; with observation normalisation
also ``obs_mean_<index>``, ``obs_std_<index>``, already folded into the weights:
``coevo.run.normalisation``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coevo.errors import ArgumentError
from coevo.files import atomic_write_bytes

FORMAT = "coevo-archive/1"
ARCHIVE_JSON = "archive.json"
ARCHIVE_NPZ = "archive.npz"


@dataclass
class ArchiveEntry:
    index: int
    phase: int
    generation: int
    score: float
    scores: dict[str, float]
    morphology: np.ndarray  # (16,) metres, as simulated
    weights: np.ndarray  # (728,)
    genome: np.ndarray  # (n_genes,) as the optimizer held it
    penalty: float = 0.0
    distances: dict[str, float] = field(default_factory=dict)  # per validation environment, m (NaN: not simulated)
    obs_mean: np.ndarray | None = None  # (27,) observation normalisation it ran with (folded into weights)
    obs_std: np.ndarray | None = None  # (27,)

    def to_json(self, param_names: list[str]) -> dict[str, Any]:
        norm = {} if self.obs_mean is None else {"obs_mean": f"obs_mean_{self.index}", "obs_std": f"obs_std_{self.index}"}
        return {**norm, 
            "index": self.index,
            "phase": self.phase,
            "generation": self.generation,
            "score": self.score,
            "scores": dict(self.scores),
            "distances": {k: (float(v) if np.isfinite(v) else None) for k, v in self.distances.items()},
            "penalty": self.penalty,
            "morphology": {n: float(v) for n, v in zip(param_names, self.morphology)},
            "weights": f"weights_{self.index}",
            "genome": f"genome_{self.index}",
        }


@dataclass
class Partition:
    phase: int
    terrains: list[str]
    entry: int  # index of the owning generalist in Archive.entries


@dataclass
class Archive:
    """G and its partitions, and the rule that grows G (``offer``).

    ``since_improvement`` counts the generations, from ``training.validate_from`` on,
    since the current phase's last append (or since the phase began, or the search
    restarted): partitioning's and restarts' patience. It travels in the checkpoint (``coevo.run.checkpoint``), not in archive.json."""

    entries: list[ArchiveEntry] = field(default_factory=list)
    partitions: list[Partition] = field(default_factory=list)
    since_improvement: int = 0

    def phase_entries(self, phase: int) -> list[ArchiveEntry]:
        return [e for e in self.entries if e.phase == phase]

    def best_score(self, phase: int) -> float | None:
        """The score a candidate of ``phase`` must beat: the phase's last entry's
        (scores only rise within a phase), or None before the phase's first entry."""
        for e in reversed(self.entries):
            if e.phase == phase:
                return e.score
        return None

    def offer(self, entry: ArchiveEntry | None, *, count: bool = True) -> bool:
        """The improvement rule, for one generation: ``entry`` (a validated candidate,
        its ``index`` ignored; None when the generation did not validate) is appended
        when its score is finite and beats ``best_score(entry.phase)`` (the first of a
        phase needs only be finite; a phase does not compete with the ones before).
        Returns whether it was appended. An append resets ``since_improvement``; a
        generation without one adds one to it when ``count`` (from
        ``training.validate_from`` on)."""
        if entry is not None and math.isfinite(entry.score):
            best = self.best_score(entry.phase)
            if best is None or entry.score > best:
                entry.index = len(self.entries)
                self.entries.append(entry)
                self.since_improvement = 0
                return True
        if count:
            self.since_improvement += 1
        return False

    def close_phase(self, phase: int, terrains: list[str], *, more: bool) -> Partition:
        """Record that ``phase``'s generalist (its last entry) owns ``terrains``; when
        training goes on (``more``: a next phase), the next phase starts with nothing
        counted toward its patience."""
        owner = self.phase_entries(phase)[-1]
        part = Partition(phase, list(terrains), owner.index)
        self.partitions.append(part)
        if more:
            self.since_improvement = 0
        return part

    def select(self, which: str | int = "last", others: tuple[str, ...] = ()) -> ArchiveEntry:
        """``last`` (the generalist: the last entry), ``best`` (highest score), or an
        index; ``others``: the caller's further choices, named in the error."""
        if not self.entries:
            raise ValueError("the archive is empty: no validated individual has entered it yet")
        if which == "last":
            return self.entries[-1]
        if which == "best":
            return max(self.entries, key=lambda e: e.score)
        allowed = ", ".join(("last", "best", *others))
        try:
            k = int(which)
        except (TypeError, ValueError):
            raise ArgumentError("entry", f"must be {allowed} or an index 0..{len(self.entries) - 1} (got {which!r})") from None
        if not -len(self.entries) <= k < len(self.entries):
            raise ArgumentError("entry", f"must be {allowed} or an index 0..{len(self.entries) - 1} (got {k})")
        return self.entries[k]

    # ------------------------------------------------------------------ (de)serialise

    def to_json(self, param_names: list[str]) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "param_names": list(param_names),
            "entries": [e.to_json(param_names) for e in self.entries],
            "partitions": [{"phase": p.phase, "terrains": list(p.terrains), "entry": p.entry} for p in self.partitions],
        }

    def arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for e in self.entries:
            out[f"weights_{e.index}"] = np.asarray(e.weights, dtype=np.float64)
            out[f"genome_{e.index}"] = np.asarray(e.genome, dtype=np.float64)
            out[f"morphology_{e.index}"] = np.asarray(e.morphology, dtype=np.float64)
            if e.obs_mean is not None:
                out[f"obs_mean_{e.index}"] = np.asarray(e.obs_mean, dtype=np.float64)
                out[f"obs_std_{e.index}"] = np.asarray(e.obs_std, dtype=np.float64)
        return out

    @classmethod
    def from_parts(cls, doc: dict[str, Any], arrays: dict[str, np.ndarray]) -> "Archive":
        if doc.get("format") != FORMAT:
            raise ValueError(f"not a coevo archive (format {doc.get('format')!r}, expected {FORMAT!r})")
        entries = []
        for d in doc["entries"]:
            i = int(d["index"])
            entries.append(
                ArchiveEntry(
                    index=i,
                    phase=int(d["phase"]),
                    generation=int(d["generation"]),
                    score=float(d["score"]),
                    scores={k: float(v) for k, v in d["scores"].items()},
                    morphology=np.array(arrays[f"morphology_{i}"]),
                    weights=np.array(arrays[d["weights"]]),
                    genome=np.array(arrays[d["genome"]]),
                    penalty=float(d.get("penalty", 0.0)),
                    distances={k: (math.nan if v is None else float(v)) for k, v in d.get("distances", {}).items()},
                    obs_mean=np.array(arrays[d["obs_mean"]]) if "obs_mean" in d else None,
                    obs_std=np.array(arrays[d["obs_std"]]) if "obs_std" in d else None,
                )
            )
        parts = [Partition(int(p["phase"]), list(p["terrains"]), int(p["entry"])) for p in doc["partitions"]]
        return cls(entries, parts)


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def save_archive(archive: Archive, run_dir: Path, param_names: list[str]) -> None:
    """Write ``archive.npz`` then ``archive.json``, each atomically."""
    for name, data in archive_files(archive, param_names):
        atomic_write_bytes(Path(run_dir) / name, data)


def archive_files(archive: Archive, param_names: list[str]) -> list[tuple[str, bytes]]:
    """``[(file name, bytes)]`` of the archive's files, in the order they are written."""
    doc = json.dumps(archive.to_json(param_names), indent=1, allow_nan=True)
    return [(ARCHIVE_NPZ, npz_bytes(archive.arrays())), (ARCHIVE_JSON, doc.encode())]


def resolve_archive_path(path: Path) -> Path:
    """A run directory or its archive file → the ``archive.json`` path."""
    path = Path(path)
    if path.is_dir():
        path = path / ARCHIVE_JSON
    elif path.suffix == ".npz":
        path = path.with_suffix(".json")
    if not path.is_file():
        raise ArgumentError("archive", f"{path}: no archive there (expected a run directory or its archive.json)")
    return path


def load_archive(path: Path) -> tuple[Archive, list[str], Path]:
    """Load an archive from a run directory or its archive file.

    Returns:
        (archive, param_names, run_dir)
    """
    import zipfile

    jpath = resolve_archive_path(path)
    try:
        doc = json.loads(jpath.read_text())
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:  # RecursionError: nested beyond any archive
        raise ArgumentError("archive", f"{jpath}: not valid JSON ({type(exc).__name__})") from None
    npath = jpath.with_suffix(".npz")
    if not npath.is_file():
        raise ArgumentError("archive", f"{jpath}: its arrays file {npath.name} is missing")
    try:
        with np.load(npath, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # cut, random bytes, or a pickle
        raise ArgumentError("archive", f"{npath}: the file is cut or corrupt ({type(exc).__name__}); it is never unpickled") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ArgumentError("archive", f"{jpath}: not a coevo archive (expected a {FORMAT!r} document)")
    try:
        return Archive.from_parts(doc, arrays), list(doc["param_names"]), jpath.parent
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:  # OverflowError: "index": 1e400
        what = " ".join(str(exc).split())[:120]
        raise ArgumentError("archive", f"{jpath}: inconsistent with {npath.name} ({type(exc).__name__}: {what})") from None
