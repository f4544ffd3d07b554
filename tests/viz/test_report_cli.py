"""``coevo report`` through the real entry point, on a tiny real run."""

from __future__ import annotations

import json
import re

import imageio.v3 as iio
import pytest

from vizhelpers import coevo, pixel_std

FIGURES = ("fitness.png", "morphology.png", "scores.png", "distances.png", "body.png")


@pytest.fixture(scope="module")
def report_dir(tiny_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    p = coevo("report", str(tiny_run), "--out", str(out), "--max-envs", "2", "--workers", "1", "-q")
    assert "2 environment(s) evaluated" in p.stdout
    return out


def test_report_writes_figures_and_a_page_that_embeds_them(report_dir):
    page = (report_dir / "report.md").read_text()
    linked = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page)
    assert sorted(linked) == sorted(FIGURES)
    for name in FIGURES:
        img = iio.imread(report_dir / name)
        assert img.ndim == 3 and img.shape[0] >= 200 and img.shape[1] >= 300, name
        assert pixel_std(img[..., :3]) > 15, name  # not blank
        assert (report_dir / name).stat().st_size > 10_000, name
    assert "## Generalist" in page and "interpolation (train suite)" in page and "extrapolation (test suite)" in page
    import mujoco

    assert "| made with | coevo " in page and f"mujoco {mujoco.__version__}" in page


def test_train_scores_are_the_archive_entry_scores(report_dir, tiny_run):
    doc = json.loads((tiny_run / "archive.json").read_text())
    last = doc["entries"][-1]
    page = (report_dir / "report.md").read_text()
    for terrain, score in last["scores"].items():  # with the distances the validation walked
        assert f"| `{terrain}` | train | {score:.2f} | {last['distances'][terrain]:.1f} | validation |" in page
    assert "## Distance walked per environment" in page and "train suite: median" in page


def test_evaluation_is_cached_and_agrees_with_coevo_evaluate(report_dir, tiny_run):
    cache = json.loads((report_dir / "evaluation.json").read_text())
    scores = cache["scores"]
    assert len(scores) == 2 and all(t.endswith("seed=1") for t in scores)  # two test-suite environments
    args = [a for t in scores for a in ("--terrain", t)]
    ev = json.loads(coevo("evaluate", "--archive", str(tiny_run), *args, "--json", "--workers", "1").stdout)
    for s in ev["groups"]["terrains"]["scores"]:
        assert scores[s["terrain"]]["score"] == s["score"]
        assert scores[s["terrain"]]["distances"] == s["distances"]
    # a second report reuses the cache and evaluates only what is new
    p = coevo("report", str(tiny_run), "--out", str(report_dir), "--max-envs", "1", "--workers", "1", "-q")
    assert "1 environment(s) evaluated" in p.stdout
    again = json.loads((report_dir / "evaluation.json").read_text())["scores"]
    assert len(again) == 3 and all(again[t] == scores[t] for t in scores)
    page = (report_dir / "report.md").read_text()
    assert page.count("| test |") == 3


def test_no_evaluate_leaves_the_test_suite_blank(tiny_run, tmp_path):
    p = coevo("report", str(tiny_run), "--out", str(tmp_path), "--no-evaluate", "--no-body", "-q")
    assert "0 environment(s) evaluated" in p.stdout
    assert not (tmp_path / "evaluation.json").exists() and not (tmp_path / "body.png").exists()
    page = (tmp_path / "report.md").read_text()
    assert "| test |" not in page and "36 of the 36 test-suite environments have no score" in page
    assert "over 0 of 36 environments" in page


def test_bad_input_is_one_line_exit_2(tiny_run, tmp_path):
    for args, text in [
        ([str(tmp_path)], "not a run directory"),
        ([str(tiny_run), "--entry", "9"], "--entry"),
        ([str(tiny_run), "--evaluate-suite", "nope"], "--evaluate-suite"),
        ([str(tiny_run), "--max-envs", "-1"], "--max-envs"),
    ]:
        p = coevo("report", *args, "--out", str(tmp_path / "r"), "-q", check=False)
        assert p.returncode == 2, (args, p.stderr)
        assert p.stderr.strip().count("\n") == 0 and text in p.stderr, (args, p.stderr)
