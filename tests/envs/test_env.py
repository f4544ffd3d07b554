"""coevo/TerrainAnt-v0: parity with Ant-v5, spawning, terminations, blow-ups."""

from __future__ import annotations

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import coevo  # noqa: F401  (registers the environment)
from coevo.body import morphology as M
from coevo.body import ant_model, physics, reward
from coevo.envs.terrain_ant import TerrainAntEnv, episode_reason
from coevo.terrains.base import TerrainData

ENV_ID = "coevo/TerrainAnt-v0"


def _step_both(a, b, action):
    ra, rb = a.step(action), b.step(action)
    assert np.array_equal(ra[0], rb[0])
    assert ra[1] == rb[1] and type(rb[1]) is not np.ndarray
    assert ra[2:4] == rb[2:4]
    for key, value in ra[4].items():
        assert np.array_equal(value, rb[4][key]), key
    return ra, rb


@pytest.mark.parametrize(
    "kwargs",
    [
        {},  # the registered defaults against Ant-v5 without contact forces
        {"terminate_when_unhealthy": False, "ctrl_cost_weight": 0.1, "reset_noise_scale": 0.3,
         "include_cfrc_ext_in_observation": True, "healthy_reward": 0.5},
    ],
    ids=["defaults", "ant_v5_keywords"],
)
def test_parity_with_ant_v5(kwargs):
    ant_kwargs = {"include_cfrc_ext_in_observation": False, **kwargs}
    a = gym.make("Ant-v5", **ant_kwargs)
    b = gym.make(ENV_ID, **kwargs)
    assert b.observation_space.shape == a.observation_space.shape
    assert b.action_space == a.action_space
    rng = np.random.default_rng(7)
    steps, episodes = 0, 0
    for seed in (3, 4, 5):
        oa, ia = a.reset(seed=seed)
        ob, ib = b.reset(seed=seed)
        assert np.array_equal(oa, ob)
        assert ia.keys() == ib.keys() and all(np.array_equal(ia[k], ib[k]) for k in ia)
        episodes += 1
        for _ in range(300):
            action = rng.uniform(-1, 1, 8).astype(np.float32)
            ra, rb = _step_both(a, b, action)
            steps += 1
            if ra[2] or ra[3]:
                assert rb[4]["termination_reason"] == "unhealthy" or ra[3]
                break
        if steps >= 400:
            break
    assert steps >= 200
    a.close(), b.close()


def test_default_model_is_ant_xml():
    """Building through MjSpec gives the very model Gymnasium loads from ant.xml."""
    ours = physics.build().model
    theirs = mujoco.MjModel.from_xml_path(physics.ant_xml_path())
    fields = [n for n in dir(theirs) if not n.startswith("_")]
    compared = 0
    for name in fields:
        try:
            x, y = getattr(ours, name), getattr(theirs, name)
        except Exception:  # noqa: BLE001 - some attributes are methods/properties that need args
            continue
        if isinstance(y, np.ndarray):
            assert np.array_equal(x, y, equal_nan=True), name
            compared += 1
    assert compared > 100


def test_pickle_roundtrip_keeps_body_and_terrain():
    morph = M.DEFAULT_BOUNDS.sample(np.random.default_rng(0))
    env = TerrainAntEnv(morphology=morph, stall_window=50, terminate_when_unhealthy=False)
    clone = pickle.loads(pickle.dumps(env))
    assert np.array_equal(clone.morphology, env.morphology)
    assert clone.settings == env.settings
    o1, _ = env.reset(seed=1)
    o2, _ = clone.reset(seed=1)
    assert np.array_equal(o1, o2)


# ------------------------------------------------------------------ terrains and spawning

TERRAINS = ["flat", "rough:block_size=1,floor_height=0.9", "hills:scale=5,floor_height=3.8,seed=2"]


def _ground_contacts(env) -> int:
    m, d = env.unwrapped.model, env.unwrapped.data
    floor = m.geom("floor").id
    return sum(1 for c in d.contact[: d.ncon] if floor in (c.geom1, c.geom2))


@pytest.mark.parametrize("terrain", TERRAINS)
def test_spawn_clear_of_ground_then_lands(terrain):
    rng = np.random.default_rng(TERRAINS.index(terrain))
    bodies = [M.DEFAULT_BOUNDS.sample(rng) for _ in range(3)]
    bodies.append(np.array([0.1, 0.08, 1.5, 0.2] * 4))  # short thighs, longest shins
    for k, body in enumerate(bodies):
        env = TerrainAntEnv(morphology=body, terrain=terrain, terminate_when_unhealthy=False)
        for seed in (k, 100 + k):
            env.reset(seed=seed)
            assert _ground_contacts(env) == 0, (terrain, k, seed)
            assert env.data.ncon == 0  # no self-contacts either (conaffinity 0 on the body)
            z0 = env.data.qpos[2]
            for step in range(50):
                env.step(np.zeros(8))
                if _ground_contacts(env):
                    break
            else:
                pytest.fail(f"{terrain} body {k} seed {seed}: no ground contact in 50 steps")
            # landed, not launched: the torso never rose far above its spawn height
            assert env.data.qpos[2] < z0 + 0.5


def test_default_body_on_plane_keeps_ant_v5_spawn_and_others_follow_the_body():
    assert physics.build().spawn_z == 0.75
    assert physics.build(settings=physics.AntSettings(reset_noise_scale=0.5)).spawn_z == 0.75
    short = physics.build(np.array([0.1, 0.08, 0.1, 0.08] * 4))
    long = physics.build(np.array([1.5, 0.2, 1.5, 0.2] * 4))
    assert short.spawn_z < 0.75 < long.spawn_z
    # the rule itself, for Gymnasium's body, lands close to Ant-v5's choice
    g = physics.build().geometry
    assert 0.7 < physics.spawn_height(g, physics.resolve_terrain("flat"), physics.AntSettings()) < 0.85


def _model_arrays(model):
    return {
        f: np.array(getattr(model, f))
        for f in dir(model)
        if not f.startswith("_") and isinstance(getattr(model, f, None), np.ndarray)
    }


@pytest.mark.parametrize("terrain", ["flat", "hills"])
def test_build_caches_leave_no_trace(terrain):
    """build caches parsed specs, height fields and spawn geometry: a body built after
    others, or with other settings, is the model it is when built first and alone."""
    rng = np.random.default_rng(11)
    a, b = M.DEFAULT_BOUNDS.sample(rng), M.DEFAULT_BOUNDS.sample(rng)
    first = physics.build(a, terrain)
    physics.build(b, terrain)
    physics.build(b, "rough")
    again = physics.build(a, terrain)
    ant_model._geometry.clear()
    ant_model._terrain_spec.cache_clear()
    ant_model._ant_spec.cache_clear()
    fresh = physics.build(a, terrain)
    for other in (again, fresh):
        assert other.spawn_z == first.spawn_z
        assert vars(other.geometry) == vars(first.geometry)
        arrays = _model_arrays(other.model)
        for name, value in _model_arrays(first.model).items():
            assert np.array_equal(value, arrays[name], equal_nan=True), name
    # the geometry follows the noise scale (a key of its cache)
    noisy = physics.build(a, terrain, physics.AntSettings(reset_noise_scale=0.3))
    assert noisy.geometry.lowest < first.geometry.lowest


def _assert_compiled_there(ant, path, terrain, morphology):
    """``ant.model`` is, field by field and in its statistics, what compiling the
    body on ``terrain`` from the file ``path`` with its torso at ``ant.spawn_z`` gives."""
    spec = ant_model._terrain_spec(path, terrain).copy()
    M.apply_to_spec(spec, morphology)
    torso = ant_model._free_body(spec)
    torso.pos = [*torso.pos[:2], ant.spawn_z]
    there = spec.compile()
    arrays = _model_arrays(ant.model)
    for name, value in _model_arrays(there).items():
        assert np.array_equal(value, arrays[name], equal_nan=True), name
    for name in ("extent", "center", "meaninertia", "meanmass", "meansize"):
        assert np.array_equal(getattr(there.stat, name), getattr(ant.model.stat, name)), name


@pytest.mark.parametrize("noise", [0.1, 0.3])
@pytest.mark.parametrize("terrain", ["flat", "rough", "hills", "field"])
def test_build_is_a_compile_at_the_spawn_height(terrain, noise):
    """build compiles once, takes the spawn geometry from that model and moves the
    torso to its spawn height in the compiled model: every field, statistics
    included, is what compiling the body there gives, and the geometry is that of
    the body compiled alone. (A noise of 0.3 spawns bodies high enough to grow
    the model's bounding box, ``stat.extent``, on flat ground and small fields.)"""
    rng = np.random.default_rng(5)
    path = physics.ant_xml_path()
    if terrain == "field":
        terrain = TerrainData("field", "field", heights=rng.uniform(0, 0.7, (9, 13)), size_x=3.0, size_y=2.0)
    t = physics.resolve_terrain(terrain)
    settings = physics.AntSettings(reset_noise_scale=noise)
    ant_model._geometry.clear()
    for m in [M.DEFAULT_MORPHOLOGY, *(M.DEFAULT_BOUNDS.sample(rng) for _ in range(6))]:
        ant = physics.build(m, terrain, settings)
        alone = ant_model._ant_spec(path).copy()
        M.apply_to_spec(alone, m)
        assert vars(ant.geometry) == vars(physics.body_geometry(alone.compile(), noise))
        _assert_compiled_there(ant, path, t, m)


@pytest.mark.parametrize("extra", [
    '<keyframe><key name="home"/></keyframe>',  # its qpos is filled from qpos0
    '<statistic extent="10" center="0 0 2"/>',  # the file's own statistics stay
])
def test_build_compiles_again_where_moving_the_torso_would_not_do(tmp_path, extra):
    """A file whose compile depends on the spawn height in ways the move does not
    redo is compiled at that height instead: still what compiling it there gives."""
    text = open(physics.ant_xml_path()).read()
    xml = tmp_path / "ant_variant.xml"
    xml.write_text(text.replace("</mujoco>", f"{extra}</mujoco>"))
    m = M.DEFAULT_BOUNDS.sample(np.random.default_rng(2))
    ant = physics.build(m, "rough", xml_file=str(xml))
    assert ant.spawn_z != 0.75
    _assert_compiled_there(ant, str(xml), physics.resolve_terrain("rough"), m)


def test_height_field_surface_matches_terrain_data():
    """Row i runs along y, column j along x, heights in metres (TerrainData conventions)."""
    rng = np.random.default_rng(3)
    terrain = TerrainData("test", "test", heights=rng.uniform(0, 0.7, (9, 13)), size_x=3.0, size_y=2.0)
    ant = physics.build(terrain=terrain)
    model = ant.model
    data = mujoco.MjData(model)
    data.qpos[2] = 50.0  # lift the ant out of the rays' way
    mujoco.mj_forward(model, data)
    geomid = np.zeros(1, np.int32)
    for i in range(1, 8):
        for j in range(1, 12):
            x, y = -3.0 + 6.0 * j / 12, -2.0 + 4.0 * i / 8
            dist = mujoco.mj_ray(model, data, np.array([x, y, 10.0]), np.array([0, 0, -1.0]), None, 1, -1, geomid)
            assert geomid[0] == model.geom("floor").id
            assert 10.0 - dist == pytest.approx(terrain.heights[i, j], abs=1e-5)


def test_healthy_z_is_measured_from_the_local_ground():
    heights = np.zeros((41, 41))
    heights[15:26, 15:26] = 2.0  # a 2 m plateau under the spawn point
    terrain = TerrainData("plateau", "test", heights=heights, size_x=10.0, size_y=10.0)
    env = TerrainAntEnv(terrain=terrain)  # Ant-v5's settings: terminate when unhealthy
    env.reset(seed=0)
    assert env.data.qpos[2] > 2.5  # absolute z far above Ant-v5's range ...
    assert env.is_healthy  # ... but 0.79 m above the plateau
    _, _, terminated, _, info = env.step(np.zeros(8))
    assert not terminated and info["reward_survive"] == 1.0


def test_healthy_z_range_rules():
    long_legs = np.array([0.3, 0.1, 1.4, 0.1] * 4)
    assert TerrainAntEnv().ant.healthy_z_range == (0.2, 1.0)
    assert TerrainAntEnv(morphology=long_legs).ant.healthy_z_range == (0.2, 1.0)  # Ant-v5 semantics
    assert TerrainAntEnv(terminate_when_unhealthy=False).ant.healthy_z_range == (0.2, 1.0)
    lo, hi = TerrainAntEnv(morphology=long_legs, terminate_when_unhealthy=False).ant.healthy_z_range
    assert lo == 0.2
    # widened by the standing-height gain: 1.4 sin 70° + 0.1 vs 0.4√2 sin 70° + 0.08
    gain = (1.4 * np.sin(np.radians(70)) + 0.1) - (0.4 * np.sqrt(2) * np.sin(np.radians(70)) + 0.08)
    assert hi == pytest.approx(1.0 + gain, abs=1e-9)
    given = TerrainAntEnv(morphology=long_legs, terminate_when_unhealthy=False, healthy_z_range=(-1, 7.5))
    assert given.ant.healthy_z_range == (-1.0, 7.5)
    # a long-legged ant standing still is healthy under its own range, not Ant-v5's
    env = TerrainAntEnv(morphology=long_legs, terminate_when_unhealthy=False)
    env.reset(seed=1)
    for _ in range(40):
        _, _, _, _, info = env.step(np.zeros(8))
    assert info["reward_survive"] == 1.0 and env.data.qpos[2] > 1.0


# ------------------------------------------------------------------ terminations


def test_zero_actions_stall():
    env = gym.make(ENV_ID, terminate_when_unhealthy=False, stall_window=60, stall_distance=0.01)
    env.reset(seed=0)
    for step in range(1, 300):
        _, _, terminated, truncated, info = env.step(np.zeros(8))
        if terminated:
            break
    assert terminated and info["termination_reason"] == "stalled"
    assert episode_reason(terminated, truncated, info) == "stalled"
    assert 60 <= step < 200
    # control: without a stall distance the same episode goes on
    env = gym.make(ENV_ID, terminate_when_unhealthy=False, stall_window=60, stall_distance=0.0)
    env.reset(seed=0)
    for _ in range(200):
        assert not env.step(np.zeros(8))[2]


def _set_upside_down(env, z=1.5):
    u = env.unwrapped
    qpos = u.data.qpos.copy()
    qpos[2] = z
    qpos[3:7] = [0.0, 1.0, 0.0, 0.0]  # 180° about x: the up axis points down
    u.set_state(qpos, np.zeros(u.model.nv))


def test_upside_down_ant_flips():
    env = gym.make(ENV_ID, terminate_when_unhealthy=False, flip_threshold=-0.75)
    env.reset(seed=0)
    assert not env.step(np.zeros(8))[2]  # upright: not flipped
    _set_upside_down(env)
    assert reward.up_z(*env.unwrapped.data.qpos[3:7]) == pytest.approx(-1.0)
    _, _, terminated, _, info = env.step(np.zeros(8))
    assert terminated and info["termination_reason"] == "flipped"
    # control: the flip test is off by default
    env = gym.make(ENV_ID, terminate_when_unhealthy=False)
    env.reset(seed=0)
    _set_upside_down(env)
    assert not env.step(np.zeros(8))[2]


def test_leaving_the_height_field_ends_at_the_edge():
    terrain = TerrainData("small", "test", heights=np.zeros((11, 11)) + np.eye(11) * 0.01, size_x=3.0, size_y=2.0)
    env = TerrainAntEnv(terrain=terrain, terminate_when_unhealthy=False)
    env.reset(seed=0)
    assert not env.step(np.zeros(8))[2]
    qpos = env.data.qpos.copy()
    qpos[0] = 3.2
    env.set_state(qpos, env.data.qvel.copy())
    _, _, terminated, _, info = env.step(np.zeros(8))
    assert terminated and info["termination_reason"] == "edge"


def test_blow_up_ends_with_non_finite_and_never_raises(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    env = gym.make(ENV_ID, terminate_when_unhealthy=False)
    obs0, _ = env.reset(seed=0)
    u = env.unwrapped
    u.set_state(u.data.qpos.copy(), np.full(u.model.nv, 1e30))  # a huge velocity injected
    obs, reward, terminated, truncated, info = env.step(np.zeros(8))
    assert terminated and not truncated and info["termination_reason"] == "non_finite"
    assert reward == 0.0 and np.isfinite(obs).all()
    # the environment is usable again after a reset
    obs, _ = env.reset(seed=0)
    assert np.array_equal(obs, obs0)
    assert not env.step(np.zeros(8))[2]
    # a NaN action (e.g. from NaN weights) ends the episode the same way
    _, reward, terminated, _, info = env.step(np.full(8, np.nan))
    assert terminated and info["termination_reason"] == "non_finite" and reward == 0.0


def test_info_carries_reward_terms_that_sum_to_the_reward():
    env = gym.make(ENV_ID, terminate_when_unhealthy=False, morphology=M.DEFAULT_BOUNDS.sample(np.random.default_rng(5)),
                   terrain="rough:block_size=2,floor_height=0.4")
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(30):
        _, r, terminated, _, info = env.step(rng.uniform(-1, 1, 8))
        assert not terminated and "termination_reason" not in info
        total = sum(info[k] for k in reward.REWARD_TERMS)
        assert r == pytest.approx(total, abs=1e-12)
        assert info["reward_ctrl"] < 0


def test_bad_terrain_and_settings_arguments():
    with pytest.raises(ValueError, match="terrain: unknown terrain 'mountains'"):
        TerrainAntEnv(terrain="mountains")
    with pytest.raises(ValueError, match="terrain rough: block_size"):
        TerrainAntEnv(terrain="rough:block_size=-1,floor_height=0.4")
    with pytest.raises(ValueError, match="terrain"):
        TerrainAntEnv(terrain=3)
    with pytest.raises(ValueError, match="morphology: front_left_upper_length must be > 0 and finite"):
        gym.make(ENV_ID, morphology={"front_left_upper_length": -0.2})
    with pytest.raises(ValueError, match="stall_window"):
        TerrainAntEnv(stall_window=0)
    with pytest.raises(ValueError, match="healthy_z_range"):
        TerrainAntEnv(healthy_z_range=(1.0, 0.5))


def test_batched_functions_match_one_at_a_time():
    """The per-step functions give each row what they give it alone (batch-ready)."""
    rng = np.random.default_rng(0)
    n = 6
    s = physics.AntSettings(include_cfrc_ext_in_observation=True)
    qpos, qvel = rng.normal(size=(n, 15)), rng.normal(size=(n, 14))
    cfrc = rng.normal(size=(n, 14, 6))
    act = rng.uniform(-1, 1, (n, 8)).astype(np.float32)
    healthy = physics.is_healthy(qpos, qvel, np.zeros(n), (0.2, 1.0))
    obs = physics.observation(qpos, qvel, cfrc, s)
    ctrl = reward.ctrl_cost(act, s.ctrl_cost_weight)
    contact = reward.contact_cost(cfrc, s.contact_force_range, s.contact_cost_weight)
    survive = reward.survive_reward(healthy, s.healthy_reward)
    assert ctrl.dtype == np.float32 and contact.dtype == np.float64  # the action's dtype, as in Ant-v5
    for i in range(n):
        one = slice(i, i + 1)
        assert ctrl[i] == reward.ctrl_cost(act[one], s.ctrl_cost_weight)[0]
        assert contact[i] == reward.contact_cost(cfrc[one], s.contact_force_range, s.contact_cost_weight)[0]
        assert survive[i] == reward.survive_reward(healthy[one], s.healthy_reward)[0]
        assert np.array_equal(obs[i], physics.observation(qpos[one], qvel[one], cfrc[one], s)[0])
    # the priority of the end checks: the first that holds
    assert reward.REASONS[reward.end_code(True, True, True, True, True)] == "non_finite"
    assert reward.REASONS[reward.end_code(False, False, False, True, True)] == "flipped"
    assert reward.REASONS[reward.end_code(False, False, False, False, True)] == "stalled"
    assert reward.end_code(False, False, False, False, False) == reward.RUNNING
