"""``--track mlflow``: the run as an MLflow run (experiment ``coevo``, named after
the run directory): the resolved config as params (``section.key``), each
generation's numbers as metrics (step = generation), and at the end the archive,
config, metrics and report as artifacts. ``--track-uri``: a tracking server
(``http://...``) or store; default a local file store ``<run>/mlruns`` (MLflow 3
keeps its file store in maintenance mode; coevo opts in to it for that default,
``MLFLOW_ALLOW_FILE_STORE``). A resume continues the same MLflow run (its id is in
``<run>/mlflow-run-id``). Needs ``pip install "coevo[mlflow]"`` (mlflow-skinny).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from coevo.files import atomic_write_bytes
from coevo.run.archive import ARCHIVE_JSON, ARCHIVE_NPZ
from coevo.run.rundir import CONFIG_FILE, METRICS_FILE, MLFLOW_RUN_ID_FILE as RUN_ID_FILE, MLFLOW_STORE_DIR as STORE_DIR
from coevo.run.rundir import PROVENANCE_FILE
from coevo.tracking.base import Tracker, TrackerUnavailable, scalars

EXPERIMENT = "coevo"
ARTIFACTS = (CONFIG_FILE, METRICS_FILE, ARCHIVE_JSON, ARCHIVE_NPZ, PROVENANCE_FILE, "report")
"""The run's files logged at the end (``report``: ``coevo report``'s default directory)."""


def experiment_id(client, name: str) -> str:
    """The id of the experiment ``name`` in ``client``'s store, created if missing (by
    another process meanwhile too: a sweep's runs start together)."""
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    try:
        return client.create_experiment(name)
    except Exception:  # created by another run since: MLflow says RESOURCE_ALREADY_EXISTS
        exp = client.get_experiment_by_name(name)
        if exp is None:
            raise
        return exp.experiment_id


def store_uri(path_or_uri: str | Path) -> str:
    """A tracking URI: a URI as given, a path as a ``file:`` URI (then MLflow's file
    store is allowed, ``MLFLOW_ALLOW_FILE_STORE``)."""
    uri = str(path_or_uri)
    if "://" not in uri and not uri.startswith("file:"):
        uri = Path(uri).resolve().as_uri()
    if uri.startswith("file:"):
        os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
    return uri


class MLflowTracker(Tracker):
    @classmethod
    def check(cls) -> None:
        try:
            import mlflow  # noqa: F401
        except ImportError:
            raise TrackerUnavailable('the mlflow tracker needs MLflow: pip install "coevo[mlflow]"', name="mlflow") from None

    def __init__(self, run_dir: Path, config: dict[str, Any], *, first_generation: int, uri: str | None,
                 experiment: str | None = None) -> None:
        self.check()
        from mlflow.entities import Param
        from mlflow.tracking import MlflowClient

        from coevo.config import flat_keys

        self.run_dir = Path(run_dir)
        uri = store_uri(self.run_dir / STORE_DIR if uri is None else uri)
        self.client = MlflowClient(tracking_uri=uri)
        id_file = self.run_dir / RUN_ID_FILE
        if id_file.is_symlink():
            raise ValueError(f"{id_file}: a symbolic link; coevo writes this file itself (remove the link)")
        if first_generation and id_file.is_file():  # a resume: the same MLflow run
            self.run_id = id_file.read_text().strip()
            self.client.update_run(self.run_id, status="RUNNING")
        else:
            exp_id = experiment_id(self.client, experiment or EXPERIMENT)
            run = self.client.create_run(exp_id, run_name=self.run_dir.name, tags={"coevo.run_dir": str(self.run_dir)})
            self.run_id = run.info.run_id
            atomic_write_bytes(id_file, (self.run_id + "\n").encode())
            params = [Param(k, str(v)[:6000]) for k, v in sorted(flat_keys(config).items())]  # MLflow's longest value
            for i in range(0, len(params), 100):  # MLflow takes at most 100 params a batch
                self.client.log_batch(self.run_id, params=params[i:i + 100])

    def log(self, record: dict[str, Any]) -> None:
        import time

        from mlflow.entities import Metric

        now, step = int(time.time() * 1000), int(record["generation"])
        self.client.log_batch(self.run_id, metrics=[Metric(k, v, now, step) for k, v in scalars(record).items()])

    def close(self) -> None:
        for name in ARTIFACTS:
            path = self.run_dir / name
            if path.is_dir():
                self.client.log_artifacts(self.run_id, str(path), artifact_path=name)
            elif path.is_file():
                self.client.log_artifact(self.run_id, str(path))
        self.client.set_terminated(self.run_id)
