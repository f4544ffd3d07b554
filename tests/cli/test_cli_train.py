"""End-to-end runs of the real ``coevo`` entry point on tiny budgets."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from clihelpers import archive_doc, assert_same_archive, coevo, entry_point, metrics, strip_times, write_tiny

pytestmark = pytest.mark.slow  # end to end: real coevo runs through the entry point

def test_help_and_version():
    p = coevo("--help")
    for cmd in ("train", "evaluate", "list-strategies", "render-terrain"):
        assert cmd in p.stdout
    assert coevo("--version").stdout.strip().startswith("coevo ")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("run")
    cfg = write_tiny(tmp)
    coevo("train", "--config", str(cfg), "--out", str(tmp / "run"), "--workers", "1")
    return tmp / "run"


def test_run_directory_files_and_fields(tiny_run: Path):
    for f in ("config.yaml", "metrics.jsonl", "archive.json", "archive.npz", "checkpoint.npz"):
        assert (tiny_run / f).is_file(), f
    recs = metrics(tiny_run)
    assert [r["generation"] for r in recs] == [0, 1, 2, 3]
    need = {"generation", "train_env", "best", "mean", "median", "generalist_score", "archive_size",
            "evaluations", "env_steps", "wall_s"}
    for r in recs:
        assert need <= r.keys()
        assert r["best"] >= r["median"] >= min(r["best"], r["mean"]) - 1e9  # ordered stats exist
        assert r["best"] >= r["mean"]
        assert r["env_steps"] > 0 and 1 <= r["evaluations"] <= 8
        assert r["generalist_score"] is not None  # validate_from = 0
    # incremental schedule cycles through E
    assert [r["train_env"].split(":")[0] for r in recs] == ["flat", "rough", "flat", "rough"]
    # each generation: up to 6 training episodes (non-physical bodies are not simulated)
    # + 2 validation episodes of the best
    assert sum(r["evaluations"] for r in recs) == json.loads(
        json.dumps(recs[-1]["total_evaluations"]))
    doc, arrays = archive_doc(tiny_run)
    assert doc["entries"], "validation from generation 0 must fill G"
    scores = [e["score"] for e in doc["entries"]]
    assert scores == sorted(scores) and len(set(scores)) == len(scores)  # G only grows on improvement
    e = doc["entries"][-1]
    assert len(e["morphology"]) == 16 and len(e["scores"]) == 2
    assert arrays[e["weights"]].shape == (728,)
    assert recs[-1]["archive_size"] == len(doc["entries"])
    # pickle-free: loads with allow_pickle=False (checked by archive_doc) and the checkpoint too
    with np.load(tiny_run / "checkpoint.npz", allow_pickle=False) as z:
        assert "state_json" in z.files


def test_evaluate_on_the_archive(tiny_run: Path):
    p = coevo("evaluate", "--archive", str(tiny_run), "--terrain", "flat", "--terrain",
              "rough:block_size=2,floor_height=0.3", "--json")
    doc = json.loads(p.stdout)
    rows = doc["groups"]["terrains"]["scores"]
    assert [r["terrain"].split(":")[0] for r in rows] == ["flat", "rough"]
    # the archive file works as well as the directory, and the table form prints
    p2 = coevo("evaluate", "--archive", str(tiny_run / "archive.json"), "--terrain", "flat")
    assert "mean" in p2.stdout
    # evaluating on the validation environments with the validation seed is not promised; but
    # the scores are finite numbers
    assert all(np.isfinite(r["score"]) for r in rows)


def test_evaluate_reports_distances_and_replays_for_other_lengths(tiny_run: Path):
    """Distance walked per episode and in the summary; --steps replays a longer episode
    (the run's are 25 steps), whose first 25 steps are the run's episode."""
    from coevo.evaluation.rollout import rollout
    from coevo.run.load import load_run
    from coevo.run.seeding import child_seed, int_seed

    args = ("evaluate", "--archive", str(tiny_run), "--terrain", "flat", "--json")
    short = json.loads(coevo(*args).stdout)
    long = json.loads(coevo(*args, "--steps", "60").stdout)
    assert (short["steps"], long["steps"]) == (25, 60)
    run = load_run(tiny_run, "last")
    seed = int_seed(child_seed(np.random.SeedSequence(run.config.seed), 100, 0))
    want = rollout(run.entry.morphology, run.entry.weights, "flat", seed=seed, env_kwargs=run.config.env.settings(),
                   max_steps=60)
    (row,) = long["groups"]["terrains"]["scores"]
    assert row["distances"] == [want.distance] and row["steps"] == [want.steps] and row["reasons"] == [want.reason]
    summary = long["groups"]["terrains"]["summary"]
    assert summary["median_distance"] == want.distance and summary["reasons"] == {want.reason: 1}
    assert summary["walks"] == float(want.distance >= 10)
    assert short["groups"]["terrains"]["scores"][0]["steps"][0] <= 25
    table = coevo("evaluate", "--archive", str(tiny_run), "--terrain", "flat", "--steps", "60").stdout
    assert "distance" in table and "median" in table
    bad = coevo("evaluate", "--archive", str(tiny_run), "--steps", "-3", check=False)
    assert bad.returncode != 0 and "--steps" in bad.stderr and "Traceback" not in bad.stderr


def test_replays_last_as_long_as_the_runs_validation_episodes(tmp_path: Path):
    """An archive's scores are measured on validation episodes: with
    training.validation_steps set, evaluate and compare replay that length unless --steps
    says otherwise (that an entry replays its stored scores at that length is
    tests/run/test_trainer.py's)."""
    cfg = write_tiny(tmp_path)
    run = tmp_path / "run"
    coevo("train", "--config", str(cfg), "--out", str(run), "--workers", "1", "--set", "training.validation_steps=40",
          "--set", "env.stall_window=null", "--set", "env.flip_threshold=null")
    doc = json.loads(coevo("evaluate", "--archive", str(run), "--terrain", "flat", "--json").stdout)
    assert doc["steps"] == 40 and doc["groups"]["terrains"]["scores"][0]["steps"] == [40]
    assert json.loads(coevo("evaluate", "--archive", str(run), "--terrain", "flat", "--steps", "7", "--json").stdout)["steps"] == 7
    coevo("compare", str(run), "--suite", "test", "--json")
    cached = json.loads((run / "evaluation-test.json").read_text())  # compare replays the same length
    assert cached["key"]["episode_steps"] == 40


def test_evaluate_gives_the_reference_episodes_whatever_the_threads(tiny_run: Path):
    """coevo evaluate runs on the batched evaluator: its returns are the Gymnasium
    environment's (rollout) for the entry, seeds and settings, with 1 or 2 threads."""
    from coevo.evaluation.rollout import rollout
    from coevo.run.load import load_run
    from coevo.run.seeding import child_seed, int_seed

    args = ("evaluate", "--archive", str(tiny_run), "--terrain", "rough:block_size=2,floor_height=0.3",
            "--episodes", "2", "--json")
    one = json.loads(coevo(*args, "--workers", "1").stdout)["groups"]["terrains"]["scores"]
    two = json.loads(coevo(*args, "--workers", "2").stdout)["groups"]["terrains"]["scores"]
    assert one == two
    run = load_run(tiny_run, "last")
    root = np.random.SeedSequence(run.config.seed)
    expected = [
        rollout(run.entry.morphology, run.entry.weights, one[0]["terrain"], seed=int_seed(child_seed(root, 100, k)),
                env_kwargs=run.config.env.settings(), max_steps=run.config.env.episode_steps).total_return
        for k in range(2)
    ]
    assert one[0]["returns"] == expected


def test_resolved_config_reproduces_the_run(tiny_run: Path, tmp_path: Path):
    coevo("train", "--config", str(tiny_run / "config.yaml"), "--out", str(tmp_path / "again"), "--workers", "1")
    assert strip_times(metrics(tiny_run)) == strip_times(metrics(tmp_path / "again"))
    assert_same_archive(tiny_run, tmp_path / "again")


def test_workers_do_not_change_results(tiny_run: Path, tmp_path: Path):
    cfg = write_tiny(tmp_path)
    coevo("train", "--config", str(cfg), "--out", str(tmp_path / "w2"), "--workers", "2")
    assert strip_times(metrics(tiny_run)) == strip_times(metrics(tmp_path / "w2"))
    assert_same_archive(tiny_run, tmp_path / "w2")


def test_blas_threads_do_not_change_results(tmp_path: Path):
    """OpenBLAS's bits depend on its thread count; the trainer pins the optimizer's to one,
    so a machine's cores (or OMP_NUM_THREADS) do not change a run (they did before)."""
    cfg = write_tiny(tmp_path, seed=5)
    runs = []
    for threads in ("1", "2"):
        run = tmp_path / f"blas{threads}"
        env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
        coevo("train", "--config", str(cfg), "--out", str(run), "--backend", "process", "--workers", "1", "-q",
              env={**env, "OMP_NUM_THREADS": threads})
        runs.append(run)
    assert len(metrics(runs[0])) == 4
    assert strip_times(metrics(runs[0])) == strip_times(metrics(runs[1]))
    assert_same_archive(*runs)


def test_sigkill_then_resume_equals_uninterrupted(tmp_path: Path):
    gens = 10
    cfg = write_tiny(tmp_path, generations=gens)
    coevo("train", "--config", str(cfg), "--out", str(tmp_path / "full"), "--workers", "1")
    run = tmp_path / "killed"
    proc = subprocess.Popen(
        [*entry_point(), "train", "--config", str(cfg), "--out", str(run), "--workers", "1", "-q"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 240
    while time.time() < deadline:
        m = run / "metrics.jsonl"
        if m.is_file() and len(m.read_text().splitlines()) >= 4:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len((run / "metrics.jsonl").read_text().splitlines())
    assert done < gens, "the run finished before the kill: make it longer"
    coevo("train", "--resume", str(run), "--workers", "1")
    assert strip_times(metrics(run)) == strip_times(metrics(tmp_path / "full"))
    assert_same_archive(run, tmp_path / "full")


def test_budget_extension_on_resume(tmp_path: Path):
    cfg = write_tiny(tmp_path, generations=2)
    run = tmp_path / "r"
    coevo("train", "--config", str(cfg), "--out", str(run), "--workers", "1")
    coevo("train", "--resume", str(run), "--set", "budget.generations=3", "--workers", "1")
    assert [r["generation"] for r in metrics(run)] == [0, 1, 2]
    bad = coevo("train", "--resume", str(run), "--set", "seed=4", check=False)
    assert bad.returncode != 0 and "budget" in bad.stderr


@pytest.mark.parametrize(
    "setting, needle",
    [
        ("budget.generations=0", "budget.generations"),
        ("budget.generations=many", "budget.generations"),
        ("optimizer.sigma0=-1", "sigma0"),
        ("optimizer.kind=adam", "optimizer"),
        ("bogus=1", "bogus"),
        ("env.flip_threshold=3", "env.flip_threshold"),
        ("training.schedule=sometimes", "training.schedule"),
        ("training.terrains=[\"lava\"]", "lava"),
        ("training.terrains=[\"rough:block_size=-2\"]", "block_size"),
        ("nokeyvalue", "key=value"),
    ],
)
def test_bad_values_give_one_line(tmp_path: Path, setting: str, needle: str):
    cfg = write_tiny(tmp_path)
    p = coevo("train", "--config", str(cfg), "--out", str(tmp_path / "x"), "--set", setting, check=False)
    assert p.returncode != 0
    err = p.stderr.strip()
    assert "Traceback" not in p.stderr
    assert len(err.splitlines()) == 1, err
    assert needle in err, err


def test_bad_files_and_arguments(tmp_path: Path):
    p = coevo("train", "--config", str(tmp_path / "missing.toml"), check=False)
    assert p.returncode != 0 and "missing.toml" in p.stderr and "Traceback" not in p.stderr
    broken = tmp_path / "broken.toml"
    broken.write_text("[budget\ngenerations = 3")
    p = coevo("train", "--config", str(broken), check=False)
    assert p.returncode != 0 and len(p.stderr.strip().splitlines()) == 1
    p = coevo("evaluate", "--archive", str(tmp_path), check=False)
    assert p.returncode != 0 and "archive" in p.stderr and "Traceback" not in p.stderr
    p = coevo("train", "--workers", "-1", check=False)
    assert p.returncode != 0 and "--workers" in p.stderr


@pytest.mark.parametrize("gl", ["bogus", "osmesa"])
@pytest.mark.parametrize("command", [["train", "--set", "budget.generations=1"], ["evaluate", "--archive", "."]])
def test_a_mujoco_gl_that_cannot_load_gives_one_line(tmp_path: Path, gl: str, command: list[str]):
    """import mujoco fails under a MUJOCO_GL it cannot load: one line, exit 2, nothing written."""
    # PYOPENGL_PLATFORM too: another test may have left it set (mujoco sets it on import)
    env = {**os.environ, "MUJOCO_GL": gl, "PYOPENGL_PLATFORM": gl}
    if gl == "osmesa" and subprocess.run([sys.executable, "-c", "import mujoco"], env=env,
                                         capture_output=True).returncode == 0:
        pytest.skip("import mujoco works under MUJOCO_GL=osmesa here (libOSMesa, or no PyOpenGL to load it)")
    extra = ["--out", str(tmp_path / "run")] if command[0] == "train" else ["--json"]
    p = coevo(*command, *extra, cwd=tmp_path, env=env, check=False)
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip()
    assert "Traceback" not in p.stderr and len(err.splitlines()) == 1, err
    assert f"MUJOCO_GL={gl}" in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("columns", [80, 200])
def test_progress_line_fits_the_terminal(tmp_path: Path, columns: int):
    """On a terminal the progress display keeps every field, time left included, within
    the width; in a pipe it is plain lines naming their figures."""
    import re

    from clihelpers import pty_run

    cfg = write_tiny(tmp_path, generations=2)
    code, out = pty_run([*entry_point(), "train", "--config", str(cfg), "--out", "run", "--workers", "1"], tmp_path,
                        columns=columns)
    assert code == 0, out
    line = [l for l in out.splitlines() if l.startswith("gen ")][-1]
    assert len(line.rstrip()) <= columns, line
    for field in ("best", "val" if columns < 130 else "latest validation", " g ", "left", "/s"):
        assert field in line, line
    assert re.search(r"left \d+:\d\d:\d\d", line), line
    if columns < 130:
        assert "val: the latest validation score, g: the generalist's" in out
    piped = coevo("train", "--config", str(cfg), "--out", str(tmp_path / "run2"), "--workers", "1",
                  extra_env={"COLUMNS": str(columns)}).stderr.splitlines()
    assert [l.split()[:2] for l in piped if l.startswith("gen ")][-1] == ["gen", "1"]  # the last generation's line
    assert all("latest validation" in l and "generalist g" in l and "elapsed" in l for l in piped if l.startswith("gen "))


def test_list_strategies_lists_every_registered_name():
    from coevo.constraints import CONSTRAINTS
    from coevo.encoders import ENCODERS
    from coevo.run.schedules import SCHEDULES
    from coevo.strategies import OPTIMIZERS
    from coevo.terrains import SUITES, TERRAINS

    doc = json.loads(coevo("list-strategies", "--json").stdout)
    for fam, reg in [("terrain", TERRAINS), ("suite", SUITES), ("encoder", ENCODERS), ("constraint", CONSTRAINTS),
                     ("optimizer", OPTIMIZERS), ("schedule", SCHEDULES)]:
        listed = {m["name"] for m in doc[fam]}
        assert listed == set(reg.names()), fam
        assert all(m["description"] for m in doc[fam])
    table = coevo("list-strategies").stdout
    assert "xnes" in table and "incremental" in table


EXAMPLES = sorted(p for p in (Path(__file__).resolve().parents[2] / "examples").glob("*.toml") if ".sweep" not in p.suffixes)
SWEEPS = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.sweep.toml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_examples_load_and_validate(path: Path):
    from coevo.config import load_config

    cfg = load_config(path)
    assert cfg.budget.generations is not None


@pytest.mark.parametrize("path", SWEEPS, ids=[p.stem for p in SWEEPS])
def test_example_sweeps_plan(path: Path):
    from coevo.run.sweep import load_sweep, plan

    spec, base = load_sweep(path)
    points = plan(spec, base)  # every arm's config validated
    assert len(points) == len(spec.arms) * len(spec.seeds)


def test_study_example_is_the_study():
    from coevo.config import load_config

    cfg = load_config(Path(__file__).resolve().parents[2] / "examples" / "study.toml")
    assert cfg.budget.generations == 5000
    assert cfg.optimizer.kind == "xnes" and cfg.optimizer.popsize == 23 and cfg.optimizer.sigma0 == 0.01
    assert cfg.training.validate_from == 2500 and cfg.training.partition.enabled
    assert cfg.training.suite == "train" and cfg.training.schedule == "incremental"


def test_quickstart_file_equals_builtin():
    from coevo.config import QUICKSTART, load_config

    assert load_config(Path(__file__).resolve().parents[2] / "examples" / "quickstart.toml") == load_config(None)
    assert QUICKSTART  # the built-in is what `coevo train` runs with no --config
