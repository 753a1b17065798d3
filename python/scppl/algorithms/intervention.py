"""The predictive takeover rule shared by PPL and SC-PPL (DESIGN.md §7).

At every step the novice is in control, its policy is rolled forward closed-loop for
``lookahead`` control steps in the physics engine (``snapshot`` → ``step`` … → ``restore``,
world unchanged afterwards). The expert takes over if any predicted step shows

- tilt: ``max(|roll|, |pitch|) > max_tilt_deg``;
- drift: ``expert.cross_track_error(position) > corridor_m`` (3-D distance to the expert's
  reference path);
- ``info["event"] == "rollover"`` or ``"stuck"`` (the env's own detectors).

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

REASONS: tuple[str, ...] = ("tilt", "corridor", "rollover", "stuck", "latched")
"""Possible takeover reasons (``latched``: still inside the latch window)."""


@dataclass(frozen=True)
class TakeoverConfig:
    """Thresholds of the predictive takeover rule.

    Attributes:
        lookahead: H, control steps the novice is rolled forward (0.5 s at 10 Hz).
        max_tilt_deg: safety limit on |roll| and |pitch| at any predicted step (degrees).
        corridor_m: half-width of the corridor around ``expert.path`` (metres, 3-D distance).
        latch_steps: control steps a takeover lasts before the rule is re-checked (≥ 1).
    """

    lookahead: int = 5
    max_tilt_deg: float = 30.0
    corridor_m: float = 1.5
    latch_steps: int = 5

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
        snap = sim.snapshot()
        try:
            action = first_action
            for _ in range(self.config.lookahead):
                obs, _, terminated, truncated, info = sim.step(action)
                reason = violation(sim.state(), str(info.get("event", "")), expert, self.config)
                if reason or terminated or truncated:
                    return reason
                action = policy(obs)
            return ""
        finally:
            sim.restore(snap)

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
