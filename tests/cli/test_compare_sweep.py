"""``coevo compare`` on a real tiny sweep: per arm the median over seeds with its
bootstrap interval, the rank test against a reference arm with Holm's correction
and Cliff's delta, in the tables (80 columns) and the JSON (no NaN); an arm of one
seed is ``n/a``; the same output twice."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
from scipy import stats

from clihelpers import coevo

pytestmark = pytest.mark.slow  # end to end: a real sweep through the entry point

SWEEP = """
seeds = [0, 1, 2]
set = ["budget.generations=2", "env.episode_steps=20", "optimizer.popsize=6", 'training.terrains=["flat"]']
workers = 1
[arms.base]
set = []
[arms.wide]
set = ["optimizer.sigma0=0.5"]
[arms.cma]
set = ["optimizer.kind=cmaes", "optimizer.sigma0=0.5"]
"""
ARMS = ["base", "wide", "cma"]
EVAL = ("--suite", "test", "--steps", "20")


def no_nan(name):
    raise AssertionError(f"{name} is not JSON")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("sweep")
    (tmp / "s.toml").write_text(SWEEP)
    out = tmp / "out"
    coevo("sweep", str(tmp / "s.toml"), "--out", str(out), "--parallel", "1")
    coevo("compare", str(out), *EVAL, "--workers", "1", "-q", "--json", timeout=900)  # fills the caches
    return out


def _json(*args: str) -> dict:
    return json.loads(coevo("compare", *args, *EVAL, "--no-evaluate", "--json").stdout, parse_constant=no_nan)


def test_the_statistics_are_scipy_on_the_runs_values(sweep):
    doc = _json(str(sweep))
    assert doc["statistics"]["reference"] == "base" and list(doc["arms"]) == ARMS  # the first arm, file order
    runs = {a: [r for r in doc["runs"] if r["arm"] == a] for a in ARMS}
    ref = [r["suites"]["test"]["median_distance"] for r in runs["base"]]
    tested = []
    for arm in ARMS:
        st = doc["arms"][arm]["suites"]["test"]["stats"]
        for measure in ("median_distance", "walks"):
            values = [r["suites"]["test"][measure] for r in runs[arm]]
            assert st[measure]["values"] == values and st[measure]["n"] == 3 and st[measure]["na"] is None
            assert st[measure]["median"] == sorted(values)[1]
            low, high = st[measure]["ci95"]
            assert min(values) - 1e-12 <= low <= st[measure]["median"] <= high <= max(values) + 1e-12
        if arm == "base":
            assert st["median_distance"]["test"] is None
            continue
        x = [r["suites"]["test"]["median_distance"] for r in runs[arm]]
        t = st["median_distance"]["test"]
        expect = stats.mannwhitneyu(x, ref, alternative="two-sided")
        assert t["U"] == expect.statistic and t["p"] == expect.pvalue
        assert t["delta"] == pytest.approx(2 * t["U"] / 9 - 1)
        tested.append(t)
    ps = sorted(t["p"] for t in tested)  # Holm over the two arms tested
    assert sorted(t["p_holm"] for t in tested) == pytest.approx([min(1, 2 * ps[0]), min(1, max(2 * ps[0], ps[1]))])


def test_another_reference_and_the_same_output_twice(sweep):
    doc = _json(str(sweep), "--reference", "wide")
    assert doc["statistics"]["reference"] == "wide"
    wide, base = (doc["arms"][a]["suites"]["test"]["stats"]["median_distance"] for a in ("wide", "base"))
    assert wide["test"] is None
    first = _json(str(sweep))["arms"]["wide"]["suites"]["test"]["stats"]["median_distance"]["test"]
    assert base["test"]["U"] == 9 - first["U"] and base["test"]["delta"] == pytest.approx(-first["delta"])
    a = coevo("compare", str(sweep), *EVAL, "--no-evaluate", extra_env={"COLUMNS": "80"}).stdout
    b = coevo("compare", str(sweep), *EVAL, "--no-evaluate", extra_env={"COLUMNS": "80"}).stdout
    assert a == b  # the bootstrap is seeded
    bad = coevo("compare", str(sweep), "--reference", "nope", *EVAL, "--no-evaluate", check=False)
    assert bad.returncode == 2 and bad.stderr.strip() == \
        "error: --reference 'nope': not an arm of the sweep; arms: base, wide, cma"


def test_the_tables_fit_80_columns(sweep):
    p = coevo("compare", str(sweep), *EVAL, "--no-evaluate", extra_env={"COLUMNS": "80"})
    head = "test: each run's median distance (m), per arm"
    assert head in p.stdout and "test: each run's share of terrains ≥ 10 m, per arm" in p.stdout
    block = p.stdout[p.stdout.index(head):].splitlines()
    assert all(len(line) <= 80 for line in block[:12])  # the notes below are prose lines
    assert block[1].split() == ["arm", "seeds", "median", "95", "%", "interval", "U", "p", "p", "Holm", "δ"]
    assert block[3].split()[:2] == ["base", "3"] and "reference" in block[3]


def test_an_arm_of_one_seed_is_na(sweep, tmp_path):
    cut = tmp_path / "cut"
    shutil.copytree(sweep, cut)
    for name in ("wide-s1", "wide-s2"):
        shutil.rmtree(cut / name)
    doc = _json(str(cut))
    st = doc["arms"]["wide"]["suites"]["test"]["stats"]["median_distance"]
    assert st["n"] == 1 and st["ci95"] is None and st["test"] is None and st["na"] == "1 seed"
    assert doc["arms"]["cma"]["suites"]["test"]["stats"]["median_distance"]["test"]["p_holm"] == \
        doc["arms"]["cma"]["suites"]["test"]["stats"]["median_distance"]["test"]["p"]  # one arm tested
    p = coevo("compare", str(cut), *EVAL, "--no-evaluate", extra_env={"COLUMNS": "80"})
    (line,) = [l for l in p.stdout.splitlines() if l.startswith("wide ") and "n/a" in l][:1]
    assert line.count("n/a (1 seed)") == 2 and "nan" not in line


def test_an_arm_not_evaluated_is_a_dash_not_nan(sweep, tmp_path):
    cut = tmp_path / "cut"
    shutil.copytree(sweep, cut)
    for name in ("wide-s0", "wide-s1", "wide-s2", "cma-s2"):
        (cut / name / "evaluation-test.json").unlink()
    doc = _json(str(cut))
    assert doc["arms"]["wide"]["suites"]["test"]["mean"] is None and doc["arms"]["wide"]["suites"]["test"]["evaluated"] == 0
    cma = doc["arms"]["cma"]["suites"]["test"]
    scores = [r["suites"]["test"]["mean"] for r in doc["runs"] if r["arm"] == "cma"][:2]
    assert cma["evaluated"] == 2 and math.isclose(cma["mean"], sum(scores) / 2)  # over the two evaluated
    out = coevo("compare", str(cut), *EVAL, "--no-evaluate", extra_env={"COLUMNS": "80"}).stdout
    assert "nan" not in out
    (row,) = [l for l in out.splitlines() if l.split()[:2] == ["wide", "3"]]
    assert row.split()[2:] == ["-", "-"], row
    assert "over the runs evaluated: wide test 0 of 3; cma test 2 of 3" in " ".join(out.split())


def test_the_plot_has_a_row_per_arm_and_a_bad_extension_is_one_line(sweep, tmp_path):
    import xml.etree.ElementTree as ET

    from matplotlib.image import imread

    p = coevo("compare", str(sweep), *EVAL, "--no-evaluate", "--plot", str(tmp_path / "arms.png"))
    assert p.stderr.strip().splitlines()[-1] == f"plot: {tmp_path / 'arms.png'} (3 arms x 36 test terrains)"
    assert imread(tmp_path / "arms.png").ndim == 3
    p = coevo("compare", str(sweep), *EVAL, "--no-evaluate", "--json", "--plot", str(tmp_path / "arms.svg"))
    json.loads(p.stdout, parse_constant=no_nan)  # the JSON stays JSON
    texts = [e.text for e in ET.parse(tmp_path / "arms.svg").iter() if e.tag.endswith("text") and e.text]
    assert [t for t in texts if t in ARMS] == ARMS
    assert texts.index("rough 1/0.1") < texts.index("rough 1/1") < texts.index("hills 5/2")  # by floor height
    bad = coevo("compare", str(sweep), *EVAL, "--no-evaluate", "--plot", str(tmp_path / "arms.gif"), check=False)
    assert bad.returncode == 2 and bad.stderr.strip() == (
        f"error: --plot {tmp_path / 'arms.gif'}: the file's extension must be one of .png, .svg, .pdf (got .gif)")
    assert not (tmp_path / "arms.gif").exists()


def test_the_plot_is_the_median_over_each_arms_seeds():
    from coevo.cli.compare_arms import plot_panels

    flat, rough = "flat", "rough:block_size=1,floor_height=0.2,seed=0"
    rows = [{"run": f"/s/{a}-s{k}", "arm": a, "_distances": {"train": d}} for a, k, d in [
        ("a", 0, {flat: 1.0, rough: 5.0}), ("a", 1, {flat: 3.0}), ("a", 2, {flat: 10.0, rough: 7.0}),
        ("b", 0, {flat: -2.0})]]
    (panel,) = plot_panels(rows, ["train"], [r["run"] for r in rows], {"train": "interpolation"})
    assert panel.arms == ["a", "b"] and panel.terrains[:2] == [flat, rough] and len(panel.terrains) == 49
    assert panel.values[0][:2] == [3.0, 6.0]  # the median of what the seeds have
    assert panel.values[1][0] == -2.0 and math.isnan(panel.values[1][1])
