"""Gymnasium environments of coevo.

- ``coevo/TerrainAnt-v0`` (``coevo.envs.terrain_ant:TerrainAntEnv``): Ant-v5 with
  a 16-parameter body (``coevo.body.morphology``) on a terrain (``coevo.terrains``);
  registered lazily by ``import coevo``.
"""
