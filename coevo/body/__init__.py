"""The body, its physics and the brain: what one simulated Ant is.

- ``morphology``: the 16 leg parameters and how they edit Gymnasium's ``ant.xml``;
- ``ant_settings``: Ant-v5's reward and termination coefficients (``AntSettings``);
- ``ant_model``: a body on a terrain compiled to an ``MjModel`` (spawn height,
  healthy z range), and the smallest-body check;
- ``reward``: the reward terms and terminations, written once for every path;
- ``physics``: the set-up the environment and the batched evaluator share;
- ``controller``: the brain, a 27 → 20 → 8 tanh MLP as pure numpy.

Nothing here runs episodes (``coevo.evaluation``) or knows about runs (``coevo.run``).
"""
