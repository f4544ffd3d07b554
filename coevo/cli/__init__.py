"""The ``coevo`` command line. Each command lives in its own module and imports
its heavy dependencies (MuJoCo, matplotlib, Ray) inside the command, so that
``coevo --help`` and ``coevo list-strategies`` stay fast."""

from __future__ import annotations

import typer

from coevo import __version__

app = typer.Typer(
    name="coevo",
    help="Co-evolve a generalist body and brain for the MuJoCo Ant.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # click's plain help: flags without Typer's <bool> metavar, whole at 80 columns
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"coevo {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Co-evolve a generalist body and brain for the MuJoCo Ant."""


def main() -> None:
    app()


def _commands() -> None:
    from coevo.cli import compare, evaluate, list_strategies, render, render_terrain, report, sweep, train

    app.command("train")(train.train)
    app.command("evaluate")(evaluate.evaluate)
    app.command("compare")(compare.compare)
    app.command("list-strategies")(list_strategies.list_strategies)
    app.command("render-terrain")(render_terrain.render_terrain)
    app.command("render")(render.render)
    app.command("report")(report.report)
    app.command("sweep")(sweep.sweep)


_commands()
