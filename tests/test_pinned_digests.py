"""A short run at the study's settings, pinned to digests stored in this file: any
change that moves a bit of the archive or of the metrics fails here, on every local
backend and worker count (the Ray backend is held equal to the local one in
tests/evaluation/test_ray_backend.py). The digests were made with the package
versions in constraints.txt; other MuJoCo/numpy releases may change physics bits,
so they are checked only there."""

from __future__ import annotations

import hashlib
import json
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pytest

from coevo.config import load_config
from coevo.evaluation.backends import make_evaluator
from coevo.run.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "examples" / "study.toml"
SHORT = [  # the study's optimizer, body bounds, penalty and reward; a short budget on flat
    "budget.generations=3", 'training.terrains=["flat"]', "training.suite=null", "training.validate_from=0",
    "env.episode_steps=60", "env.stall_window=20", "training.partition.enabled=false",
]
PINNED = {
    "metrics": "72fce3091d5eceb724f19d1d6fbd664219311a9ec89c425b72e32ad4b5056a18",
    "archive": "dc320360aad93d873999e42e9cb90fd3782093893232f2bc5eddd024643cd097",
}
TIMES = {"wall_s"}  # the only fields that depend on the machine


def _pinned_versions() -> bool:
    pins = dict(l.split("==") for l in (ROOT / "constraints.txt").read_text().split() if "==" in l)
    return all(version(p) == pins.get(p) for p in ("mujoco", "numpy", "gymnasium", "cma"))


def run_digests(run_dir: Path) -> dict[str, str]:
    """sha256 of the metrics records (machine times left out) and of the archive
    (its JSON index and every array's dtype, shape and bytes)."""
    recs = [{k: v for k, v in json.loads(l).items() if k not in TIMES}
            for l in (run_dir / "metrics.jsonl").read_text().splitlines()]
    m = hashlib.sha256(json.dumps(recs, sort_keys=True).encode()).hexdigest()
    a = hashlib.sha256((run_dir / "archive.json").read_bytes())
    with np.load(run_dir / "archive.npz", allow_pickle=False) as z:
        for k in sorted(z.files):
            arr = z[k]
            a.update(f"{k}:{arr.dtype.str}:{arr.shape}".encode())
            a.update(np.ascontiguousarray(arr).tobytes())
    return {"metrics": m, "archive": a.hexdigest()}


@pytest.mark.parametrize("backend, workers", [("batch", 1), ("batch", 2), ("batch-threads", 2), ("process", 2)])
def test_a_short_study_run_keeps_its_bits(tmp_path: Path, backend: str, workers: int):
    cfg = load_config(STUDY, SHORT)
    ev = make_evaluator(backend, workers)
    try:
        tr = Trainer(cfg, tmp_path, evaluator=ev)
        tr.start()
        assert tr.run() == "generations"
    finally:
        ev.close()
    got = run_digests(tmp_path)
    assert tr.archive.entries, "the short run must fill the archive, or the digest pins little"
    if not _pinned_versions():
        pytest.skip("digests are pinned for constraints.txt's versions")
    assert got == PINNED
