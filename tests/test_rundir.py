"""Run-directory guards and provenance, and through the real CLI: one writer at a
time, no run over foreign files, a resume that refuses what would lose or mix
results, and a record of what made each run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from clihelpers import coevo, metrics, write_tiny
from coevo.rundir import (
    BIT_PACKAGES, RunLock, RunLocked, check_new_run_dir, clean_stale_temp_files, read_provenance,
    record_provenance, version_changes,
)

HOLD = "import sys, time; from coevo.rundir import RunLock; l = RunLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)"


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
    with pytest.raises(FileExistsError, match="--resume"):
        check_new_run_dir(tmp_path)
    assert clean_stale_temp_files(tmp_path) == [".archive.npz.abc.tmp"]
    assert not (tmp_path / ".archive.npz.abc.tmp").exists()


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
