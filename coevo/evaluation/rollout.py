"""One episode of ``coevo/TerrainAnt-v0`` driven by the controller: the reference
evaluation path (a trainer calls it in worker processes; a batched evaluator must
reproduce its results).

The episode is the registered Gymnasium environment made with
``gymnasium.make`` (``TimeLimit`` at ``max_steps``), reset with ``seed``, and
stepped with ``coevo.body.controller`` actions (float64) until it terminates or is
truncated. Rewards and reward terms are summed in step order in Python floats
(float64).

A physics blow-up never raises: the episode ends with reason ``"non_finite"``,
``total_return`` and ``reward_terms`` are those accumulated over the steps before
the blow-up (the environment reports 0 for the blow-up step), ``steps`` counts
the blow-up step, and ``final_x`` is the torso's x after the last finite step.

Bad arguments (a non-physical morphology, an unknown terrain, wrong weight shape)
raise ValueError, naming the argument.

Models are not cached here: building a body takes ~5 ms on the plane and ~10 ms
on an 801 x 801 height field (``physics.build`` caches the parsed file, each
terrain's height field and each body's spawn geometry), against 0.5-0.8 s for a
1000-step episode.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from coevo.body.ant_settings import AntSettings
from coevo.evaluation.contract import EpisodeResult

ENV_ID = "coevo/TerrainAnt-v0"


def split_env_kwargs(env_kwargs: AntSettings | Mapping[str, Any] | None) -> tuple[AntSettings, dict[str, Any]]:
    """``(settings, other keywords)``: settings as given, or a mapping's ``AntSettings``
    fields made into settings (the one validation, ValueError naming the field) and its
    other keywords."""
    if isinstance(env_kwargs, AntSettings):
        return env_kwargs, {}
    kwargs = dict(env_kwargs or {})
    fields = {k: kwargs.pop(k) for k in list(kwargs) if k in AntSettings.model_fields}
    return AntSettings(**fields), kwargs

def rollout(
    morphology: Any,
    weights: np.ndarray,
    terrain: Any,
    *,
    seed: int,
    env_kwargs: AntSettings | Mapping[str, Any] | None = None,
    max_steps: int = 1000,
    on_step: Callable[[Any, float | None], None] | None = None,
    xml_file: str = "ant.xml",
) -> EpisodeResult:
    """Run one episode and return its ``EpisodeResult``.

    Args:
        morphology: 16 numbers in ``PARAM_NAMES`` order or a mapping by name.
        weights: ``(728,)`` controller parameters (``coevo.body.controller`` layout).
        terrain: a spec string, config, mapping or ``TerrainData``.
        seed: the environment's reset seed.
        env_kwargs: the episode's ``AntSettings``, or ``coevo/TerrainAnt-v0``
            keywords: ``AntSettings`` fields (made into settings once, here) and
            others (``xml_file``, ``render_mode``, ...).
        max_steps: control steps before truncation (reason ``"time_limit"``).
        on_step: called as ``on_step(env, None)`` after the reset and
            ``on_step(env, reward)`` after every step (``env``: the unwrapped
            environment, whose ``data`` is the state then), e.g. to record states.
        xml_file: the Ant model file (``physics.build``), unless ``env_kwargs`` names one.
    """
    import gymnasium

    import coevo  # noqa: F401  (registers the environment)
    from coevo.body import controller, physics
    from coevo.envs.terrain_ant import episode_reason

    settings, kwargs = split_env_kwargs(env_kwargs)
    for key in ("morphology", "terrain", "max_episode_steps", "settings"):
        if key in kwargs:
            raise ValueError(f"env_kwargs: {key!r} is an argument of rollout itself")
    kwargs.setdefault("xml_file", xml_file)
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1 (got {max_steps})")
    brain = controller.unpack(np.asarray(weights, dtype=np.float64).reshape(-1))
    env = gymnasium.make(
        ENV_ID, morphology=morphology, terrain=terrain, max_episode_steps=int(max_steps), settings=settings, **kwargs
    )
    try:
        obs, info = env.reset(seed=int(seed))
        if on_step is not None:
            on_step(env.unwrapped, None)
        total = 0.0
        terms = {k: 0.0 for k in physics.REWARD_TERMS}
        final_x = start_x = float(info["x_position"])
        obs_sum = np.zeros(controller.N_OBS)
        obs_sq = np.zeros(controller.N_OBS)
        steps = 0
        reason = physics.TIME_LIMIT
        while True:
            obs_sum += obs
            obs_sq += np.square(obs)
            action = controller.forward_unpacked(brain, obs[None])[0]
            obs, reward, terminated, truncated, info = env.step(action)
            if on_step is not None:
                on_step(env.unwrapped, float(reward))
            steps += 1
            total += float(reward)
            for k in terms:
                terms[k] += float(info[k])
            ended = episode_reason(terminated, truncated, info)
            if ended != "non_finite":
                final_x = float(info["x_position"])
            if ended is not None:
                reason = ended
                break
    finally:
        env.close()
    return EpisodeResult(total, steps, reason, terms, final_x, start_x, tuple(obs_sum.tolist()), tuple(obs_sq.tolist()))
