"""``coevo sweep``: arms × seeds of one base config, each a run directory under ``--out``."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

import shlex

from coevo.cli._errors import fail, user_errors, writable_dir
from coevo.cli.signals import STOPS, stoppable, stopped

KEPT = "kept (finished, without its checkpoint: nothing to run)"


@stoppable
def sweep(
    sweep_file: Path = typer.Argument(..., help="The sweep file (TOML: base, seeds, set, workers and one table per arm, arms.NAME)."),
    out: Path = typer.Option(..., "--out", "-o", help="Directory of the sweep's runs (<arm>-s<seed>)."),
    backend: str = typer.Option("local", "--backend", help="local (processes here) or ray (a task per run)."),
    address: Optional[str] = typer.Option(None, "--address", help="ray: the cluster to join (default: a local instance)."),
    parallel: int = typer.Option(1, "--parallel", "-p", help="local: runs at a time."),
    cpus_per_run: int = typer.Option(1, "--cpus-per-run", help="ray: CPUs each run reserves on its node."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Print the runs and their commands; run nothing."),
    track: Optional[str] = typer.Option(None, "--track", help="mlflow: every run in one MLflow store, one experiment named after --out."),
    track_uri: Optional[str] = typer.Option(None, "--track-uri", help="mlflow: the store (a tracking URI or a directory); default OUT/mlruns."),
) -> None:
    """Run every arm with every seed; re-running resumes unfinished runs and keeps finished ones."""
    if backend not in ("local", "ray"):
        raise fail(f"--backend must be local or ray (got {backend})")
    if address is not None and backend != "ray":
        raise fail("--address is for --backend ray")
    if not 1 <= parallel <= 4096:
        raise fail(f"--parallel must be 1..4096 (got {parallel})")
    if not 1 <= cpus_per_run <= 4096:
        raise fail(f"--cpus-per-run must be 1..4096 (got {cpus_per_run})")
    with user_errors():
        from coevo.run.sweep import check_sweep_out, command, load_sweep, plan, write_plan

        spec, base = load_sweep(sweep_file)
        points = plan(spec, base)
        check_sweep_out(out, tuple(p.name for p in points))  # before any run's checkpoint is looked for under it
        extra = _tracking(track, track_uri, out, make=False)
        planned = {p.name: command(p, base, out, spec.workers, extra) for p in points}  # a changed point: one line
        kept = [name for name, cmd in planned.items() if cmd is None]  # finished, kept without a checkpoint
        commands = {name: cmd for name, cmd in planned.items() if cmd is not None}
        if dry_run:
            for name, cmd in planned.items():
                typer.echo(f"{name}: " + (KEPT if cmd is None else shlex.join(['coevo', *cmd[3:]])))
            return
        if backend == "ray":
            from coevo.evaluation.ray_backend import INSTALL_HINT

            try:
                import ray  # noqa: F401  (only whether it imports)
            except ImportError:
                raise ValueError(f"--backend ray: {INSTALL_HINT}") from None
        writable_dir(out, f"--out {out}")
        write_plan(out, sweep_file, spec, points)
        _tracking(track, track_uri, out, make=True)

    from coevo.cli.sweep_status import Status

    status = Status(out, commands)
    for name in kept:
        typer.echo(f"{name}: {KEPT}")
    again = _again(sweep_file, out, backend, address, parallel, cpus_per_run)
    again += "".join(f" {a} {shlex.quote(v)}" for a, v in (("--track", track), ("--track-uri", track_uri)) if v)
    try:
        if backend == "local":
            from coevo.run.sweep import run_local

            codes = run_local(commands, out, parallel=parallel, on_done=status.done, on_start=status.started)
        else:
            with user_errors():
                from coevo.run.sweep import run_ray

                for name in commands:
                    status.started(name, "submitted to Ray: ")
                todo = [p for p in points if p.name in commands]
                codes = run_ray(todo, base, out, workers=spec.workers, address=address, cpus_per_run=cpus_per_run,
                                on_done=status.done, extra=extra)
    except STOPS as exc:  # the runs are killed with the sweep; each resumes from its checkpoint
        raise stopped(exc, f"{len(status.finished) + len(kept)} of {len(planned)} runs done; continue: {again}") from None
    failed = [n for n, c in codes.items() if c]
    typer.echo(f"{len(codes) + len(kept) - len(failed)} of {len(planned)} runs done in {out}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    if failed:
        raise typer.Exit(1)


def _tracking(track: str | None, uri: str | None, out: Path, make: bool) -> tuple[str, ...]:
    """The runs' tracking options: one MLflow store (``uri``, default ``OUT/mlruns``) and
    one experiment, the sweep directory's name, made now (the runs start together)."""
    if track is None:
        if uri is not None:
            raise ValueError("--track-uri is for --track mlflow")
        return ()
    if track != "mlflow":
        raise ValueError(f"--track {track!r}: a sweep tracks to mlflow (each run's own trackers: coevo train --track)")
    from coevo.tracking import TRACKERS, TrackerUnavailable
    from coevo.tracking.mlflow import experiment_id, store_uri

    try:
        TRACKERS.get("mlflow").check()
    except TrackerUnavailable as exc:
        raise ValueError(f"--track: {exc}") from None
    name = Path(out).resolve().name
    store = store_uri(uri or Path(out) / "mlruns")
    if make:
        from mlflow.tracking import MlflowClient

        experiment_id(MlflowClient(tracking_uri=store), name)
    return ("--track", "mlflow", "--track-uri", store, "--track-experiment", name)


def _again(sweep_file: Path, out: Path, backend: str, address: str | None, parallel: int, cpus_per_run: int) -> str:
    """The ``coevo sweep`` command that continues this one (the options that were not defaults)."""
    import shlex

    args = ["coevo", "sweep", str(sweep_file), "--out", str(out)]
    args += ["--backend", backend] if backend != "local" else []
    args += ["--address", address] if address else []
    args += ["--parallel", str(parallel)] if parallel != 1 else []
    args += ["--cpus-per-run", str(cpus_per_run)] if cpus_per_run != 1 else []
    return shlex.join(args)
