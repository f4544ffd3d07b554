"""coevo: co-evolve the body and brain of the MuJoCo Ant for a generalist gait.

Importing ``coevo`` registers the Gymnasium environment ``coevo/TerrainAnt-v0``
(lazily, by a ``"module:Class"`` entry point, so nothing heavy is imported here).

The library's entry points are here, imported on first use (``docs/api.md``):
``coevo.load_walker(path, entry="last")`` -> a `coevo.walker.Walker` (``rollout``,
``make_env``, ``act``) and ``coevo.train(config, out=..., workers=...)``.
"""

__version__ = "0.1.0"


def _register_envs() -> None:
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    if "coevo/TerrainAnt-v0" not in gymnasium.registry:
        gymnasium.register(
            id="coevo/TerrainAnt-v0",
            entry_point="coevo.envs.terrain_ant:TerrainAntEnv",
            max_episode_steps=1000,
            reward_threshold=6000.0,
        )


_register_envs()

_LAZY = {"load_walker": "coevo.walker", "Walker": "coevo.walker", "Episode": "coevo.walker", "train": "coevo.api"}
"""Top-level names and the module each comes from, imported when first used."""


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'coevo' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = ["__version__", *_LAZY]
