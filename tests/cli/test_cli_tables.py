"""``coevo evaluate`` and ``coevo compare`` tables: whole names at 80 columns and piped,
no wrapped cells, no empty columns, and the markdown / csv / json formats."""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import pytest

from clihelpers import coevo, write_tiny
from coevo.cli.tables import Table, _split, terrain_labels


def _suite(name: str) -> list[str]:
    from coevo.evaluation.cache import suite_terrains

    return suite_terrains(name)


@pytest.mark.parametrize("names", [_suite("train"), _suite("test"), _suite("train") + _suite("test"),
                                   ["flat", "rough:block_size=2,floor_height=0.4,seed=0",
                                    "rough:block_size=2,floor_height=0.4,seed=5", "hills:floor_height=2,scale=5,seed=1"]])
def test_terrain_labels_are_short_distinct_and_explained(names):
    labels, legend = terrain_labels(names)
    assert len(set(labels.values())) == len(set(names))  # distinct terrains, distinct labels
    assert max(len(v) for v in labels.values()) <= 16
    kinds = {n.split(":")[0] for n in names if ":" in n}
    assert len(legend) == 1 and all(k in legend[0] for k in kinds)


def test_train_suite_labels_are_the_values_in_the_spec_order():
    labels, legend = terrain_labels(_suite("train"))
    assert labels["rough:block_size=2,floor_height=0.4,seed=0"] == "rough 2/0.4"
    assert "hills scale/floor_height (seed=0)" in legend[0]


def test_a_wide_table_splits_and_repeats_its_label_column():
    t = Table("t", ["run", *(f"column number {i}" for i in range(8))], [["run-a", *("123.4 ± 56.7",) * 8]])
    parts = _split(t, 80)
    from coevo.cli.tables import width

    assert len(parts) > 1 and all(width(p) <= 80 for p in parts)
    assert all(p.columns[0] == "run" for p in parts)
    assert [c for p in parts for c in p.columns[1:]] == t.columns[1:]


def _data_lines(out: str, labels: list[str]) -> dict[str, str]:
    """Each label's table line (the line starting with it and a column gap)."""
    found = {}
    for line in out.splitlines():
        for lab in labels:
            if re.match(re.escape(lab) + r"(  | *$)", line):
                found.setdefault(lab, line)
    return found


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("tables")
    cfg = write_tiny(tmp, generations=2)
    coevo("train", "--config", str(cfg), "--out", str(tmp / "run"), "--workers", "1", "-q")
    return tmp / "run"


@pytest.mark.slow
@pytest.mark.parametrize("columns", ["80", ""])  # COLUMNS=80, and piped without COLUMNS (Rich: 80)
def test_evaluate_fits_80_columns(run_dir, columns):
    p = coevo("evaluate", "--archive", str(run_dir), "--suite", "test", "--steps", "5", "--workers", "1",
              extra_env={"COLUMNS": columns})
    labels, legend = terrain_labels(_suite("test"))
    rows = _data_lines(p.stdout, list(labels.values()))
    assert len(rows) == 36 and len(set(labels.values())) == 36  # every terrain on its own line, named whole
    table_lines = [l for l in p.stdout.splitlines() if not l.startswith(("test:", "terrains:", "archive entry", "run made"))]
    assert all(len(l.rstrip()) <= 80 for l in table_lines), max(table_lines, key=len)
    assert legend[0] in p.stdout
    assert "std" not in p.stdout.split("terrain", 1)[1].splitlines()[0]  # one episode: no std column


@pytest.mark.slow
def test_evaluate_formats(run_dir):
    args = ("evaluate", "--archive", str(run_dir), "--terrain", "flat", "--terrain", "rough:block_size=3",
            "--episodes", "2", "--workers", "1")
    md = coevo(*args, "--format", "markdown").stdout
    assert "| terrain | score | std | distance m | speed m/s | ended |" in md and "| flat |" in md
    rows = list(csv.DictReader(io.StringIO(coevo(*args, "--format", "csv").stdout)))
    assert [r["terrain"] for r in rows] == ["flat", "rough:block_size=3,floor_height=0.4,seed=0"]
    assert all(float(r["std_over_episodes"]) >= 0 for r in rows)
    doc = json.loads(coevo(*args, "-f", "json").stdout)
    assert doc == json.loads(coevo(*args, "--json").stdout)
    bad = coevo(*args, "--format", "html", check=False)
    assert bad.returncode == 2 and "--format" in bad.stderr and "Traceback" not in bad.stderr


@pytest.fixture(scope="module")
def two_long_names(run_dir, tmp_path_factory) -> list[Path]:
    """The run twice, under long names, evaluated on both suites (5-step episodes)."""
    import shutil

    tmp = tmp_path_factory.mktemp("cmp80")
    runs = [tmp / "generalist-with-a-long-name-s0", tmp / "generalist-with-a-long-name-s1"]
    for r in runs:
        shutil.copytree(run_dir, r)
    coevo("compare", *map(str, runs), "--steps", "5", "--workers", "1", "--json")
    return runs


@pytest.mark.slow
def test_compare_fits_80_columns_and_drops_empty_columns(two_long_names):
    p = coevo("compare", *map(str, two_long_names), "--steps", "5", "--no-evaluate", extra_env={"COLUMNS": "80"})
    lines = p.stdout.splitlines()
    table = [l for l in lines if not l.startswith(("all runs", "setup", "train:", "-"))]
    assert all(len(l.rstrip()) <= 80 for l in table), max(table, key=len)
    for r in two_long_names:  # each run's name whole on its rows: runs, scores (maybe split), distances
        assert sum(l.startswith(r.name + " ") for l in lines) >= 3
    assert "test flat" not in p.stdout  # the test suite has no flat terrain: no empty column
    assert "test hills" in p.stdout and "train flat" in p.stdout
    assert "all runs: optimizer xnes" in p.stdout  # the same setup is a line, not four constant columns


@pytest.mark.slow
def test_compare_formats_and_blanks(two_long_names):
    runs = list(map(str, two_long_names))
    rows = list(csv.DictReader(io.StringIO(coevo("compare", *runs, "--steps", "5", "--no-evaluate", "-f", "csv").stdout)))
    assert [r["run"] for r in rows] == [Path(r).name for r in runs]
    assert float(rows[0]["test_mean"]) == json.loads(coevo("compare", *runs, "--steps", "5", "--no-evaluate",
                                                           "--json").stdout)["runs"][0]["suites"]["test"]["mean"]
    md = coevo("compare", *runs, "--steps", "5", "--no-evaluate", "--format", "markdown").stdout
    assert "### median distance walked (m)" in md and md.count("| generalist-with-a-long-name-s0 |") == 3
    # the cache is for 5-step episodes: at the run's own length it is stale, and compare says what fills it
    p = coevo("compare", runs[0], "--suite", "test", "--no-evaluate", extra_env={"COLUMNS": "80"})
    assert "evaluation-test.json is stale (made for another episode length (--steps))" in p.stdout
    assert f"fill it: coevo compare {runs[0]} --suite test" in p.stdout
    Path(runs[1], "evaluation-train.json").unlink()
    p = coevo("compare", runs[1], "--steps", "5", "--no-evaluate")
    assert "no evaluation-train.json" in p.stdout and f"coevo compare {runs[1]} --suite train --steps 5" in p.stdout
