"""``coevo.viz.arms_plot``: terrains ordered by difficulty, and the terrain × arm
figure written as a valid PNG, SVG or PDF with one row per arm."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from coevo.evaluation.cache import suite_terrains
from coevo.viz.arms_plot import Panel, difficulty_order, save_arms_figure


def _floor(t: str) -> float:
    return float(re.search(r"floor_height=([0-9.]+)", t).group(1))


def test_terrains_go_by_type_then_floor_height():
    order = difficulty_order(suite_terrains("train"))
    assert sorted(order) == sorted(suite_terrains("train"))
    kinds = [t.split(":")[0] for t in order]
    assert kinds == ["flat"] + ["rough"] * 24 + ["hills"] * 24
    for kind in ("rough", "hills"):
        floors = [_floor(t) for t in order if t.startswith(kind)]
        assert floors == sorted(floors)
    assert order[1:5] == [f"rough:block_size={b},floor_height=0.2,seed=0" for b in (1, 2, 3, 4)]  # then block size


def _panel(arms: list[str]) -> Panel:
    terrains = difficulty_order(suite_terrains("test"))
    values = [[float(i + j) if j != 3 else math.nan for j in range(len(terrains))] for i in range(len(arms))]
    return Panel("test", arms, terrains, [f"t{j}" for j in range(len(terrains))], values)


@pytest.mark.parametrize("suffix", ["png", "svg", "pdf"])
def test_the_figure_is_a_valid_file_with_a_row_per_arm(tmp_path: Path, suffix: str):
    arms = ["generalist", "specialist-flat", "cmaes"]
    path = save_arms_figure([_panel(arms), _panel(arms)], tmp_path / f"arms.{suffix}")
    data = path.read_bytes()
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically: no temp file left
    if suffix == "png":
        from matplotlib.image import imread

        img = imread(path)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 600
    elif suffix == "svg":
        texts = [e.text for e in ET.fromstring(data).iter() if e.tag.endswith("text") and e.text]
        assert [t for t in texts if t in arms] == arms * 2  # each panel's rows, top to bottom
        assert "distance walked, median over seeds (m)" in texts
    else:
        assert data.startswith(b"%PDF") and data.rstrip().endswith(b"%%EOF")
