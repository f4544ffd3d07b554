"""Hostile and careless inputs (issue 31): nothing is written through a symbolic link,
sweep names stay inside the sweep, only coevo's own temp files are removed, and
every refusal is one line naming the file or field and what is allowed."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.clihelpers import coevo, metrics, write_tiny

from coevo.files import LinkRefused, append_line
from coevo.run.rundir import RunLock, _temp_file, clean_stale_temp_files
from coevo.run.sweep import read_plan

pytestmark = pytest.mark.slow  # real coevo commands (the quick subset: pytest -m "not slow")


def one_line(p) -> str:
    """The refusal of a failed command: exit 2, no traceback, one ``error:`` line."""
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert "Traceback" not in p.stderr and len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    return lines[0]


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


def test_a_metrics_link_or_directory_is_refused_before_anything_changes(run_copy, tmp_path):
    victim = _victim(tmp_path)
    config = (run_copy / "config.yaml").read_bytes()
    shutil.move(run_copy / "metrics.jsonl", tmp_path / "m")
    (run_copy / "metrics.jsonl").symlink_to(tmp_path / "m")
    p = coevo("train", "--resume", str(run_copy), "--set", "budget.generations=3", "--workers", "1", check=False)
    assert "metrics.jsonl: not a regular file" in one_line(p)
    assert len((tmp_path / "m").read_text().splitlines()) == 2 and victim.read_text() == "precious\n"
    (run_copy / "metrics.jsonl").unlink()
    (run_copy / "metrics.jsonl").mkdir()
    p = coevo("train", "--resume", str(run_copy), "--set", "budget.generations=3", "--workers", "1", check=False)
    assert "metrics.jsonl: not a regular file" in one_line(p)
    assert (run_copy / "config.yaml").read_bytes() == config  # the budget was not rewritten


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


# -- corrupt checkpoints -------------------------------------------------------------------
def _edit_checkpoint(run: Path, doc_edit=None, arrays_edit=None) -> Path:
    import numpy as np

    path = run / "checkpoint.npz"
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    doc = json.loads(str(arrays["state_json"]))
    if doc_edit is not None:
        doc = doc_edit(doc)
    if arrays_edit is not None:
        arrays_edit(arrays)
    arrays["state_json"] = np.array(json.dumps(doc))
    np.savez(path, **arrays)
    return path


def _set(doc, key, value):
    doc["trainer"][key] = value
    return doc


@pytest.mark.parametrize("edit, needle", [
    (lambda d: _set(d, "surprise", 1), "trainer: unknown key 'surprise'"),
    (lambda d: {**d, "trainer": [1, 2]}, "trainer must be an object"),
    (lambda d: _set(d, "generation", -5), "trainer.generation: must be an integer"),
    (lambda d: _set(d, "generation", "7"), "trainer.generation: must be an integer"),
    (lambda d: _set(d, "train_envs", "flat"), "trainer.train_envs: must be a list"),
    (lambda d: _set(d, "wall_s", float("nan")), "trainer.wall_s"),
    (lambda d: {**d, "optimizer": []}, "'optimizer' must be an object"),
    (lambda d: {**d, "config": None}, "'config' must be the run's config"),  # it skipped the resume check
    (lambda d: {**d, "archive": {**d["archive"], "entries": [{"index": 1e400}]}}, "the archive is corrupt"),
])
def test_a_corrupt_checkpoint_document_is_one_line_naming_the_file(run_copy, edit, needle):
    from coevo.run.checkpoint import read_checkpoint

    path = _edit_checkpoint(run_copy, doc_edit=edit)
    with pytest.raises(ValueError, match="checkpoint.npz") as exc:
        read_checkpoint(path)
    assert needle in str(exc.value)


@pytest.mark.parametrize("key, value, needle", [
    ("opt.mean", lambda a: a[:5], "the optimizer's state is corrupt"),
    ("opt.B", lambda a: a * float("nan"), "non-finite"),
    ("opt.mean", lambda a: a * float("inf"), "non-finite"),
])
def test_a_corrupt_optimizer_state_is_one_line_naming_the_file(run_copy, key, value, needle):
    from coevo.run.checkpoint import read_checkpoint, restore_optimizer

    def edit(arrays):
        arrays[key] = value(arrays[key])

    path = _edit_checkpoint(run_copy, arrays_edit=edit)
    ck = read_checkpoint(path)
    with pytest.raises(ValueError, match="checkpoint.npz") as exc:
        restore_optimizer(ck.optimizer, path, len(ck.archive.entries[0].genome) if ck.archive.entries else 744)
    assert needle in str(exc.value)
    p = coevo("train", "--resume", str(run_copy), "--set", "budget.generations=3", "--workers", "1", check=False)
    assert needle in one_line(p)


def test_a_checkpoint_claiming_a_huge_generation_costs_no_memory(run_copy):
    from coevo.run.checkpoint import records_before

    keep, note = records_before(run_copy / "metrics.jsonl", 10**15)
    assert len(keep) == 2 and "records of 999999999999998 generation(s)" in note and "generation 2" in note


# -- configs: bounded, strict ----------------------------------------------------------------
_BOMB = "".join(f"{chr(97 + k)}: &{chr(97 + k)} [{', '.join([f'*{chr(96 + k)}'] * 9) if k else 'x, x, x, x, x, x, x, x, x'}]\n"
                for k in range(9))


@pytest.mark.parametrize("text, needle", [
    (_BOMB, "expands to more than 100000 values"),
    ("a: &a [x]\n" + "".join(f"k{k}: *a\n" for k in range(101)), "more than 100 aliases"),
    ("budget:\n  generations: 3\n  generations: 5\n", "key 'generations' given twice (line 3)"),
    ("budget: {generations: 3}\nbudget: {generations: 4}\n", "key 'budget' given twice"),
    ("budget:\n  generations: yes\n", "budget.generations: expected a number, not true"),
    ("morphology:\n  length: [0.1, true]\n", "morphology.length[1]: expected a number"),
    ("optimizer:\n  kind: cmaes\n  popsize: no\n", "optimizer.popsize: expected a number, not false"),
    ("seed: " + "9" * 5000 + "x\n", "(got '99999"),
])
def test_yaml_configs_that_are_bombs_or_ambiguous_are_refused(tmp_path, text, needle):
    from coevo.config import ConfigError, load_config

    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    assert needle in str(exc.value) and len(str(exc.value)) < 300


def test_a_huge_config_file_is_refused_unread(tmp_path):
    from coevo.config import ConfigError, load_config

    path = tmp_path / "c.toml"
    path.write_text("# " + "x" * 2_000_000 + "\nseed = 1\n")
    with pytest.raises(ConfigError, match="larger than 1000000 bytes"):
        load_config(path)


@pytest.mark.parametrize("override, needle", [
    ("budget.generations=true", "budget.generations: expected a number, not true"),
    ("budget.wall_time_s=false", "budget.wall_time_s: expected a number"),
    ("optimizer.sigma0=true", "optimizer.sigma0: expected a number"),
    ("optimizer.popsize=10001", "optimizer.popsize: Input should be less than or equal to 10000"),
    ("optimizer.kind=snes", None),
    ('training.terrains=["rough:floor_height=1e308"]', "floor_height"),
    ('training.terrains=["hills:floor_height=1e308"]', "floor_height"),
])
def test_numbers_are_numbers_and_bounded(override, needle):
    from coevo.config import ConfigError, load_config

    if needle is None:
        load_config(None, [override])
        return
    with pytest.raises(ConfigError) as exc:
        load_config(None, [override])
    assert needle in str(exc.value)


@pytest.mark.parametrize("kind", ["xnes", "snes", "cmaes"])
def test_every_optimizer_bounds_sigma0_and_popsize(kind):
    from coevo.config import ConfigError, load_config

    for bad in ("sigma0=1e300", "popsize=10001"):
        with pytest.raises(ConfigError, match=f"optimizer.{bad.split('=')[0]}: Input should be less than or equal"):
            load_config(None, [f"optimizer.kind={kind}", f"optimizer.{bad}"])


@pytest.mark.parametrize("options, needle", [
    ({"CMA_diag": 1}, "'CMA_diag' is not a pycma option (similar: CMA_diagonal"),
    ({"tolfun": "1e-3"}, "tolfun: '1e-3': pycma would evaluate this string"),
    ({"AdaptSigma": "__import__('os')"}, "pycma would evaluate this string"),
    ({"CMA_const_trace": "nope"}, "or one of ['aeig', 'arithm', 'geig', 'geom']"),
    ({"signals_filename": "x.in"}, "set by the adapter"),
])
def test_cmaes_options_pycma_would_eval_or_drop_are_refused(options, needle):
    from coevo.strategies.cmaes import CMAESConfig

    with pytest.raises(ValueError) as exc:
        CMAESConfig(options=options)
    assert needle in str(exc.value)
    assert CMAESConfig(options={"CMA_const_trace": "geom", "CMA_diagonal": True}).options["CMA_const_trace"] == "geom"


def test_cmaes_options_pycma_refuses_at_its_first_tell_are_refused_at_the_start():
    import numpy as np

    from coevo.strategies import make_optimizer

    with pytest.raises(ValueError, match="CMA_mu must be 1..popsize"):
        make_optimizer("cmaes", np.zeros(10), 0.1, seed=0, popsize=6, options={"CMA_mu": 1000})


def test_cmaes_ignores_a_signals_file_in_the_working_directory(tmp_path, monkeypatch):
    import numpy as np

    from coevo.strategies import make_optimizer

    monkeypatch.chdir(tmp_path)
    (tmp_path / "cma_signals.in").write_text('{"maxiter": 1, "tolfun": 1e300}')
    opt = make_optimizer("cmaes", np.ones(5), 0.5, seed=0)
    for _ in range(3):
        X = opt.ask()
        opt.tell(X, (X**2).sum(1))
    assert opt.stop() is None


# -- corrupt run files read by evaluate, compare, report --------------------------------------
def _deep(n: int) -> str:
    return "[" * n + "]" * n


@pytest.mark.parametrize("name, content, command, needle", [
    ("archive.json", _deep(200_000), "evaluate", "archive.json: not valid JSON"),
    ("archive.json", "index-1e400", "evaluate", "OverflowError"),
    ("metrics.jsonl", "[1, 2]\n", "compare", "metrics.jsonl: line 1 is not a record"),
    ("metrics.jsonl", '{"generation": "x"}\n{"generation": 1}\n', "compare", "line 1: 'generation' must be an integer"),
    ("metrics.jsonl", '{"generation": 0}\n{"generation": 1}\n', "compare", "'total_evaluations' must be an integer >= 0 (missing)"),
    ("provenance.json", "[1]", "evaluate", "provenance.json: not a list of provenance records"),
    ("provenance.json", "[{}]", "compare", "provenance.json: not a list of provenance records"),
])
def test_corrupt_run_files_are_one_line_naming_the_file(run_copy, name, content, command, needle):
    path = run_copy / name
    if content == "index-1e400":
        doc = json.loads(path.read_text())
        doc["entries"][0]["index"] = "__BIG__"
        content = json.dumps(doc).replace('"__BIG__"', "1e400")
    path.write_text(content)
    if command == "evaluate":
        p = coevo("evaluate", "--archive", str(run_copy), "--terrain", "flat", "--workers", "1", check=False)
    else:
        p = coevo("compare", str(run_copy), "--no-evaluate", check=False)
    line = one_line(p)
    assert name in line and needle in line


@pytest.mark.parametrize("doc", [[], "x", {"format": "coevo-report-evaluation/2", "key": None, "scores": []},
                                 {"scores": {"flat": {"score": "high", "returns": [], "distances": [], "steps": [],
                                                      "reasons": []}}}])
def test_a_corrupt_evaluation_cache_is_not_used(tmp_path, doc):
    from coevo.evaluation.cache import load_cache

    (tmp_path / "evaluation-train.json").write_text(json.dumps(doc))
    assert load_cache(tmp_path / "evaluation-train.json", {}) == {}


# -- worker caps and refusals before anything is written ---------------------------------------
def test_compare_refuses_negative_workers_even_when_cached(finished):
    p = coevo("compare", str(finished), "--no-evaluate", "--workers", "-1", check=False)
    assert "--workers must be 0" in one_line(p)


@pytest.mark.parametrize("command", ["evaluate", "compare"])
def test_evaluating_commands_cap_workers_at_the_cpus_in_one_line(finished, command):
    args = (["evaluate", "--archive", str(finished), "--terrain", "flat"] if command == "evaluate"
            else ["compare", str(finished), "--no-evaluate"])
    p = coevo(*args, "--workers", "64", "--json")
    assert "warning: --workers 64: capped at" in p.stderr
    json.loads(p.stdout)


def test_a_bad_config_is_refused_before_out_exists_or_a_worker_starts(tmp_path):
    out = tmp_path / "out"
    p = coevo("train", "--set", 'training.terrains=["rough:floor_height=1e308"]', "--out", str(out), check=False)
    assert "training.terrains[0]: terrain rough: floor_height must be <= 1000" in one_line(p)
    assert not out.exists()


def test_runs_started_without_out_in_the_same_second_get_their_own_directories(tmp_path, monkeypatch):
    from coevo.cli.train import _default_out

    monkeypatch.chdir(tmp_path)
    first, second = _default_out(), _default_out()
    assert first != second and first.is_dir() and second.is_dir()


@pytest.mark.parametrize("content, needle", [({"config.yaml": "seed: 0\n"}, "a run directory, not a sweep's"),
                                             ({"thesis.tex": "x"}, "not empty and not a sweep (holds thesis.tex)")])
def test_sweep_out_must_be_new_empty_or_a_sweep(tmp_path, content, needle):
    out = tmp_path / "o"
    out.mkdir()
    for name, text in content.items():
        (out / name).write_text(text)
    (tmp_path / "s.toml").write_text('seeds = [0]\nset = ["budget.generations=1"]\n[arms.a]\nset = []\n')
    p = coevo("sweep", str(tmp_path / "s.toml"), "--out", str(out), check=False)
    assert needle in one_line(p)
    assert sorted(x.name for x in out.iterdir()) == sorted(content)


def test_workers_that_keep_dying_end_a_command_in_one_line(capsys):
    import typer

    from coevo.cli._errors import user_errors, write_errors
    from coevo.evaluation.contract import WorkersDied

    for guard in (write_errors, user_errors):
        with pytest.raises(typer.Exit) as exc:
            with guard():
                raise WorkersDied("an evaluation worker died 3 times on the same jobs (last exit code -9)")
        assert exc.value.exit_code == 1
        err = capsys.readouterr().err
        assert err.startswith("error: an evaluation worker died 3 times") and err.count("\n") == 1


def test_an_empty_saved_config_or_validation_list_is_refused(run_copy):
    from coevo.config import ConfigError, load_config
    from coevo.run.load import load_run_config

    with pytest.raises(ConfigError, match=r"validation_terrains: an empty list.*\(V = E or validation_suite\)"):
        load_config(None, ["training.validation_terrains=[]"])
    with pytest.raises(ConfigError, match=r"training.terrains: an empty list.*\(train on the suite\)"):
        load_config(None, ["training.terrains=[]"])
    (run_copy / "config.yaml").write_text("")
    with pytest.raises(ConfigError, match="config.yaml: empty"):
        load_run_config(run_copy)


def test_compare_json_is_json_without_nan(finished):
    def no_constants(name):
        raise AssertionError(f"{name} is not JSON")

    p = coevo("compare", str(finished), "--no-evaluate", "--json")
    doc = json.loads(p.stdout, parse_constant=no_constants)
    assert doc["runs"][0]["suites"]["test"]["mean"] is None


@pytest.mark.parametrize("overrides, needle", [
    (["training.suite=test", 'training.terrains=["flat"]'], "suite 'test' and terrains are both set"),
    (["training.validation_suite=test", 'training.validation_terrains=["flat"]'], "validation_suite 'test' and"),
    (['training.terrains=["flat"]'], None),  # the default suite with terrains: a saved config.yaml says both
    (["training.suite=train", 'training.terrains=["flat"]'], None),
])
def test_a_suite_and_terrains_both_set_are_refused_not_ignored(overrides, needle):
    from coevo.config import ConfigError, load_config

    if needle is None:
        assert load_config(None, overrides).training.terrains == ["flat"]
        return
    with pytest.raises(ConfigError) as exc:
        load_config(None, overrides)
    assert needle in str(exc.value)


@pytest.mark.parametrize("handler", ["repair", "penalty"])
def test_a_fixed_body_outside_the_bounds_is_refused_before_the_run(tmp_path, handler):
    """Repair clipped it to another body (exit 0); a penalty rejected every individual
    (exit 0, an empty archive). Now one line naming the value, and no run directory."""
    from clihelpers import coevo

    body = [0.28, 0.08, 0.57, 0.08] * 3 + [0.28, 0.08, 5.0, 0.08]
    p = coevo("train", "--set", "encoder.kind=fixed", "--set", f"encoder.body={body}", "--set",
              f"constraints.kind={handler}", "--set", "budget.generations=1", "--out", str(tmp_path / "run"),
              check=False)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "encoder.body: value 14 (back_right_lower_length) = 5 m is outside" in p.stderr
    assert not (tmp_path / "run").exists()
