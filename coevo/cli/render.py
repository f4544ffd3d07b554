"""``coevo render``: a video of an archive entry's episode on a terrain."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from coevo.cli._errors import fail, user_errors, writable_dir

EXIT_NO_GL = 3
"""Exit status when no offscreen OpenGL backend works (bad input exits 2)."""


def render(
    archive: Path = typer.Option(..., "--archive", "-a", help="A run directory or its archive.json."),
    entry: str = typer.Option("last", "--entry", help="last (the generalist), best, or an entry index."),
    terrain: str = typer.Option("flat", "--terrain", "-t", help="A terrain spec, e.g. rough:block_size=2,floor_height=0.4."),
    out: Path = typer.Option(..., "--out", "-o", help="The video file: .mp4 (H.264) or .gif (short clips)."),
    seconds: Optional[float] = typer.Option(None, "--seconds", help="Video length, s (default: the whole episode, at most the run's episode_steps)."),
    width: int = typer.Option(640, "--width", help="Frame width, pixels."),
    height: int = typer.Option(480, "--height", help="Frame height, pixels."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Episode reset seed (default: the first seed coevo evaluate uses)."),
    fast: bool = typer.Option(False, "--fast", help="No shadows, no anti-aliasing: a draft 3-5x faster on a CPU."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Render an episode offscreen (no display or GPU needed) with a tracking camera.

    The episode uses the run's env settings (config.yaml) and the archive entry's
    body and brain; upper legs are red, lower legs blue. One frame per control
    step at 1/dt frames per second (20: real time).
    """
    if seconds is not None and not seconds > 0:
        raise fail(f"--seconds must be > 0 (got {seconds})")
    from coevo.viz import gl

    try:
        backend = gl.setup()  # before anything imports mujoco
    except gl.NoOffscreenGL as exc:
        raise fail(str(exc), EXIT_NO_GL) from None
    with user_errors():
        from coevo.terrains import make_terrain
        from coevo.rundir import load_run
        from coevo.viz import video
        from coevo.viz.report import episode_seeds

        video.check_video_path(out, width, height)
        writable_dir(out.parent, f"--out {out}")
        if seed is not None and not 0 <= seed < 2**32:
            raise ValueError(f"--seed must be in 0..{2**32 - 1} (got {seed})")
        run = load_run(archive, entry, what="--archive")
        chosen, cfg = run.entry, run.config
        data = make_terrain(terrain)
        episode_seed = episode_seeds(cfg.seed, 1)[0] if seed is None else int(seed)
        try:
            summary = _render(video, chosen, data, out, cfg, episode_seed, seconds, width, height, fast, quiet)
        except gl.NoOffscreenGL as exc:
            raise fail(str(exc), EXIT_NO_GL) from None
    rec = summary.recording
    ended = "ran to the time limit" if rec.reason == "time_limit" else f"ended: {rec.reason}"
    typer.echo(
        f"wrote {summary.path}: {summary.frames} frames {summary.width}x{summary.height}, "
        f"{summary.seconds:.2f} s at {summary.fps:g} fps ({summary.frames / max(summary.render_s, 1e-9):.1f} frames/s "
        f"rendered with MUJOCO_GL={backend})"
    )
    typer.echo(
        f"archive entry {chosen.index} (generation {chosen.generation}) on {data.name}, seed {episode_seed}: "
        f"return {rec.total_return:.2f} over {rec.steps} control steps ({ended})"
    )


def _render(video, chosen, data, out, cfg, seed, seconds, width, height, fast, quiet):
    kwargs = dict(seed=seed, env_kwargs=cfg.env.env_kwargs(), max_steps=cfg.env.episode_steps,
                  seconds=seconds, width=width, height=height, fast=fast)
    if quiet:
        return video.render_video(chosen.morphology, chosen.weights, data, out, **kwargs)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    columns = [TextColumn("render"), BarColumn(bar_width=30), MofNCompleteColumn(), TextColumn("frames"),
               TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn()]
    with Progress(*columns, console=Console(stderr=True), transient=True) as progress:
        task = progress.add_task("render", total=None)

        def on_frame(done: int, total: int) -> None:
            progress.update(task, completed=done, total=total)

        return video.render_video(chosen.morphology, chosen.weights, data, out, progress=on_frame, **kwargs)
