"""A coevo plugin: one new terrain kind and one new optimizer family.

- terrain ``stairs`` (`coevo_example.stairs`): flat landing around the spawn point,
  then steps of ``step_height`` m every ``step_length`` m climbing away along ±x;
- optimizer ``pgpe`` (`coevo_example.pgpe`): PGPE, policy gradients with
  parameter-based exploration (Sehnke et al. 2010), symmetric sampling.

Importing this module registers both, exactly as coevo's own packages register
their members; coevo imports it through the entry point in ``pyproject.toml``
(group ``coevo.plugins``), so ``coevo train --set optimizer.kind=pgpe`` and the
terrain spec ``stairs:step_height=0.1`` work from every command and backend.
"""

from coevo.strategies import OPTIMIZERS
from coevo.terrains import TERRAINS

from coevo_example import pgpe, stairs

TERRAINS.register("stairs", stairs.generate, "steps of step_height m every step_length m, climbing along ±x",
                  stairs.StairsConfig)
OPTIMIZERS.register("pgpe", pgpe.PGPE, "PGPE: symmetric parameter-exploring policy gradients (Sehnke et al. 2010)")
