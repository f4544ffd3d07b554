"""``coevo sweep`` locally: arms × seeds as run directories, each what ``coevo
train`` gives alone; re-running continues; ``compare`` groups the arms; bad sweep
files are one line; a killed sweep leaves no run behind and resumes."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import psutil
import pytest

from clihelpers import assert_same_run, coevo, entry_point, write_tiny

pytestmark = pytest.mark.slow  # end to end: real coevo runs through the entry point

SWEEP = """
base = "tiny.toml"
seeds = [3, 4]
set = ["budget.generations={generations}"]
workers = 1

[arms.both]
set = []

[arms.flat]
set = ['training.terrains=["flat"]']
"""


def write_sweep(tmp: Path, generations: int = 3) -> Path:
    write_tiny(tmp)
    p = tmp / "small.sweep.toml"
    p.write_text(SWEEP.format(generations=generations))
    return p


def test_a_sweep_is_its_runs_and_continues(tmp_path: Path):
    sweep, out = write_sweep(tmp_path), tmp_path / "out"
    p = coevo("sweep", str(sweep), "--out", str(out), "--parallel", "2")
    assert "4 of 4 runs done" in p.stdout
    names = sorted(d.name for d in out.iterdir() if d.is_dir())
    assert names == ["both-s3", "both-s4", "flat-s3", "flat-s4"]
    plan = json.loads((out / "sweep.json").read_text())
    assert [r["name"] for r in plan["runs"]] == ["both-s3", "both-s4", "flat-s3", "flat-s4"]
    # each point is the run coevo train gives alone
    alone = tmp_path / "alone"
    coevo("train", "-c", str(tmp_path / "tiny.toml"), "--set", "budget.generations=3", "--set",
          'training.terrains=["flat"]', "--seed", "4", "--out", str(alone), "--workers", "1", "-q")
    assert_same_run(out / "flat-s4", alone)
    # the same command again: finished runs stay as they are
    before = (out / "both-s3" / "metrics.jsonl").read_text()
    coevo("sweep", str(sweep), "--out", str(out), "--parallel", "2")
    assert (out / "both-s3" / "metrics.jsonl").read_text() == before
    # a larger budget in the sweep file continues every run to it; another change is refused
    sweep.write_text(SWEEP.format(generations=4))
    coevo("sweep", str(sweep), "--out", str(out), "--parallel", "2")
    assert all(len((out / n / "metrics.jsonl").read_text().splitlines()) == 4 for n in names)
    sweep.write_text(SWEEP.format(generations=4).replace("set = []", "set = ['optimizer.sigma0=0.1']"))
    p = coevo("sweep", str(sweep), "--out", str(out), check=False)
    assert p.returncode == 2 and "optimizer.sigma0" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    # compare groups the seeds of each arm
    doc = json.loads(coevo("compare", str(out), "--suite", "test", "--no-evaluate", "--json").stdout)
    assert set(doc["arms"]) == {"both", "flat"} and doc["arms"]["both"]["runs"] == ["both-s3", "both-s4"]
    assert [r["arm"] for r in doc["runs"]] == ["both", "both", "flat", "flat"]


def test_a_killed_sweep_leaves_nothing_running_and_resumes(tmp_path: Path):
    sweep, out = write_sweep(tmp_path, generations=40), tmp_path / "out"
    p = subprocess.Popen([*entry_point(), "sweep", str(sweep), "--out", str(out), "--parallel", "2"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not any((d / "checkpoint.npz").is_file() for d in out.glob("*-s*")) and time.time() < deadline:
        time.sleep(0.2)
    children = psutil.Process(p.pid).children(recursive=True)
    assert children, "the sweep started its runs"
    p.send_signal(signal.SIGKILL)
    p.wait()
    gone, alive = psutil.wait_procs(children, timeout=30)
    assert not alive, f"runs outlived the sweep: {[c.pid for c in alive]}"
    q = coevo("sweep", str(sweep), "--out", str(out), "--parallel", "2", check=False)
    assert q.returncode == 0, q.stderr + q.stdout
    for name in ("both-s3", "both-s4", "flat-s3", "flat-s4"):
        assert (out / name / "checkpoint.npz").is_file()


def test_runs_kept_without_their_checkpoints_count_as_done_and_are_never_trained_over(tmp_path: Path):
    """A sweep committed to a repository keeps its runs' results, not their checkpoints:
    re-run (another session, another machine), it keeps those runs as they are."""
    sweep, out = write_sweep(tmp_path), tmp_path / "out"
    coevo("sweep", str(sweep), "--out", str(out), "--parallel", "2")
    for run in out.glob("*-s*"):
        (run / "checkpoint.npz").unlink()
    (out / "both-s3" / "evaluation-test.json").write_text("{}")  # a committed run carries its evaluation cache
    before = {r.name: (r / "metrics.jsonl").read_text() for r in out.glob("*-s*")}
    p = coevo("sweep", str(sweep), "--out", str(out), "--parallel", "2")
    assert p.stdout.count("kept (finished, without its checkpoint") == 4 and "4 of 4 runs done" in p.stdout
    assert {r.name: (r / "metrics.jsonl").read_text() for r in out.glob("*-s*")} == before
    assert not any((r / "checkpoint.npz").exists() for r in out.glob("*-s*"))
    # runs copied into a new directory: a sweep there keeps them (no plan there yet)
    import shutil

    fresh = tmp_path / "fresh"
    shutil.copytree(out / "both-s3", fresh / "both-s3")
    p = coevo("sweep", str(sweep), "--out", str(fresh), "--dry-run")
    assert "both-s3: kept (" in p.stdout and "both-s4: coevo train" in p.stdout
    (fresh / "notes.txt").write_text("mine")
    p = coevo("sweep", str(sweep), "--out", str(fresh), "--dry-run", check=False)
    assert p.returncode != 0 and "not a sweep (holds notes.txt)" in p.stderr
    # one point gone: only it runs

    shutil.rmtree(out / "flat-s4")
    p = coevo("sweep", str(sweep), "--out", str(out), "--parallel", "2")
    assert p.stdout.count(": kept (") == 3, p.stdout
    assert "flat-s4: started" in p.stdout and "4 of 4 runs done" in p.stdout
    # further than a kept run went: refused in one line naming the point, nothing run
    sweep.write_text(SWEEP.format(generations=4))
    p = coevo("sweep", str(sweep), "--out", str(out), check=False)
    assert p.returncode != 0 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "both-s3" in p.stderr and "without their checkpoint" in p.stderr and "Traceback" not in p.stderr
    assert (out / "both-s3" / "metrics.jsonl").read_text() == before["both-s3"]
    # and coevo train does not start over a kept run
    q = coevo("train", "-c", str(tmp_path / "tiny.toml"), "--out", str(out / "both-s4"), "--workers", "1", check=False)
    assert q.returncode != 0 and "without its checkpoint" in q.stderr and len(q.stderr.strip().splitlines()) == 1
    assert (out / "both-s4" / "metrics.jsonl").read_text() == before["both-s4"]


@pytest.mark.parametrize("text, needle", [
    ("seeds = [1]\n", "arms"),
    ("seeds = []\n[arms.a]\n", "seeds"),
    ("seeds = [1]\n[arms.'a b']\n", "arm name"),
    ("seeds = [1]\nbase = 'missing.toml'\n[arms.a]\n", "missing.toml"),
    ("seeds = [1]\n[arms.a]\nset = ['optimizer.sigma0=-1']\n", "arm a: optimizer.sigma0"),
    ("seeds = [1\n", "not TOML"),
])
def test_bad_sweep_files_are_one_line(tmp_path: Path, text: str, needle: str):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    p = coevo("sweep", str(f), "--out", str(tmp_path / "out"), check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert needle in line, line
    assert not (tmp_path / "out").exists()
