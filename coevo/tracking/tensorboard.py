"""``--track tensorboard``: each generation's numbers as TensorBoard scalars
(``coevo/<name>``, step = generation) in event files under ``<run>/tensorboard``,
written with tensorboardX; the resolved config as a text summary. On a resume the
generations after the checkpoint, which run again, are purged (``purge_step``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from coevo.run.rundir import TENSORBOARD_DIR as LOG_DIR
from coevo.tracking.base import Tracker, TrackerUnavailable, scalars



class TensorBoardTracker(Tracker):
    @classmethod
    def check(cls) -> None:
        try:
            import tensorboardX  # noqa: F401
        except ImportError:
            raise TrackerUnavailable('the tensorboard tracker needs tensorboardX: pip install "coevo[tensorboard]"',
                                     name="tensorboardX") from None

    def __init__(self, run_dir: Path, config: dict[str, Any], *, first_generation: int, uri: str | None,
                 experiment: str | None = None) -> None:
        self.check()
        from tensorboardX import SummaryWriter

        logdir = Path(uri) if uri else Path(run_dir) / LOG_DIR
        self.writer = SummaryWriter(logdir=str(logdir), purge_step=first_generation or None, flush_secs=10)
        if not first_generation:
            self.writer.add_text("config", "```\n" + json.dumps(config, indent=1) + "\n```", 0)

    def log(self, record: dict[str, Any]) -> None:
        step = int(record["generation"])
        for k, v in scalars(record).items():
            self.writer.add_scalar(f"coevo/{k}", v, step)

    def close(self) -> None:
        self.writer.close()
