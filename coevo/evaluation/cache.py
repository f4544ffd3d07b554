"""Evaluate an archive entry on many environments, with a cache on disk.

``coevo report`` and ``coevo compare`` score a run's generalist on whole suites;
the results are cached in a JSON file keyed by the entry (a digest of its body,
weights and penalty), the env settings, the episode length and the reset seeds, so
a second call evaluates only what is missing.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from coevo.body.ant_settings import AntSettings

CACHE_FORMAT = "coevo-report-evaluation/2"

Progress = Callable[[str, int, int], None]
"""``progress(step, done, total)``: called as the evaluation advances."""


def suite_terrains(name: str) -> list[str]:
    """Canonical names of a built-in suite's environments, in order."""
    from coevo.terrains import canonical_spec, get_suite

    return [canonical_spec(c) for c in get_suite(name)]


def episode_seeds(seed: int, episodes: int) -> list[int]:
    """The reset seeds ``coevo evaluate`` uses for ``episodes`` episodes of a run with ``seed``."""
    from coevo.run.seeding import EVALUATION, child_seed, int_seed

    root = np.random.SeedSequence(seed)
    return [int_seed(child_seed(root, EVALUATION, k)) for k in range(episodes)]


# --------------------------------------------------------------------------- evaluation cache


def entry_digest(morphology: np.ndarray, weights: np.ndarray, penalty: float) -> str:
    h = hashlib.sha256()
    for a in (morphology, weights, [penalty]):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def digest_of(entry: Any) -> str:
    """The cache key's ``entry``: an archive entry's `entry_digest`, or, for a list of
    entries (an ensemble, ``coevo.evaluation.ensemble``), ``ensemble:`` and a digest of
    the members' digests in order (never the same text as one entry's)."""
    if isinstance(entry, (list, tuple)):
        h = hashlib.sha256()
        for m in entry:
            h.update(digest_of(m).encode())
        return f"ensemble:{h.hexdigest()[:16]}"
    return entry_digest(entry.morphology, entry.weights, entry.penalty)


KEYED_SETTINGS = (
    "forward_reward_weight", "ctrl_cost_weight", "contact_cost_weight", "healthy_reward", "terminate_when_unhealthy",
    "healthy_z_range", "reset_noise_scale", "stall_window", "stall_distance", "flip_threshold",
)
"""The settings every key names (those a run config could set before its env section took
every ``AntSettings`` field); any other is named only where it is not Ant-v5's default,
so the keys of caches written before are the same JSON."""


def settings_key(settings: AntSettings) -> dict[str, Any]:
    """The cache key's ``env_kwargs``: `KEYED_SETTINGS`, then any other field not at its default."""
    doc, default = settings.model_dump(mode="json"), AntSettings().model_dump(mode="json")
    return {**{k: doc[k] for k in KEYED_SETTINGS}, **{k: v for k, v in doc.items() if v != default[k]}}


def cache_key(digest: str, settings: AntSettings, episode_steps: int, seeds: Sequence[int]) -> dict[str, Any]:
    from coevo.terrains.common import NCOL, NROW, SIZE_X, SIZE_Y

    return {"entry": digest, "env_kwargs": settings_key(settings),
            "episode_steps": int(episode_steps), "seeds": [int(s) for s in seeds],
            "grid": [NROW, NCOL, SIZE_X, SIZE_Y]}  # a spec names other heights on another grid


def load_cache(path: Path, key: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Cached ``{terrain: {"score", "returns", "distances", "steps", "reasons"}}`` for ``key``; empty if the file is
    missing, unreadable or for another entry or settings."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError, RecursionError):
        return {}
    if not isinstance(doc, dict) or doc.get("format") != CACHE_FORMAT or doc.get("key") != dict(key):
        return {}
    scores = doc.get("scores")
    return {t: r for t, r in scores.items() if _cached_score(r)} if isinstance(scores, dict) else {}


def _cached_score(r: Any) -> bool:
    """Whether a cached terrain's scores have the shapes ``save_cache`` writes (others,
    hand-edited or from elsewhere, are evaluated again)."""
    def numbers(v: Any, none: bool = False) -> bool:
        return isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                           or none and x is None for x in v)

    return (isinstance(r, dict) and isinstance(r.get("score"), (int, float)) and not isinstance(r.get("score"), bool)
            and numbers(r.get("returns")) and numbers(r.get("distances"), none=True) and numbers(r.get("steps"))
            and isinstance(r.get("reasons"), list) and all(isinstance(x, str) for x in r["reasons"])
            and len({len(r["returns"]), len(r["distances"]), len(r["steps"]), len(r["reasons"])}) == 1)


def save_cache(path: Path, key: Mapping[str, Any], scores: Mapping[str, Mapping[str, Any]]) -> None:
    from coevo.files import atomic_write_bytes

    doc = {"format": CACHE_FORMAT, "key": dict(key), "scores": dict(scores)}
    atomic_write_bytes(Path(path), json.dumps(doc, indent=1, allow_nan=True).encode())


def evaluate_terrains(
    entry: Any,
    terrains: Sequence[str],
    *,
    settings: AntSettings,
    episode_steps: int,
    seeds: Sequence[int],
    workers: int,
    cache_path: Path,
    progress: Progress | None = None,
) -> dict[str, dict[str, Any]]:
    """Scores of ``entry`` on ``terrains``: cached ones from ``cache_path``, the rest
    evaluated (``score_entry`` on the batched evaluator, ``workers`` threads, 0: one
    per core) and added to the cache as they finish (a few terrains at a time).
    Returns ``{terrain: {"score", "returns", "distances", "steps", "reasons"}}`` (one entry per
    episode in the lists) for every cached or evaluated terrain. ``entry`` may be a list
    of entries, an ensemble: each terrain is the best member's (``score_ensemble``),
    with its archive index as ``member``."""
    from coevo.evaluation.backends import make_evaluator
    from coevo.evaluation.ensemble import score_ensemble

    key = cache_key(digest_of(entry), settings, episode_steps, seeds)
    ensemble = isinstance(entry, (list, tuple))
    members = list(entry) if ensemble else [entry]
    cached = load_cache(cache_path, key)
    todo = [t for t in terrains if t not in cached]
    if not todo:
        return cached
    total = len(todo)
    if progress is not None:
        progress("evaluate", 0, total)
    ev = make_evaluator("batch", workers)
    chunk = 4 * ev.threads  # terrains per batch: enough simulations to fill the threads
    try:
        for k in range(0, total, chunk):
            part = todo[k : k + chunk]
            for s, member in score_ensemble(members, part, settings=settings, episode_steps=episode_steps,
                                            seeds=list(seeds), evaluator=ev):
                cached[s.terrain] = {"score": s.score, "returns": s.returns, "distances": s.distances,
                                     "steps": s.steps, "reasons": s.reasons,
                                     **({"member": member} if ensemble else {})}
            save_cache(cache_path, key, cached)
            if progress is not None:
                progress("evaluate", min(total, k + chunk), total)
    finally:
        ev.close()
    return cached


