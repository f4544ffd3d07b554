"""Experiment trackers fed from the run's metrics records (``metrics.jsonl`` stays
the source of truth): ``coevo train --track NAME``.

Members (registry ``TRACKERS``, one module each):

- ``tensorboard`` (``tensorboard.py``): event files under ``<run>/tensorboard``
  (``pip install "coevo[tensorboard]"``);
- ``mlflow`` (``mlflow.py``): an MLflow run, in ``<run>/mlruns`` or at
  ``--track-uri`` (``pip install "coevo[mlflow]"``).

A tracker is made with the run directory and the resolved config, gets each
generation's record (``log``) and is closed at the end (``close``). It runs on a
thread of its own behind a queue (``Tracking``), so a slow or failing tracker never
slows or stops the run: its first error is one warning line, and it is dropped.
"""

from __future__ import annotations

from coevo.registry import Registry
from coevo.tracking.base import Tracker, Tracking, TrackerUnavailable
from coevo.tracking.mlflow import MLflowTracker
from coevo.tracking.tensorboard import TensorBoardTracker

TRACKERS: Registry[type[Tracker]] = Registry("tracker")
TRACKERS.register("tensorboard", TensorBoardTracker, "TensorBoard event files under <run>/tensorboard (tensorboardX)")
TRACKERS.register("mlflow", MLflowTracker, "an MLflow run: params, metrics per generation, the run's files as artifacts")

__all__ = ["TRACKERS", "Tracker", "TrackerUnavailable", "Tracking"]
