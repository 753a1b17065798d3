"""The predictive takeover rule shared by PPL and SC-PPL (DESIGN.md §7).

At every step the novice is in control, its policy is rolled forward closed-loop for
``lookahead`` control steps in the physics engine (``snapshot`` → ``step`` … → ``restore``,
world unchanged afterwards). The expert takes over if any predicted step shows

- tilt: ``max(|roll|, |pitch|) > max_tilt_deg``;
- drift: ``expert.cross_track_error(position) > corridor_m`` (3-D distance to the expert's
  reference path);
- ``info["event"] == "rollover"`` or ``"stuck"`` (the env's own detectors);
- stall (entrapment the env cannot see): after all H steps the novice has advanced less than
  ``min_progress_m`` along the expert's path (:func:`path_progress`). The env's ``stuck``
  detector needs commanded motion, so without this a novice that commands v ≈ 0 (as an
  untrained one does) would sit still until the episode times out, never corrected.

A takeover is latched for ``latch_steps`` control steps (the triggering one included), after
which the rule is checked again at every step. A predicted ``success`` or ``timeout`` ends
the roll-out without a violation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from scppl.algorithms.base import ExpertLike, Sim
from scppl.types import RobotState

REASONS: tuple[str, ...] = ("tilt", "corridor", "rollover", "stuck", "stall", "latched")
"""Possible takeover reasons (``latched``: still inside the latch window)."""


@dataclass(frozen=True)
class TakeoverConfig:
    """Thresholds of the predictive takeover rule.

    Attributes:
        lookahead: H, control steps the novice is rolled forward (0.5 s at 10 Hz).
        max_tilt_deg: safety limit on |roll| and |pitch| at any predicted step (degrees).
        corridor_m: half-width of the corridor around ``expert.path`` (metres, 3-D distance).
        latch_steps: control steps a takeover lasts before the rule is re-checked (≥ 1).
        min_progress_m: least progress along ``expert.path`` over the H predicted steps
            (metres; 0.05 m in 0.5 s = 0.1 m/s); ≤ 0 disables the stall check.
    """

    lookahead: int = 5
    max_tilt_deg: float = 30.0
    corridor_m: float = 1.5
    latch_steps: int = 5
    min_progress_m: float = 0.05

    def __post_init__(self) -> None:
        if self.lookahead < 1 or self.latch_steps < 1:
            raise ValueError("lookahead and latch_steps must be >= 1")


def violation(state: RobotState, event: str, expert: ExpertLike, cfg: TakeoverConfig) -> str:
    """Reason a (predicted) step is unsafe, or ``""`` when it is fine."""
    if event in ("rollover", "stuck"):
        return event
    if max(abs(float(state.rpy[0])), abs(float(state.rpy[1]))) > math.radians(cfg.max_tilt_deg):
        return "tilt"
    if expert.cross_track_error(np.asarray(state.position)) > cfg.corridor_m:
        return "corridor"
    return ""


def path_progress(path: np.ndarray, start_xyz: np.ndarray, end_xyz: np.ndarray) -> float:
    """Arc length (m) along ``path`` (N, 3) from the projection of ``start`` to that of ``end``.

    Planar (x, y) projection onto the nearest segment; negative when driving backwards.
    """
    xy = np.asarray(path, np.float64)[:, :2]
    if len(xy) < 2:
        return float(np.linalg.norm(np.asarray(end_xyz)[:2] - np.asarray(start_xyz)[:2]))
    a, ab = xy[:-1], np.diff(xy, axis=0)
    den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    cum = np.concatenate([[0.0], np.cumsum(np.sqrt(den))])

    def arc(p: np.ndarray) -> float:
        t = np.clip(np.einsum("ij,ij->i", p[:2] - a, ab) / den, 0.0, 1.0)
        off = a + t[:, None] * ab - p[:2]
        i = int(np.argmin(np.einsum("ij,ij->i", off, off)))
        return float(cum[i] + t[i] * (cum[i + 1] - cum[i]))

    return arc(np.asarray(end_xyz, np.float64)) - arc(np.asarray(start_xyz, np.float64))


class PredictiveTakeover:
    """Stateful rule: holds the latch counter of the current episode."""

    def __init__(self, config: TakeoverConfig) -> None:
        self.config = config
        self.latch_left = 0

    def reset(self) -> None:
        """Clear the latch (episode start)."""
        self.latch_left = 0

    def predict_failure(
        self,
        sim: Sim,
        expert: ExpertLike,
        first_action: np.ndarray,
        policy: Callable[[dict], np.ndarray],
    ) -> str:
        """Roll the novice forward closed-loop; return the first violation's reason or ``""``."""
        cfg = self.config
        start = np.asarray(sim.state().position)
        snap = sim.snapshot()
        try:
            action = first_action
            for h in range(cfg.lookahead):
                obs, _, terminated, truncated, info = sim.step(action)
                state = sim.state()
                reason = violation(state, str(info.get("event", "")), expert, cfg)
                if reason or terminated or truncated:
                    return reason
                if h + 1 < cfg.lookahead:
                    action = policy(obs)
        finally:
            sim.restore(snap)
        if cfg.min_progress_m > 0 and (
            path_progress(expert.path, start, state.position) < cfg.min_progress_m
        ):
            return "stall"
        return ""

    def decide(
        self,
        sim: Sim,
        expert: ExpertLike,
        first_action: np.ndarray,
        policy: Callable[[dict], np.ndarray],
    ) -> str:
        """Reason the expert drives this step (``""``: the novice drives)."""
        if self.latch_left > 0:
            self.latch_left -= 1
            return "latched"
        reason = self.predict_failure(sim, expert, first_action, policy)
        if reason:
            self.latch_left = self.config.latch_steps - 1
        return reason
