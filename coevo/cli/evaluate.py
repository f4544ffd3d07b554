"""``coevo evaluate``: score an archive entry per environment, on suites or terrains."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from coevo.cli._errors import fail, local_workers, require_mujoco, user_errors


def evaluate(
    archive: Path = typer.Option(..., "--archive", "-a", help="A run directory or its archive.json."),
    entry: str = typer.Option("last", "--entry", help="last (the generalist), best, or an entry index."),
    suite: list[str] = typer.Option([], "--suite", help="Built-in suite: train (interpolation), test (extrapolation). Repeatable."),
    terrain: list[str] = typer.Option([], "--terrain", "-t", help="A terrain spec, e.g. rough:block_size=2,floor_height=0.4. Repeatable."),
    episodes: int = typer.Option(1, "--episodes", "-n", help="Episodes per environment (different reset seeds)."),
    steps: int = typer.Option(0, "--steps", help="Control steps per episode (0: the run's validation episode length; the study's yardstick is 1000)."),
    workers: int = typer.Option(0, "--workers", "-w", help="Worker processes of the batched evaluator (0: one per core). Results do not depend on it."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON document instead of tables."),
) -> None:
    """Scores per environment, mean and std; interpolation vs extrapolation when both suites are given."""
    require_mujoco()
    if episodes < 1:
        raise fail(f"--episodes must be >= 1 (got {episodes})")
    workers = local_workers(workers)
    if not 0 <= steps <= 1_000_000:
        raise fail(f"--steps must be 0 (the run's) or 1..1000000 (got {steps})")
    with user_errors():
        import numpy as np

        from coevo.evaluation.backends import make_evaluator
        from coevo.evaluation.cache import episode_seeds
        from coevo.evaluation.suite import score_entry, summarise
        from coevo.terrains import SUITES, canonical_spec, get_suite
        from coevo.rundir import load_run
        from coevo.terrains import terrain_list

        run = load_run(archive, entry, what="--archive")
        chosen, names, cfg = run.entry, run.param_names, run.config
        groups: dict[str, list[str]] = {}
        for s in suite:
            if s not in SUITES:
                raise ValueError(f"--suite {s!r}: unknown; known: {', '.join(SUITES.names())}")
            groups[s] = [canonical_spec(t) for t in get_suite(s)]
        if terrain:
            groups["terrains"] = [canonical_spec(t) for t in terrain]  # checked, not generated: a worker builds each
        if not groups:
            groups["training"] = terrain_list(cfg.training.suite, cfg.training.terrains)
        seeds = episode_seeds(cfg.seed, episodes)
        ev = make_evaluator("batch", workers)  # the same results as the trainer's evaluation, on every backend
        try:
            results = {
                g: score_entry(
                    chosen.morphology, chosen.weights, ts, env_kwargs=cfg.env.env_kwargs(),
                    episode_steps=steps or cfg.validation_episode_steps, seeds=seeds, penalty=chosen.penalty, evaluator=ev,
                )
                for g, ts in groups.items()
            }
        finally:
            ev.close()
    summary = {g: summarise(r) for g, r in results.items()}
    from coevo.rundir import read_provenance

    with user_errors():  # a provenance.json that is not records: one line
        made = read_provenance(run.run_dir)
    doc = {
        "archive": str(archive),
        "made_with": made[0]["versions"] if made else None,  # the run's start (provenance.json)
        "entry": {"index": chosen.index, "generation": chosen.generation, "score": chosen.score, "phase": chosen.phase,
                  "morphology": dict(zip(names, map(float, chosen.morphology)))},
        "episodes": episodes,
        "steps": steps or cfg.validation_episode_steps,
        "groups": {g: {"summary": summary[g], "scores": [s.to_json() for s in r]} for g, r in results.items()},
    }
    if "train" in summary and "test" in summary:
        doc["interpolation"] = summary["train"]["mean"]
        doc["extrapolation"] = summary["test"]["mean"]
    if as_json:
        typer.echo(json.dumps(doc, indent=1, allow_nan=True))
        return
    from collections import Counter

    from rich.console import Console
    from rich.table import Table

    from coevo.evaluation.suite import WALKS_M

    c = Console()
    c.print(f"archive entry {chosen.index} (generation {chosen.generation}, training score g = {chosen.score:.2f})")
    if doc["made_with"]:
        c.print("run made with " + ", ".join(f"{k} {v}" for k, v in doc["made_with"].items() if v))
    for g, r in results.items():
        t = Table("terrain", "score", "std over episodes", "distance (m)", "speed (m/s)", "ended", title=f"{g}")
        for s in r:
            ended = ", ".join(f"{k}×{v}" if v > 1 else k for k, v in Counter(s.reasons).items())
            t.add_row(s.terrain, f"{s.score:.2f}", f"{np.std(s.returns):.2f}", f"{s.distance:.1f}", f"{s.speed:.2f}", ended)
        c.print(t)
        sm = summary[g]
        c.print(f"{g}: mean {sm['mean']:.2f}  std {sm['std']:.2f}  over {sm['n']} environment(s); distance median "
                f"{sm['median_distance']:.1f} m, mean {sm['mean_distance']:.1f} m, ≥ {WALKS_M:g} m on "
                f"{sm['walks']:.0%}; ended: " + ", ".join(f"{k} {v}" for k, v in sm["reasons"].items()))
    if "interpolation" in doc:
        c.print(f"[bold]interpolation (train) {doc['interpolation']:.2f}   extrapolation (test) {doc['extrapolation']:.2f}[/bold]")
