"""Run-directory guards and provenance, and through the real CLI: one writer at a
time, no run over foreign files, a resume that refuses what would lose or mix
results, and a record of what made each run."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from clihelpers import coevo, metrics, write_tiny
from coevo.run.provenance import BIT_PACKAGES, read_provenance, record_provenance, version_changes
from coevo.run.rundir import RunLock, RunLocked, check_new_run_dir, clean_stale_temp_files

pytestmark = pytest.mark.slow  # real coevo commands on run directories (the quick subset: pytest -m "not slow")

HOLD = "import sys, time; from coevo.run.rundir import RunLock; l = RunLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)"


def test_the_lock_is_exclusive_across_processes_and_dies_with_its_holder(tmp_path: Path):
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "held"
        with pytest.raises(RunLocked, match="another coevo process"):
            RunLock(tmp_path).acquire()
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    with RunLock(tmp_path):  # the killed holder's lock is gone
        with pytest.raises(RunLocked):
            RunLock(tmp_path).acquire()
    RunLock(tmp_path).acquire().release()


def test_a_new_run_goes_only_where_nothing_else_is(tmp_path: Path):
    check_new_run_dir(tmp_path / "new")
    check_new_run_dir(tmp_path)  # empty
    (tmp_path / "config.yaml").write_text("seed: 0\n")
    (tmp_path / ".archive.npz.abc.tmp").write_bytes(b"x")
    check_new_run_dir(tmp_path)  # a start that never reached its first checkpoint
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not a coevo run"):
        check_new_run_dir(tmp_path)
    (tmp_path / "notes.txt").unlink()
    (tmp_path / "checkpoint.npz").write_bytes(b"")
    with pytest.raises(FileExistsError, match="a run is already there"):
        check_new_run_dir(tmp_path)
    assert clean_stale_temp_files(tmp_path) == [".archive.npz.abc.tmp"]
    assert not (tmp_path / ".archive.npz.abc.tmp").exists()
    (tmp_path / "checkpoint.npz").unlink()
    record = '{"generation": %d, "total_evaluations": 1, "total_env_steps": 1}\n'
    (tmp_path / "metrics.jsonl").write_text(record % 0)
    check_new_run_dir(tmp_path)  # one generation, killed before its checkpoint was written
    (tmp_path / "metrics.jsonl").write_text(record % 0 + record % 1)
    with pytest.raises(FileExistsError, match=r"results \(2 generations\) without its checkpoint"):
        check_new_run_dir(tmp_path)  # a checkpoint was written, and is gone: results kept without it
    (tmp_path / "config.yaml").write_text("seed: 0\ncheckpoint_every: 5\n")
    check_new_run_dir(tmp_path)  # a run checkpointing every 5 generations had not reached its first


def test_provenance_records_versions_machine_and_command(tmp_path: Path):
    rec = record_provenance(tmp_path, ["coevo", "train"])
    assert rec["command"] == ["coevo", "train"] and rec["cpu"] and rec["started"]
    for name in ("coevo", "python", *BIT_PACKAGES):
        assert rec["versions"][name], name
    record_provenance(tmp_path, ["coevo", "train", "--resume", str(tmp_path)])
    assert len(read_provenance(tmp_path)) == 2
    assert version_changes(tmp_path) == {}
    recs = read_provenance(tmp_path)
    recs[0]["versions"]["mujoco"] = "3.0.0"
    (tmp_path / "provenance.json").write_text(json.dumps(recs))
    assert set(version_changes(tmp_path)) == {"mujoco"}


# ----------------------------------------------------------------------------- through the CLI

def files_of(run: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(run.iterdir()) if p.is_file() and p.name != ".lock"}


def one_line_refusal(p: subprocess.CompletedProcess, needle: str) -> None:
    assert p.returncode == 2, (p.returncode, p.stderr)
    err = p.stderr.strip()
    assert "Traceback" not in p.stderr and len(err.splitlines()) == 1, err
    assert needle in err, err


@pytest.fixture()
def done_run(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    coevo("train", "--config", str(write_tiny(tmp_path, generations=3)), "--out", str(run), "--workers", "1", "-q")
    return run


def test_a_second_writer_of_a_run_directory_is_refused(tmp_path: Path):
    from clihelpers import entry_point

    run = tmp_path / "run"
    cfg = write_tiny(tmp_path, generations=400)
    first = subprocess.Popen([*entry_point(), "train", "--config", str(cfg), "--out", str(run), "--workers", "1", "-q"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while not (run / "checkpoint.npz").exists() and time.time() < deadline:
            time.sleep(0.2)
        assert (run / "checkpoint.npz").exists()
        one_line_refusal(coevo("train", "--config", str(cfg), "--seed", "9", "--out", str(run), check=False),
                         "use --resume")
        one_line_refusal(coevo("train", "--resume", str(run), check=False), "another coevo process")
    finally:
        first.send_signal(signal.SIGTERM)
        first.wait(60)
    assert json.loads(json.dumps(metrics(run)))  # one run's records, each generation once
    gens = [r["generation"] for r in metrics(run)]
    assert gens == list(range(len(gens)))


def test_out_on_a_foreign_directory_is_refused_and_left_alone(tmp_path: Path):
    foreign = tmp_path / "data"
    foreign.mkdir()
    (foreign / "metrics.jsonl").write_text("mine\n")
    (foreign / "results.csv").write_text("a,b\n")
    before = files_of(foreign)
    one_line_refusal(coevo("train", "--config", str(write_tiny(tmp_path)), "--out", str(foreign), check=False),
                     "not a coevo run")
    assert files_of(foreign) == before


def test_resume_without_a_checkpoint_is_refused_and_touches_nothing(done_run: Path):
    (done_run / "checkpoint.npz").unlink()
    before = files_of(done_run)
    one_line_refusal(coevo("train", "--resume", str(done_run), check=False), "nothing to resume")
    assert files_of(done_run) == before


@pytest.mark.parametrize("edit, needle", [
    (("seed: 3", "seed: 4"), "seed"),
    (("popsize: 6", "popsize: 8"), "optimizer.popsize"),
    (("kind: xnes", "kind: cmaes"), "optimizer."),  # invalid for cmaes, or a changed kind: refused either way
    (("episode_steps: 25", "episode_steps: 30"), "env.episode_steps"),
    (("- flat\n", "- rough:block_size=1,floor_height=0.3\n"), "training.terrains"),
])
def test_resume_refuses_a_hand_edited_config(done_run: Path, edit, needle):
    cfg = done_run / "config.yaml"
    text = cfg.read_text()
    assert edit[0] in text
    cfg.write_text(text.replace(edit[0], edit[1]))
    before = files_of(done_run)
    one_line_refusal(coevo("train", "--resume", str(done_run), "--set", "budget.generations=5", check=False), needle)
    assert files_of(done_run) == before


def test_resume_refuses_a_smaller_budget_and_extends_a_larger_one(done_run: Path):
    before = files_of(done_run)
    one_line_refusal(coevo("train", "--resume", str(done_run), "--set", "budget.generations=2", check=False),
                     "budget.generations")
    assert files_of(done_run) == before  # config.yaml keeps 3
    coevo("train", "--resume", str(done_run), "--set", "budget.generations=4", "-q")
    assert [r["generation"] for r in metrics(done_run)] == [0, 1, 2, 3]
    prov = read_provenance(done_run)
    assert len(prov) == 2 and prov[1]["command"][-3:] == ["--set", "budget.generations=4", "-q"]


def test_a_garbled_metrics_line_is_reported_and_stale_temp_files_are_removed(done_run: Path):
    lines = (done_run / "metrics.jsonl").read_text().splitlines()
    lines[1] = lines[1][:40]  # cut in the middle
    (done_run / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    (done_run / ".checkpoint.npz.x1y2.tmp").write_bytes(b"\0" * 1000)  # a write cut by SIGKILL
    p = coevo("train", "--resume", str(done_run), "--set", "budget.generations=4", "-q")
    assert "warning: metrics.jsonl" in p.stderr and "generation 1" in p.stderr and "line 2" in p.stderr
    assert [r["generation"] for r in metrics(done_run)] == [0, 2, 3]
    assert not (done_run / ".checkpoint.npz.x1y2.tmp").exists()


def test_evaluate_shows_what_the_run_was_made_with(done_run: Path):
    import mujoco

    doc = json.loads(coevo("evaluate", "--archive", str(done_run), "--terrain", "flat", "--json").stdout)
    assert doc["made_with"]["mujoco"] == mujoco.__version__
    assert "run made with" in coevo("evaluate", "--archive", str(done_run), "--terrain", "flat").stdout
    rec = read_provenance(done_run)[0]
    assert rec["command"][1:3] == ["train", "--config"] and rec["versions"]["python"]
