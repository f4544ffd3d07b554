"""``coevo train``: run (or resume) the generalist co-evolution."""

from __future__ import annotations

import shlex
from datetime import datetime
from pathlib import Path
from typing import Optional

import typer

from coevo.cli._errors import fail, require_mujoco, user_errors, write_errors, writable_dir
from coevo.cli.signals import STOPS, resume_line, stoppable, stopped
from coevo.cli.train_progress import run_with_progress


MAX_WORKERS = 4096
"""Most workers ``--workers`` takes (Ray actors on a cluster included)."""


def _default_out() -> Path:
    """A new ``runs/<timestamp>`` directory, made here: mkdir is atomic, so two runs
    started in the same second get ``<timestamp>`` and ``<timestamp>-2``."""
    base = Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")
    base.parent.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        path = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise FileExistsError(f"{base}: 999 runs started this second; give --out")


@stoppable
def train(
    config: Optional[Path] = typer.Option(None, "--config", "-c", help="Run config (TOML or YAML). None: the built-in quickstart."),
    set_: list[str] = typer.Option([], "--set", "-s", help="Override a config value: section.key=value (repeatable)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Run directory (default runs/<timestamp>)."),
    resume: Optional[Path] = typer.Option(None, "--resume", help="Continue the run in this directory."),
    workers: int = typer.Option(0, "--workers", "-w", help="Worker processes (process, batch), threads (batch-threads) or Ray actors (0: one per core). Results do not depend on it."),
    backend: str = typer.Option("batch", "--backend", "-b", help="Where episodes run: batch (mujoco.batch on worker processes), batch-threads (one mujoco.batch on threads), process (the Gymnasium environment) or ray (Ray actors). Results do not depend on it."),
    address: Optional[str] = typer.Option(None, "--address", help="With --backend ray: join the Ray cluster at ADDR (host:port of its head); default: start a local Ray instance."),
    seed: Optional[int] = typer.Option(None, "--seed", help="The run's seed (same as --set seed=S)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
    track: list[str] = typer.Option([], "--track", help="Also send each generation's metrics to a tracker: tensorboard, mlflow (repeatable)."),
    track_uri: list[str] = typer.Option([], "--track-uri", help="Where the tracker writes (tensorboard: a log directory; mlflow: a tracking URI); default: under the run. With several --track: one each, in the same order."),
    track_experiment: Optional[str] = typer.Option(None, "--track-experiment", help="mlflow: the experiment the run goes in (default coevo; a sweep's: the sweep's name)."),
) -> None:
    """Co-evolve body and brain; with no --config, the quickstart (about six minutes on 2 cores)."""
    require_mujoco()
    if not 0 <= workers <= MAX_WORKERS:
        raise fail(f"--workers must be 0 (one per core) or 1..{MAX_WORKERS} (got {workers})")
    from coevo.evaluation.backends import make_evaluator
    from coevo.evaluation.contract import capped_workers

    if backend != "ray" or address is None:  # local workers (a local Ray too): more than CPUs only contend
        workers, capped = capped_workers(workers)
        if capped:
            _warn(capped)

    with user_errors():  # an unknown tracker or its missing dependency: one line, before anything starts
        from coevo.tracking import TRACKERS, TrackerUnavailable

        try:
            tracker_types = [TRACKERS.get(t) for t in track]
            for t in tracker_types:
                t.check()
        except TrackerUnavailable as exc:
            raise ValueError(f"--track: {exc}") from None
        if track_uri and len(track_uri) != len(track):
            raise ValueError(f"--track-uri: give none or one per --track, in the same order "
                             f"(got {len(track_uri)} for {len(track)} tracker(s))")
    with user_errors():  # a bad --backend/--address: one line, before the config is read
        from coevo.evaluation.backends import BACKENDS

        BACKENDS.get(backend)
        if address is not None and backend != "ray":
            raise ValueError(f"--address is for the ray backend (got backend {backend})")
    lock = evaluator = None

    def start_evaluator():  # once the config is checked: no worker starts for a bad config
        nonlocal evaluator
        evaluator = make_evaluator(backend, workers, address)  # a missing dependency: one line
        return evaluator

    try:
        with user_errors():
            from coevo.config import load_config
            from coevo.run.provenance import record_provenance, version_changes
            from coevo.run.rundir import CHECKPOINT_FILE, CONFIG_FILE, RunLock, check_new_run_dir, clean_stale_temp_files
            from coevo.run.trainer import Trainer

            overrides = list(set_) + ([f"seed={seed}"] if seed is not None else [])
            if resume is not None:
                if config is not None or out is not None or seed is not None:
                    raise ValueError("--resume takes the run's own config: drop --config, --out and --seed")
                if not resume.is_dir():
                    raise FileNotFoundError(f"--resume {resume}: no such run directory")
                from coevo.run.checkpoint import resumable_override

                for o in set_:  # the library says the same without the flags
                    if not resumable_override(o):
                        raise ValueError(f"--set {o}: with --resume only budget.* can change")
                for name, why in ((CONFIG_FILE, "not a run directory"), (CHECKPOINT_FILE, "nothing to resume")):
                    if not (resume / name).is_file():
                        raise FileNotFoundError(f"--resume {resume}: no {name}, {why} (nothing was changed)")
                from coevo.run.load import load_run_config

                load_run_config(resume, overrides)  # a bad --set: one line before any worker starts
                lock = RunLock(resume).acquire()  # before anything in it is read or written
                clean_stale_temp_files(resume)
                trainer = Trainer.resume(resume, overrides=overrides, evaluator=start_evaluator())
                changed = version_changes(resume)
                record_provenance(resume)
                if changed:
                    _warn("the run was made with other versions of packages that change results ("
                          + ", ".join(f"{p} {a} -> {b}" for p, (a, b) in changed.items())
                          + "): from here on it may differ from an uninterrupted run")
                for note in trainer.notes:
                    _warn(note)
            else:
                cfg = load_config(config, overrides)
                run_dir = out
                if run_dir is not None and (run_dir / CHECKPOINT_FILE).exists():
                    raise FileExistsError(f"--out {run_dir}: a run is already there; use --resume {run_dir}")
                if run_dir is not None:
                    check_new_run_dir(run_dir, "--out")
                from coevo.body.ant_model import check_smallest_body_builds

                check_smallest_body_builds(cfg.morphology, cfg.encoder.kind)
                start_evaluator()  # before --out is made: a missing dependency leaves nothing behind
                run_dir = run_dir or _default_out()
                writable_dir(run_dir, f"--out {run_dir}")
                lock = RunLock(run_dir).acquire()
                clean_stale_temp_files(run_dir)  # a killed start's
                trainer = Trainer(cfg, run_dir, evaluator=evaluator)
                trainer.start()
                record_provenance(run_dir)
        tracking = _start_tracking(tracker_types, trainer, track_uri, track_experiment)
        try:
            with write_errors():
                reason = run_with_progress(trainer, quiet, tracking)
        except STOPS as exc:  # the loop's files are flushed by now (Trainer.run)
            extra = ["--backend", backend, *(["--address", address] if address else [])] if backend != "batch" else []
            raise stopped(exc, resume_line(trainer.run_dir, extra)) from None
        finally:
            if tracking is not None:
                tracking.close()
    finally:
        if evaluator is not None:
            evaluator.close()
        if lock is not None:
            lock.release()
    _summary(trainer, reason)


def _warn(message: str) -> None:
    import sys

    print(f"warning: {message}", file=sys.stderr)


def _start_tracking(types: list, trainer, uris: list[str], experiment: str | None = None):
    """The run's trackers, started and fed on their own thread (``coevo.tracking.Tracking``),
    or None; one that cannot start or fails is a warning, never the run's end."""
    if not types:
        return None
    import functools

    from coevo.tracking import Tracking

    config = trainer.config.model_dump(mode="json")
    starters = []
    for t, uri in zip(types, uris or [None] * len(types)):
        start = functools.partial(t, trainer.run_dir, config, first_generation=trainer.state.generation, uri=uri,
                                  experiment=experiment)
        start.name = t.__name__  # type: ignore[attr-defined]
        starters.append(start)
    return Tracking(starters, _warn)


def _summary(trainer, reason: str) -> None:
    from rich.console import Console

    c = Console(soft_wrap=True)  # a summary line is not wrapped at 80 columns when piped
    st = trainer.state
    c.print(f"[bold]run finished[/bold] ({reason}) after {st.generation} generations, "
            f"{st.evaluations} episodes, {st.env_steps} control steps, {st.wall_s:.0f} s")
    if trainer.archive.entries:
        e = trainer.archive.entries[-1]
        c.print(f"generalist: archive entry {e.index} from generation {e.generation}, score g = {e.score:.2f} "
                f"over {len(e.scores)} environment(s)")
        c.print(_walked(e, trainer.config.validation_episode_steps))
        run = shlex.quote(str(trainer.run_dir))
        c.print(f"test it on the 36 unseen terrains: coevo evaluate --archive {run} --suite test")
        c.print(f"watch it: coevo render --archive {run} --suite test --grid 3x3 --seconds 20 --fast --out grid.mp4")
    elif st.generation <= trainer.config.training.validate_from:
        c.print(f"the archive is empty: validation starts at generation {trainer.config.training.validate_from}")
    else:
        c.print("the archive is empty: no validated individual had a finite score "
                "(each failed to build, blew up or was not simulated)")
    c.print(f"run directory: {trainer.run_dir}")


def _walked(entry, steps: int) -> str:
    """How far the generalist walked in its validation episodes (median over V, m)."""
    import numpy as np

    d = np.array([v for v in entry.distances.values() if np.isfinite(v)])
    if d.size == 0:
        return "it walked nowhere: none of its validation episodes was simulated"
    n = len(entry.distances)
    return (f"it walks a median of {np.median(d):.1f} m on its {n} validation terrain(s) "
            f"({steps}-step episodes; >= 10 m on {np.mean(d >= 10):.0%} of them)")
