"""docs/api.md's code blocks run as written, in order, in one interpreter."""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_api_md_blocks_run(monkeypatch, capsys):
    text = (ROOT / "docs" / "api.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 4
    monkeypatch.chdir(ROOT)
    ns: dict = {}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/api.md block {k + 1}", "exec"), ns)
    out = capsys.readouterr().out.splitlines()
    assert out[4] == f"{ns['episode'].distance:.2f} m"  # the own loop walked rollout's distance
    assert ns["mine"].generation in (0, 1) and os.path.isdir(ns["run_dir"])
