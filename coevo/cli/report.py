"""``coevo report``: figures and a Markdown page of a run."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from coevo.cli._errors import local_workers, require_mujoco, user_errors, writable_dir


def report(
    run_dir: Path = typer.Argument(..., help="The run directory (config.yaml, metrics.jsonl, archive.json)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output directory (default RUN_DIR/report)."),
    entry: str = typer.Option("last", "--entry", help="The archive entry shown: last (the generalist), best, or an index."),
    evaluate: bool = typer.Option(True, "--evaluate/--no-evaluate", help="Evaluate the test-suite environments the entry has no score for; results are cached in OUT/evaluation.json."),
    evaluate_suite: list[str] = typer.Option(["test"], "--evaluate-suite", help="Suite to evaluate where the entry has no score: test (default), train (cells outside the run's V). Repeatable."),
    max_envs: Optional[int] = typer.Option(None, "--max-envs", help="Evaluate at most N environments, evenly spread over those missing (the rest stay blank)."),
    episodes: int = typer.Option(1, "--episodes", "-n", help="Episodes per evaluated environment (coevo evaluate's seeds)."),
    steps: int = typer.Option(0, "--steps", help="Control steps per episode (0: the run's validation episode length; another length evaluates every cell; the study's yardstick is 1000)."),
    workers: int = typer.Option(0, "--workers", "-w", help="Worker processes of the batched evaluator (0: one per core). Results do not depend on it."),
    body: bool = typer.Option(True, "--body/--no-body", help="Render the generalist's body (offscreen OpenGL)."),
    grid: bool = typer.Option(True, "--grid/--no-grid", help="Render grid.png: the generalist's last state on 9 test terrains, with the distances walked."),
    video: bool = typer.Option(False, "--video", help="Render those 9 episodes as grid.mp4 too (minutes on a CPU), linked from the page."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Fitness, body and per-environment score figures, report.md and a self-contained report.html for a run."""
    workers = local_workers(workers)
    if body or grid or video:
        from coevo.viz import gl

        try:
            gl.choose_backend()  # before anything imports mujoco; a failure is a note in the report
        except gl.NoOffscreenGL:
            pass
    require_mujoco()
    with user_errors():
        from coevo.viz.report import build_report

        if out is not None:
            writable_dir(out, f"--out {out}")

        kwargs = dict(out_dir=out, entry=entry, evaluate=evaluate, evaluate_suites=tuple(evaluate_suite), workers=workers,
                      episodes=episodes, max_envs=max_envs, body=body, grid=grid, video=video, steps=steps)
        rep = _with_progress(build_report, run_dir, kwargs, quiet)
    for n in rep.notes:
        typer.echo(f"note: {n}", err=True)
    made = ", ".join(p.name for p in rep.figures.values())
    also = ", ".join(p.name for p in (rep.html, rep.video) if p is not None)
    typer.echo(f"wrote {rep.page} and {also} ({made}; {rep.evaluated} environment(s) evaluated)")


def _with_progress(build_report, run_dir, kwargs, quiet):
    if quiet:
        return build_report(run_dir, **kwargs)
    from coevo.cli.progress import Steps

    labels = {"report": "figures", "evaluate": "evaluate"}
    with Steps("report") as show:
        tick = show.callback()
        return build_report(run_dir, progress=lambda step, done, total: tick(labels.get(step, step), done, total),
                            **kwargs)
