"""``coevo.train``: a training run from Python, as ``coevo train`` runs it.

::

    import coevo
    run_dir = coevo.train("examples/quickstart.toml", out="runs/mine", workers=2,
                          overrides=["budget.generations=10"])
    walker = coevo.load_walker(run_dir)

The run directory is the command's: the same guards (a new or empty ``out``, one
writer at a time), config, checkpoints, archive, metrics and provenance, so
``coevo evaluate``, ``compare``, ``report`` and ``train --resume`` take it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping


def train(
    config: str | Path | Mapping[str, Any] | Any | None = None,
    *,
    out: str | Path,
    workers: int = 0,
    backend: str = "batch",
    address: str | None = None,
    overrides: list[str] | None = None,
    on_generation: Callable[[Any, dict], None] | None = None,
) -> Path:
    """Run a training to its budget and return its run directory.

    Args:
        config: a TOML/YAML file, a mapping like one (every key optional), a
            ``coevo.config.RunConfig``, or None for the built-in quickstart.
        out: the run directory: new, empty, or a start that never checkpointed.
        workers: processes, threads or Ray actors of ``backend`` (0: one per core);
            results do not depend on it (nor on ``backend``).
        backend: ``batch``, ``batch-threads``, ``process`` or ``ray``.
        address: with ``ray``, the cluster to join (None: a local Ray instance).
        overrides: ``section.key=value`` strings, as ``--set`` takes them.
        on_generation: called as ``on_generation(trainer, record)`` after each
            generation (``record`` is its ``metrics.jsonl`` line).

    Raises:
        ConfigError (a ValueError): a bad config, one line naming the field.
        ValueError, FileExistsError: a bad ``out`` or argument, one line.
    """
    from coevo.config import RunConfig, load_config
    from coevo.evaluation.backends import make_evaluator
    from coevo.body.ant_model import check_smallest_body_builds
    from coevo.plugins import load_plugins
    from coevo.run.provenance import record_provenance
    from coevo.run.rundir import RunLock, check_new_run_dir
    from coevo.run.trainer import Trainer

    load_plugins()
    if isinstance(config, RunConfig):
        cfg = load_config(base=config.model_dump(mode="json"), overrides=overrides)
    elif isinstance(config, Mapping):
        cfg = load_config(base=dict(config), overrides=overrides)
    else:
        cfg = load_config(None if config is None else Path(config), overrides)
    run_dir = Path(out)
    check_new_run_dir(run_dir, "out")
    check_smallest_body_builds(cfg.morphology, cfg.encoder.kind)
    evaluator = make_evaluator(backend, workers, address)
    try:
        with RunLock(run_dir):
            trainer = Trainer(cfg, run_dir, evaluator=evaluator)
            trainer.start()
            record_provenance(run_dir)
            trainer.run(on_generation)
    finally:
        evaluator.close()
    return run_dir
