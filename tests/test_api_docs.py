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


def test_readme_changing_one_piece_runs():
    import tomllib

    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Changing one piece"):text.index("## Speed")]
    (code,) = re.findall(r"```python\n(.*?)```", section, re.S)
    ns: dict = {}
    exec(compile(code, "README.md, Changing one piece", "exec"), ns)
    assert ns["terrain"].name == "rough:block_size=4,floor_height=0.4,seed=0"
    assert ns["encoder"].n_genes == 62 and ns["handler"].config.alpha == 10
    assert ns["optimizer"].dim == 744 and ns["pick"](5, 3, seed=None) == 2
    (toml,) = re.findall(r"```toml\n(.*?)```", section, re.S)
    example = tomllib.loads((ROOT / "examples" / "plugin" / "pyproject.toml").read_text())
    assert set(tomllib.loads(toml)["project"]["entry-points"]) == set(example["project"]["entry-points"]) == {"coevo.plugins"}
