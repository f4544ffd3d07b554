"""``coevo/TerrainAnt-v0``: Gymnasium's Ant-v5 with a body and a terrain.

``TerrainAntEnv`` subclasses Gymnasium's ``AntEnv`` (``ant_v5``) and builds its
model through ``coevo.body.physics.build`` (``mujoco.MjSpec`` on the installed
``ant.xml``), so every Ant-v5 keyword works. With its defaults (Gymnasium's body,
terrain ``"flat"``) it reproduces ``gymnasium.make("Ant-v5",
include_cfrc_ext_in_observation=False)`` bit for bit: observations, rewards,
terminations and the ``info`` reward terms, for the same seed and actions.

Keywords beyond Ant-v5's (all settings live in ``coevo.body.physics.AntSettings``):

- ``morphology``: a mapping by ``coevo.body.morphology.PARAM_NAMES`` or 16 numbers in
  that order, metres; default Gymnasium's body;
- ``terrain``: a name (``"flat"``), a name with parameters
  (``"rough:block_size=2,floor_height=0.4"``), a terrain config or mapping, or
  ``TerrainData``;
- ``healthy_z_range`` defaults to ``None``: Ant-v5's ``(0.2, 1.0)``, widened with
  the body when ``terminate_when_unhealthy=False``; it is measured from the ground
  under the torso;
- ``stall_window`` / ``stall_distance``, ``flip_threshold``: the study's extra
  terminations (off by default; the study used 300, 0.01 and -0.75);
- ``spawn_margin``: clearance of the spawn, metres;
- ``settings``: an ``AntSettings`` instead of its fields as keywords (what a
  ``Job`` carries; ``rollout`` passes it so).

The reward and the terminations are ``coevo.body.reward``'s functions, the ones the
batched evaluator compiles.

``info`` carries Ant-v5's keys (``x_position``, ``y_position``,
``distance_from_origin``, ``x_velocity``, ``y_velocity`` and the reward terms
``reward_forward``, ``reward_ctrl``, ``reward_contact``, ``reward_survive``) and,
on a step with ``terminated``, ``termination_reason``: one of
``coevo.body.physics.TERMINATION_REASONS``. Truncation is Gymnasium's ``TimeLimit``
wrapper's (``max_episode_steps``, 1000 as registered), which the environment
cannot see; ``episode_reason(terminated, truncated, info)`` names it
``"time_limit"``.

On a height field the episode ends (``"edge"``) once the torso centre leaves the
field (``|x| > size_x`` or ``|y| > size_y`` of the ``TerrainData``). A physics
blow-up (NaN/inf state or reward, a MuJoCo instability warning or error) ends the
episode with ``"non_finite"``; that step returns the last finite observation and
a reward of 0 (its terms 0), and never raises.
"""

from __future__ import annotations

import inspect
from collections import deque
from typing import Any

import mujoco
import numpy as np
from gymnasium import utils
from gymnasium.envs.mujoco.ant_v5 import DEFAULT_CAMERA_CONFIG, AntEnv

from coevo.body import physics, reward


_ANT_ENV_SETTINGS = tuple(
    k for k in physics.AntSettings.model_fields
    if k in inspect.signature(AntEnv.__init__).parameters and k != "healthy_z_range"
)
"""The settings Ant-v5's constructor takes too (the healthy range it gets is the body's)."""


class TerrainAntEnv(AntEnv):
    """Ant-v5 with a 16-parameter body on a generated terrain (module docstring)."""

    def __init__(
        self,
        morphology: Any = None,
        terrain: Any = "flat",
        xml_file: str = "ant.xml",
        default_camera_config: dict[str, float | int] = DEFAULT_CAMERA_CONFIG,
        settings: physics.AntSettings | None = None,
        **kwargs: Any,
    ):
        """``morphology``, ``terrain`` and ``xml_file`` as ``physics.build`` takes them;
        the settings as ``settings`` (typed, as a ``Job`` carries them) or every
        ``physics.AntSettings`` field as a keyword (their defaults are Ant-v5's,
        declared there once); other keywords go to ``MujocoEnv`` (``render_mode``, ...)."""
        fields = {k: kwargs.pop(k) for k in list(kwargs) if k in physics.AntSettings.model_fields}
        if settings is not None and fields:
            raise ValueError(f"give settings or AntSettings keywords, not both (got settings and {sorted(fields)})")
        settings = physics.AntSettings(**fields) if settings is None else physics.AntSettings.model_validate(settings)
        self.settings = settings
        # built before AntEnv.__init__, which calls _initialize_simulation
        self.ant = physics.build(morphology, terrain, settings, xml_file)
        super().__init__(
            xml_file=xml_file,
            default_camera_config=default_camera_config,
            healthy_z_range=self.ant.healthy_z_range,
            **{k: getattr(settings, k) for k in _ANT_ENV_SETTINGS},
            **kwargs,
        )
        # AntEnv pickles its own positional arguments; record ours instead
        utils.EzPickle.__init__(
            self,
            morphology=self.ant.morphology,
            terrain=self.ant.terrain,
            xml_file=xml_file,
            default_camera_config=default_camera_config,
            **settings.model_dump(),
            **kwargs,
        )
        self._steps = 0
        self._x_history: deque[float] = deque(maxlen=(settings.stall_window or 0) + 1)
        self._last_obs: np.ndarray | None = None

    # --------------------------------------------------------------- MujocoEnv hooks

    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        model = self.ant.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    @property
    def morphology(self) -> np.ndarray:
        return self.ant.morphology

    @property
    def terrain(self):
        return self.ant.terrain

    @property
    def is_healthy(self) -> bool:
        return bool(self._healthy()[0])

    def _healthy(self) -> np.ndarray:
        qpos = self.data.qpos[None]
        ground = physics.ground_height(self.ant.terrain, qpos[:, 0], qpos[:, 1])
        return physics.is_healthy(qpos, self.data.qvel[None], ground, self.ant.healthy_z_range)

    def _get_obs(self) -> np.ndarray:
        cfrc = self.data.cfrc_ext[None] if self.settings.include_cfrc_ext_in_observation else None
        return physics.observation(self.data.qpos[None], self.data.qvel[None], cfrc, self.settings)[0]

    def _warning_counts(self) -> np.ndarray:
        return np.array([[self.data.warning[w].number for w in physics.INSTABILITY_WARNINGS]])

    # --------------------------------------------------------------- step / reset

    def step(self, action):
        s = self.settings
        action = np.asarray(action)
        xy_before = self.data.body(s.main_body).xpos[:2].copy()
        try:
            self.do_simulation(action, self.frame_skip)
            error = False
        except mujoco.FatalError:
            error = True
        xy_after = self.data.body(s.main_body).xpos[:2].copy()
        self._steps += 1

        qpos, qvel = self.data.qpos[None], self.data.qvel[None]
        healthy = self._healthy()
        x_velocity = reward.velocity(xy_before[0], xy_after[0], self.dt)
        y_velocity = reward.velocity(xy_before[1], xy_after[1], self.dt)
        forward = reward.forward_reward(x_velocity, s.forward_reward_weight)
        survive = reward.survive_reward(healthy, s.healthy_reward)[0]
        ctrl = reward.ctrl_cost(action[None], s.ctrl_cost_weight)[0]
        contact = reward.contact_cost(self.data.cfrc_ext[None], s.contact_force_range, s.contact_cost_weight)[0]
        r = reward.total_reward(forward, survive, ctrl, contact)
        x = float(qpos[0, 0])
        self._x_history.append(x)
        unstable = bool(physics.instability(self._warning_counts())[0]) or error
        half_x, half_y = self.ant.half_size or (np.inf, np.inf)
        code = reward.end_code(
            reward.blown(bool(physics.state_finite(qpos, qvel)[0]), r, unstable),
            reward.off_edge(qpos[0, 0], qpos[0, 1], half_x, half_y),
            s.terminate_when_unhealthy and not healthy[0],
            s.flip_threshold is not None and reward.flipped(reward.up_z(*qpos[0, 3:7]), s.flip_threshold),
            s.stall_window is not None
            and reward.stalled(x, self._x_history[0], self._steps, s.stall_window, s.stall_distance),
        )
        reason = reward.REASONS[code]
        terminated = bool(reason)
        terms = {"reward_forward": forward, "reward_ctrl": -ctrl, "reward_contact": -contact,
                 "reward_survive": survive}

        info = {
            "x_position": self.data.qpos[0],
            "y_position": self.data.qpos[1],
            "distance_from_origin": np.linalg.norm(self.data.qpos[0:2], ord=2),
            "x_velocity": x_velocity,
            "y_velocity": y_velocity,
            **{k: terms[k] for k in reward.REWARD_TERMS},
        }
        if code == reward.NON_FINITE:
            last = self._last_obs
            observation = np.zeros(self.observation_space.shape) if last is None else last.copy()
            r = 0.0
            info.update({k: 0.0 for k in reward.REWARD_TERMS})
        else:
            observation = self._get_obs()
            self._last_obs = observation
        if terminated:
            info["termination_reason"] = reason

        if self.render_mode == "human":
            self.render()
        return observation, r, terminated, False, info

    def reset_model(self) -> np.ndarray:
        qpos, qvel = physics.spawn_state(
            self.init_qpos, self.init_qvel, self.np_random, self.settings.reset_noise_scale
        )
        self.set_state(qpos, qvel)
        self._steps = 0
        self._x_history.clear()
        self._x_history.append(float(self.data.qpos[0]))
        self._last_obs = self._get_obs()
        return self._last_obs


def episode_reason(terminated: bool, truncated: bool, info: dict) -> str | None:
    """Why an episode ended after a ``step``: ``info["termination_reason"]`` when
    terminated, ``"time_limit"`` when truncated (Gymnasium's ``TimeLimit``), else None."""
    if terminated:
        return info.get("termination_reason", "unhealthy")
    if truncated:
        return physics.TIME_LIMIT
    return None
