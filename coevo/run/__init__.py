"""The run loop and its files: one training run, generation by generation.

- ``trainer``: the runner (``Trainer``): evaluator, writer, overlap, checkpoints,
  resume; ``algorithm``: one generation's plan, learn and finish;
  ``generation``: what a generation works with;
- ``archive``: the generalist archive and its improvement rule; ``partition``:
  environment partitioning; ``restart``: restarts of the search; ``budget``: what ends a run; ``schedules``: which
  environment a generation trains on; ``seeding``: the run's seed tree;
  ``normalisation``: observation statistics;
- ``rundir``: a run directory's file names and guards; ``checkpoint``: the
  checkpoint file; ``writer``: run files written beside the loop;
  ``provenance``: what made a run and the plugins it needs; ``load``: a saved
  run's config and archive entry;
- ``sweep``: many runs (arms × seeds) from one file.
"""
