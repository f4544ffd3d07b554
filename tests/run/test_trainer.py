"""The run loop in-process: every strategy combination, budgets, partitioning, schedules."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from coevo.config import load_config
from coevo.constraints import CONSTRAINTS
from coevo.encoders import ENCODERS
from coevo.strategies import OPTIMIZERS
from coevo.run.trainer import Trainer

BASE = {
    "seed": 1,
    "budget": {"generations": 2},
    "optimizer": {"kind": "xnes", "sigma0": 0.05, "popsize": 4},
    "env": {"episode_steps": 12, "stall_window": 6},
    "training": {"terrains": ["flat", "rough:block_size=3,floor_height=0.2"], "validate_from": 0},
}


def make(tmp: Path, *overrides: str, base=BASE) -> Trainer:
    tr = Trainer(load_config(base=base, overrides=list(overrides)), tmp, workers=1)
    tr.start()
    return tr


def records(tmp: Path) -> list[dict]:
    return [json.loads(l) for l in (tmp / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("optimizer", OPTIMIZERS.names())
@pytest.mark.parametrize("handler", CONSTRAINTS.names())
@pytest.mark.parametrize("encoder", ENCODERS.names())
def test_every_combination_runs_two_generations(tmp_path: Path, encoder: str, handler: str, optimizer: str):
    # each optimizer with each encoder and handler; validating the centre with one of the three
    candidate = "center" if optimizer == "snes" else "best"
    tr = make(tmp_path, f"encoder.kind={encoder}", f"constraints.kind={handler}", f"optimizer.kind={optimizer}",
              f"training.validation_candidate={candidate}")
    assert tr.run() == "generations"
    recs = records(tmp_path)
    assert [r["generation"] for r in recs] == [0, 1]
    assert all(r["best"] is None or np.isfinite(r["best"]) for r in recs)
    assert all(r["best"] is not None for r in recs) or handler == "multiobjective"
    n_morph = ENCODERS.get(encoder)(ENCODERS.get(encoder).Config()).n_genes
    assert tr.n_genes == 728 + n_morph
    if tr.archive.entries:
        e = tr.archive.entries[-1]
        assert e.genome.shape == (728 + n_morph,)
        if encoder == "fixed":  # the body never changes
            from coevo.body.morphology import DEFAULT_MORPHOLOGY

            assert np.array_equal(e.morphology, DEFAULT_MORPHOLOGY)
        if handler == "repair":  # the simulator only ever saw in-bounds bodies
            assert np.all(e.morphology >= tr.lower) and np.all(e.morphology <= tr.upper)


def test_budgets_end_the_run_cleanly(tmp_path: Path):
    tr = make(tmp_path / "e", "budget.generations=null", "budget.evaluations=9")
    assert tr.run() == "evaluations"
    assert tr.state.evaluations >= 9
    assert sum(r["evaluations"] for r in records(tmp_path / "e")) == tr.state.evaluations
    tr = make(tmp_path / "s", "budget.generations=null", "budget.env_steps=60")
    assert tr.run() == "env_steps"
    assert tr.state.env_steps >= 60
    assert sum(r["env_steps"] for r in records(tmp_path / "s")) == tr.state.env_steps
    # everything saved: the checkpoint marks the run finished, resume has nothing to do
    again = Trainer.resume(tmp_path / "s")
    assert again.state.finished and again.budget_reason() == "env_steps"


def test_validation_window(tmp_path: Path):
    tr = make(tmp_path, "budget.generations=6", "training.validate_from=2", "training.validate_every=2")
    tr.run()
    validated = [r["generation"] for r in records(tmp_path) if r["validated"]]
    assert validated == [2, 4]
    assert all(e.generation in (2, 4) for e in tr.archive.entries)


def test_validation_steps_set_the_validation_episodes_only(tmp_path: Path):
    """Longer validation episodes change what the archive sees, never the search:
    the training returns are those of a run without them, and each entry's stored
    scores replay at the validation length."""
    from coevo.evaluation.suite import score_entry

    steps = ("budget.generations=4", "env.stall_window=null", "env.flip_threshold=null")
    plain = make(tmp_path / "p", *steps)
    plain.run()
    longer = make(tmp_path / "l", *steps, "training.validation_steps=30")
    longer.run()
    a, b = records(tmp_path / "p"), records(tmp_path / "l")
    assert [r["best"] for r in a] == [r["best"] for r in b]
    assert [r["mean"] for r in a] == [r["mean"] for r in b]
    # nothing ends early: a validation episode is 30 steps on each of V's 2 terrains, training's 12
    assert [r["env_steps"] for r in b] == [r["env_steps"] + 2 * (30 - 12) for r in a]
    cfg, entry = longer.config, longer.archive.entries[-1]
    for t, want in entry.scores.items():
        (again,) = score_entry(entry.morphology, entry.weights, [t], settings=cfg.env.settings(),
                               episode_steps=30, seeds=[longer._val_seed[t]], penalty=entry.penalty,
                               evaluator=longer.evaluator)
        assert again.score == want and again.steps == [30], t


def test_validating_the_centre_scores_the_search_distributions_mean(tmp_path: Path):
    """With validation_candidate = center a validating generation scores the optimizer's
    mean after its update, run with the generation's observation statistics: the search is
    the same as the study's (best), each entry is that mean (its body repaired) and replays
    its stored scores."""
    from coevo.body.controller import N_PARAMS
    from coevo.evaluation.suite import score_entry
    from coevo.run.normalisation import fold

    steps = ("budget.generations=10", "optimizer.kind=snes", "optimizer.mirrored=true", "obs_norm.enabled=true",
             "constraints.kind=repair")
    best = make(tmp_path / "b", *steps)
    best.run()
    centre = make(tmp_path / "c", *steps, "training.validation_candidate=center")
    added = 0
    while centre.budget_reason() is None:
        record = centre.step()  # after step: the optimizer as told, before the next ask
        centre.after_generation(record, centre.budget_reason())
        if record["archive_added"]:
            added += 1
            entry, mean = centre.archive.entries[-1], centre.optimizer.mean
            assert np.array_equal(entry.genome[:N_PARAMS], mean[:N_PARAMS])
            lo, hi = centre.lower, centre.upper  # the body: the mean's, repaired into the bounds
            assert np.all((lo <= entry.morphology) & (entry.morphology <= hi))
            assert np.array_equal(entry.weights, fold(mean[None, :N_PARAMS], entry.obs_mean, entry.obs_std)[0])
    centre.evaluator.close()
    assert added >= 2
    a, c = records(tmp_path / "b"), records(tmp_path / "c")
    assert [r["best"] for r in a] == [r["best"] for r in c] and [r["mean"] for r in a] == [r["mean"] for r in c]
    assert [r["generalist_score"] for r in a] != [r["generalist_score"] for r in c]
    entry = centre.archive.entries[-1]
    for t, want in entry.scores.items():
        (again,) = score_entry(entry.morphology, entry.weights, [t], settings=centre.config.env.settings(),
                               episode_steps=12, seeds=[centre._val_seed[t]], penalty=entry.penalty,
                               evaluator=centre.evaluator)
        assert again.score == want, t
    from coevo.config import ConfigError

    with pytest.raises(ConfigError, match="validation_candidate"):
        make(tmp_path / "x", "training.validation_candidate=mean")


def test_schedules(tmp_path: Path):
    terrains = ["flat", "rough:block_size=3,floor_height=0.2", "rough:block_size=4,floor_height=0.3"]
    base = dict(BASE, training={"terrains": terrains, "validate_from": 100})
    make(tmp_path / "f", "budget.generations=3", "training.schedule=fixed", "training.fixed_index=2", base=base).run()
    assert {r["train_env"] for r in records(tmp_path / "f")} == {"rough:block_size=4,floor_height=0.3,seed=0"}
    make(tmp_path / "r", "budget.generations=8", "training.schedule=random", base=base).run()
    picked = [r["train_env"] for r in records(tmp_path / "r")]
    from coevo.terrains import make_terrain

    cycle = [make_terrain(terrains[i % 3]).name for i in range(8)]
    assert len(set(picked)) > 1 and picked != cycle  # random, not the incremental cycle
    bad = pytest.raises(ValueError, make, tmp_path / "b", "training.schedule=fixed", "training.fixed_index=7", base=base)
    assert "fixed_index" in str(bad.value)


def test_partitioning_splits_the_environments(tmp_path: Path):
    terrains = ["flat", "rough:block_size=3,floor_height=0.2", "rough:block_size=1,floor_height=0.9",
                "hills:scale=5,floor_height=3.0"]
    base = dict(BASE, training={"terrains": terrains, "validate_from": 0, "partition": {"enabled": True, "patience": 2}})
    tr = make(tmp_path, "budget.generations=40", base=base)
    tr.run()
    parts = tr.archive.partitions
    assert parts, "patience 2 over 40 generations must partition"
    owned = [t for p in parts for t in p.terrains]
    assert len(owned) == len(set(owned))  # each environment in at most one partition
    for p in parts:
        owner = tr.archive.entries[p.entry]
        assert owner.phase == p.phase
        s = np.array(list(owner.scores.values()))
        thr = s.mean() - s.std()
        assert sorted(p.terrains) == sorted(t for t, v in owner.scores.items() if v >= thr)
    # partitioned environments have left E
    assert not set(owned) & set(tr.state.train_envs)
    phases = [r["phase"] for r in records(tmp_path)]
    assert phases == sorted(phases) and phases[-1] == len(parts) - (1 if tr.state.stop_reason == "partitioned" else 0)
    if tr.state.stop_reason == "partitioned":
        assert sorted(owned) == sorted(tr.archive.entries[0].scores)  # every environment owned


def test_growing_penalty_never_overflows(tmp_path: Path):
    tr = make(tmp_path, "constraints.rate=1.03")
    tr.state.generation = 100_000  # as deep into a run as anyone will go
    rec = tr.step()
    assert math.isfinite(rec["best"]) and math.isfinite(rec["mean"])
