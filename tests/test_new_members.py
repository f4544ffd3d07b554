"""A new member of every family is one module plus one registration: the run
config's unions, the terrain spec parser, the schedule field and the trainer pick
it up from the registries, with no other edit. The toy members live in a module
written here; the run happens in a fresh interpreter (registrations before the
run config is first imported, as a package's ``__init__`` makes them)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

TOYS = '''
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from coevo.constraints import CONSTRAINTS
from coevo.constraints.repair import RepairConfig, RepairHandler
from coevo.encoders import ENCODERS
from coevo.encoders.direct import DirectConfig, DirectEncoder
from coevo.run.schedules import SCHEDULES
from coevo.strategies import OPTIMIZERS
from coevo.strategies.snes import SNES, SNESConfig
from coevo.terrains import TERRAINS
from coevo.terrains.common import NCOL, NROW, height_field


class SlopeConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    kind: Literal["slope"] = "slope"
    grade: float = Field(0.02, ge=0, le=0.2, description="rise per metre along x")
    seed: int = 0


def slope(*, grade: float, seed: int):
    config = SlopeConfig(grade=grade, seed=seed)
    x = (np.arange(NCOL) - NCOL // 2) * 0.4
    return height_field(config, np.tile(np.clip(x, 0, None) * config.grade, (NROW, 1)))


class ToyOptConfig(SNESConfig):
    kind: Literal["toyopt"] = "toyopt"


class ToyOpt(SNES):
    kind = "toyopt"
    Config = ToyOptConfig


class ToyEncConfig(DirectConfig):
    kind: Literal["toyenc"] = "toyenc"


class ToyEnc(DirectEncoder):
    Config = ToyEncConfig


class ToyConConfig(RepairConfig):
    kind: Literal["toycon"] = "toycon"


class ToyCon(RepairHandler):
    Config = ToyConConfig


def backwards(generation, n_envs, *, seed, fixed_index=0):
    return n_envs - 1 - generation % n_envs


TERRAINS.register("slope", slope, "a plane rising along x", SlopeConfig)
OPTIMIZERS.register("toyopt", ToyOpt, "SNES under another name")
ENCODERS.register("toyenc", ToyEnc, "direct under another name")
CONSTRAINTS.register("toycon", ToyCon, "repair under another name")
SCHEDULES.register("backwards", backwards, "E from its last environment down")
'''

RUN = '''
import json, sys
import toys  # noqa: F401  (registers the toy members)
from coevo.config import load_config
from coevo.run.trainer import Trainer

cfg = load_config(overrides=[
    "optimizer.kind=toyopt", "optimizer.sigma0=0.05", "encoder.kind=toyenc", "constraints.kind=toycon",
    "training.schedule=backwards", 'training.terrains=["flat", "slope:grade=0.05"]', "budget.generations=3",
    "env.episode_steps=15", "env.stall_window=null",
])
tr = Trainer(cfg, sys.argv[1], workers=1)
tr.start()
tr.run()
again = Trainer.resume(sys.argv[1])
print(json.dumps({"kinds": [cfg.optimizer.kind, cfg.encoder.kind, cfg.constraints.kind, cfg.training.schedule],
                  "optimizer": type(again.optimizer).__name__, "train_envs": tr.state.train_envs,
                  "entries": len(tr.archive.entries)}))
'''


def test_a_toy_member_of_every_family_needs_only_its_registration(tmp_path: Path):
    (tmp_path / "toys.py").write_text(TOYS)
    p = subprocess.run([sys.executable, "-c", RUN, str(tmp_path / "run")], cwd=tmp_path, capture_output=True,
                       text=True, env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)})
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["kinds"] == ["toyopt", "toyenc", "toycon", "backwards"]
    assert out["optimizer"] == "ToyOpt"  # the checkpoint's state found its class through the registry
    assert out["train_envs"] == ["flat", "slope:grade=0.05,seed=0"]
    assert out["entries"] >= 1
    recs = [json.loads(l) for l in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["train_env"] for r in recs] == ["slope:grade=0.05,seed=0", "flat", "slope:grade=0.05,seed=0"]
