"""The report's figures and the score grids, on made-up data."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from vizhelpers import pixel_std


def _suite(name):
    from coevo.viz.report import suite_terrains

    return suite_terrains(name)


def test_score_grids_put_each_score_in_its_cell():
    from coevo.viz.plots import score_grids

    train = _suite("train")
    scores = {"flat": 1.5, "rough:block_size=3,floor_height=0.7,seed=0": 7.0, "hills:floor_height=2.2,scale=20,seed=0": -4.0}
    s = score_grids("train", train, scores)
    rough, hills = s.grids["rough"], s.grids["hills"]
    assert rough.x == (1, 2, 3, 4) and rough.y == (0.2, 0.3, 0.4, 0.7, 0.8, 0.9)
    assert hills.x == (5, 10, 15, 20) and hills.y == (2.2, 2.4, 2.6, 3.4, 3.6, 3.8)
    assert rough.values[rough.y.index(0.7), rough.x.index(3)] == 7.0
    assert hills.values[0, 3] == -4.0
    assert np.isnan(rough.values).sum() == 23 and np.isnan(hills.values).sum() == 23  # blank: no score
    assert rough.present.all() and hills.present.all()
    assert s.singles == {"flat": 1.5}
    assert s.n_scored == 3
    test = score_grids("test", _suite("test"), {})
    assert test.grids["rough"].values.shape == (4, 4) and test.grids["hills"].values.shape == (5, 4)
    assert test.singles == {} and test.n_scored == 0


def test_spread_is_even_and_bounded():
    from coevo.viz.report import spread

    items = list(range(36))
    for n in (1, 2, 5, 36, 50):
        got = spread(items, n)
        assert len(got) == min(n, 36) and got == sorted(set(got))
    assert spread(items, 2) == [0, 35]
    assert spread(items, 0) == [] and spread(items, None) == items


def _records(n=30, penalty_at=(5,)):
    recs = []
    for g in range(n):
        kind = ["flat", "rough:block_size=2,floor_height=0.3,seed=0", "hills:floor_height=2.4,scale=10,seed=0"][g % 3]
        best = 0.5 * g
        recs.append({
            "generation": g, "phase": 0 if g < 20 else 1, "train_env": kind,
            "best": best, "mean": -1e6 if g in penalty_at else best - 5, "median": best - 2,
            "generalist_score": None if g % 2 else best - 1, "archive_added": g % 4 == 0,
        })
    return recs


def test_fitness_figure_marks_types_and_goes_symlog_on_penalties(tmp_path):
    from coevo.viz.plots import _symlog_threshold, fitness_figure

    p = fitness_figure(_records(), tmp_path / "f.png")
    img = iio.imread(p)
    assert img.shape[0] > 400 and img.shape[1] > 600 and pixel_std(img) > 10
    best = np.array([r["best"] for r in _records()])
    mean = np.array([r["mean"] for r in _records()])
    assert _symlog_threshold(best, mean) is not None  # one penalised generation at -1e6
    assert _symlog_threshold(best, best - 5) is None
    # every terrain type appears with its own colour
    from coevo.viz.plots import KIND_STYLE

    rgb = img[..., :3].astype(int)
    for colour, _ in KIND_STYLE.values():
        c = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
        assert (np.abs(rgb - c).sum(axis=-1) < 30).sum() > 20, colour


def test_empty_inputs_still_make_a_figure(tmp_path):
    from coevo.body.morphology import PARAM_NAMES
    from coevo.viz.plots import fitness_figure, morphology_figure, score_grids, scores_figure

    assert iio.imread(fitness_figure([], tmp_path / "a.png")).size
    assert iio.imread(morphology_figure([], np.zeros((0, 16)), PARAM_NAMES, tmp_path / "b.png")).size
    s = [score_grids("test", _suite("test"), {})]
    assert iio.imread(scores_figure(s, tmp_path / "c.png")).size


def test_morphology_and_scores_figures_are_not_blank(tmp_path):
    from coevo.body.morphology import DEFAULT_MORPHOLOGY, PARAM_NAMES, MorphologyBounds
    from coevo.viz.plots import morphology_figure, score_grids, scores_figure

    rng = np.random.default_rng(1)
    m = DEFAULT_MORPHOLOGY + rng.uniform(-0.05, 0.05, (5, 16))
    b = MorphologyBounds()
    p = morphology_figure([0, 3, 4, 9, 15], m, PARAM_NAMES, tmp_path / "m.png", last_generation=20,
                          phases=[0, 0, 0, 1, 1], lower=b.lower, upper=b.upper, default=DEFAULT_MORPHOLOGY)
    assert pixel_std(iio.imread(p)) > 10
    train = _suite("train")
    test = _suite("test")
    grids = [score_grids("train", train, {t: rng.normal() for t in train}),
             score_grids("test", test, {t: rng.normal() for t in test[::2]})]
    img = iio.imread(scores_figure(grids, tmp_path / "s.png"))
    assert img.shape[1] > img.shape[0] and pixel_std(img) > 10


@pytest.mark.parametrize("last", [30, 5000, 250_000])
def test_morphology_tick_labels_do_not_overlap_on_long_runs(tmp_path, monkeypatch, last):
    import numpy as np

    from coevo.body.morphology import PARAM_NAMES
    from coevo.viz import morphology_plot

    seen = []

    def check(fig, path, dpi):
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        for ax in fig.axes:
            boxes = [t.get_window_extent(r) for t in ax.get_xticklabels() if t.get_text() and t.get_visible()]
            boxes.sort(key=lambda b: b.x0)
            seen.append(len(boxes))
            assert all(a.x1 < b.x0 for a, b in zip(boxes, boxes[1:])), [t.get_text() for t in ax.get_xticklabels()]
        return path

    monkeypatch.setattr(morphology_plot, "save_png", check)
    gens = np.linspace(0, last, 40).astype(int)
    morphology_plot.morphology_figure(gens, np.random.default_rng(0).uniform(0.1, 1, (40, 16)), PARAM_NAMES,
                                      tmp_path / "m.png", last_generation=last)
    assert seen and max(seen) >= 2
