"""``coevo train --track tensorboard``: the event files hold metrics.jsonl's numbers,
read back with TensorBoard's own reader, across a resume;
a tracker that fails warns once and the run goes on; a missing extra is one line."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from clihelpers import coevo, metrics, write_tiny

pytestmark = pytest.mark.slow  # end to end: real coevo runs through the entry point



def scalars(logdir: Path) -> dict[str, dict[int, float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(logdir))
    acc.Reload()
    return {tag: {e.step: e.value for e in acc.Scalars(tag)} for tag in acc.Tags()["scalars"]}


def test_tensorboard_holds_the_metrics_and_a_resume_continues_them(tmp_path: Path):
    pytest.importorskip("tensorboardX")
    pytest.importorskip("tensorboard")
    cfg, run = write_tiny(tmp_path, generations=2), tmp_path / "run"
    coevo("train", "-c", str(cfg), "--out", str(run), "--workers", "1", "-q", "--track", "tensorboard")
    coevo("train", "--resume", str(run), "--set", "budget.generations=4", "--workers", "1", "-q",
          "--track", "tensorboard")
    got = scalars(run / "tensorboard")
    recs = metrics(run)
    assert [r["generation"] for r in recs] == [0, 1, 2, 3]
    for name in ("best", "mean", "sigma", "total_env_steps", "archive_size"):
        want = {r["generation"]: r[name] for r in recs if r[name] is not None}
        assert got[f"coevo/{name}"] == pytest.approx(want, rel=1e-6), name  # event files hold float32
    assert set(got["coevo/generalist_score"]) == {r["generation"] for r in recs if r["generalist_score"] is not None}


def test_mlflow_holds_params_metrics_and_files_in_a_real_store(tmp_path: Path):
    pytest.importorskip("mlflow")
    from mlflow.tracking import MlflowClient

    cfg, run = write_tiny(tmp_path, generations=2), tmp_path / "run"
    coevo("train", "-c", str(cfg), "--out", str(run), "--workers", "1", "-q", "--track", "mlflow")
    coevo("train", "--resume", str(run), "--set", "budget.generations=3", "--workers", "1", "-q", "--track", "mlflow")
    os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
    client = MlflowClient(tracking_uri=(run / "mlruns").resolve().as_uri())
    (found,) = client.search_runs([client.get_experiment_by_name("coevo").experiment_id])
    assert found.info.run_id == (run / "mlflow-run-id").read_text().strip()  # the resume continued it
    assert found.info.run_name == "run" and found.info.status == "FINISHED"
    assert found.data.params["seed"] == "3" and found.data.params["optimizer.kind"] == "xnes"
    recs = metrics(run)
    history = {m.step: m.value for m in client.get_metric_history(found.info.run_id, "best")}
    assert history == {r["generation"]: r["best"] for r in recs}
    assert {a.path for a in client.list_artifacts(found.info.run_id)} >= {"archive.json", "archive.npz", "metrics.jsonl"}


@pytest.mark.parametrize("tracker", ["tensorboard", "mlflow"])
def test_a_failing_tracker_warns_once_and_the_run_goes_on(tmp_path: Path, tracker: str):
    pytest.importorskip({"tensorboard": "tensorboardX", "mlflow": "mlflow"}[tracker])
    from rayhelpers import free_port

    cfg, run = write_tiny(tmp_path, generations=3), tmp_path / "run"
    blocker = tmp_path / "afile"
    blocker.write_text("not a directory")
    uri = str(blocker / "logs") if tracker == "tensorboard" else f"http://127.0.0.1:{free_port()}"  # nobody there
    p = coevo("train", "-c", str(cfg), "--out", str(run), "--workers", "1", "-q", "--track", tracker,
              "--track-uri", uri, extra_env={"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "0"})
    assert p.returncode == 0
    warnings = [l for l in p.stderr.splitlines() if l.startswith("warning: tracker")]
    assert len(warnings) == 1, p.stderr
    assert len(metrics(run)) == 3


def test_a_missing_tracker_extra_is_one_line(tmp_path: Path):
    fake = tmp_path / "no-tbx" / "tensorboardX"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named tensorboardX')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(fake.parent), os.environ.get("PYTHONPATH")])))
    p = coevo("train", "-c", str(write_tiny(tmp_path)), "--out", str(tmp_path / "run"), "--track", "tensorboard",
              env=env, check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert 'pip install "coevo[tensorboard]"' in line
    assert not (tmp_path / "run").exists()
    p = coevo("train", "-c", str(write_tiny(tmp_path)), "--out", str(tmp_path / "run"), "--track", "wandb", check=False)
    assert p.returncode == 2 and "unknown tracker 'wandb'" in p.stderr


def test_a_sweep_logs_every_run_to_one_mlflow_experiment(tmp_path: Path):
    """``coevo sweep --track mlflow``: one store (OUT/mlruns), one experiment named after
    the sweep, a run per point, read back with MLflow's own client."""
    pytest.importorskip("mlflow")
    from mlflow.tracking import MlflowClient

    (tmp_path / "s.toml").write_text(
        'seeds = [0, 1]\nset = ["budget.generations=2", "env.episode_steps=25", "optimizer.popsize=6", '
        "'training.terrains=[\"flat\"]']\nworkers = 1\n[arms.a]\nset = []\n[arms.b]\nset = [\"optimizer.sigma0=0.1\"]\n")
    out = tmp_path / "my-sweep"
    coevo("sweep", str(tmp_path / "s.toml"), "--out", str(out), "--parallel", "2", "--track", "mlflow")
    os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
    client = MlflowClient(tracking_uri=(out / "mlruns").resolve().as_uri())
    exp = client.get_experiment_by_name("my-sweep")
    runs = client.search_runs([exp.experiment_id])
    assert sorted(r.info.run_name for r in runs) == ["a-s0", "a-s1", "b-s0", "b-s1"]
    assert all(r.info.status == "FINISHED" for r in runs)
    by_name = {r.info.run_name: r for r in runs}
    assert by_name["b-s1"].data.params["optimizer.sigma0"] == "0.1" and by_name["b-s1"].data.params["seed"] == "1"
    recs = metrics(out / "a-s0")
    history = {m.step: m.value for m in client.get_metric_history(by_name["a-s0"].info.run_id, "best")}
    assert history == {r["generation"]: r["best"] for r in recs}
    bad = coevo("sweep", str(tmp_path / "s.toml"), "--out", str(out), "--track", "tensorboard", check=False)
    assert bad.returncode == 2 and "--track" in bad.stderr


def test_an_mlflow_run_id_file_that_is_a_link_is_not_followed(tmp_path: Path):
    """A resume that finds ``mlflow-run-id`` replaced by a link warns (the tracker does
    not start) and neither reads nor writes through it; the run goes on."""
    pytest.importorskip("mlflow")
    cfg, run = write_tiny(tmp_path, generations=1), tmp_path / "run"
    coevo("train", "-c", str(cfg), "--out", str(run), "--workers", "1", "-q", "--track", "mlflow")
    before = metrics(run)[-1]["generation"]
    victim = tmp_path / "victim"
    victim.write_text("keep\n")
    (run / "mlflow-run-id").unlink()
    (run / "mlflow-run-id").symlink_to(victim)
    p = coevo("train", "--resume", str(run), "--set", "budget.generations=2", "--workers", "1", "-q",
              "--track", "mlflow")
    assert "symbolic link" in p.stdout + p.stderr
    assert victim.read_text() == "keep\n"
    assert metrics(run)[-1]["generation"] == before + 1


def test_each_tracker_gets_its_own_uri_and_a_spare_uri_is_refused(tmp_path: Path):
    """``--track-uri`` pairs with ``--track`` in order; one more (or fewer) than the
    trackers is one line, before anything starts (click would keep only the last)."""
    pytest.importorskip("tensorboardX")
    pytest.importorskip("mlflow")
    cfg = write_tiny(tmp_path, generations=1)
    p = coevo("train", "-c", str(cfg), "--out", str(tmp_path / "no"), "-q", "--track", "tensorboard",
              "--track-uri", str(tmp_path / "a"), "--track-uri", str(tmp_path / "b"), check=False)
    assert p.returncode != 0 and "--track-uri" in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not (tmp_path / "no").exists()
    tb, store, run = tmp_path / "tb", tmp_path / "store", tmp_path / "run"
    coevo("train", "-c", str(cfg), "--out", str(run), "--workers", "1", "-q", "--track", "tensorboard",
          "--track", "mlflow", "--track-uri", str(tb), "--track-uri", str(store))
    assert any(f.name.startswith("events.out.tfevents") for f in tb.rglob("*"))
    assert any(store.rglob("meta.yaml")) and not (run / "mlruns").exists() and not (run / "tensorboard").exists()
