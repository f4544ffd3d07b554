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
    terrain: Optional[list[str]] = typer.Option(None, "--terrain", "-t", help="A terrain spec, e.g. rough:block_size=2,floor_height=0.4 (default flat). Repeat for a grid, one tile each."),
    suite: Optional[str] = typer.Option(None, "--suite", help="A grid of a suite's terrains (train, test, ...), evenly spread over it when the grid holds fewer."),
    grid: Optional[str] = typer.Option(None, "--grid", help="COLSxROWS tiles side by side, e.g. 3x3 (default: 3x3 with --suite, else what fits the --terrain's)."),
    out: Path = typer.Option(Path("render.mp4"), "--out", "-o", help="The video file: .mp4 (H.264) or .gif (5-10 times larger: short clips)."),
    steps: Optional[int] = typer.Option(None, "--steps", help="Episode length, control steps (default: the run's validation episode length; the study's yardstick is 1000)."),
    seconds: Optional[float] = typer.Option(None, "--seconds", help="Video length, s (default: the whole episode, the longest one in a grid)."),
    width: Optional[int] = typer.Option(None, "--width", help="Frame width, pixels (default 640; a grid: 320 per tile)."),
    height: Optional[int] = typer.Option(None, "--height", help="Frame height, pixels (default 480; a grid: 240 per tile)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Episode reset seed (default: the first seed coevo evaluate uses)."),
    fast: bool = typer.Option(False, "--fast", help="No shadows, no anti-aliasing: a draft 3-5x faster on a CPU."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Render an episode offscreen (no display or GPU needed) with a tracking camera.

    The episode uses the run's env settings (config.yaml) and the archive entry's
    body and brain; upper legs are red, lower legs blue. One frame per control
    step at 1/dt frames per second (20: real time). With --grid, --suite or
    several --terrain: one tile per terrain, labelled with the distance walked.
    """
    if seconds is not None and not seconds > 0:
        raise fail(f"--seconds must be > 0 (got {seconds})")
    if steps is not None and steps < 1:
        raise fail(f"--steps must be >= 1 (got {steps})")
    from coevo.viz import gl

    try:
        backend = gl.setup()  # before anything imports mujoco
    except gl.NoOffscreenGL as exc:
        raise fail(str(exc), EXIT_NO_GL) from None
    with user_errors():
        from coevo.terrains import make_terrain
        from coevo.run.load import load_run
        from coevo.viz import video
        from coevo.viz.report import episode_seeds

        from coevo.viz import grid as tiles

        specs, layout = _terrains(tiles, terrain, suite, grid)
        default = (640, 480) if layout is None else (layout[0] * tiles.TILE[0], layout[1] * tiles.TILE[1])
        width, height = (default[0] if width is None else width), (default[1] if height is None else height)
        if layout is not None:
            tiles.tile_size(*layout, width, height)
        video.check_video_path(out, width, height)
        writable_dir(out.parent, f"--out {out}")
        if seed is not None and not 0 <= seed < 2**32:
            raise ValueError(f"--seed must be in 0..{2**32 - 1} (got {seed})")
        run = load_run(archive, entry, what="--archive")
        chosen, cfg = run.entry, run.config
        data = [make_terrain(t) for t in specs]
        episode_seed = episode_seeds(cfg.seed, 1)[0] if seed is None else int(seed)
        kwargs = dict(seed=episode_seed, env_kwargs=cfg.env.settings(), max_steps=steps or cfg.validation_episode_steps,
                      seconds=seconds, width=width, height=height, fast=fast)
        try:
            if layout is not None:
                summary = _progress(lambda p: tiles.render_grid(chosen.morphology, chosen.weights, data, out,
                                                                grid=layout, progress=p, **kwargs), quiet)
            else:
                summary = _progress(lambda p: video.render_video(chosen.morphology, chosen.weights, data[0], out,
                                                                 progress=p, **kwargs), quiet)
        except gl.NoOffscreenGL as exc:
            raise fail(str(exc), EXIT_NO_GL) from None
    typer.echo(
        f"wrote {summary.path}: {summary.frames} frames {summary.width}x{summary.height}, "
        f"{summary.seconds:.2f} s at {summary.fps:g} fps ({summary.frames / max(summary.render_s, 1e-9):.1f} frames/s "
        f"rendered with MUJOCO_GL={backend})"
    )
    if layout is not None:
        typer.echo(f"archive entry {chosen.index} (generation {chosen.generation}), seed {episode_seed}, "
                   f"{layout[0]}x{layout[1]} tiles:")
        for t in summary.tiles:
            r = t.recording
            typer.echo(f"  {t.name}: {r.distance:.1f} m in {r.steps} control steps ({tiles.ending(r.reason)}), "
                       f"return {r.total_return:.2f}")
        return
    rec = summary.recording
    ended = "ran to the time limit" if rec.reason == "time_limit" else f"ended: {rec.reason}"
    typer.echo(
        f"archive entry {chosen.index} (generation {chosen.generation}) on {data[0].name}, seed {episode_seed}: "
        f"return {rec.total_return:.2f} over {rec.steps} control steps, {rec.distance:.1f} m ({ended})"
    )


def _terrains(tiles, terrain: list[str] | None, suite: str | None, grid: str | None):
    """The terrain specs to render and the grid ``(cols, rows)`` (None: one plain video)."""
    from coevo.errors import ArgumentError

    layout = tiles.parse_grid(grid) if grid is not None else None
    if suite is not None:
        from coevo.evaluation.cache import suite_terrains
        from coevo.viz.report import spread

        if terrain:
            raise ArgumentError("suite", "and --terrain are alternatives: give one of them")
        layout = layout or (3, 3)
        return spread(suite_terrains(suite), layout[0] * layout[1]), layout
    specs = list(terrain or ["flat"])
    if layout is None and len(specs) > 1:
        layout = tiles.fit_grid(len(specs))
    if layout is not None and len(specs) > layout[0] * layout[1]:
        raise ArgumentError("grid", f"{layout[0]}x{layout[1]} holds {layout[0] * layout[1]} tiles, "
                                    f"not {len(specs)} terrains")
    return specs, layout


def _progress(run, quiet: bool):
    """``run(on_frame)`` with the frames' progress (``coevo.cli.progress``; None when quiet)."""
    if quiet:
        return run(None)
    from coevo.cli.progress import Steps

    with Steps("render") as show:
        tick = show.callback()
        return run(lambda done, total: tick("frames", done, total))
