"""The checkpoint (``coevo.run.checkpoint``): what it holds, read back into a fresh
algorithm; the archive's counters in the trainer document; what it refuses."""

from __future__ import annotations

import json
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np
import pytest

from coevo.run.algorithm import Algorithm
from coevo.files import atomic_write_bytes
from coevo.run.archive import ArchiveEntry, npz_bytes
from coevo.run.checkpoint import ARCHIVE_COUNTERS, TrainerState, check_resumable, read_checkpoint, records_before
from coevo.config import ConfigError, load_config

BASE = {"seed": 11, "budget": {"generations": 4}, "optimizer": {"kind": "snes", "sigma0": 0.05, "popsize": 4},
        "training": {"terrains": ["flat", "hills:floor_height=2,scale=10"]}, "obs_norm": {"enabled": True}}


def algorithm_mid_run() -> Algorithm:
    """An algorithm whose every checkpointed part has moved: optimizer asked and
    told, archive of two phases, counters, observation statistics."""
    algo = Algorithm(load_config(base=BASE))
    for gen in range(3):
        genomes = np.array(algo.optimizer.ask())
        algo.optimizer.tell(genomes, np.linspace(0.0, 1.0, len(genomes)) + gen)
    for phase, score in ((0, 2.0), (0, 3.0), (1, -1.0)):
        if phase == 1 and not algo.archive.partitions:
            algo.archive.close_phase(0, ["hills:floor_height=2,scale=10"], more=True)
        algo.archive.offer(ArchiveEntry(index=-1, phase=phase, generation=phase, score=score, scores={"flat": score},
                                        morphology=np.full(16, 0.3), weights=np.full(728, score), genome=np.ones(algo.n_genes)))
    algo.archive.offer(None)
    algo.archive.offer(None)
    algo.obs_stats.add(5, np.arange(27.0), np.arange(27.0) ** 2 + 1)
    st = algo.state
    st.generation, st.phase, st.phase_generation, st.evaluations, st.env_steps, st.wall_s = 7, 1, 2, 40, 900, 1.5
    st.train_envs = st.val_envs = ["flat"]
    return algo


def state_json(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["state_json"]))


def test_a_checkpoint_restores_everything_a_run_goes_on_with(tmp_path: Path):
    algo = algorithm_mid_run()
    path = tmp_path / "checkpoint.npz"
    atomic_write_bytes(path, algo.checkpoint_bytes())
    again = Algorithm(load_config(base=BASE))
    again.restore(read_checkpoint(path), path)
    assert asdict(again.state) == asdict(algo.state)
    assert json.dumps(again.archive.to_json([])) == json.dumps(algo.archive.to_json([]))
    assert again.archive.since_improvement == algo.archive.since_improvement == 2
    assert all(np.array_equal(a, b) for a, b in zip(again.archive.arrays().values(), algo.archive.arrays().values()))
    assert again.obs_stats.to_json() == algo.obs_stats.to_json()
    assert np.array_equal(again.optimizer.ask(), algo.optimizer.ask())  # the optimizer's RNG included


def test_the_trainer_document_keeps_the_archive_counters(tmp_path: Path):
    algo = algorithm_mid_run()
    path = tmp_path / "checkpoint.npz"
    atomic_write_bytes(path, algo.checkpoint_bytes())
    doc = state_json(path)["trainer"]
    assert set(doc) == {f.name for f in fields(TrainerState)} | set(ARCHIVE_COUNTERS)
    assert doc["best_g"] == -1.0 and doc["since_improvement"] == 2  # phase 1's best, not phase 0's 3.0
    assert not set(ARCHIVE_COUNTERS) & set(read_checkpoint(path).trainer)  # read back into the archive


def rewrite(path: Path, edit) -> None:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    doc = json.loads(str(arrays["state_json"]))
    edit(doc)
    arrays["state_json"] = np.array(json.dumps(doc))
    path.write_bytes(npz_bytes(arrays))


def test_a_checkpoint_without_the_counters_reads_as_nothing_counted(tmp_path: Path):
    path = tmp_path / "checkpoint.npz"
    atomic_write_bytes(path, algorithm_mid_run().checkpoint_bytes())
    rewrite(path, lambda d: [d["trainer"].pop(k) for k in ARCHIVE_COUNTERS])
    assert read_checkpoint(path).archive.since_improvement == 0


@pytest.mark.parametrize("key, value, needle", [
    ("since_improvement", -1, "since_improvement: must be an integer"),
    ("since_improvement", 1.5, "since_improvement: must be an integer"),
    ("best_g", "high", "best_g: wrong type"),
    ("generation", True, "generation: must be an integer"),
    ("restarts", -2, "restarts: must be an integer"),
    ("val_envs", "flat", "val_envs: must be a list"),
    ("patience_left", 3, "unknown key 'patience_left'"),
])
def test_a_bad_trainer_field_is_one_line_naming_it(tmp_path: Path, key, value, needle):
    path = tmp_path / "checkpoint.npz"
    atomic_write_bytes(path, algorithm_mid_run().checkpoint_bytes())
    rewrite(path, lambda d: d["trainer"].__setitem__(key, value))
    with pytest.raises(ValueError) as err:
        read_checkpoint(path)
    assert needle in str(err.value) and str(path) in str(err.value) and "\n" not in str(err.value)


def test_a_cut_checkpoint_is_refused(tmp_path: Path):
    path = tmp_path / "checkpoint.npz"
    data = algorithm_mid_run().checkpoint_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="cut or corrupt"):
        read_checkpoint(path)


def test_a_wrong_genome_length_is_refused(tmp_path: Path):
    path = tmp_path / "checkpoint.npz"
    atomic_write_bytes(path, algorithm_mid_run().checkpoint_bytes())
    other = Algorithm(load_config(base={**BASE, "encoder": {"kind": "fixed"}}))
    with pytest.raises(ValueError, match="genes"):
        other.restore(read_checkpoint(path), path)


def test_only_a_larger_budget_may_change():
    saved = load_config(base=BASE).model_dump(mode="json")
    check_resumable(saved, load_config(base=BASE, overrides=["budget.generations=9"]).model_dump(mode="json"), "c")
    for over, needle in (("budget.generations=3", "only extend"), ("seed=12", "seed"),
                         ("budget.env_steps=100", "only extend")):
        with pytest.raises(ConfigError, match=needle):
            check_resumable(saved, load_config(base=BASE, overrides=[over]).model_dump(mode="json"), "c")


def test_records_before_keeps_one_line_per_earlier_generation(tmp_path: Path):
    metrics = tmp_path / "metrics.jsonl"
    lines = [json.dumps({"generation": g}) for g in (0, 1, 1, 2, 3)] + ['{"generation": 4', json.dumps({"generation": 5})]
    metrics.write_text("\n".join(lines) + "\n")
    keep, note = records_before(metrics, 5)
    assert [json.loads(l)["generation"] for l in keep] == [0, 1, 2, 3]  # the first of a repeated generation
    assert "1 generation(s)" in note and "generation 4" in note and "line 6" in note
    assert records_before(metrics, 3) == (keep[:3], None)
