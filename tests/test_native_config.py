"""The binding's boundary: one config object for Sim and VecSim, and actions converted by
the binding and checked once by the core, with errors that name the argument and range."""

import numpy as np
import pytest

import scppl
from scppl import ActionError, ConfigError, EnvConfig, _native

FLAT = np.zeros((121, 121), np.float32)  # 30 m × 30 m at 0.25 m
START, GOALS = (0.0, 0.0, 0.0), [(4.0, 0.0), (8.0, 0.0)]


def test_env_config_becomes_one_native_sim_config():
    cfg = EnvConfig(friction=0.75, imu_noise=0.25, lidar_noise=0.5, camera_size=(32, 48))
    native = cfg.sim_config(sensor_seed=5, reach_radius=1.5, max_steps=77)
    assert isinstance(native, _native.SimConfig)
    got = [getattr(native, k) for k in ("friction", "imu_noise", "lidar_noise", "reach_radius")]
    assert got == [0.75, 0.25, 0.5, 1.5]  # exact in float32
    assert (native.sensor_seed, native.max_steps) == (5, 77)
    assert (native.camera_height, native.camera_width) == (32, 48)


def test_sim_config_keeps_the_cores_defaults_and_names_a_bad_field():
    default = _native.SimConfig()
    assert (default.max_steps, default.camera_height, default.camera_width) == (2000, 64, 64)
    assert _native.SimConfig(max_steps=9).camera_width == 64
    with pytest.raises(ConfigError, match="reach_radius"):
        _native.SimConfig(reach_radius=-1.0)
    with pytest.raises(ConfigError, match="max_steps"):
        _native.SimConfig(max_steps=0)
    with pytest.raises(TypeError):
        _native.SimConfig(frcition=0.5)  # a misspelt setting is not silently dropped


def test_sim_and_vec_sim_built_from_one_config_observe_alike():
    terrain = _native.Terrain.from_array(FLAT, 0.25)
    config = _native.SimConfig(camera_height=16, camera_width=24, lidar_noise=0.1, sensor_seed=3)
    sim = _native.Sim(terrain, START, GOALS, config)
    vec = _native.VecSim(1, config, spin_us=0)
    vec.set(0, terrain, START, GOALS, config.sensor_seed)
    action = np.array([0.8, 0.3], np.float32)
    for _ in range(3):
        obs, _ = sim.step_observe(action)
        batch = vec.step(action[None])[0]
        for k in obs:
            assert np.array_equal(batch[k][0], obs[k]), k
    assert batch["camera"].shape == (1, 3, 16, 24)


def test_action_errors_name_the_argument_and_the_allowed_range():
    env = scppl.TerrainNavEnv(heightfield=FLAT, start_pose=START, goalpoints=GOALS)
    env.reset()
    with pytest.raises(ActionError, match=r"action \(v, omega\) is not finite.*\[-2, 2\]"):
        env.step([np.nan, 0.0])
    with pytest.raises(ActionError, match="action must be floating point.*int64"):
        env.step(np.array([1, 0]))
    with pytest.raises(ActionError, match=r"action must have shape \(2,\).*got shape \(1, 2\)"):
        env.step([[1.0, 0.0]])
    with pytest.raises(ActionError, match=r"action must have shape \(2,\).*got shape \(3,\)"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ActionError, match="not finite"):
        env.predict([0.0, np.inf], horizon=2)
    venv = scppl.VecTerrainNavEnv(2, heightfield=FLAT, start_pose=START, goalpoints=GOALS)
    venv.reset(seed=0)
    with pytest.raises(ActionError, match=r"actions\[1\]: action \(v, omega\) is not finite"):
        venv.step(np.array([[0.5, 0.0], [0.0, -np.inf]], np.float32))
    with pytest.raises(ActionError, match="actions must be floating point"):
        venv.step(np.zeros((2, 2), np.int32))
