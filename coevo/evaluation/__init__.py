"""Evaluating bodies and brains in the simulator.

- ``rollout`` (``rollout.py``): one episode of the real Gymnasium environment
  ``coevo/TerrainAnt-v0`` driven by the controller, the reference evaluation
  path; returns an ``EpisodeResult``.
- ``contract`` (``contract.py``): what every backend shares: ``Job``,
  ``EpisodeResult``, the ``Evaluator`` protocol, the worker count and retry policy.
- ``backends`` (``backends.py``): the registry of backends (``make_evaluator``):
  ``process`` (``pool.py``: the reference path on worker processes), ``batch``
  (``batch_pool.py`` and ``batch_worker.py``: ``mujoco.batch`` on worker processes),
  ``batch-threads`` (``batch.py``, with ``batch_models.py``, ``batch_episodes.py``
  and the compiled bookkeeping ``kernel.py``), ``ray`` (``ray_backend.py``).
- ``suite`` (``suite.py``): scores over a terrain suite; ``cache.py``: the same for
  ``report`` and ``compare``, cached on disk; ``ensemble.py``: a partitioned run's
  generalists scored per terrain by the best of them (``--entry ensemble``).
- ``statistics`` (``statistics.py``): ``compare``'s bootstrap interval, rank test and
  Holm's correction over a sweep's seeds.

Nothing heavy is imported here: ``from coevo.evaluation.rollout import rollout``.
"""
