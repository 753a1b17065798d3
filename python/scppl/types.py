"""Plain data shared across scppl: the robot's privileged state and a route.

Frames (docs/architecture.md): world ENU, z up; body x forward, y left, z up; SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

ACTION_LOW = np.array([-2.0, -2.0], dtype=np.float32)
"""Lower action bounds: (v m/s, omega rad/s)."""
ACTION_HIGH = np.array([2.0, 2.0], dtype=np.float32)
"""Upper action bounds: (v m/s, omega rad/s)."""


@dataclass(frozen=True)
class RobotState:
    """The privileged state an expert needs, at the current or a predicted step.

    Attributes:
        position: chassis origin in the world (m), shape (3,).
        quaternion: orientation ``[x, y, z, w]``, shape (4,).
        rpy: ZYX Euler angles ``[roll, pitch, yaw]`` (rad), shape (3,).
        lin_vel_body: linear velocity in the body frame (m/s), shape (3,).
        ang_vel_body: angular velocity in the body frame (rad/s), shape (3,).
        wheel_speeds: FL, FR, RL, RR wheel spin (rad/s), shape (4,).
        waypoint_index: index of the goalpoint currently being driven to.
        step: control steps since reset.
    """

    position: np.ndarray
    quaternion: np.ndarray
    rpy: np.ndarray
    lin_vel_body: np.ndarray
    ang_vel_body: np.ndarray
    wheel_speeds: np.ndarray
    waypoint_index: int
    step: int

    @property
    def xy(self) -> np.ndarray:
        """Planar position (x, y) in metres."""
        return self.position[:2]

    @property
    def yaw(self) -> float:
        """Heading in radians."""
        return float(self.rpy[2])


@dataclass(frozen=True)
class Route:
    """A start pose and an ordered list of goalpoints on one terrain.

    Attributes:
        start_pose: ``(x, y, yaw)`` in metres and radians.
        goalpoints: shape (N, 2), world (x, y) of each goalpoint in metres.
        reach_radius: a goalpoint counts as reached within this distance (m).
    """

    start_pose: tuple[float, float, float]
    goalpoints: np.ndarray
    reach_radius: float = 1.0
    meta: dict = field(default_factory=dict)
