"""``--help`` of every command: flags without a ``<bool>`` metavar, nothing cut at 80 columns."""

from __future__ import annotations

import pytest

from clihelpers import coevo

COMMANDS = ["train", "evaluate", "compare", "list-strategies", "render-terrain", "render", "report", "sweep"]


@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_flags_without_bool(command):
    out = coevo(command, "--help", extra_env={"COLUMNS": "80"}).stdout
    assert "<bool>" not in out and "Usage: coevo" in out
    assert all(len(line) <= 80 for line in out.splitlines())
    if command in ("train", "report", "render", "compare"):
        assert any(line.split()[-2:] != ["<bool>"] and "--quiet" in line for line in out.splitlines())


def test_list_strategies_shows_parameters_with_defaults_and_ranges():
    import json

    doc = json.loads(coevo("list-strategies", "--json").stdout)
    rough = next(m for m in doc["terrain"] if m["name"] == "rough")
    assert {"name": "block_size", "default": 2, "ge": 1, "le": 100} in rough["parameters"]
    xnes = next(m for m in doc["optimizer"] if m["name"] == "xnes")
    assert {"name": "sigma0", "default": 0.01, "gt": 0, "le": 1000} in xnes["parameters"]
    table = coevo("list-strategies", extra_env={"COLUMNS": "120"}).stdout
    assert "block_size=2 (≥ 1, ≤ 100)" in table and "a terrain spec: KIND or KIND:KEY=VALUE" in table
