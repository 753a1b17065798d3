"""Evaluation pipeline: held-out split, episode loop, parallel evaluation, eval.json/CSV.

Most tests drive a small kinematic stand-in of the environment contract
(:class:`FakeEnv`, docs/architecture.md) so the pipeline is checked whatever state the
simulator is in; the ``real_env`` tests run the same code on ``scppl.TerrainNavEnv``
once it exists.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from scppl import evaluate, heldout, metrics
from scppl.evaluate import AgentSpec, Backend, EvalRoute, run_episode
from scppl.types import RobotState, Route

DT = 0.1


class FakeEnv:
    """Unicycle on a gentle slope honouring the env contract the evaluation uses."""

    def __init__(self, terrain_seed: int = 0, route_seed: int = 0, max_steps: int | None = None):
        self.cell_size = 0.5
        rows = cols = 61
        y, x = np.mgrid[0:rows, 0:cols].astype(np.float32)
        self.heightfield = (0.02 * (x - 30) * self.cell_size).astype(np.float32)  # 1.1° slope
        self.surface = ((x // 15 + y // 15) % 4).astype(np.uint8)
        off = 0.5 * (route_seed % 3)
        self.route = Route(
            start_pose=(0.0, 0.0, 0.0),
            goalpoints=np.array([[4.0, off], [8.0, off], [8.0, 4.0], [4.0, 6.0]]),
        )
        self.max_steps = max_steps or 300
        self.unwrapped = self

    def _height(self, x: float, y: float) -> float:
        return 0.02 * x

    def _obs(self) -> dict:
        gx, gy = self.route.goalpoints[min(self.wp, len(self.route.goalpoints) - 1)]
        d = np.hypot(gx - self.x, gy - self.y)
        head = np.arctan2(gy - self.y, gx - self.x) - self.yaw
        return {
            "camera": np.full((3, 64, 64), 100, np.uint8),
            "lidar": np.full(675, 0.5, np.float32),
            "imu": np.zeros(6, np.float32),
            "goal": np.array([d, np.arctan2(np.sin(head), np.cos(head))], np.float32),
        }

    def _pose(self) -> np.ndarray:
        roll = 0.05 * np.sin(0.3 * self.t)
        return np.array([self.x, self.y, self._height(self.x, self.y) + 0.1, roll, 0.02, self.yaw])

    def reset(self, seed: int | None = None):
        self.x, self.y, self.yaw = self.route.start_pose
        self.t, self.wp = 0, 0
        return self._obs(), {"pose": self._pose(), "event": "running"}

    def state(self) -> RobotState:
        p = self._pose()
        return RobotState(
            position=p[:3],
            quaternion=np.array([0, 0, 0, 1.0]),
            rpy=p[3:],
            lin_vel_body=np.zeros(3),
            ang_vel_body=np.zeros(3),
            wheel_speeds=np.zeros(4),
            waypoint_index=self.wp,
            step=self.t,
        )

    def _advance(self, action: np.ndarray) -> str:
        v, w = np.clip(np.asarray(action, np.float64), -2, 2)
        self.yaw += w * DT
        self.x += v * np.cos(self.yaw) * DT
        self.y += v * np.sin(self.yaw) * DT
        self.t += 1
        goals = self.route.goalpoints
        event = "running"
        if self.wp < len(goals) and np.hypot(*(goals[self.wp] - [self.x, self.y])) < 1.0:
            self.wp += 1
            event = "success" if self.wp == len(goals) else "waypoint"
        if event == "running" and self.t >= self.max_steps:
            event = "timeout"
        return event

    def step(self, action):
        event = self._advance(action)
        info = {
            "pose": self._pose(),
            "event": event,
            "waypoint_index": self.wp,
            "route_completion": self.wp / len(self.route.goalpoints),
        }
        return self._obs(), 0.0, event == "success", event == "timeout", info

    def snapshot(self) -> tuple:
        return (self.x, self.y, self.yaw, self.t, self.wp)

    def restore(self, snap: tuple) -> None:
        self.x, self.y, self.yaw, self.t, self.wp = snap

    def predict(self, action, horizon: int = 2):
        saved, out = self.snapshot(), []
        for _ in range(horizon):
            self._advance(action)
            out.append((self._obs(), self.state()))
        self.restore(saved)
        return out

    def close(self) -> None:
        pass


class FakeExpert:
    """Pursues the current goalpoint; ``path`` is the goal polyline on the surface."""

    def __init__(self, env: FakeEnv):
        self.env = env
        pts = np.vstack([np.array(env.route.start_pose[:2])[None], env.route.goalpoints])
        self.path = np.c_[pts, 0.02 * pts[:, 0]]

    def cross_track_error(self, xyz: np.ndarray) -> float:
        p = np.array([xyz[0], xyz[1], 0.02 * xyz[0]])
        return float(metrics.point_to_polyline_distance(p[None], self.path)[0])

    def act(self, state: RobotState) -> np.ndarray:
        goals = self.env.route.goalpoints
        g = goals[min(state.waypoint_index, len(goals) - 1)]
        err = np.arctan2(g[1] - state.position[1], g[0] - state.position[0]) - state.rpy[2]
        err = np.arctan2(np.sin(err), np.cos(err))
        return np.array([1.0 if abs(err) < 0.8 else 0.2, np.clip(3 * err, -2, 2)], np.float32)


class FakeBackend(Backend):
    """Builds :class:`FakeEnv` and :class:`FakeExpert` (module level: picklable)."""

    def make_env(self, route, max_steps=None):
        return FakeEnv(route.terrain_seed, route.route_seed, max_steps)

    def make_expert(self, env):
        return FakeExpert(env.unwrapped)


class StillPolicy:
    """A 'learned' policy that never moves."""

    def act(self, obs):
        return np.zeros(2, np.float32)


ROUTES = [EvalRoute(1000, 0), EvalRoute(1001, 1), EvalRoute(1002, 2)]


# ----------------------------------------------------------------------- held-out split
def test_heldout_set_is_large_and_disjoint_from_training():
    routes = heldout.heldout_routes()
    assert len(routes) >= 50 and len(set(routes)) == len(routes)
    terrains = {r.terrain_seed for r in routes}
    assert len(terrains) >= 10
    assert not terrains & set(heldout.TRAINING_TERRAIN_SEEDS)
    assert routes[: len(terrains)] == sorted(routes[: len(terrains)])  # route-major order
    assert heldout.heldout_routes() == routes  # generated, deterministic


def test_check_training_config_rejects_heldout_seeds():
    from dataclasses import dataclass

    @dataclass
    class Cfg:
        terrain_seeds: tuple = (0, 1, 2)
        seed: int = 1005  # a policy seed, not a terrain seed: ignored

    heldout.check_training_config(Cfg())
    with pytest.raises(ValueError, match="1003"):
        heldout.check_training_config(Cfg(terrain_seeds=(5, 1003)))
    with pytest.raises(ValueError):
        heldout.check_training_config({"env": {"terrain_seed": 1000}})


def test_real_training_config_never_uses_heldout_seeds():
    train = pytest.importorskip("scppl.train")
    import argparse

    parser = argparse.ArgumentParser()
    train.add_train_arguments(parser)
    for method in ("bc", "ensemble-dagger", "moe", "ppl", "sc-ppl"):
        config = train.config_from_args(parser.parse_args(["--method", method, "--out", "x"]))
        seeds = heldout.training_terrain_seeds(config)
        assert seeds, "TrainConfig names no terrain seed: the split cannot be checked"
        assert seeds <= set(heldout.TRAINING_TERRAIN_SEEDS)
        heldout.check_training_config(config)


# ------------------------------------------------------------------------ episode loop
def test_expert_episode_succeeds_with_small_cte():
    agent = AgentSpec(kind="expert").build()
    trace = run_episode(agent, ROUTES[0], backend=FakeBackend())
    assert trace.success and trace.final_event == "success"
    assert trace.goalpoints_reached == trace.num_goalpoints == 4
    m = trace.metrics
    assert m["route_completion"] == 1.0 and m["success"] == 1.0
    assert m["mean_cte"] < 0.5
    assert 11.0 < m["distance"] < 16.0  # polyline 14.8 m, less the last reach radius
    assert m["max_pitch"] == pytest.approx(0.02)
    assert len(trace.actions) == len(trace.positions) == len(trace.cte)


def test_still_policy_times_out_with_zero_completion():
    trace = run_episode(
        evaluate.PolicyAgent(StillPolicy()), ROUTES[0], backend=FakeBackend(), max_steps=20
    )
    assert not trace.success and trace.final_event == "timeout"
    assert len(trace.actions) == 20
    assert trace.metrics["route_completion"] == 0.0
    assert trace.metrics["distance"] == 0.0
    assert trace.metrics["v_jitter"] == 0.0
    # the robot sits at the path's start: CTE is the footprint distance, i.e. 0
    assert trace.metrics["mean_cte"] == pytest.approx(0.0, abs=1e-9)


def test_surface_height_bilinear_and_centred():
    h = np.arange(12, dtype=np.float32).reshape(3, 4)  # rows y, cols x
    # centre of the grid (x = 0, y = 0) sits between cols 1 and 2 on row 1
    assert evaluate.surface_height(h, 1.0, np.array([[0.0, 0.0]]))[0] == pytest.approx(5.5)
    assert evaluate.surface_height(h, 2.0, np.array([[-3.0, -2.0]]))[0] == pytest.approx(0.0)
    assert evaluate.surface_height(h, 1.0, np.array([[1.5, 1.0]]))[0] == pytest.approx(11.0)


def test_surface_height_of_float32_map_is_its_float64_interpolation():
    # A float32 heightfield is interpolated in float64, exactly as if it were cast first.
    h32 = np.random.default_rng(3).normal(0.0, 2.0, (40, 50)).astype(np.float32)
    xy = np.random.default_rng(4).uniform(-8.0, 8.0, (64, 2))
    got = evaluate.surface_height(h32, 0.3, xy)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, evaluate.surface_height(h32.astype(np.float64), 0.3, xy))


# ------------------------------------------------------------------ parallel + outputs
@pytest.mark.parametrize("workers", [1, 2])
def test_evaluate_run_writes_json_csv_and_cte(tmp_path: Path, workers: int):
    run = tmp_path / "runs" / "demo"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(
        json.dumps(
            {
                "method": "ppl",
                "seed": 0,
                "total_steps": 300,
                "expert_data_percentage": 12.5,
                "interventions": 4,
                "wall_time_s": 1.0,
                "label_error_by_horizon": [0.1, 0.2],
            }
        )
    )
    res = evaluate.evaluate_run(
        run,
        routes=ROUTES,
        workers=workers,
        backend=FakeBackend(),
        spec=AgentSpec(kind="expert"),
        progress=False,
        log=None,
    )
    data = json.loads((run / "eval.json").read_text())
    assert data["num_episodes"] == 3 and data["routes"] == [r.name for r in ROUTES]
    assert data["summary"]["success"] == 1.0
    assert data["summary"] == pytest.approx(res["summary"])
    assert data["machine"]["cpu"] and data["machine"]["cores"] >= 1  # which CPU ran it
    with open(run / "eval_episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["route"] for r in rows] == [r.name for r in ROUTES]  # route order kept
    assert set(rows[0]) >= {"mean_cte", "v_jitter", "final_event", "route_completion"}
    with np.load(run / "eval_cte.npz") as cte:
        assert sorted(cte.files) == sorted(r.name for r in ROUTES)


def test_parallel_and_serial_agree():
    kw = {"backend": FakeBackend(), "progress": False}
    serial = evaluate.evaluate_routes(
        AgentSpec(kind="random", seed=3), ROUTES[:2], workers=1, max_steps=30, **kw
    )
    par = evaluate.evaluate_routes(
        AgentSpec(kind="random", seed=3), ROUTES[:2], workers=2, max_steps=30, **kw
    )
    assert [t.route for t in par] == ROUTES[:2]
    for a, b in zip(serial, par, strict=True):
        np.testing.assert_array_equal(a.actions, b.actions)
        assert a.metrics == b.metrics


def test_episodes_limit_is_validated(tmp_path: Path):
    with pytest.raises(ValueError, match="episodes"):
        evaluate.evaluate_run(
            tmp_path,
            routes=ROUTES,
            episodes=10,
            backend=FakeBackend(),
            spec=AgentSpec(kind="expert"),
            progress=False,
            log=None,
        )


# ---------------------------------------------------------------------- the real env
def _real_env():
    scppl = pytest.importorskip("scppl")
    if not hasattr(scppl, "TerrainNavEnv"):
        pytest.skip("scppl.TerrainNavEnv is not built yet")
    return scppl


def test_real_env_expert_episode_on_a_heldout_route():
    _real_env()
    try:
        agent = AgentSpec(kind="expert").build()
        trace = run_episode(agent, heldout.heldout_routes()[0])
    except ImportError as err:
        pytest.skip(f"expert not available: {err}")
    assert trace.num_goalpoints >= 3
    assert np.isfinite(trace.metrics["mean_cte"])
    assert trace.metrics["route_completion"] > 0.0
    assert trace.metrics["mean_cte"] == pytest.approx(trace.cte.mean())
    # our CTE is the expert's own cross-track error (footprint on the surface vs its path)
    scppl = _real_env()
    env = Backend().make_env(heldout.heldout_routes()[0])
    env.reset(seed=0)
    expert = Backend().make_expert(env)
    idx = np.linspace(0, len(trace.positions) - 1, 7).astype(int)
    theirs = [expert.cross_track_error(trace.positions[i]) for i in idx]
    np.testing.assert_allclose(trace.cte[idx], theirs, atol=1e-3)
    assert isinstance(env.unwrapped, scppl.TerrainNavEnv)
