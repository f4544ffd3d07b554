"""``coevo report`` through the real entry point, on a tiny real run."""

from __future__ import annotations

import json
import re
import shutil

import imageio.v3 as iio
import pytest

from vizhelpers import coevo, pixel_std

pytestmark = pytest.mark.slow  # end to end: real coevo runs through the entry point

FIGURES = ("fitness.png", "morphology.png", "scores.png", "distances.png", "body.png", "grid.png")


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
    assert (tmp_path / "grid.png").is_file()  # --no-grid turns it off (below)
    page = (tmp_path / "report.md").read_text()
    assert "| test |" not in page and "36 of the 36 test-suite environments have no score" in page
    assert "over 0 of 36 environments" in page


def test_steps_replays_every_cell_at_that_length(tiny_run, tmp_path):
    """``--steps N``, as in evaluate: the archive's scores are for the run's own episode
    length (25), so every cell is evaluated at N and cached apart."""
    p = coevo("report", str(tiny_run), "--out", str(tmp_path), "--steps", "30", "--max-envs", "2", "--no-body",
              "--no-grid", "--workers", "1", "-q")
    assert "2 environment(s) evaluated" in p.stdout and "episodes of 30 control steps" in p.stderr
    assert not (tmp_path / "evaluation.json").exists()
    cache = json.loads((tmp_path / "evaluation-30steps.json").read_text())
    assert cache["key"]["episode_steps"] == 30 and len(cache["scores"]) == 2
    args = [a for t in cache["scores"] for a in ("--terrain", t)]
    ev = json.loads(coevo("evaluate", "--archive", str(tiny_run), *args, "--steps", "30", "--json", "--workers", "1").stdout)
    assert {s["terrain"]: s["score"] for s in ev["groups"]["terrains"]["scores"]} == \
        {t: c["score"] for t, c in cache["scores"].items()}
    page = (tmp_path / "report.md").read_text()
    assert "Every cell replayed in 30-step episodes" in page and "| validation |" not in page
    bad = coevo("report", str(tiny_run), "--out", str(tmp_path), "--steps", "-1", "-q", check=False)
    assert bad.returncode == 2 and "steps" in bad.stderr and "Traceback" not in bad.stderr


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


def test_report_html_embeds_every_figure(report_dir):
    from html.parser import HTMLParser
    import base64
    import io

    from PIL import Image

    class Images(HTMLParser):
        srcs: list = []

        def handle_starttag(self, tag, attrs):
            if tag == "img":
                self.srcs.append(dict(attrs)["src"])

    parser = Images()
    parser.srcs = []
    parser.feed((report_dir / "report.html").read_text())
    assert len(parser.srcs) == len(FIGURES)
    for src in parser.srcs:  # each a PNG inside the page: the file stands alone
        assert src.startswith("data:image/png;base64,"), src[:40]
        img = Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1])))
        assert img.width >= 300 and img.height >= 200
    assert "coevo report" in (report_dir / "report.md").read_text()  # how to get the video is said


def test_the_grid_still_shows_nine_test_terrains_with_distances(report_dir):
    page = (report_dir / "report.md").read_text()
    assert "## At a glance" in page and "nine test-suite terrains" in page
    img = iio.imread(report_dir / "grid.png")
    assert img.shape[:2] == (3 * 240, 3 * 320)
    tiles = [img[r * 240:(r + 1) * 240, c * 320:(c + 1) * 320] for r in range(3) for c in range(3)]
    assert all(pixel_std(t) > 15 for t in tiles)  # nine pictures, none blank


def test_video_is_rendered_and_linked(tiny_run, tmp_path):
    p = coevo("report", str(tiny_run), "--out", str(tmp_path), "--no-evaluate", "--no-body", "--no-grid", "--video", "-q")
    assert "report.html, grid.mp4" in p.stdout
    frames = iio.imread(tmp_path / "grid.mp4", index=None)
    assert frames.shape[1:3] == (720, 960) and frames.shape[0] >= 2
    assert not (tmp_path / "grid.png").exists()
    assert '<a href="grid.mp4">grid.mp4</a>' in (tmp_path / "report.html").read_text()


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium here (Debian: apt-get install chromium)")
def test_report_html_shows_every_image_in_a_headless_browser(report_dir):
    """The page opened by a real browser: every image decoded (naturalWidth > 0)."""
    from browser import images_in_page

    shown = images_in_page(CHROMIUM, report_dir / "report.html")
    assert len(shown) == len(FIGURES)
    assert all(i["complete"] and i["width"] > 0 and i["height"] > 0 for i in shown), shown
