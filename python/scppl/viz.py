"""Rerun recordings of episodes (docs/architecture.md, issue 4 item 6).

:func:`record_episode` drives an agent over one route and writes a ``.rrd`` file:

* ``world/terrain`` — the heightfield as a mesh (downsampled), coloured by surface
  class (grass, dirt, gravel, rock);
* ``world/goalpoints``, ``world/start``, ``world/expert_path`` — the route and the
  expert's planned path (static);
* ``world/robot`` — the chassis pose over time, with ``world/robot/body`` (a box)
  and ``world/robot/lidar`` (the 675 returns as 3-D points in the body frame);
* ``world/trajectory`` — the driven path so far;
* ``camera`` — the 64×64 RGB observation;
* ``world/predicted`` and ``world/interventions`` — with a :class:`PredictiveMonitor`,
  the novice's predicted closed-loop rollout at every step (red when it violates the
  PPL/SC-PPL takeover rule) and a marker wherever the rule fires (also a
  ``plots/intervention`` scalar, a warning with the reason in ``events``, and all
  sites at once, static, in ``world/intervention_sites``);
* ``plots/*`` — commanded v and ω, roll, pitch, route completion; ``events`` — the
  episode's events as a text log.

Timelines: ``step`` (control steps) and ``time`` (simulated seconds, 0.1 s a step).
Frames are ENU, z up (``ViewCoordinates.RIGHT_HAND_Z_UP``). :func:`read_entities`
reads a file back with rerun's own reader.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from scppl.episode import Driver, Episode, Observer, Step
from scppl.heldout import EvalRoute
from scppl.metrics import CONTROL_DT
from scppl.rollout import (
    Agent,
    AgentDriver,
    Backend,
    EpisodeTrace,
    run_episode,
    single_threaded_torch,
    surface_height,
)

SURFACE_COLORS = np.array(
    [[86, 140, 58], [135, 98, 62], [150, 148, 138], [104, 100, 98]], dtype=np.uint8
)
"""RGB per surface class: 0 grass, 1 dirt, 2 gravel, 3 rock."""
LIDAR_RAYS, LIDAR_FOV_DEG, LIDAR_MAX_RANGE = 675, 270.0, 30.0
JACKAL_HALF_SIZES = (0.21, 0.155, 0.092)
"""Half extents of the Jackal chassis box (m)."""


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion ``[x, y, z, w]`` of ZYX Euler angles (rad)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def terrain_mesh(
    heightfield: np.ndarray, surface: np.ndarray | None, cell_size: float, max_side: int = 100
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangle mesh of a heightfield, downsampled to at most ``max_side`` vertices a side.

    Args:
        heightfield: ``heights[row, col]`` (m), row ↔ y, col ↔ x, origin at the grid
            centre, spacing ``cell_size`` metres.
        surface: same shape, uint8 surface class per cell (or None: all grass).
        cell_size: grid spacing in metres.
        max_side: vertex budget per side.

    Returns:
        ``(vertices (V, 3) float32, triangles (F, 3) uint32, colors (V, 3) uint8)``.
    """
    h = np.asarray(heightfield, dtype=np.float32)
    rows, cols = h.shape
    stride = max(1, int(np.ceil(max(rows, cols) / max_side)))
    ri = np.unique(np.r_[np.arange(0, rows, stride), rows - 1])
    ci = np.unique(np.r_[np.arange(0, cols, stride), cols - 1])
    rr_, cc = np.meshgrid(ri, ci, indexing="ij")
    x = (cc - (cols - 1) / 2.0) * cell_size
    y = (rr_ - (rows - 1) / 2.0) * cell_size
    verts = np.stack([x, y, h[rr_, cc]], axis=-1).reshape(-1, 3).astype(np.float32)
    cls = np.zeros_like(rr_) if surface is None else np.asarray(surface)[rr_, cc]
    colors = SURFACE_COLORS[np.clip(cls, 0, len(SURFACE_COLORS) - 1)].reshape(-1, 3)
    nr, nc = len(ri), len(ci)
    idx = np.arange(nr * nc).reshape(nr, nc)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    tris = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.uint32)
    return verts, tris, colors


def lidar_points(lidar: np.ndarray) -> np.ndarray:
    """LiDAR returns as 3-D points in the body frame (m); rays without a return dropped."""
    ranges = np.asarray(lidar, dtype=np.float32).reshape(-1)
    n = len(ranges)
    yaw = np.deg2rad(-LIDAR_FOV_DEG / 2 + np.arange(n) * LIDAR_FOV_DEG / max(n - 1, 1))
    hit = ranges < 0.999
    r = ranges[hit] * LIDAR_MAX_RANGE
    return np.stack([r * np.cos(yaw[hit]), r * np.sin(yaw[hit]), np.zeros_like(r)], axis=1)


class PredictiveMonitor:
    """The PPL/SC-PPL predictive takeover rule, run alongside an episode for the recording.

    The very rule training uses (:class:`~scppl.algorithms.intervention.PredictiveTakeover`:
    the novice rolled forward closed-loop for ``config.lookahead`` steps, judged for tilt,
    corridor, rollover, stuck and stall, a takeover latched for ``config.latch_steps``),
    with the same thresholds, so a recording shows the decisions training would make.

    Args:
        config: the run's ``TakeoverConfig`` (default: the training defaults).
    """

    def __init__(self, config: Any = None) -> None:
        from scppl.algorithms.intervention import PredictiveTakeover, TakeoverConfig

        self.config = config if config is not None else TakeoverConfig()
        self.rule = PredictiveTakeover(self.config)

    @classmethod
    def from_run(cls, run_dir: str | Path | None) -> PredictiveMonitor:
        """The rule with the thresholds stored in ``run_dir/config.json`` (if any; a run of
        a method without the rule monitors with the training options' defaults)."""
        import dataclasses

        from scppl.algorithms.intervention import TakeoverConfig, TakeoverOptions

        path = Path(run_dir or "") / "config.json"
        if run_dir is None or not path.exists():
            return cls()
        import json

        values, options = json.loads(path.read_text()), dataclasses.asdict(TakeoverOptions())
        if not options.keys() & values.keys():  # its method has no takeover rule
            values.update(options)
        return cls(TakeoverConfig.from_mapping(values))

    def check(
        self, env: Any, action: np.ndarray, expert: Any, policy: Any
    ) -> tuple[np.ndarray, str]:
        """``(predicted positions (≤ H, 3), reason)``; reason ``""`` when the novice may drive.

        No positions while a takeover is latched (the rule predicts nothing then).
        """
        reason = self.rule.decide(
            env.unwrapped,
            expert,
            np.asarray(action, np.float32),
            lambda obs: np.asarray(policy(obs), np.float32),
        )
        return np.array(self.rule.last_positions[1:]).reshape(-1, 3), reason


class Recorder(Observer):
    """An :func:`scppl.rollout.run_episode` observer that logs everything to rerun; its
    :meth:`monitored` driver runs the monitor on every action first.

    Args:
        path: output ``.rrd`` file.
        name: recording name shown in the viewer.
        monitor: log predicted rollouts and intervention markers with this rule.
        agent: the driver, rolled forward closed-loop by the monitor.
        takeover: when the monitor fires, execute the expert's action (as in PPL
            training) instead of only marking the step.
        mesh_side: terrain mesh vertices per side.
        sensor_every: log camera and LiDAR every N-th step (file size).
        lidar_stride: keep every N-th LiDAR ray (file size).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        name: str = "scppl episode",
        monitor: PredictiveMonitor | None = None,
        takeover: bool = False,
        mesh_side: int = 100,
        agent: Agent | None = None,
        sensor_every: int = 1,
        lidar_stride: int = 1,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream("scppl", recording_id=f"{name}")
        self.rec.save(str(self.path))
        self.rec.send_recording_name(name)
        self.monitor, self.takeover, self.mesh_side = monitor, takeover, mesh_side
        self.agent = agent
        self.sensor_every, self.lidar_stride = max(1, sensor_every), max(1, lidar_stride)
        self.expert: Any = None
        self.expert_path: np.ndarray | None = None
        self.positions: list[np.ndarray] = []
        self.interventions: list[np.ndarray] = []
        self.intervened = False

    def _time(self, step: int) -> None:
        self.rec.set_time("step", sequence=step)
        self.rec.set_time("time", duration=step * CONTROL_DT)

    def _pose(self, pose: np.ndarray) -> None:
        pose = np.asarray(pose, dtype=np.float64)
        q = quat_from_rpy(*pose[3:6])
        self.rec.log(
            "world/robot", rr.Transform3D(translation=pose[:3], quaternion=rr.Quaternion(xyzw=q))
        )
        self.positions.append(pose[:3])

    def on_reset(self, ep: Episode) -> None:
        """Log the static scene and the initial pose."""
        u, rec, obs, expert = ep.sim, self.rec, ep.obs, ep.expert
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        verts, tris, cols = terrain_mesh(
            u.heightfield, getattr(u, "surface", None), float(u.cell_size), self.mesh_side
        )
        rec.log(
            "world/terrain",
            rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_colors=cols),
            static=True,
        )
        goals = np.asarray(u.route.goalpoints, dtype=np.float64).reshape(-1, 2)
        gz = surface_height(u.heightfield, float(u.cell_size), goals) + 0.3
        rec.log(
            "world/goalpoints",
            rr.Points3D(
                np.c_[goals, gz],
                radii=float(getattr(u.route, "reach_radius", 1.0)) * 0.5,
                colors=[40, 220, 60],
                labels=[f"g{i}" for i in range(len(goals))],
            ),
            static=True,
        )
        sx, sy, _ = u.route.start_pose
        sz = surface_height(u.heightfield, float(u.cell_size), np.array([[sx, sy]]))[0]
        rec.log(
            "world/start",
            rr.Points3D([[sx, sy, sz + 0.3]], radii=0.4, colors=[60, 120, 255]),
            static=True,
        )
        rec.log(
            "world/robot/body",
            rr.Boxes3D(half_sizes=[JACKAL_HALF_SIZES], colors=[250, 200, 40]),
            static=True,
        )
        self.expert = expert
        if expert is not None:
            self.expert_path = np.asarray(expert.path, dtype=np.float64).reshape(-1, 3)
            rec.log(
                "world/expert_path",
                rr.LineStrips3D(
                    [self.expert_path + [0, 0, 0.05]], radii=0.08, colors=[255, 140, 0]
                ),
                static=True,
            )
        self._time(0)
        s = u.state()
        self._pose(np.r_[np.asarray(s.position), np.asarray(s.rpy)])
        self._sensors(obs)

    def _sensors(self, obs: dict, step: int = 0) -> None:
        if step % self.sensor_every:
            return
        cam = np.ascontiguousarray(np.asarray(obs["camera"]).transpose(1, 2, 0))
        self.rec.log("camera", rr.Image(cam).compress(jpeg_quality=85))
        pts = lidar_points(obs["lidar"])[:: self.lidar_stride]
        self.rec.log("world/robot/lidar", rr.Points3D(pts, radii=0.03, colors=[255, 60, 60]))

    def monitored(self, driver: Driver) -> Driver:
        """``driver``, with :meth:`check` run on each of its actions."""
        return _Monitored(driver, self)

    def check(self, ep: Episode, action: np.ndarray) -> np.ndarray:
        """Run the monitor (if any) on the chosen action; may hand over to the expert."""
        t, env = ep.t, ep.env
        self.intervened = False
        if self.monitor is None:
            return action
        self._time(t)
        policy = self.agent.act if self.agent is not None else (lambda obs: action)
        pos, reason = self.monitor.check(env, action, self.expert, policy)
        color = [255, 40, 40] if reason else [80, 200, 255]
        self.rec.log("world/predicted", rr.LineStrips3D([pos], radii=0.05, colors=[color]))
        self.rec.log("plots/intervention", rr.Scalars(float(bool(reason))))
        if not reason:
            return action
        self.intervened = True
        s = env.unwrapped.state()
        self.interventions.append(np.asarray(s.position, np.float64))
        self.rec.log(
            "world/interventions",
            rr.Points3D([self.interventions[-1]], radii=0.3, colors=[255, 0, 0]),
        )
        self.rec.log("events", rr.TextLog(f"intervention ({reason}) at step {t}", level="WARN"))
        if self.takeover and self.expert is not None:
            return np.asarray(self.expert.act(s), dtype=np.float32)
        return action

    def on_step(self, ep: Episode, step: Step) -> None:
        """Log the new pose, sensors, commands and events at step ``t + 1``."""
        t, obs, info, action = step.t, step.next_obs, step.info, step.action
        self._time(t + 1)
        pose = np.asarray(info["pose"], dtype=np.float64)
        self._pose(pose)
        self._sensors(obs, t + 1)
        rec = self.rec
        rec.log("plots/v", rr.Scalars(float(action[0])))
        rec.log("plots/omega", rr.Scalars(float(action[1])))
        rec.log("plots/roll", rr.Scalars(float(pose[3])))
        rec.log("plots/pitch", rr.Scalars(float(pose[4])))
        if "route_completion" in info:
            rec.log("plots/route_completion", rr.Scalars(float(info["route_completion"])))
        event = str(info.get("event", "running"))
        if event != "running":
            level = "INFO" if event in ("waypoint", "success") else "ERROR"
            rec.log("events", rr.TextLog(f"{event} at step {t + 1}", level=level))
        if t % 20 == 0 or event not in ("running", "waypoint"):  # O(T²/20) points in all
            rec.log(
                "world/trajectory",
                rr.LineStrips3D([np.array(self.positions)], radii=0.06, colors=[250, 200, 40]),
            )

    def close(self) -> None:
        """Log every intervention site (static), flush and close the file."""
        if self.interventions:
            self.rec.log(
                "world/intervention_sites",
                rr.Points3D(np.array(self.interventions), radii=0.15, colors=[200, 0, 0]),
                static=True,
            )
        self.rec.flush()
        self.rec.disconnect()


class _Monitored:
    """A driver whose every action the recorder checks first (:meth:`Recorder.check`)."""

    def __init__(self, inner: Driver, recorder: Recorder) -> None:
        self.inner, self.recorder = inner, recorder

    def reset(self, ep: Episode) -> None:
        self.inner.reset(ep)

    def act(self, ep: Episode) -> np.ndarray:
        return self.recorder.check(ep, self.inner.act(ep))


def record_episode(
    agent: Agent,
    route: EvalRoute,
    out: str | Path,
    *,
    backend: Backend | None = None,
    monitor: PredictiveMonitor | None = None,
    takeover: bool = False,
    max_steps: int | None = None,
    name: str | None = None,
    sensor_every: int = 1,
    lidar_stride: int = 1,
) -> EpisodeTrace:
    """Drive ``agent`` over ``route`` and write the episode to the rerun file ``out``.

    ``sensor_every`` and ``lidar_stride`` thin out camera/LiDAR logging (see
    :class:`Recorder`); the pose, commands and events are logged at every step.
    """
    recorder = Recorder(
        out,
        name=name or f"{route.name}",
        monitor=monitor,
        takeover=takeover,
        agent=agent,
        sensor_every=sensor_every,
        lidar_stride=lidar_stride,
    )
    try:
        with single_threaded_torch():
            driver = recorder.monitored(AgentDriver(agent))
            trace = run_episode(
                agent,
                route,
                backend=backend,
                max_steps=max_steps,
                observers=[recorder],
                driver=driver,
            )
        recorder.rec.log("events", rr.TextLog(f"episode end: {trace.final_event}", level="INFO"))
    finally:
        recorder.close()
    return trace


def read_entities(path: str | Path) -> dict[str, int]:
    """Entity paths in a ``.rrd`` file with their total logged rows (rerun's own reader)."""
    from rerun.chunk import RrdReader

    counts: dict[str, int] = {}
    for chunk in RrdReader(str(path)).stream():
        counts[chunk.entity_path] = counts.get(chunk.entity_path, 0) + chunk.num_rows
    return counts


def expected_entities(with_monitor: bool = False) -> Sequence[str]:
    """Entities every recording holds (plus the monitor's with ``with_monitor``)."""
    base = [
        "/world/terrain",
        "/world/goalpoints",
        "/world/robot",
        "/world/robot/lidar",
        "/world/trajectory",
        "/camera",
        "/plots/v",
        "/events",
    ]
    return base + (["/world/predicted", "/plots/intervention"] if with_monitor else [])
