"""Where the Ant's XML comes from, and that finding it starts no process."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from coevo.body.ant_model import ant_xml_path


def test_the_asset_is_the_one_gymnasium_resolves(tmp_path):
    from gymnasium.envs.mujoco.mujoco_env import expand_model_path

    assert ant_xml_path() == expand_model_path("ant.xml")
    own = tmp_path / "mine.xml"
    own.write_text("<mujoco/>")
    assert ant_xml_path(str(own)) == expand_model_path(str(own)) == str(own)
    with pytest.raises(OSError, match="does not exist"):
        ant_xml_path("no-such-ant.xml")


def test_training_imports_no_glfw_in_the_parent(tmp_path):
    """gymnasium.envs.mujoco imports glfw, whose import runs a ``python -c`` probe: a
    child that a Ctrl-C while ``coevo train`` starts would interrupt with its own
    traceback. The parent of a run on workers never imports it (the workers do, with
    SIGINT ignored)."""
    script = textwrap.dedent(f"""
        import sys
        from coevo.cli import main
        if __name__ == "__main__":
            sys.argv = ["coevo", "train", "--set", "budget.generations=1", "--set", "env.episode_steps=10",
                        "--set", "training.validation_steps=10", "--workers", "2", "--out", {str(tmp_path / "run")!r}, "-q"]
            try:
                main()
            except SystemExit as stop:
                assert not stop.code, stop.code
            print("glfw" in sys.modules, "gymnasium.envs.mujoco" in sys.modules)
    """)
    path = tmp_path / "train_in_process.py"
    path.write_text(script)
    done = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MUJOCO_GL": "egl"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-2:] == ["False", "False"]
