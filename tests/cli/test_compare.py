"""``coevo compare`` on tiny run directories, through the real entry point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clihelpers import coevo, write_tiny

pytestmark = pytest.mark.slow  # end to end: real coevo runs through the entry point


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory) -> list[Path]:
    tmp = tmp_path_factory.mktemp("cmp")
    cfg = write_tiny(tmp, generations=2)
    a, b = tmp / "xnes", tmp / "cmaes"
    coevo("train", "--config", str(cfg), "--out", str(a), "--workers", "2", "-q")
    coevo("train", "--config", str(cfg), "--out", str(b), "--workers", "2", "-q", "--set", "optimizer.kind=cmaes")
    return [a, b]


def test_compare_json(two_runs):
    p = coevo("compare", *map(str, two_runs), "--json", "--workers", "2")
    doc = json.loads(p.stdout)
    assert doc["suites"] == ["train", "test"]
    rows = doc["runs"]
    assert [r["optimizer"] for r in rows] == ["xnes", "cmaes"]
    for r, run in zip(rows, two_runs):
        train, test = r["suites"]["train"], r["suites"]["test"]
        assert train["n"] == 49 and test["n"] == 36 and train["missing"] == test["missing"] == 0
        assert set(train["by_type"]) == {"flat", "rough", "hills"} and set(test["by_type"]) == {"rough", "hills"}
        assert train["by_type"]["rough"]["n"] == 24 and test["by_type"]["hills"]["n"] == 20
        metrics = [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]
        assert r["generations"] == 2 and r["evaluations"] == metrics[-1]["total_evaluations"]
        assert r["env_steps"] == sum(m["env_steps"] for m in metrics)
        assert (run / "evaluation-train.json").is_file() and (run / "evaluation-test.json").is_file()
        cache = json.loads((run / "evaluation-test.json").read_text())["scores"]
        dists = [d for c in cache.values() for d in c["distances"]]
        assert test["median_distance"] == float(np.median(dists))  # one episode per terrain
        assert test["by_type"]["hills"]["median_distance"] == float(np.median(
            [c["distances"][0] for t, c in cache.items() if t.startswith("hills")]))
        assert sum(test["reasons"].values()) == 36
    # a second call reads the cache: same numbers, nothing simulated
    again = json.loads(coevo("compare", *map(str, two_runs), "--json", "--no-evaluate").stdout)
    assert again["runs"] == rows


def test_compare_table_and_errors(two_runs, tmp_path):
    p = coevo("compare", str(two_runs[0]), "--suite", "train", "--no-evaluate")
    assert "interpolation" in p.stdout and "xnes" in p.stdout
    bad = coevo("compare", str(two_runs[0]), "--suite", "moon", check=False)
    assert bad.returncode == 2 and "moon" in bad.stderr and "Traceback" not in bad.stderr
    bad = coevo("compare", str(tmp_path), check=False)
    assert bad.returncode == 2 and "archive" in bad.stderr
