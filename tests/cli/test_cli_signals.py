"""Ctrl-C and SIGTERM end ``coevo train`` and ``coevo sweep`` with one line naming what
was kept and the command that continues, exit status 130 / 143, no traceback; the
command printed continues the run (real entry point, in a pipe and under a pty)."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import time
from pathlib import Path

import pytest

from clihelpers import coevo, entry_point, metrics, pty_run, tiny_sweep, write_tiny

pytestmark = pytest.mark.slow

GENERATIONS = 40
SWEEP_GENERATIONS = 16


def _wait_for_lines(path: Path, n: int, proc_alive, timeout: float = 240) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if path.is_file() and len(path.read_text().splitlines()) >= n:
            return
        assert proc_alive(), "the command ended before it could be stopped"
        time.sleep(0.1)
    raise AssertionError(f"{path}: fewer than {n} lines after {timeout} s")


def _continue_command(stderr: str, prefix: str) -> list[str]:
    """The command after ``continue: `` on the one ``stopped by`` line, as argv of the real entry point."""
    lines = [l for l in stderr.splitlines() if l.startswith("stopped by")]
    assert len(lines) == 1, stderr
    cmd = shlex.split(lines[0].split("continue: ", 1)[1])
    assert cmd[:2] == ["coevo", prefix]
    return [*entry_point(), *cmd[1:]]


def _check_resumes(cmd: list[str], run: Path, cwd: Path) -> None:
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=600, env={**os.environ, "COLUMNS": "200"})
    assert p.returncode == 0, p.stderr
    assert "run finished" in p.stdout
    assert [r["generation"] for r in metrics(run)] == list(range(GENERATIONS))


def test_sigterm_in_a_pipe_says_how_to_resume_and_the_command_resumes(tmp_path):
    cfg = write_tiny(tmp_path, generations=GENERATIONS)
    proc = subprocess.Popen([*entry_point(), "train", "-c", str(cfg), "--out", "run", "--workers", "1"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_lines(tmp_path / "run" / "metrics.jsonl", 3, lambda: proc.poll() is None)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "Traceback" not in out
    line = next(l for l in err.splitlines() if l.startswith("stopped by SIGTERM"))
    done = int(re.search(r"generations 0-(\d+)", line).group(1))
    assert done >= 2 and "coevo train --resume run" in line
    assert re.search(r"^gen 0  best \S+  latest validation \S+  generalist g \S+ \(median .* m\)  archive \d+  "
                     r".* steps/s  elapsed \d+:\d\d  left ", err, re.M)  # piped: plain progress lines
    _check_resumes(_continue_command(err, "train"), tmp_path / "run", tmp_path)


def test_ctrl_c_on_a_terminal_says_how_to_resume_and_the_command_resumes(tmp_path):
    cfg = write_tiny(tmp_path, generations=GENERATIONS)
    ms = tmp_path / "run" / "metrics.jsonl"
    code, out = pty_run([*entry_point(), "train", "-c", str(cfg), "--out", "run", "--workers", "1"], tmp_path,
                        stop_when=lambda: ms.is_file() and len(ms.read_text().splitlines()) >= 3)
    assert code == 130, out
    assert "Traceback" not in out and "KeyboardInterrupt" not in out
    assert re.search(r"gen \d+ .*best .*val .*g .*left", out)  # the Rich display (100 columns: short labels)
    _check_resumes(_continue_command(out, "train"), tmp_path / "run", tmp_path)


def test_a_stopped_sweep_says_how_to_continue(tmp_path):
    (tmp_path / "s.toml").write_text(tiny_sweep(SWEEP_GENERATIONS))
    proc = subprocess.Popen([*entry_point(), "sweep", "s.toml", "--out", "sw"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_lines(tmp_path / "sw" / "a-s0" / "metrics.jsonl", 2, lambda: proc.poll() is None)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in err
    assert "a-s0: started" in out
    assert "0 of 2 runs done; continue: coevo sweep s.toml --out sw" in err
    cmd = _continue_command(err, "sweep")
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "a-s0: resumed" in p.stdout and "a-s1: started" in p.stdout
    assert re.search(r"a-s0: done \(resumed\), g = \S+, median distance \S+ m \(generation \d+\), \d+ s", p.stdout)
    again = coevo("sweep", "s.toml", "--out", "sw", cwd=tmp_path)
    assert "a-s0: kept" in again.stdout and "a-s1: kept" in again.stdout
    (tmp_path / "s.toml").write_text(tiny_sweep(SWEEP_GENERATIONS + 1))
    more = coevo("sweep", "s.toml", "--out", "sw", cwd=tmp_path)
    assert "a-s0: extended" in more.stdout and "a-s0: done (extended)" in more.stdout


def test_dry_run_prints_commands_that_run_as_pasted(tmp_path):
    (tmp_path / "s.toml").write_text(tiny_sweep(1))
    p = coevo("sweep", "s.toml", "--out", "sw", "--dry-run", cwd=tmp_path)
    lines = p.stdout.splitlines()
    assert [l.split(":")[0] for l in lines] == ["a-s0", "a-s1"]
    cmd = lines[0].split(": ", 1)[1]
    assert "'training.terrains=[\"flat\"]'" in cmd  # quoted for the shell
    script = shlex.join(entry_point()) + cmd[len("coevo"):]
    run = subprocess.run(["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert [r["generation"] for r in metrics(tmp_path / "sw" / "a-s0")] == [0]
