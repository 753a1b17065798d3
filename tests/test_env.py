"""The gymnasium environment over the Rust core: API, determinism, snapshot/predict, errors."""

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest

import scppl
from scppl import ActionError, ConfigError, TerrainError

FLAT = np.zeros((121, 121), np.float32)  # 30 m × 30 m at 0.25 m
ROUTE = {
    "start_pose": (0.0, 0.0, 0.0),
    "goalpoints": [(4.0, 0.0), (8.0, 0.0)],
    "route_scale": "study",
}
"""A fixed route on the bare procedural terrain (the `study` preset: no walls)."""


def flat_env(**kw):
    kw = {"heightfield": FLAT, "cell_size": 0.25, "imu_noise": 0.0, **ROUTE, **kw}
    return scppl.TerrainNavEnv(**kw)


def rollout(env, actions):
    obs, _ = env.reset(seed=1)
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    return out


def same(a, b):
    return all(np.array_equal(x[k], y[k]) for x, y in zip(a, b, strict=True) for k in x)


def test_gym_make_spaces_and_reward_free_steps():
    env = gym.make("scppl/UnevenTerrain-v0", terrain_seed=3, **ROUTE)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["camera"].shape == (3, 64, 64) and obs["camera"].dtype == np.uint8
    assert obs["lidar"].shape == (675,) and obs["lidar"].dtype == np.float32
    assert info["event"] == "running"
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0], np.float32))
        assert reward == 0.0
        assert env.observation_space.contains(obs)
    assert set(info) >= {"event", "pose", "twist", "waypoint_index", "route_completion"}
    assert info["pose"].shape == (6,)


def test_driving_the_route_on_flat_ground_succeeds():
    env = flat_env()
    env.reset(seed=0)
    events = []
    for _ in range(120):
        _, _, terminated, truncated, info = env.step([1.0, 0.0])
        events.append(info["event"])
        if terminated or truncated:
            break
    assert events[-1] == "success"
    assert "waypoint" in events
    assert info["route_completion"] == 1.0


def test_goal_observation_is_distance_and_heading():
    env = flat_env()
    obs, _ = env.reset(seed=0)
    assert obs["goal"][0] == pytest.approx(4.0, abs=0.05)
    assert obs["goal"][1] == pytest.approx(0.0, abs=0.02)


def test_proprio_is_wheel_odometry_and_the_previous_action():
    env = flat_env(goalpoints=[(12.0, 0.0)])
    obs, _ = env.reset(seed=0)
    assert obs["proprio"].dtype == np.float32 and obs["proprio"].shape == (4,)
    assert env.observation_space["proprio"].shape == (4,)
    np.testing.assert_array_equal(obs["proprio"], np.zeros(4))  # at rest, nothing commanded
    for _ in range(20):  # 2 s at 1 m/s: past the ramp, every wheel at 1/0.098 rad/s
        obs, *_ = env.step([1.0, 0.0])
    v, omega, v_prev, omega_prev = obs["proprio"]
    assert v == pytest.approx(1.0, abs=0.02) and omega == pytest.approx(0.0, abs=0.02)
    assert (v_prev, omega_prev) == (1.0, 0.0)
    for _ in range(20):  # spin in place, clockwise: right wheels back, left ones forward
        obs, *_ = env.step([0.0, -1.0])
    v, omega, v_prev, omega_prev = obs["proprio"]
    assert v == pytest.approx(0.0, abs=0.02) and omega == pytest.approx(-1.0, abs=0.05)
    assert (v_prev, omega_prev) == (0.0, -1.0)
    obs, *_ = env.step([3.0, 0.5])  # clamped to the action bounds, as the core steps it
    np.testing.assert_array_equal(obs["proprio"][2:], [2.0, 0.5])
    assert env.observation_space.contains(obs)
    # the previous action of a predicted step is the held action; reset zeroes it again
    (pred, _), *_ = env.unwrapped.predict(np.array([0.5, 0.25], np.float32), 2)
    np.testing.assert_array_equal(pred["proprio"][2:], [0.5, 0.25])
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["proprio"], np.zeros(4))


def test_same_seeds_same_episode_bit_for_bit_and_another_seed_differs():
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 2.0, size=(200, 2)).astype(np.float32)
    a = rollout(scppl.TerrainNavEnv(terrain_seed=5, route_seed=0, lidar_noise=0.01), actions)
    b = rollout(scppl.TerrainNavEnv(terrain_seed=5, route_seed=0, lidar_noise=0.01), actions)
    assert same(a, b)
    c = rollout(scppl.TerrainNavEnv(terrain_seed=6, route_seed=0, lidar_noise=0.01), actions)
    assert not np.array_equal(a[-1]["lidar"], c[-1]["lidar"])


def test_restore_then_step_replays_exactly():
    env = scppl.TerrainNavEnv(terrain_seed=2, lidar_noise=0.01, **ROUTE)
    env.reset(seed=3)
    for _ in range(10):
        env.step([1.0, 0.2])
    snap = env.unwrapped.snapshot()
    first = [env.step([1.2, -0.3])[0] for _ in range(15)]
    env.unwrapped.restore(snap)
    second = [env.step([1.2, -0.3])[0] for _ in range(15)]
    assert same(first, second)


def test_predict_leaves_env_unchanged_and_matches_step():
    env = scppl.TerrainNavEnv(terrain_seed=2, **ROUTE)
    env.reset(seed=0)
    for _ in range(5):
        env.step([1.0, 0.0])
    before = env.unwrapped.state()
    future = env.unwrapped.predict(np.array([1.5, 0.5], np.float32), horizon=2)
    after = env.unwrapped.state()
    assert np.array_equal(before.position, after.position)
    assert len(future) == 2
    obs1, state1 = future[0]
    obs, *_ = env.step([1.5, 0.5])
    assert np.array_equal(obs["lidar"], obs1["lidar"])
    assert np.array_equal(obs["camera"], obs1["camera"])
    assert np.array_equal(env.unwrapped.state().position, state1.position)
    assert isinstance(state1, scppl.RobotState)


def test_bad_actions_raise_action_error_and_leave_env_unchanged():
    env = flat_env()
    env.reset()
    env.step([0.5, 0.0])
    before = env.unwrapped.state().position.copy()
    bad_actions = (
        [np.nan, 0.0],
        [0.0, np.inf],
        np.array([np.nan, 0.0], np.float32),
        np.array([0.0, -np.inf], np.float32),
        np.zeros(3, np.float32),
        [1.0],
        [[1.0, 0.0]],
        "fast",
        np.array([1, 0]),
        np.array([True, False]),
        [1.0, "x"],
    )
    for bad in bad_actions:
        with pytest.raises(ActionError):
            env.step(bad)
    assert np.array_equal(env.unwrapped.state().position, before)
    env.step(np.array([0.5, 0.0], np.float64))  # still works, float64 accepted


def test_every_accepted_action_form_steps_alike():
    """A list, a tuple, float64, float32 and a strided float32 view: one action."""
    strided = np.zeros(4, np.float32)[::2]
    strided[:] = (0.75, -0.25)
    forms = ([0.75, -0.25], (0.75, -0.25), np.array([0.75, -0.25]), strided.copy(), strided)
    results = []
    for action in forms:
        env = flat_env()
        env.reset(seed=0)
        obs, *_ = env.step(action)
        results.append((obs["camera"], obs["lidar"], env.unwrapped.state().position))
    for i, got in enumerate(results[1:], 1):
        for ref, arr in zip(results[0], got, strict=True):
            assert np.array_equal(ref, arr), f"form {i}: {forms[i]!r}"


def test_bad_config_names_the_field():
    with pytest.raises(ConfigError, match="difficulty"):
        scppl.TerrainNavEnv(difficulty=2.0)
    with pytest.raises(ConfigError, match="reach_radius"):
        scppl.TerrainNavEnv(reach_radius=-1.0, **ROUTE)
    with pytest.raises(ConfigError, match="unknown EnvConfig option"):
        scppl.TerrainNavEnv(terrian_seed=1)
    with pytest.raises(ConfigError, match="heightfield"):
        scppl.TerrainNavEnv(heightfield=np.full((10, 10), np.nan), **ROUTE)
    with pytest.raises(ConfigError, match="heightfield"):
        scppl.TerrainNavEnv(heightfield=np.zeros((1, 10)), **ROUTE)
    with pytest.raises(ConfigError, match="heightfield"):
        scppl.TerrainNavEnv(heightfield=np.zeros((1, 1)), **ROUTE)
    with pytest.raises(ConfigError, match="cell_size"):
        scppl.TerrainNavEnv(heightfield=FLAT, cell_size=-0.25, **ROUTE)
    with pytest.raises(ConfigError, match="horizon"):
        env = flat_env()
        env.reset()
        env.predict([1.0, 0.0], horizon=0)


def test_off_terrain_goal_is_a_terrain_error():
    env = scppl.TerrainNavEnv(
        heightfield=FLAT, start_pose=(0.0, 0.0, 0.0), goalpoints=[(100.0, 0.0)]
    )
    with pytest.raises(TerrainError, match="off the terrain"):
        env.reset()


def test_user_heightfield_index_maps_to_world_xy():
    # A 2 m tall block at row 80..90 (y = 5..7.5 m), col 60..70 (x = 0..2.5 m) on a
    # 121×121 grid: the surface height the env reports there must be the block's.
    heights = np.zeros((121, 121), np.float32)
    heights[80:91, 60:71] = 2.0
    env = scppl.TerrainNavEnv(heightfield=heights, **ROUTE)
    assert env.terrain.height_at(1.25, 6.25) == pytest.approx(2.0)
    assert env.terrain.height_at(6.25, 1.25) == pytest.approx(0.0)


def test_sync_and_async_vector_envs_agree_with_a_single_env():
    make = lambda: flat_env()  # noqa: E731
    actions = np.array([[1.0, 0.1], [0.5, -0.2]], np.float32)
    sync = gym.vector.SyncVectorEnv([make, make])
    asyn = gym.vector.AsyncVectorEnv([make, make])
    try:
        o1, _ = sync.reset(seed=[1, 1])
        o2, _ = asyn.reset(seed=[1, 1])
        for _ in range(3):
            o1, *_ = sync.step(actions)
            o2, *_ = asyn.step(actions)
        assert all(np.array_equal(o1[k], o2[k]) for k in o1)
    finally:
        sync.close()
        asyn.close()


@pytest.mark.parametrize(
    ("n", "spin_us", "camera_size"), [(2, 200, (64, 64)), (5, 0, (64, 64)), (2, 200, (9, 8))]
)
def test_rust_vector_env_matches_single_envs_bit_for_bit(n, spin_us, camera_size):
    # n = 5 is more simulations than threads: whichever thread takes a job, or a part
    # of a camera frame, same result; (9, 8) splits a narrow frame.
    kw = {"imu_noise": 0.01, "camera_size": camera_size}
    venv = scppl.VecTerrainNavEnv(n, heightfield=FLAT, spin_us=spin_us, **kw, **ROUTE)
    seeds = [4 + i for i in range(n)]
    obs, _ = venv.reset(seed=seeds)
    singles = [flat_env(**kw) for _ in range(n)]
    for env, s in zip(singles, seeds, strict=True):
        env.reset(seed=s)
    rng = np.random.default_rng(n)
    acts = rng.uniform([-0.5, -1.0], [1.5, 1.0], size=(n, 2)).astype(np.float32)
    for _ in range(4):
        obs, rew, term, trunc, info = venv.step(acts)
        for i, env in enumerate(singles):
            o, _, t, tr, inf = env.step(acts[i])
            for k in o:
                assert np.array_equal(obs[k][i], o[k]), k
            assert (term[i], trunc[i], info["event"][i]) == (t, tr, inf["event"])
    assert obs["camera"].shape == (n, 3, *camera_size)
    assert obs["proprio"].shape == (n, 4) and obs["proprio"].dtype == np.float32
    np.testing.assert_array_equal(obs["proprio"][:, 2:], np.clip(acts, -2, 2))
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


@pytest.mark.parametrize("spin_us", [-1, 100_001, 2.5, True])
def test_rust_vector_env_rejects_a_bad_spin_window(spin_us):
    with pytest.raises(scppl.ConfigError, match="spin_us"):
        scppl.VecTerrainNavEnv(2, heightfield=FLAT, spin_us=spin_us, **ROUTE)


def test_rust_vector_env_autoresets_on_the_next_step():
    venv = scppl.VecTerrainNavEnv(1, heightfield=FLAT, max_steps=3, **ROUTE)
    venv.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, info = venv.step(np.zeros((1, 2), np.float32))
    assert trunc[0] and info["event"][0] == "timeout"
    obs, _, term, trunc, info = venv.step(np.ones((1, 2), np.float32))
    assert not (term[0] or trunc[0])
    assert obs["goal"][0, 0] == pytest.approx(4.0, abs=0.05)  # back at the start


def test_rust_vector_env_autoreset_replays_the_first_episode_bit_for_bit():
    # The autoreset restores the snapshot taken when the episode was set up; it must
    # give exactly what rebuilding the simulation (reset) gives.
    venv = scppl.VecTerrainNavEnv(2, heightfield=FLAT, imu_noise=0.01, max_steps=3, **ROUTE)
    first, _ = venv.reset(seed=7)
    acts = np.random.default_rng(0).uniform(-1, 1, size=(3, 2, 2)).astype(np.float32)
    episode = [venv.step(a)[0] for a in acts]
    again = venv.step(np.zeros((2, 2), np.float32))[0]
    replay = [venv.step(a)[0] for a in acts]
    for k in first:
        assert np.array_equal(again[k], first[k]), k
        for a, b in zip(episode, replay, strict=True):
            assert np.array_equal(a[k], b[k]), k
    assert not np.array_equal(episode[0]["camera"], episode[2]["camera"])


def test_rust_vector_env_converts_action_lists_and_rejects_wrong_shapes():
    venv = scppl.VecTerrainNavEnv(2, heightfield=FLAT, **ROUTE)
    venv.reset(seed=0)
    as_list = venv.step([[0.5, 0.0], [0.5, 0.0]])[0]
    assert as_list["camera"].shape == (2, 3, 64, 64)
    venv.step(np.full((2, 2), 0.5))  # float64 is converted
    for bad in (np.zeros(2, np.float32), np.zeros((3, 2), np.float32), [[0.5], [0.5]]):
        with pytest.raises(ActionError, match=r"shape \(2, 2\)"):
            venv.step(bad)
    with pytest.raises(ActionError, match="not finite"):
        venv.step(np.array([[0.5, 0.0], [np.nan, 0.0]], np.float32))
    venv.step(np.zeros((2, 2), np.float32))  # still works


def test_rust_vector_env_times_each_sub_environment_out_on_its_own_budget():
    venv = scppl.VecTerrainNavEnv(2, heightfield=FLAT, cell_size=0.25, **ROUTE)
    venv.reset(seed=0)
    for i, budget in enumerate([2, 4]):
        venv.envs[i].config = dataclasses.replace(venv.envs[i].config, max_steps=budget)
        venv._set(i)
    stop = np.zeros((2, 2), np.float32)
    ends = [venv.step(stop)[3].tolist() for _ in range(4)]
    assert ends == [[False, False], [True, False], [False, False], [False, True]]


# The one explained warning: both checkers recommend a normalised [-1, 1] action box. Ours
# is (v m/s, omega rad/s) in [-2, 2]² in physical units by contract (docs/architecture.md);
# the policies normalise internally.
UNNORMALISED_BOX = ".*symmetric and normalized"


def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=UNNORMALISED_BOX)
        check_env(flat_env(), skip_render_check=True)


def test_stable_baselines3_check_env_and_dummy_vec_env():
    from stable_baselines3.common.env_checker import check_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=UNNORMALISED_BOX)
        check_env(flat_env(), warn=True)
    venv = DummyVecEnv([flat_env, flat_env])
    obs = venv.reset()
    assert obs["camera"].shape == (2, 3, 64, 64)
    for _ in range(3):
        obs, rewards, dones, infos = venv.step(np.array([[1.0, 0.0], [0.5, 0.5]], np.float32))
    assert rewards.tolist() == [0.0, 0.0]
