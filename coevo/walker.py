"""A trained walker from Python: load an archive entry, replay it, step it yourself.

::

    import coevo
    walker = coevo.load_walker("docs/learning/walker1000-s0")      # the generalist
    ep = walker.rollout("rough:block_size=2,floor_height=0.4")     # coevo evaluate's episode
    print(ep.distance, ep.steps, ep.reason, ep.score)

`Walker.rollout` runs the episode ``coevo evaluate`` runs for the same terrain, episode
length and reset seed (by default the run's validation length and ``evaluate``'s first
seed), on the Gymnasium reference path (``coevo.evaluation.rollout``), which every
backend reproduces bit for bit: the same distance, steps, end reason and score.
`Walker.make_env` and `Walker.act` are the environment with the walker's body and its
controller, for a loop of one's own (``docs/api.md``).

The weights an archive entry holds have the observation normalisation it ran with
folded in (``coevo.run.normalisation.fold``), so `act` takes the environment's raw
observations; ``obs_mean`` and ``obs_std`` are kept for reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coevo.errors import ArgumentError


@dataclass(frozen=True)
class Episode:
    """One episode of a walker: ``distance`` (m, torso x at the end − after the reset;
    NaN if the body was not simulated), ``steps`` (control steps), ``reason`` (how it
    ended: ``time_limit``, ``stalled``, ``flipped``, ...), ``score`` (the return less
    the entry's penalty, as ``coevo evaluate`` scores it) and ``total_return``."""

    terrain: str
    distance: float
    steps: int
    reason: str
    score: float
    total_return: float
    seed: int


@dataclass(frozen=True)
class Walker:
    """An archive entry with what it needs to walk (`load_walker` makes one).

    Attributes:
        morphology: ``(16,)`` leg parameters in ``param_names`` order, m (as simulated).
        weights: ``(728,)`` controller parameters (``coevo.body.controller`` layout), the
            observation normalisation folded in.
        obs_mean, obs_std: ``(27,)`` each, the normalisation it ran with (None: off).
        settings: the run's reward and termination settings (``config.env.settings()``;
            ``env_kwargs``: the same as ``coevo/TerrainAnt-v0`` keywords).
        steps: the run's validation episode length, control steps (the default).
        seed: the reset seed ``coevo evaluate`` uses first (the default).
        penalty: the entry's constraint penalty (its score is return − penalty).
        score: the generalist score g it entered the archive with.
    """

    morphology: np.ndarray
    weights: np.ndarray
    param_names: tuple[str, ...]
    obs_mean: np.ndarray | None
    obs_std: np.ndarray | None
    settings: Any  # coevo.body.ant_settings.AntSettings
    steps: int
    seed: int
    penalty: float
    score: float
    entry: int
    generation: int
    run_dir: Path
    config: Any = field(repr=False)  # coevo.config.RunConfig of the run

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The run's settings as ``coevo/TerrainAnt-v0`` keywords (``AntSettings`` fields)."""
        return self.settings.model_dump()

    @property
    def body(self) -> dict[str, float]:
        """The morphology by parameter name, m."""
        return {n: float(v) for n, v in zip(self.param_names, self.morphology)}

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The controller's action ``(8,)`` in [-1, 1] for one raw observation ``(27,)``."""
        from coevo.body import controller

        return controller.forward_unpacked(self._brain, np.asarray(obs, dtype=np.float64)[None])[0]

    @property
    def _brain(self):
        from coevo.body import controller

        return controller.unpack(self.weights)

    def make_env(self, terrain: Any, steps: int | None = None):
        """The Gymnasium environment ``coevo/TerrainAnt-v0`` with this walker's body on
        ``terrain`` (a spec string, config or ``TerrainData``) and the run's env
        settings, truncated after ``steps`` control steps (None: `steps`). Reset it
        with ``seed=walker.seed`` for ``coevo evaluate``'s episode."""
        import gymnasium

        import coevo  # noqa: F401  (registers the environment)
        from coevo.evaluation.rollout import ENV_ID

        return gymnasium.make(ENV_ID, morphology=self.body, terrain=terrain,
                              max_episode_steps=self._steps(steps), settings=self.settings)

    def rollout(self, terrain: Any, steps: int | None = None, seed: int | None = None) -> Episode:
        """One episode on ``terrain``: ``coevo evaluate``'s for the same terrain, ``steps``
        (None: the run's validation length) and reset ``seed`` (None: evaluate's first)."""
        from coevo.evaluation.rollout import rollout
        from coevo.terrains import make_terrain

        name = make_terrain(terrain).name
        seed = self.seed if seed is None else int(seed)
        r = rollout(self.morphology, self.weights, name, seed=seed, env_kwargs=self.settings,
                    max_steps=self._steps(steps))
        total = float(r.total_return)
        return Episode(name, float(r.distance) if r.steps else float("nan"), int(r.steps), r.reason,
                       total - self.penalty, total, seed)

    def _steps(self, steps: int | None) -> int:
        if steps is None:
            return self.steps
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not 1 <= steps <= 1_000_000:
            raise ArgumentError("steps", f"must be an integer in 1..1000000 or None (got {steps!r})")
        return int(steps)


def load_walker(path: str | Path, entry: str | int = "last") -> Walker:
    """The walker of an archive entry: ``path`` is a run directory or its
    ``archive.json``; ``entry`` is ``last`` (the generalist), ``best`` or an index.

    Raises ValueError (one line) for a path that is not a run, an empty archive or a
    bad entry, and when the run needs a plugin that is not installed."""
    from coevo.evaluation.cache import episode_seeds
    from coevo.run.load import load_run

    run = load_run(Path(path), entry, what="path")
    e, cfg = run.entry, run.config
    return Walker(
        morphology=np.array(e.morphology, dtype=np.float64),
        weights=np.array(e.weights, dtype=np.float64),
        param_names=tuple(run.param_names),
        obs_mean=None if e.obs_mean is None else np.array(e.obs_mean),
        obs_std=None if e.obs_std is None else np.array(e.obs_std),
        settings=cfg.env.settings(),
        steps=cfg.validation_episode_steps,
        seed=episode_seeds(cfg.seed, 1)[0],
        penalty=float(e.penalty),
        score=float(e.score),
        entry=int(e.index),
        generation=int(e.generation),
        run_dir=run.run_dir,
        config=cfg,
    )
