"""Seeing what evolved: videos, figures and a run report.

- ``gl`` (``gl.py``): picks an offscreen OpenGL backend for MuJoCo (``MUJOCO_GL``:
  EGL, else OSMesa) before ``mujoco`` is imported; one-line errors when none works.
- ``scene`` (``scene.py``): the render-only model (legs coloured by segment, the
  height field cropped around the path), the tracking camera, frames of recorded
  states, the still picture of a body.
- ``video`` (``video.py``): record an episode as the rollout runs it and write it as
  ``.mp4`` or ``.gif`` (``coevo render``).
- ``plots`` (``plots.py``): the report's figures, one module each:
  ``fitness_plot`` (fitness and g per generation), ``morphology_plot`` (the leg
  parameters of the archive entries), ``scores_plot`` (per-environment heatmaps);
  ``arms_plot`` is ``coevo compare --plot``'s terrain × arm figure;
  ``style`` holds their shared colours, markers and canvas (matplotlib's object
  API on the Agg canvas).
- ``report`` (``report.py``): a run's figures, cached evaluation and ``report.md``
  (``coevo report``).

Nothing heavy is imported here: MuJoCo, matplotlib and imageio are imported inside
the functions that use them.
"""
