"""``--entry ensemble``: a partitioned run scored per terrain by the best of its
partition generalists (``coevo.evaluation.ensemble``), in ``evaluate`` and
``compare``, labelled as an ensemble, cached apart from one entry's scores, and
refused in one line for a run without partitions."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from clihelpers import coevo, write_tiny
from coevo.evaluation.ensemble import best_of
from coevo.evaluation.suite import TerrainScore

PARTITIONED = """
seed = 3
[budget]
generations = 8
[optimizer]
kind = "xnes"
sigma0 = 0.05
popsize = 6
[env]
episode_steps = 20
stall_window = 10
[training]
terrains = ["flat", "rough:block_size=2,floor_height=0.3", "hills:floor_height=2,scale=5",
            "rough:block_size=1,floor_height=0.6"]
validate_from = 0
[training.partition]
enabled = true
patience = 1
"""
TERRAINS = ["flat", "rough:block_size=1,floor_height=0.5,seed=1", "rough:block_size=4,floor_height=1,seed=1",
            "hills:floor_height=2,scale=5,seed=1", "hills:floor_height=4,scale=20,seed=1"]


def _score(terrain: str, score: float) -> TerrainScore:
    return TerrainScore(terrain, [score], score, [score / 10], [20], ["time_limit"])


def test_best_of_takes_the_highest_score_nan_last_ties_first():
    a = [_score("x", 1.0), _score("y", math.nan), _score("z", 2.0)]
    b = [_score("x", 3.0), _score("y", -5.0), _score("z", 2.0)]
    picked = best_of([a, b])
    assert [k for _, k in picked] == [1, 1, 0]
    assert [s.score for s, _ in picked] == [3.0, -5.0, 2.0] and picked[0][0].distances == [0.3]


@pytest.fixture(scope="module")
def partitioned(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("part")
    (tmp / "p.toml").write_text(PARTITIONED)
    coevo("train", "-c", str(tmp / "p.toml"), "--out", str(tmp / "run"), "--workers", "1", "-q", timeout=600)
    return tmp / "run"


def _members(run: Path) -> list[int]:
    doc = json.loads((run / "archive.json").read_text())
    owners = [p["entry"] for p in doc["partitions"]]
    last = doc["entries"][-1]
    return owners + [last["index"]] * (last["phase"] not in {p["phase"] for p in doc["partitions"]})


@pytest.mark.slow
def test_evaluate_ensemble_is_the_best_member_per_terrain(partitioned):
    members = _members(partitioned)
    assert len(members) >= 2, "the tiny run partitioned its environments"
    args = ["--archive", str(partitioned), *(x for t in TERRAINS for x in ("--terrain", t)), "--steps", "20",
            "--workers", "1", "--json"]
    ens = json.loads(coevo("evaluate", *args, "--entry", "ensemble").stdout)
    assert ens["entry"]["reading"].startswith(f"ensemble of {len(members)} partition generalists")
    assert [m["index"] for m in ens["entry"]["members"]] == members
    alone = {k: json.loads(coevo("evaluate", *args, "--entry", str(k)).stdout)["groups"]["terrains"]["scores"]
             for k in members}
    for i, row in enumerate(ens["groups"]["terrains"]["scores"]):
        scores = {k: alone[k][i]["score"] for k in members}
        best = max(scores.values())
        assert row["score"] == best and scores[row["member"]] == best
        assert row["distances"] == alone[row["member"]][i]["distances"]
    table = coevo("evaluate", *args[:-1], "--entry", "ensemble", extra_env={"COLUMNS": "80"}).stdout
    assert table.startswith(f"ensemble of {len(members)} partition generalists") and "terrains (ensemble)" in table


@pytest.mark.slow
def test_compare_ensemble_is_labelled_and_cached_apart(partitioned, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(partitioned, run)
    ev = ("--suite", "test", "--steps", "20")
    first = json.loads(coevo("compare", str(run), *ev, "--entry", "ensemble", "--workers", "1", "-q", "--json").stdout)
    row = first["runs"][0]
    assert "ensemble" in row["entry"]["reading"] and [m["index"] for m in row["entry"]["members"]] == _members(run)
    cache = json.loads((run / "evaluation-test-ensemble.json").read_text())
    assert cache["key"]["entry"].startswith("ensemble:") and not (run / "evaluation-test.json").exists()
    dists = sorted(c["distances"][0] for c in cache["scores"].values())
    assert row["suites"]["test"]["median_distance"] == pytest.approx((dists[17] + dists[18]) / 2)
    again = json.loads(coevo("compare", str(run), *ev, "--entry", "ensemble", "--no-evaluate", "--json").stdout)
    assert again["runs"] == first["runs"]
    # the ensemble's scores never stand for the last entry's, even under its file name
    shutil.copy(run / "evaluation-test-ensemble.json", run / "evaluation-test.json")
    p = coevo("compare", str(run), *ev, "--no-evaluate", extra_env={"COLUMNS": "80"})
    assert "evaluation-test.json is stale (made for another archive entry)" in p.stdout
    table = " ".join(coevo("compare", str(run), *ev, "--entry", "ensemble", "--no-evaluate").stdout.split())
    assert "score of the partition ensemble" in table and "median distance walked (m), partition ensemble" in table


@pytest.mark.slow
@pytest.mark.parametrize("command", ["evaluate", "compare"])
def test_ensemble_of_a_run_without_partitions_is_one_line(command, tmp_path):
    cfg = write_tiny(tmp_path, generations=1)
    coevo("train", "-c", str(cfg), "--out", str(tmp_path / "run"), "--workers", "1", "-q")
    args = ["--archive", str(tmp_path / "run")] if command == "evaluate" else [str(tmp_path / "run"), "--no-evaluate"]
    p = coevo(command, *args, "--entry", "ensemble", check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert line.startswith("error: --entry ensemble needs a partitioned run") and "use last, best or an index" in line
    p = coevo(command, *args, "--entry", "nope", check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert "--entry" in line and "must be last, best, ensemble or an index" in line, line


@pytest.mark.slow
def test_a_sweep_reads_its_partitioning_arm_both_ways_and_the_others_as_generalists(tmp_path):
    """``compare SWEEP --entry ensemble``: the thesis's two readings of a partitioned
    run (its last generalist, and per terrain the best of its partition generalists)
    beside arms that do not partition, in one table and one set of statistics."""
    (tmp_path / "p.toml").write_text(PARTITIONED)
    (tmp_path / "s.toml").write_text('base = "p.toml"\nseeds = [3, 4]\n[arms.part]\n'
                                     '[arms.plain]\nset = ["training.partition.enabled=false"]\n')
    out = tmp_path / "sweep"
    coevo("sweep", str(tmp_path / "s.toml"), "--out", str(out), "--parallel", "2", timeout=600)
    ev = ("--suite", "test", "--steps", "20", "--workers", "1", "-q")
    doc = json.loads(coevo("compare", str(out), *ev, "--entry", "ensemble", "--json").stdout)
    assert list(doc["arms"]) == ["part", "part ensemble", "plain"]
    readings = [(Path(r["run"]).name, r["arm"], "reading" in r["entry"]) for r in doc["runs"]]
    assert readings == [("part-s3", "part", False), ("part-s3", "part ensemble", True), ("part-s4", "part", False),
                        ("part-s4", "part ensemble", True), ("plain-s3", "plain", False), ("plain-s4", "plain", False)]
    # each reading is what the run alone gives at that entry
    for name, entry in (("part-s3", "ensemble"), ("part-s3", "last"), ("plain-s4", "last")):
        alone = json.loads(coevo("compare", str(out / name), *ev, "--entry", entry, "--json").stdout)["runs"][0]
        row = next(r for r in doc["runs"] if Path(r["run"]).name == name and ("reading" in r["entry"]) == (entry == "ensemble"))
        assert row["suites"]["test"]["median_distance"] == alone["suites"]["test"]["median_distance"]
    # the ensemble never scores below the generalist it holds
    for k in (0, 2):
        last, ens = doc["runs"][k], doc["runs"][k + 1]
        assert ens["suites"]["test"]["mean"] >= last["suites"]["test"]["mean"] - 1e-9
    assert doc["statistics"]["reference"] == "part"
    table = coevo("compare", str(out), *ev, "--entry", "ensemble", "--no-evaluate", extra_env={"COLUMNS": "80"}).stdout
    assert "part-s3 ensemble" in table and "'... ensemble': the run read as an ensemble" in " ".join(table.split())
