"""Many runs from one file: arms (named ``--set`` overrides of one base config) ×
seeds, each a normal run directory ``<out>/<arm>-s<seed>``.

A sweep file (TOML)::

    base = "study.toml"            # the base config, relative to this file (none: coevo's defaults)
    seeds = [0, 1, 2]
    set = ["budget.env_steps=1000000"]   # for every arm
    workers = 1                    # each run's --workers (0: one per core of where it runs)

    [arms.generalist]
    set = []
    [arms.flat-specialist]
    set = ['training.terrains=["flat"]', "training.schedule=fixed"]

``run_local`` runs ``parallel`` points at a time as ``coevo train`` processes (killed
with the sweep, however it ends); ``run_ray`` hands each point to Ray as a task
(Ray schedules it on a node with the CPUs free and retries it when its node dies).
Either way a point with a checkpoint is resumed (a finished one ends at once), so
re-running the same sweep continues it, and each run is what ``coevo train`` alone
gives for its config and seed. ``<out>/sweep.json`` records the plan; ``coevo
compare <out>`` groups its runs by arm.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from coevo.procs import dies_with
from coevo.run.rundir import CHECKPOINT_FILE

SWEEP_FILE = "sweep.json"
SWEEP_FORMAT = "coevo-sweep/1"
_NAME = re.compile(r"^(?!.*\.\.)[A-Za-z0-9][A-Za-z0-9_.-]*$")
"""An arm's (and so a run directory's) name: no '/', no '..'."""


class Arm(BaseModel):
    model_config = ConfigDict(extra="forbid")

    set: list[str] = Field(default_factory=list, description="--set overrides of this arm.")


class SweepSpec(BaseModel):
    """A sweep file's contents (module docstring)."""

    model_config = ConfigDict(extra="forbid")

    base: str | None = Field(None, description="Base config file, relative to the sweep file; None: coevo's defaults.")
    seeds: list[int] = Field(..., min_length=1, description="Seeds, one run per arm and seed.")
    set: list[str] = Field(default_factory=list, description="--set overrides for every arm.")
    workers: int = Field(1, ge=0, le=4096, description="Each run's --workers (0: one per core of where it runs).")
    arms: dict[str, Arm] = Field(..., min_length=1, description="Named arms.")

    @field_validator("arms")
    @classmethod
    def _names(cls, arms: dict[str, Arm]) -> dict[str, Arm]:
        for name in arms:
            if not _NAME.match(name):
                raise ValueError(f"arm name {name!r}: letters, digits, '_', '.', '-' only, no '..'")
        return arms

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, seeds: list[int]) -> list[int]:
        if len(set(seeds)) != len(seeds) or min(seeds) < 0:
            raise ValueError("distinct seeds >= 0")
        return seeds


@dataclass(frozen=True)
class Point:
    """One run of a sweep."""

    arm: str
    seed: int
    name: str  # <arm>-s<seed>
    overrides: tuple[str, ...]


def load_sweep(path: Path) -> tuple[SweepSpec, Path | None]:
    """The sweep file and its base config's path; a bad file is one ValueError line."""
    import tomllib

    from coevo.config import format_validation_error

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the sweep file ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not TOML ({exc})") from None
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"{path}: {format_validation_error(exc)}") from None
    base = None if spec.base is None else (path.parent / spec.base).resolve()
    if base is not None and not base.is_file():
        raise ValueError(f"{path}: base {spec.base!r}: no such file ({base})")
    return spec, base


def plan(spec: SweepSpec, base: Path | None) -> list[Point]:
    """Every point, arms in file order then seeds; each point's config is checked
    now (a bad override is one line before anything runs)."""
    from coevo.config import load_config
    from coevo.body.ant_model import check_smallest_body_builds

    points = []
    for arm, a in spec.arms.items():
        overrides = (*spec.set, *a.set)
        try:
            cfg = load_config(base, list(overrides))
            check_smallest_body_builds(cfg.morphology, cfg.encoder.kind)
        except ValueError as exc:
            raise ValueError(f"arm {arm}: {exc}") from None
        points += [Point(arm, s, f"{arm}-s{s}", overrides) for s in spec.seeds]
    return points


def command(point: Point, base: Path | None, out: Path, workers: int,
            extra: tuple[str, ...] = ()) -> list[str] | None:
    """The ``coevo train`` command of a point: where a checkpoint exists, a resume
    with the sweep's ``budget.*`` overrides (a larger budget extends the run); a
    sweep whose config for the point changed otherwise is refused (ConfigError
    naming the field), since that run is not the point any more. None: the point's
    run finished and was kept without its checkpoint (runs committed to a
    repository, copied in): nothing to do; asked to go further, it is refused."""
    from coevo.run.rundir import results_without_checkpoint

    run = Path(out) / point.name
    cli = [sys.executable, "-m", "coevo.cli", "train"]
    kept = results_without_checkpoint(run)
    if (run / CHECKPOINT_FILE).is_file() or kept is not None:
        from coevo.run.checkpoint import check_resumable
        from coevo.config import load_config
        from coevo.run.load import load_run_config

        now = load_config(base, [*point.overrides, f"seed={point.seed}"]).model_dump(mode="json")
        saved_cfg = load_run_config(run)
        saved = saved_cfg.model_dump(mode="json")
        check_resumable(saved, now, f"the sweep ({point.name})")
        budget = [x for k, v in now["budget"].items() if v is not None and v != saved["budget"].get(k)
                  for x in ("--set", f"budget.{k}={v}")]  # a budget raised in the sweep or in its base
        if kept is None:
            return [*cli, "--resume", str(run), *budget, "--workers", str(workers), *extra, "-q"]
        from coevo.run.budget import finished_by

        if budget or not finished_by(kept, saved_cfg.budget):
            raise ValueError(f"{point.name}: {run} holds {len(kept)} generations without their checkpoint, "
                             + ("and the sweep's budget is larger" if budget else "and the run had not finished")
                             + "; nothing can continue it: put its checkpoint.npz back or move the run away")
        return None
    cfg = ["--config", str(base)] if base is not None else []
    sets = [x for o in point.overrides for x in ("--set", o)]
    return [*cli, *cfg, *sets, "--seed", str(point.seed), "--out", str(run), "--workers", str(workers), *extra, "-q"]


def write_plan(out: Path, sweep_file: Path, spec: SweepSpec, points: list[Point]) -> None:
    from coevo.files import atomic_write_bytes

    doc = {"format": SWEEP_FORMAT, "sweep": str(Path(sweep_file).resolve()), "spec": spec.model_dump(),
           "runs": [{"name": p.name, "arm": p.arm, "seed": p.seed} for p in points]}
    Path(out).mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(Path(out) / SWEEP_FILE, json.dumps(doc, indent=1).encode())


def check_sweep_out(out: Path, runs: tuple[str, ...] = ()) -> None:
    """``--out`` of a sweep is new, empty, a sweep's directory (its ``sweep.json``:
    re-running continues it) or holds only directories named as its ``runs`` (runs
    of the same configs copied in); a run directory or other files are refused (ValueError)."""
    from coevo.run.rundir import CONFIG_FILE

    out = Path(out)
    if not out.exists():
        return
    if not out.is_dir():
        raise ValueError(f"--out {out}: not a directory")
    if (out / SWEEP_FILE).is_file():
        read_plan(out)  # a corrupt plan: one line
        return
    if (out / CONFIG_FILE).exists() or (out / CHECKPOINT_FILE).exists():
        raise ValueError(f"--out {out}: a run directory, not a sweep's; choose a new or empty directory")
    other = sorted(p.name for p in out.iterdir() if not (p.name in runs and p.is_dir() and not p.is_symlink()))
    if other:
        raise ValueError(f"--out {out}: not empty and not a sweep (holds {', '.join(other[:3])}"
                         f"{', ...' if len(other) > 3 else ''}); choose a new or empty directory")


def read_plan(out: Path) -> dict[str, Any] | None:
    """A sweep directory's plan, or None when ``out`` is not one; a plan that is not
    what `write_plan` writes (not JSON, a run named ``../x``: a path out of the sweep)
    is one ValueError line naming the file."""
    path = Path(out) / SWEEP_FILE
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text(errors="replace"))
    except (ValueError, RecursionError):
        raise ValueError(f"{path}: not JSON") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: not a coevo sweep plan (the top level must be an object)")
    if doc.get("format") != SWEEP_FORMAT:
        return None
    runs = doc.get("runs")
    if not isinstance(runs, list):
        raise ValueError(f"{path}: 'runs' must be a list of runs (got {_short(runs)})")
    for k, r in enumerate(runs):
        if not (isinstance(r, dict) and isinstance(r.get("name"), str) and isinstance(r.get("arm"), str)):
            raise ValueError(f"{path}: runs[{k}] must be an object with a name and an arm (got {_short(r)})")
        if not _NAME.match(r["name"]):
            raise ValueError(f"{path}: runs[{k}].name {_short(r['name'])}: a run directory inside the sweep "
                             "(letters, digits, '_', '.', '-'; not '..' or '/')")
    return doc


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def error_file(out: Path, name: str) -> Path:
    """Where a failed run's error output goes: beside its run directory, not in it."""
    return Path(out) / f"{name}.error.txt"


def _launch(cmd: list[str], err: Path) -> subprocess.Popen:
    from coevo.files import open_no_follow

    fd = open_no_follow(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    with os.fdopen(fd, "w") as f:  # a file, not a pipe: a long error cannot block the run; killed with this process
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=f, preexec_fn=dies_with(os.getpid()))


def _settle(err: Path, code: int) -> None:
    """Keep a failed run's error output; drop an empty or successful one."""
    if err.is_file() and (code == 0 or not err.read_text().strip()):
        err.unlink()


def run_local(commands: dict[str, list[str]], out: Path, *, parallel: int,
              on_done: Callable[[str, int], None] | None = None,
              on_start: Callable[[str], None] | None = None) -> dict[str, int]:
    """Run each point's command (``command``), ``parallel`` at a time, as child
    processes of this one (each dies with it). Returns each point's exit code."""
    todo, running, codes = list(commands), {}, {}
    try:
        while todo or running:
            while todo and len(running) < parallel:
                name = todo.pop(0)
                if on_start is not None:
                    on_start(name)
                running[name] = _launch(commands[name], error_file(out, name))
            for name, proc in list(running.items()):
                if proc.poll() is None:
                    continue
                codes[name] = proc.returncode
                _settle(error_file(out, name), proc.returncode)
                del running[name]
                if on_done is not None:
                    on_done(name, proc.returncode)
            time.sleep(0.2)
    finally:
        for proc in running.values():
            proc.kill()
            proc.wait()
    return codes


def run_ray(points: list[Point], base: Path | None, out: Path, *, workers: int, address: str | None,
            cpus_per_run: int, on_done: Callable[[str, int], None] | None = None,
            extra: tuple[str, ...] = ()) -> dict[str, int]:
    """Each point as a Ray task reserving ``cpus_per_run`` CPUs on one node; Ray
    retries a task whose node or worker died (``contract.RETRIES`` times), and the
    retry resumes the run from its checkpoint (``out`` must be a path every node
    sees). Returns each point's exit code."""
    from coevo.evaluation.contract import RETRIES
    from coevo.evaluation.ray_backend import import_ray

    ray = import_ray()
    own = not ray.is_initialized()
    untoken = lambda: None  # noqa: E731
    if own:
        if address is None:
            from coevo.evaluation.ray_backend import private_local_token

            untoken = private_local_token()  # a local instance writes no ~/.ray/auth_token
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=cpus_per_run, max_retries=RETRIES)(_ray_point)
        refs = {task.remote(p, base, Path(out).resolve(), workers, extra): p for p in points}
        codes = {}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            p = refs[done[0]]
            try:
                codes[p.name] = ray.get(done[0])
            except ray.exceptions.RayError as exc:  # its node or worker died RETRIES + 1 times
                error_file(out, p.name).write_text(f"ray: {type(exc).__name__}: {str(exc).strip().splitlines()[0]}\n")
                codes[p.name] = -1
            if on_done is not None:
                on_done(p.name, codes[p.name])
        return codes
    finally:
        if own:
            ray.shutdown()
            untoken()


def _ray_point(point: Point, base: Path | None, out: Path, workers: int, extra: tuple[str, ...] = ()) -> int:
    """One point, in a Ray worker: ``coevo train`` (or, on a retry after a lost node,
    its resume) as a child process."""
    err, cmd = error_file(out, point.name), command(point, base, out, workers, extra)
    if cmd is None:  # kept without its checkpoint (the driver leaves such points out)
        return 0
    proc = _launch(cmd, err)
    code = proc.wait()
    _settle(err, code)
    return code
