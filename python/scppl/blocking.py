"""When a leg of a route is blocked: the criterion of the perception benchmark.

A route of the ``"blocked"`` preset (:data:`scppl.routes.ROUTE_SCALES`) must be one that a
controller which never looks cannot drive. Each leg — the straight line from the start to
the first goalpoint, or from one goalpoint to the next — is checked three ways by
:func:`check_leg`:

1. **On the cost map:** the straight line crosses ground the expert's cost map rates
   untraversable, at least :data:`MIN_BLOCK_GAP_M` from either end.
2. **In the simulator:** the blind go-to-goal rule (:func:`blind_action`), started on the
   leg's first point facing its goalpoint, fails to reach it (stuck, rollover or out of
   time) at every speed in :data:`BLIND_SPEEDS`. The cost map is conservative — a cell it
   rejects may still be crossable — so only the physics says the ground really blocks.
3. **In sight:** the block lies at most :data:`MAX_SIGHT_M` beyond the point where the
   expert's planned path leaves the straight line, so a reactive policy sees it (the
   walls of the benchmark stand 0.9–1.4 m tall, above the LiDAR's scan plane at about
   0.35 m and in the camera's view) by the time it must turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scppl import _native

BLIND_SPEEDS = (0.6, 1.0, 1.5)
"""Speeds (m/s) of the blind rule that a blocked leg must stop."""
BLIND_SLOW_SPEED = 0.2
"""The blind rule's speed (m/s) while the goalpoint is more than :data:`BLIND_TURN_DEG` off."""
BLIND_TURN_DEG = 70.0
BLIND_GAIN = 2.0
"""ω = clip(gain · heading, ±2 rad/s)."""
MIN_BLOCK_GAP_M = 1.5
"""The block starts at least this far from a leg's first point and ends this far from its
goalpoint (m), so neither stands on it and the robot has room to see it and turn."""
MAX_SIGHT_M = 15.0
"""Longest distance (m) from where the expert leaves the straight line to the block."""
LEAVE_OFFSET_M = 0.5
"""The expert's path has left the straight line once it is this far from it (m)."""
CONTROL_HZ = 10
SLACK_S = 15.0
"""Time the blind rule gets beyond the leg's length at its speed (s)."""


def blind_action(heading: float, speed: float) -> tuple[float, float]:
    """The blind go-to-goal rule: ``(v, ω)`` from the goalpoint's heading (rad) alone.

    ``ω = clip(2 · heading, ±2)``; ``v = speed``, or 0.2 m/s while the goalpoint is more
    than 70° off the nose.
    """
    omega = float(np.clip(BLIND_GAIN * heading, -2.0, 2.0))
    v = BLIND_SLOW_SPEED if abs(heading) > math.radians(BLIND_TURN_DEG) else float(speed)
    return v, omega


@dataclass(frozen=True)
class LegCheck:
    """What :func:`check_leg` found on one leg.

    Attributes:
        block_m: distance (m) along the straight line to its first untraversable cell,
            or None when the line is clear on the cost map.
        block_end_m: distance (m) along the line to its last untraversable cell, or None.
        blind_events: the blind rule's final event at each of :data:`BLIND_SPEEDS`
            (empty when the cost-map test already failed).
        leave_m: distance (m) along the line at which the expert's path leaves it, or
            None when no path was given (or it never leaves).
        length_m: the leg's straight-line length (m).
    """

    block_m: float | None
    block_end_m: float | None
    blind_events: tuple[str, ...]
    leave_m: float | None
    length_m: float

    @property
    def on_costmap(self) -> bool:
        """The line crosses untraversable ground away from both ends."""
        return (
            self.block_m is not None
            and self.block_end_m is not None
            and self.block_m >= MIN_BLOCK_GAP_M
            and self.block_end_m <= self.length_m - MIN_BLOCK_GAP_M
        )

    @property
    def in_simulator(self) -> bool:
        """The blind rule failed at every speed."""
        return len(self.blind_events) == len(BLIND_SPEEDS) and "success" not in self.blind_events

    @property
    def in_sight(self) -> bool:
        """The block lies within :data:`MAX_SIGHT_M` of where the expert turns off the line
        (true when no path was given: then only the other two tests count)."""
        if self.block_m is None:
            return False
        leave = 0.0 if self.leave_m is None else self.leave_m
        return self.block_m - leave <= MAX_SIGHT_M

    @property
    def blocked(self) -> bool:
        """All three tests pass."""
        return self.on_costmap and self.in_simulator and self.in_sight


BARRIER_RISE_M = 0.35
"""A cell is a barrier where the ground rises this much (m) within :data:`BARRIER_RUN_M`."""
BARRIER_RUN_M = 0.5


def barrier_mask(heights: np.ndarray, cell_size: float) -> np.ndarray:
    """bool (rows, cols): cells at the foot or on the face of a step the Jackal cannot
    climb — the ground rises more than :data:`BARRIER_RISE_M` within :data:`BARRIER_RUN_M`
    (a face steeper than 35°, taller than the bumper). Walls, cliffs and tall rocks are
    barriers; smooth slopes and pit bowls are not. Used to aim legs at such ground before
    the simulator decides (:func:`check_leg`)."""
    h = np.asarray(heights, np.float64)
    k = max(1, int(round(BARRIER_RUN_M / cell_size)))
    rows, cols = h.shape
    pad = np.pad(h, k, mode="edge")
    rise = np.zeros_like(h)
    for dr in range(-k, k + 1):
        for dc in range(-k, k + 1):
            if (dr or dc) and math.hypot(dr, dc) <= k + 1e-9:
                shifted = pad[k + dr : k + dr + rows, k + dc : k + dc + cols]
                np.maximum(rise, shifted - h, out=rise)
    return rise > BARRIER_RISE_M


def line_blocks(
    traversable: np.ndarray, cell_size: float, a: np.ndarray, b: np.ndarray
) -> tuple[float | None, float | None]:
    """First and last distance (m) along ``a → b`` at which the line meets untraversable
    cells of a ``(rows, cols)`` mask (row ↔ y, col ↔ x, origin at the grid centre), sampled
    every half cell; ``(None, None)`` if it meets none. Off-grid samples count as blocked."""
    rows, cols = traversable.shape
    length = float(np.hypot(*(b - a)))
    n = max(2, int(math.ceil(length / (0.5 * cell_size))) + 1)
    s = np.linspace(0.0, length, n)
    pts = a[None, :] + (s / max(length, 1e-9))[:, None] * (b - a)[None, :]
    col = np.rint(pts[:, 0] / cell_size + 0.5 * (cols - 1)).astype(np.int64)
    row = np.rint(pts[:, 1] / cell_size + 0.5 * (rows - 1)).astype(np.int64)
    inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
    hit = ~inside
    hit[inside] = ~traversable[row[inside], col[inside]]
    if not hit.any():
        return None, None
    idx = np.flatnonzero(hit)
    return float(s[idx[0]]), float(s[idx[-1]])


def leave_distance(path_xy: np.ndarray, a: np.ndarray, b: np.ndarray) -> float | None:
    """Distance (m) along ``a → b`` of the first point of ``path_xy`` (the expert's path of
    this leg) more than :data:`LEAVE_OFFSET_M` from the line; None if none is."""
    u = (b - a) / max(float(np.hypot(*(b - a))), 1e-9)
    rel = np.asarray(path_xy, np.float64)[:, :2] - a[None, :]
    along = rel @ u
    off = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    far = np.flatnonzero(off > LEAVE_OFFSET_M)
    return None if far.size == 0 else float(max(along[far[0]], 0.0))


def blind_drive(
    terrain: _native.Terrain, a: np.ndarray, b: np.ndarray, speed: float, reach_radius: float
) -> str:
    """The blind rule's final event driving from ``a`` (facing ``b``) to ``b`` (world m)."""
    length = float(np.hypot(*(b - a)))
    max_steps = int((length / speed + SLACK_S) * CONTROL_HZ)
    config = _native.SimConfig(
        imu_noise=0.0, lidar_noise=0.0, reach_radius=reach_radius, max_steps=max_steps
    )
    yaw = math.atan2(b[1] - a[1], b[0] - a[0])
    sim = _native.Sim(
        terrain, (float(a[0]), float(a[1]), yaw), [(float(b[0]), float(b[1]))], config
    )
    event = "running"
    while event in ("running", "waypoint"):
        _, heading = sim.goal_vector()
        event = sim.step(blind_action(heading, speed))
    return event


def check_leg(
    terrain: _native.Terrain,
    traversable: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    *,
    path_xy: np.ndarray | None = None,
    reach_radius: float = 1.0,
    simulate: bool = True,
) -> LegCheck:
    """Checks one leg ``a → b`` (world ``(x, y)`` in metres) of a route.

    Args:
        terrain: the terrain the route runs on (``scppl._native.Terrain``).
        traversable: the expert's cost map's traversable mask of that terrain.
        a, b: the leg's first point and goalpoint.
        path_xy: the expert's planned path of this leg, ``(N, 2+)``, for the sight test.
        reach_radius: goalpoint reach radius (m) of the blind drives.
        simulate: run the blind drives (skipped anyway when the cost-map test fails).
    """
    a, b = np.asarray(a, np.float64)[:2], np.asarray(b, np.float64)[:2]
    first, last = line_blocks(traversable, float(terrain.cell_size), a, b)
    length = float(np.hypot(*(b - a)))
    leave = None if path_xy is None else leave_distance(path_xy, a, b)
    check = LegCheck(first, last, (), leave, length)
    if not (simulate and check.on_costmap):
        return check
    events = []
    for speed in BLIND_SPEEDS:
        events.append(blind_drive(terrain, a, b, speed, reach_radius))
        if events[-1] == "success":
            break
    return LegCheck(first, last, tuple(events), leave, length)
