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
