"""Hostile and careless inputs (issue 31): nothing is written through a symbolic link,
sweep names stay inside the sweep, only coevo's own temp files are removed, and
every refusal is one line naming the file or field and what is allowed."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from tests.clihelpers import coevo, metrics, write_tiny

from coevo.rundir import LinkRefused, RunLock, _temp_file, append_line, clean_stale_temp_files
from coevo.sweep import read_plan


def one_line(p) -> str:
    """The refusal of a failed command: exit 2, no traceback, one ``error:`` line."""
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert "Traceback" not in p.stderr and len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    return lines[0]


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A two-generation run, copied by the tests that change it."""
    tmp = tmp_path_factory.mktemp("hostile")
    run = tmp / "run"
    coevo("train", "--config", str(write_tiny(tmp, generations=2)), "--out", str(run), "--workers", "1", "-q")
    return run


@pytest.fixture
def run_copy(finished, tmp_path) -> Path:
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    return run


def _victim(tmp_path: Path) -> Path:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    return victim


# -- symbolic links ------------------------------------------------------------------------
def test_lock_and_metrics_are_not_opened_through_a_link(tmp_path):
    victim = _victim(tmp_path)
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / ".lock").symlink_to(victim)
    with pytest.raises(LinkRefused, match=r"\.lock: a symbolic link"):
        RunLock(tmp_path / "r").acquire()
    (tmp_path / "r" / "metrics.jsonl").symlink_to(victim)
    with pytest.raises(LinkRefused, match="metrics.jsonl"):
        append_line(tmp_path / "r" / "metrics.jsonl", "{}\n")
    assert victim.read_text() == "precious\n"


def test_a_lock_link_in_a_new_out_is_refused(tmp_path):
    victim = _victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / ".lock").symlink_to(victim)
    p = coevo("train", "--config", str(write_tiny(tmp_path)), "--out", str(out), "--workers", "1", check=False)
    assert "a symbolic link" in one_line(p)
    assert victim.read_text() == "precious\n"


def test_a_lock_link_in_a_resumed_run_is_refused(run_copy, tmp_path):
    victim = _victim(tmp_path)
    (run_copy / ".lock").unlink(missing_ok=True)
    (run_copy / ".lock").symlink_to(victim)
    p = coevo("train", "--resume", str(run_copy), "--set", "budget.generations=3", "--workers", "1", check=False)
    assert ".lock: a symbolic link" in one_line(p)
    assert victim.read_text() == "precious\n"
    assert len(metrics(run_copy)) == 2  # nothing changed


def test_a_metrics_link_is_replaced_not_written_through(run_copy, tmp_path):
    victim = _victim(tmp_path)
    shutil.copy(run_copy / "metrics.jsonl", tmp_path / "m")
    (run_copy / "metrics.jsonl").unlink()
    (run_copy / "metrics.jsonl").symlink_to(tmp_path / "m")
    coevo("train", "--resume", str(run_copy), "--set", "budget.generations=3", "--workers", "1", "-q")
    assert not (run_copy / "metrics.jsonl").is_symlink()
    assert [r["generation"] for r in metrics(run_copy)] == [0, 1, 2]
    assert len((tmp_path / "m").read_text().splitlines()) == 2  # the link's target kept its two lines
    assert victim.read_text() == "precious\n"


def test_report_files_that_are_links_are_replaced_not_written_through(run_copy, tmp_path):
    victim = _victim(tmp_path)
    (run_copy / "report").mkdir()
    for name in ("report.md", "report.html", "fitness.png"):
        (run_copy / "report" / name).symlink_to(victim)
    coevo("report", str(run_copy), "--no-evaluate", "--no-body", "--no-grid", "-q")
    assert victim.read_text() == "precious\n"
    assert not (run_copy / "report" / "report.md").is_symlink()
    assert "Run report" in (run_copy / "report" / "report.html").read_text()


# -- temp files ----------------------------------------------------------------------------
@pytest.mark.parametrize("name, ours", [
    (".archive.npz.k2j_9x0a.tmp", True), (".archive.npz.abc.tmp", True), (".checkpoint.npz.abcdefgh.tmp", True), (".metrics.jsonl.a1b2c3d4.tmp", True),
    (".evaluation-test.json.zzzzzzzz.tmp", True),
    (".notes.tmp", False), (".my-data.tmp", False), (".archive.npz.tmp", False), (".thesis.docx.abcdefgh.tmp", False),
    ("archive.npz.abcdefgh.tmp", False),
])
def test_only_coevos_own_temp_files_count_as_temp_files(name, ours):
    assert _temp_file(name) is ours


def test_resume_removes_its_temp_files_and_keeps_the_users(run_copy):
    (run_copy / ".notes.tmp").write_text("mine")
    (run_copy / ".archive.npz.abcdefgh.tmp").write_bytes(b"\0" * 10)
    assert clean_stale_temp_files(run_copy) == [".archive.npz.abcdefgh.tmp"]
    assert (run_copy / ".notes.tmp").read_text() == "mine"


def test_a_killed_starts_temp_files_are_cleaned_by_the_next_start(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "config.yaml").write_text("seed: 0\n")
    (out / ".archive.npz.x1y2z3w4.tmp").write_bytes(b"\0" * 100)  # a start killed mid-write
    coevo("train", "--config", str(write_tiny(tmp_path, generations=1)), "--out", str(out), "--workers", "1", "-q")
    assert not list(out.glob(".*.tmp"))


# -- sweep plans ---------------------------------------------------------------------------
def _plan(tmp_path: Path, doc) -> Path:
    (tmp_path / "sw").mkdir(exist_ok=True)
    (tmp_path / "sw" / "sweep.json").write_text(json.dumps(doc))
    return tmp_path / "sw"


@pytest.mark.parametrize("doc, needle", [
    ([], "the top level must be an object"),
    ({"format": "coevo-sweep/1"}, "'runs' must be a list"),
    ({"format": "coevo-sweep/1", "runs": [{"name": "../../etc", "arm": "a"}]}, "runs[0].name '../../etc'"),
    ({"format": "coevo-sweep/1", "runs": [{"name": "a/b", "arm": "a"}]}, "not '..' or '/'"),
    ({"format": "coevo-sweep/1", "runs": [{"name": "..", "arm": "a"}]}, "runs[0].name"),
    ({"format": "coevo-sweep/1", "runs": [[1, 2]]}, "runs[0] must be an object"),
])
def test_sweep_plans_that_lead_out_of_the_sweep_are_refused(tmp_path, doc, needle):
    sw = _plan(tmp_path, doc)
    with pytest.raises(ValueError, match="sweep.json") as exc:
        read_plan(sw)
    assert needle in str(exc.value)
    p = coevo("compare", str(sw), "--no-evaluate", check=False)
    assert needle in one_line(p)


def test_arm_names_with_dot_dot_are_refused(tmp_path):
    (tmp_path / "s.toml").write_text('seeds = [0]\n[arms."a..b"]\nset = []\n')
    p = coevo("sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--dry-run", check=False)
    assert "no '..'" in one_line(p)
