"""``coevo render-terrain SPEC --out FILE.png``: a picture of a terrain."""

from __future__ import annotations

from pathlib import Path

import typer


def render_terrain(
    spec: str = typer.Argument(
        ...,
        help="Terrain spec, e.g. flat, rough:block_size=2,floor_height=0.4 or "
        "hills:scale=10,floor_height=2.4,seed=3.",
    ),
    out: Path = typer.Option(..., "--out", help="PNG file to write (folders are created)."),
) -> None:
    """Draw a terrain: the whole field from above, the spawn area from above and in 3-D."""
    from coevo.terrains import make_terrain

    if out.suffix.lower() != ".png":
        typer.echo(f"error: --out {out}: the picture is a PNG; the file must end in .png", err=True)
        raise typer.Exit(2)
    try:
        data = make_terrain(spec)
    except ValueError as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(2) from None

    from coevo.terrains.render import render_terrain_png

    try:
        render_terrain_png(data, out)
    except OSError as e:
        typer.echo(f"error: cannot write {out}: {e.strerror or e}", err=True)
        raise typer.Exit(1) from None
    typer.echo(f"wrote {out} ({data.name})")
