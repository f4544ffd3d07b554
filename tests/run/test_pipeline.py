"""``Trainer.run`` overlaps each generation's validation with the next generation's
training (``coevo.run.trainer``): its files must be bit for bit those of ``Trainer.step``
one generation after the other, including where the overlapped generation is dropped
(partitioning, a budget reached by the validation's steps)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from coevo.run.checkpoint import read_checkpoint
from coevo.config import load_config
from coevo.evaluation.backends import make_evaluator
from coevo.run.trainer import Trainer

pytestmark = pytest.mark.slow  # whole runs compared bit for bit (the quick subset: pytest -m "not slow")

BASE = {
    "seed": 5,
    "budget": {"generations": 9},
    "optimizer": {"kind": "snes", "sigma0": 0.05, "popsize": 6, "mirrored": True},
    "constraints": {"kind": "penalty"},  # its weight grows with the generation
    "env": {"episode_steps": 20, "stall_window": 8},
    "obs_norm": {"enabled": True},
    "training": {"terrains": ["flat", "rough:block_size=3,floor_height=0.2", "hills:floor_height=2,scale=10"],
                 "validate_from": 1, "validate_every": 2, "envs_per_generation": 2,
                 "partition": {"enabled": True, "patience": 2}},
}


def sequential(tr: Trainer) -> None:
    """The run loop without overlap: ``step`` then the same files."""
    while tr.budget_reason() is None:
        record = tr.step()
        tr.after_generation(record, tr.budget_reason())
    tr.evaluator.close()


def files(run: Path) -> dict:
    out = {}
    for name in ("archive.npz", "archive.json"):
        out[name] = hashlib.sha256((run / name).read_bytes()).hexdigest()
    recs = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]
    for r in recs:
        r.pop("wall_s")
    out["metrics"] = recs
    ck = read_checkpoint(run / "checkpoint.npz")
    out["trainer"] = {k: v for k, v in ck.trainer.items() if k != "wall_s"}
    out["optimizer"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in ck.optimizer.items()
                        if not k.endswith("timer.elapsed")}  # pycma's wall clock
    return out


def both(tmp: Path, *overrides: str, workers: int = 1, backend: str = "batch", base: dict = BASE):
    """The files of ``run`` and of ``step`` in a loop, and ``run``'s overlap counts."""
    cfg = load_config(base=base, overrides=list(overrides))
    got, overlap = [], None
    for name, loop in (("run", lambda tr: tr.run()), ("step", sequential)):
        tr = Trainer(cfg, tmp / name, evaluator=make_evaluator(backend, workers))
        tr.start()
        loop(tr)
        got.append(files(tmp / name))
        overlap = overlap or dict(tr.overlap)
    assert overlap["planned"] > 0
    return got[0], got[1], overlap


def test_overlapped_run_equals_one_generation_after_the_other(tmp_path: Path):
    run, step, overlap = both(tmp_path)
    assert overlap["dropped"] >= 1 and overlap["planned"] >= 3  # dropped where a phase ended
    assert run == step
    recs = run["metrics"]
    assert any("partitioned" in r for r in recs)  # a phase ended: an overlapped generation was dropped
    assert sum(r["validated"] for r in recs) >= 3


def test_overlap_with_the_centre_validated(tmp_path: Path):
    run, step, _ = both(tmp_path, "training.validation_candidate=center")
    assert run == step


@pytest.mark.parametrize("optimizer", ["xnes", "cmaes"])
def test_a_budget_reached_by_validation_drops_the_overlapped_generation(tmp_path: Path, optimizer: str):
    # every generation validates, so the run ends on a validating generation whose plan for the next one
    # is dropped; the checkpoint holds the optimizer as it was before that plan's ask
    base = {**BASE, "optimizer": {"kind": optimizer, "sigma0": 0.05, "popsize": 6},
            "budget": {"generations": None, "env_steps": 900},
            "training": {**BASE["training"], "validate_every": 1, "partition": {"enabled": False}}}
    run, step, overlap = both(tmp_path, base=base)
    assert overlap["dropped"] == 1
    assert run == step
    assert run["metrics"][-1]["validated"] and run["trainer"]["stop_reason"] == "env_steps"


def test_overlap_is_the_same_on_two_workers(tmp_path: Path):
    run, step, _ = both(tmp_path, workers=2)
    one, _, _ = both(tmp_path / "one")
    assert run == step == one


def test_a_resumed_overlapped_run_ends_as_an_uninterrupted_one(tmp_path: Path):
    cfg = load_config(base=BASE)
    whole = Trainer(cfg, tmp_path / "whole", evaluator=make_evaluator("batch", 1))
    whole.start()
    whole.run()
    short = load_config(base=BASE, overrides=["budget.generations=4"])
    part = Trainer(short, tmp_path / "part", evaluator=make_evaluator("batch", 1))
    part.start()
    part.run()  # stops after generation 3, whose validation ran beside no plan (the limit is known)
    resumed = Trainer.resume(tmp_path / "part", overrides=["budget.generations=9"])
    resumed.run()
    assert files(tmp_path / "part") == files(tmp_path / "whole")


def test_a_restart_drops_the_overlapped_generation(tmp_path: Path):
    # the generation planned beside a validation was asked of the search a restart replaces
    base = {**BASE, "training": {**BASE["training"], "validate_every": 1, "partition": {"enabled": False},
                                 "restart": {"enabled": True, "patience": 1, "max_restarts": 2}}}
    run, step, overlap = both(tmp_path, base=base)
    assert run == step
    recs = run["metrics"]
    assert any(b["restarts"] > a["restarts"] for a, b in zip(recs, recs[1:])), "patience 1 must restart"
    assert overlap["dropped"] >= 1 and run["trainer"]["restarts"] >= 1
