"""``coevo evaluate``: score an archive entry per environment, on suites or terrains."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from coevo.cli._errors import fail, local_workers, require_mujoco, user_errors


def evaluate(
    archive: Path = typer.Option(..., "--archive", "-a", help="A run directory or its archive.json."),
    entry: str = typer.Option("last", "--entry", help="last (the generalist), best, an entry index, or ensemble (a partitioned run: per terrain the best of its partition generalists)."),
    suite: list[str] = typer.Option([], "--suite", help="Built-in suite: train (interpolation), test (extrapolation). Repeatable."),
    terrain: list[str] = typer.Option([], "--terrain", "-t", help="A terrain spec, e.g. rough:block_size=2,floor_height=0.4. Repeatable."),
    episodes: int = typer.Option(1, "--episodes", "-n", help="Episodes per environment (different reset seeds)."),
    steps: int = typer.Option(0, "--steps", help="Control steps per episode (0: the run's validation episode length; the study's yardstick is 1000)."),
    workers: int = typer.Option(0, "--workers", "-w", help="Worker processes of the batched evaluator (0: one per core). Results do not depend on it."),
    fmt: str = typer.Option("table", "--format", "-f", help="table (fits the terminal), markdown, csv or json."),
    as_json: bool = typer.Option(False, "--json", help="The same as --format json."),
) -> None:
    """Scores per environment, mean and std; interpolation vs extrapolation when both suites are given."""
    require_mujoco()
    if episodes < 1:
        raise fail(f"--episodes must be >= 1 (got {episodes})")
    workers = local_workers(workers)
    if not 0 <= steps <= 1_000_000:
        raise fail(f"--steps must be 0 (the run's) or 1..1000000 (got {steps})")
    with user_errors():
        from coevo.cli.tables import check_format

        fmt = check_format(fmt, as_json)
    with user_errors():
        import numpy as np

        from coevo.cli.progress import Steps
        from coevo.evaluation.backends import make_evaluator
        from coevo.evaluation.cache import episode_seeds
        from coevo.evaluation.ensemble import ENSEMBLE, score_ensemble
        from coevo.evaluation.suite import summarise
        from coevo.terrains import SUITES, canonical_spec, get_suite
        from coevo.run.load import load_run
        from coevo.terrains import terrain_list

        run = load_run(archive, entry, what="--archive", ensemble=True)
        chosen, names, cfg, members = run.entry, run.param_names, run.config, run.members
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
            results, picks = {}, {}
            with Steps("evaluate") as show:
                for g, ts in groups.items():
                    tick, chunk, results[g], picks[g] = show.callback(), 4 * ev.threads, [], []
                    for k in range(0, len(ts), chunk):  # a few terrains a map, to show progress; each episode is its job's
                        tick(g, k, len(ts))
                        for s, m in score_ensemble(members, ts[k : k + chunk], settings=cfg.env.settings(),
                                                   episode_steps=steps or cfg.validation_episode_steps, seeds=seeds,
                                                   evaluator=ev):  # one member: its own scores
                            results[g].append(s)
                            picks[g].append(m)
                    tick(g, len(ts), len(ts))
        finally:
            ev.close()
    summary = {g: summarise(r) for g, r in results.items()}
    from coevo.run.provenance import read_provenance

    with user_errors():  # a provenance.json that is not records: one line
        made = read_provenance(run.run_dir)
    doc = {
        "archive": str(archive),
        "made_with": made[0]["versions"] if made else None,  # the run's start (provenance.json)
        "entry": _entry_doc(chosen, names),
        "episodes": episodes,
        "steps": steps or cfg.validation_episode_steps,
        "groups": {g: {"summary": summary[g], "scores": [s.to_json() for s in r]} for g, r in results.items()},
    }
    if entry == ENSEMBLE:
        from coevo.evaluation.ensemble import ensemble_label

        doc["entry"] = {"reading": ensemble_label(members), "members": [_entry_doc(e, names) for e in members]}
        for g in results:
            for row, m in zip(doc["groups"][g]["scores"], picks[g]):
                row["member"] = m
    if "train" in summary and "test" in summary:
        doc["interpolation"] = summary["train"]["mean"]
        doc["extrapolation"] = summary["test"]["mean"]
    if fmt == "json":
        typer.echo(json.dumps(doc, indent=1, allow_nan=True))
        return
    _print(doc, results, summary, fmt, picks if entry == ENSEMBLE else None)


def _entry_doc(e, names: list[str]) -> dict:
    return {"index": e.index, "generation": e.generation, "score": e.score, "phase": e.phase,
            "morphology": dict(zip(names, map(float, e.morphology)))}


def _print(doc: dict, results: dict, summary: dict, fmt: str, picks: dict | None = None) -> None:
    from collections import Counter

    import numpy as np

    from coevo.cli.tables import Table, print_tables, terrain_labels, write_csv
    from coevo.evaluation.suite import WALKS_M

    def ended(s) -> str:
        return ", ".join(f"{k}×{v}" if v > 1 else k for k, v in Counter(s.reasons).items())

    ens = picks is not None  # an ensemble: each terrain's row is its best member's, named in an entry column
    if fmt == "csv":
        write_csv(["group", "terrain", *["entry"] * ens, "score", "std_over_episodes", "distance_m", "speed_m_s",
                   "ended"],
                  [[g, s.terrain, *[m] * ens, s.score, float(np.std(s.returns)), s.distance, s.speed, ended(s)]
                   for g, r in results.items() for s, m in zip(r, picks[g] if ens else [None] * len(r))])
        return
    e = doc["entry"]
    what = e["reading"] if ens else \
        f"archive entry {e['index']} (generation {e['generation']}, training score g = {e['score']:.2f})"
    lines = [f"{what}, {doc['episodes']} episode(s) of {doc['steps']} control steps per environment"]
    if doc["made_with"]:
        lines.append("run made with " + ", ".join(f"{k} {v}" for k, v in doc["made_with"].items() if v))
    tables, many = [], doc["episodes"] > 1
    for g, r in results.items():
        sm = summary[g]
        labels, legend = terrain_labels([s.terrain for s in r])
        t = Table(g + " (ensemble)" * ens, ["terrain", *["entry"] * ens, "score", *["std"] * many, "distance m",
                                           "speed m/s", "ended"])
        t.rows = [[labels[s.terrain], *[str(m)] * ens, f"{s.score:.2f}", *[f"{np.std(s.returns):.2f}"] * many,
                   f"{s.distance:.1f}", f"{s.speed:.2f}", ended(s)]
                  for s, m in zip(r, picks[g] if ens else [None] * len(r))]
        t.notes = [*legend, f"{g}: score mean {sm['mean']:.2f}, std {sm['std']:.2f} over {sm['n']} environment(s); "
                   f"distance median {sm['median_distance']:.1f} m, mean {sm['mean_distance']:.1f} m, >= {WALKS_M:g} m "
                   f"on {sm['walks']:.0%}; ended: " + ", ".join(f"{k} {v}" for k, v in sm["reasons"].items())]
        tables.append(t)
    if ens:
        tables[-1].notes.append("entry: the partition generalist (archive entry) with the best score on the terrain")
    if many:
        tables[-1].notes.append("std: of the returns over the episodes")
    if "interpolation" in doc:
        tables[-1].notes.append(f"interpolation (train) {doc['interpolation']:.2f}   "
                                f"extrapolation (test) {doc['extrapolation']:.2f}")
    print_tables(tables, fmt, lines)
