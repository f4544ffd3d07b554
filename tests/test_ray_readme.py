"""The README's Ray cluster commands, as written, with today's Ray (token authentication
on): the head generates its token, starts, a second node joins (on this host, the
head's port chosen free), and a tiny ``coevo sweep --backend ray`` runs on them; every
Ray process is gone at the end. And a local Ray instance writes no ~/.ray/auth_token."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from clihelpers import entry_point, metrics, tiny_sweep
from rayhelpers import free_port, marked_processes, private_home, readme_ray_commands

pytestmark = [pytest.mark.ray, pytest.mark.slow]

README = Path(__file__).resolve().parents[1] / "README.md"

def _bin(name: str) -> str:
    return str(Path(sys.executable).parent / name)


def test_the_readme_cluster_commands_run_as_written(tmp_path):
    cmds = readme_ray_commands(README)
    ray_cmds = [c for c in cmds if c[0] == "ray"]
    sweep = next(c for c in cmds if c[:2] == ["coevo", "sweep"])
    assert [c[:2] for c in ray_cmds] == [["ray", "get-auth-token"], ["ray", "start"], ["ray", "start"]]
    port = str(free_port())

    def here(argv: list[str]) -> list[str]:  # HEAD is this host; 6379 a free port
        return [a.replace("HEAD", "127.0.0.1").replace("6379", port) for a in argv]

    (tmp_path / "tiny.sweep.toml").write_text(tiny_sweep())
    with private_home() as env:
        for c in ray_cmds:
            p = subprocess.run([_bin("ray"), *here(c)[1:]], env=env, cwd=tmp_path, capture_output=True, text=True,
                               timeout=300)
            assert p.returncode == 0, f"{' '.join(c)}:\n{p.stdout}\n{p.stderr}"
        assert (Path(env["HOME"]) / ".ray" / "auth_token").is_file()
        assert len(marked_processes(env["COEVO_RAY_TEST"])) >= 3
        args = here(sweep)[2:]
        args[0], args[args.index("--out") + 1] = "tiny.sweep.toml", "sw"  # the README's sweep, made tiny
        p = subprocess.run([*entry_point(), "sweep", *args], env=env, cwd=tmp_path, capture_output=True, text=True,
                           timeout=900)
        assert p.returncode == 0, p.stdout + p.stderr
        assert "2 of 2 runs done" in p.stdout
        for s in (0, 1):
            assert [r["generation"] for r in metrics(tmp_path / "sw" / f"a-s{s}")] == [0, 1]


def test_a_local_ray_instance_writes_no_token_file(tmp_path):
    (tmp_path / "tiny.sweep.toml").write_text(tiny_sweep(seeds=(0,)))
    with private_home() as env:
        p = subprocess.run([*entry_point(), "sweep", "tiny.sweep.toml", "--out", "sw", "--backend", "ray"], env=env,
                           cwd=tmp_path, capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, p.stdout + p.stderr
        assert not (Path(env["HOME"]) / ".ray").exists()
