"""``coevo compare``: several runs side by side on the train (interpolation) and test
(extrapolation) suites."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import typer

from coevo.cli._errors import fail, local_workers, require_mujoco, user_errors

CACHE_NAME = "evaluation-{suite}.json"
ENSEMBLE_CACHE_NAME = "evaluation-{suite}-ensemble.json"
"""Where ``--entry ensemble``'s scores are cached: apart from one entry's, never overwriting them."""


def run_summary(run_dir: Path, suites: list[str], *, entry: str, episodes: int, workers: int, evaluate: bool,
                steps: int = 0, progress=None) -> dict:
    """One run's row: the generalist's scores per suite (evaluated once, cached in the
    run directory as ``evaluation-<suite>.json``) and what the run spent."""
    from coevo.evaluation.suite import TerrainScore, summarise
    from coevo.run.load import load_run
    from coevo.run.rundir import METRICS_FILE
    from coevo.evaluation.cache import episode_seeds, evaluate_terrains, suite_terrains

    from coevo.evaluation.ensemble import ENSEMBLE, ensemble_label

    run = load_run(run_dir, entry, ensemble=True)
    arch, chosen, rdir, cfg = run.archive, run.entry, run.run_dir, run.config
    cache_name = CACHE_NAME
    chosen_doc = {"index": chosen.index, "generation": chosen.generation, "score": chosen.score}
    if entry == ENSEMBLE:  # the list of partition generalists: evaluate_terrains scores each terrain by the best
        chosen, cache_name = run.members, ENSEMBLE_CACHE_NAME
        chosen_doc = {"reading": ensemble_label(chosen),
                      "members": [{"index": e.index, "generation": e.generation, "score": e.score, "phase": e.phase}
                                  for e in chosen]}
    from coevo.run.provenance import read_provenance
    from coevo.run.rundir import read_metrics

    from coevo.run.budget import spent_by

    done = spent_by(read_metrics(rdir) if (rdir / METRICS_FILE).is_file() else [])  # a cut last line is skipped
    spent = {"generations": done.generation, "evaluations": done.evaluations, "env_steps": done.env_steps}
    made = read_provenance(rdir)
    row = {
        "run": str(run_dir),
        "made_with": made[0]["versions"] if made else None,
        "optimizer": cfg.optimizer.kind,
        "encoder": cfg.encoder.kind,
        "constraints": cfg.constraints.kind,
        "schedule": cfg.training.schedule,
        "seed": cfg.seed,
        "entry": chosen_doc,
        "partitions": len(arch.partitions),
        **spent,
        "suites": {},
    }
    seeds = episode_seeds(cfg.seed, episodes)
    for suite in suites:
        terrains = suite_terrains(suite)
        scores = evaluate_terrains(
            chosen, terrains if evaluate else [], settings=cfg.env.settings(), episode_steps=steps or cfg.validation_episode_steps,
            seeds=seeds, workers=workers, cache_path=rdir / cache_name.format(suite=suite), progress=progress,
        )
        missing = sum(t not in scores for t in terrains)
        if missing:
            row.setdefault("blanks", {})[suite] = _why_blank(
                rdir / cache_name.format(suite=suite), chosen, cfg.env.settings(),
                steps or cfg.validation_episode_steps, seeds, missing)
        have = [TerrainScore(t, scores[t]["returns"], scores[t]["score"], scores[t]["distances"], scores[t]["steps"],
                             scores[t]["reasons"]) for t in terrains if t in scores]
        row["suites"][suite] = summarise(have) if have else {"mean": float("nan"), "std": float("nan"), "n": 0, "by_type": {}}
        row["suites"][suite]["missing"] = len(terrains) - len(have)
        row.setdefault("_distances", {})[suite] = {s.terrain: s.distance for s in have}  # the plot's; not in the JSON
    return row


def _why_blank(path: Path, entry, settings: Any, steps: int, seeds: list[int], missing: int) -> str:
    """Why a suite's cache lacks terrains: missing, made for another entry or settings, or partial."""
    import json as _json

    from coevo.evaluation.cache import cache_key, digest_of

    if not path.is_file():
        return f"no {path.name}"
    key = cache_key(digest_of(entry), settings, steps, seeds)
    try:
        old = _json.loads(path.read_text()).get("key", {})
    except (OSError, ValueError, AttributeError):
        return f"{path.name} is unreadable"
    what = {"entry": "another archive entry" + " or ensemble" * isinstance(entry, list),
            "episode_steps": "another episode length (--steps)", "seeds": "other episodes (--episodes)", "env_kwargs": "other env settings", "grid": "another terrain grid"}
    differs = [w for k, w in what.items() if old.get(k) != key[k]]
    if differs:
        return f"{path.name} is stale (made for {', '.join(differs)})"
    return f"{path.name} lacks {missing} terrain(s)"


def compare(
    runs: list[Path] = typer.Argument(..., help="Run directories (or their archive.json files)."),
    suite: list[str] = typer.Option([], "--suite", help="train (interpolation) and/or test (extrapolation); default both."),
    entry: str = typer.Option("last", "--entry", help="Which archive entry of each run: last (the generalist), best, N, or ensemble (a partitioned run: per terrain the best of its partition generalists)."),
    episodes: int = typer.Option(1, "--episodes", "-n", help="Episodes per environment."),
    steps: int = typer.Option(0, "--steps", help="Control steps per episode (0: each run's validation episode length; the study's yardstick is 1000)."),
    workers: int = typer.Option(0, "--workers", "-w", help="Worker processes of the batched evaluator (0: one per core). Results do not depend on it."),
    no_evaluate: bool = typer.Option(False, "--no-evaluate", help="Only use cached evaluations."),
    fmt: str = typer.Option("table", "--format", "-f", help="table (fits the terminal), markdown, csv or json."),
    as_json: bool = typer.Option(False, "--json", help="The same as --format json."),
    reference: Optional[str] = typer.Option(None, "--reference", help="A sweep's arm the others are tested against (default: its first)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Also draw the median distance over seeds per terrain and arm: a .png, .svg or .pdf file."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Interpolation and extrapolation means and std, per terrain type, and what each run spent."""
    require_mujoco()
    if episodes < 1:
        raise fail(f"--episodes must be >= 1 (got {episodes})")
    if not 0 <= steps <= 1_000_000:
        raise fail(f"--steps must be 0 (each run's) or 1..1000000 (got {steps})")
    workers = local_workers(workers)  # refused below 0 even when every score is cached
    suites = list(suite) or ["train", "test"]
    with user_errors():
        from coevo.cli.compare_tables import print_comparison
        from coevo.cli.progress import Steps
        from coevo.cli.tables import check_format
        from coevo.terrains import SUITES

        fmt = check_format(fmt, as_json)
        if plot is not None:
            _check_plot(plot)
        for s in suites:
            if s not in SUITES:
                raise ValueError(f"--suite {s!r}: unknown; known: {', '.join(SUITES.names())}")
        from coevo.cli.compare_arms import METHODS, arm_statistics, check_reference, group_arms

        expanded = _expand_sweeps(runs, entry)
        arms = {a: None for _, a, _ in expanded if a is not None}
        reference = check_reference(arms, reference)  # before any evaluation
        rows = []
        with Steps("compare", quiet=quiet) as show:
            for r, _, e in expanded:
                rows.append(run_summary(r, suites, entry=e, episodes=episodes, workers=workers,
                                        evaluate=not no_evaluate, steps=steps,
                                        progress=show.callback(f"{Path(r).name}")))
    for row, (_, arm, _) in zip(rows, expanded):
        row["arm"] = arm
    arms = group_arms(rows, suites)
    if arms:
        arm_statistics(rows, arms, suites, reference)
    if plot is not None:
        from coevo.cli.compare_arms import plot_panels
        from coevo.cli.compare_tables import LABEL, run_names
        from coevo.viz.arms_plot import save_arms_figure

        panels = plot_panels(rows, suites, run_names(rows), LABEL)
        with user_errors():
            save_arms_figure(panels, plot)
        typer.echo(f"plot: {plot} ({len(panels[0].arms)} arms x " +
                   ", ".join(f"{len(p.terrains)} {s} terrains" for p, s in zip(panels, suites)) + ")", err=True)
    if fmt == "json":
        stats = {"statistics": {"reference": reference, **METHODS}} if arms else {}
        runs_doc = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
        doc = {"suites": suites, "runs": runs_doc, **({"arms": arms} if arms else {}), **stats}
        typer.echo(json.dumps(_json_safe(doc), indent=1, allow_nan=False))  # NaN is not JSON: null
        return
    again = [f"--steps {steps}"] * bool(steps) + [f"--episodes {episodes}"] * (episodes != 1)
    print_comparison(rows, arms, suites, fmt, again=" ".join(again), reference=reference, entry=entry)


def _check_plot(path: Path) -> None:
    """``--plot``: a file name ending in one of the figure formats, in a writable folder (ValueError)."""
    from coevo.cli._errors import writable_dir
    from coevo.viz.style import FIGURE_FORMATS

    if path.suffix.lower().lstrip(".") not in FIGURE_FORMATS:
        raise ValueError(f"--plot {path}: the file's extension must be one of "
                         f"{', '.join('.' + f for f in FIGURE_FORMATS)} (got {path.suffix or 'none'})")
    if path.is_dir():
        raise ValueError(f"--plot {path}: a directory, not a file")
    writable_dir(path.parent, f"--plot {path}")


def _json_safe(value):
    """``value`` with every non-finite float (a suite with no score: NaN) as None."""
    import math

    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _expand_sweeps(paths: list[Path], entry: str) -> list[tuple[Path, str | None, str]]:
    """Each path as given, or a sweep directory's runs that exist, with their arm, and
    the entry each is read at. ``--entry ensemble`` on a sweep reads each run of an arm
    that partitions both ways: its generalist in the arm, and its ensemble in the arm
    ``<arm> ensemble``; runs of other arms, their generalist (``last``)."""
    from coevo.evaluation.ensemble import ENSEMBLE
    from coevo.run.load import load_run_config
    from coevo.run.rundir import CONFIG_FILE
    from coevo.run.sweep import read_plan

    out: list[tuple[Path, str | None, str]] = []
    for p in paths:
        doc = read_plan(p) if Path(p).is_dir() else None
        if doc is None:
            out.append((Path(p), None, entry))
            continue
        runs = [(Path(p) / r["name"], r["arm"]) for r in doc["runs"] if (Path(p) / r["name"] / CONFIG_FILE).is_file()]
        if not runs:
            raise ValueError(f"{p}: a sweep directory with no run started yet")
        for run, arm in runs:
            if entry != ENSEMBLE:
                out.append((run, arm, entry))
                continue
            out.append((run, arm, "last"))
            if load_run_config(run).training.partition.enabled:
                out.append((run, f"{arm} {ENSEMBLE}", ENSEMBLE))
    return out
