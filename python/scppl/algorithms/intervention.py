"""The predictive takeover rules shared by HG-DAgger, PPL, SC-PPL and PVP (docs/architecture.md).

:class:`TakeoverOptions` are the rule's ``scppl train`` options (a part of those learners'
configs) and :class:`TakeoverGate` the component they drive with: the rule, the decision it
gives and the reasons counted.

The novice's policy is rolled forward closed-loop in the physics engine (``snapshot`` →
``step`` … → ``restore``, world unchanged afterwards). The expert takes over if any predicted
step shows

- tilt: ``max(|roll|, |pitch|) > max_tilt_deg``;
- drift: ``expert.cross_track_error(position) > corridor_m`` (3-D distance to the expert's
  reference path);
- ``info["event"] == "rollover"`` or ``"stuck"`` (the env's own detectors);
- stall (entrapment the env cannot see): over the whole prediction the novice advances less
  than ``min_progress_mps`` × its duration along the expert's path (:func:`path_progress`).
  The env's ``stuck`` detector needs commanded motion, so without this a novice that commands
  v ≈ 0 (as an untrained one does) would sit still until the episode times out, never
  corrected.

Two cadences (``TakeoverConfig.rule``):

- ``lookahead`` (this project's first reading): predict ``lookahead`` steps at every step the
  novice drives; a takeover is latched for ``latch_steps`` steps (the triggering one
  included), after which the rule is checked again at every step.
- ``reference`` (the PPL code): predict ``predict_steps`` steps, but decide only at episode
  steps 0, ``decide_every``, 2·``decide_every``, … and hold that decision — expert or novice
  — until the next decision point.

A predicted ``success`` or ``timeout`` ends the roll-out without a violation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Literal

import numpy as np

from scppl.algorithms.base import Decision, ExpertLike, Sim, StepContext
from scppl.algorithms.registry import MethodConfig, option
from scppl.metrics import CONTROL_DT
from scppl.types import RobotState

REASONS: tuple[str, ...] = ("tilt", "corridor", "rollover", "stuck", "stall", "latched")
"""Possible takeover reasons (``latched``: still inside the latch window)."""


TakeoverRule = Literal["lookahead", "reference"]
"""When the rule predicts and how long a decision lasts (see the module docstring)."""


@dataclass(frozen=True)
class TakeoverConfig:
    """Thresholds and cadence of the predictive takeover rule.

    Attributes:
        rule: ``lookahead`` (predict every step, latch takeovers) or ``reference`` (decide
            every ``decide_every`` steps from a ``predict_steps`` prediction, hold it).
        lookahead: ``lookahead`` rule: H, control steps the novice is rolled forward.
        latch_steps: ``lookahead`` rule: steps a takeover lasts before re-checking (≥ 1).
        predict_steps: ``reference`` rule: control steps the novice is rolled forward.
        decide_every: ``reference`` rule: control steps between decisions (≥ 1).
        max_tilt_deg: safety limit on |roll| and |pitch| at any predicted step (degrees).
        corridor_m: half-width of the corridor around ``expert.path`` (metres, 3-D distance).
        min_progress_mps: least mean progress speed along ``expert.path`` over a prediction
            (m/s; 0.1 m/s is 0.05 m in 5 steps, 0.2 m in 20); ≤ 0 disables the stall check.
        reuse_forecast: ``lookahead`` rule: slide the last verified forecast by one step
            while the novice keeps driving with the same weights, instead of re-predicting
            all H steps (identical decisions, see :class:`PredictiveTakeover`).
    """

    rule: TakeoverRule = "lookahead"
    lookahead: int = 5
    latch_steps: int = 5
    predict_steps: int = 20
    decide_every: int = 10
    max_tilt_deg: float = 30.0
    corridor_m: float = 1.5
    min_progress_mps: float = 0.1
    reuse_forecast: bool = True

    def __post_init__(self) -> None:
        if self.rule not in ("lookahead", "reference"):
            raise ValueError(f"takeover rule must be 'lookahead' or 'reference', got {self.rule!r}")
        for name in ("lookahead", "latch_steps", "predict_steps", "decide_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    @property
    def horizon(self) -> int:
        """Control steps one prediction covers under the chosen rule."""
        return self.lookahead if self.rule == "lookahead" else self.predict_steps

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> TakeoverConfig:
        """The fields of ``values`` (e.g. a run's ``config.json``) that name a field here;
        ``takeover`` is read as ``rule``."""
        names = {f.name for f in fields(cls)}
        kw = {k: values[k] for k in names if k in values}
        if "takeover" in values:
            kw["rule"] = values["takeover"]
        if "min_progress_m" in values and "min_progress_mps" not in values:  # older runs
            steps = kw.get("lookahead", cls.lookahead)
            kw["min_progress_mps"] = values["min_progress_m"] / (steps * CONTROL_DT)
        return cls(**kw)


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


@dataclass
class Forecast:
    """A verified roll-out: positions of s_t … s_{t+H}, and the world and observation at s_{t+H}."""

    version: int | None
    positions: list[np.ndarray]
    tail: Any
    tail_obs: dict[str, np.ndarray]


class PredictiveTakeover:
    """Stateful rule: the latch counter and the last forecast of the current episode.

    While the novice keeps driving with unchanged weights (same ``version``) the world follows
    the last forecast exactly (deterministic simulator and policy), so s_{t+1} … s_{t+H} are
    already verified and only s_{t+H+1} is new: with ``reuse_forecast`` the rule restores the
    forecast's tail, predicts that one step, and slides the window — the same decisions as a
    full H-step roll-out at about 1/H of the cost.
    """

    def __init__(self, config: TakeoverConfig) -> None:
        self.config = config
        self.latch_left = 0
        """Steps the expert still holds control without a new prediction."""
        self.hold_left = 0
        """``reference`` rule: steps the novice still drives without a new prediction."""
        self.forecast: Forecast | None = None
        self.rollouts = {"full": 0, "slid": 0}
        self.last_positions: list[np.ndarray] = []
        """Positions of the last roll-out checked, s_t first (for recordings)."""

    def reset(self) -> None:
        """Clear the latch, the hold and the forecast (episode start)."""
        self.latch_left = self.hold_left = 0
        self.forecast = None

    def predict_failure(
        self,
        sim: Sim,
        expert: ExpertLike,
        first_action: np.ndarray,
        policy: Callable[[dict], np.ndarray],
        version: int | None = None,
    ) -> str:
        """Roll the novice forward ``config.horizon`` steps closed-loop; the first violation's
        reason or ``""``."""
        cfg = self.config
        self.forecast, positions = None, [np.array(sim.state().position, np.float64)]
        self.last_positions = positions
        self.rollouts["full"] += 1
        snap = sim.snapshot()
        try:
            action = first_action
            for h in range(cfg.horizon):
                obs, _, terminated, truncated, info = sim.step(action)
                state = sim.state()
                positions.append(np.array(state.position, np.float64))
                reason = violation(state, str(info.get("event", "")), expert, cfg)
                if reason or terminated or truncated:
                    return reason
                if h + 1 < cfg.horizon:
                    action = policy(obs)
            tail = sim.snapshot()
        finally:
            sim.restore(snap)
        return self._accept(expert, Forecast(version, positions, tail, _copy(obs)))

    def _slide(self, sim: Sim, expert: ExpertLike, policy: Callable[[dict], np.ndarray]) -> str:
        """Extend the current forecast by one predicted step (see the class docstring)."""
        f, self.forecast = self.forecast, None
        assert f is not None
        self.rollouts["slid"] += 1
        now = sim.snapshot()
        try:
            sim.restore(f.tail)
            obs, _, terminated, truncated, info = sim.step(policy(f.tail_obs))
            state = sim.state()
            positions = [*f.positions[1:], np.array(state.position, np.float64)]
            self.last_positions = positions
            reason = violation(state, str(info.get("event", "")), expert, self.config)
            if reason or terminated or truncated:
                return reason
            tail = sim.snapshot()
        finally:
            sim.restore(now)
        return self._accept(expert, Forecast(f.version, positions, tail, _copy(obs)))

    def _accept(self, expert: ExpertLike, forecast: Forecast) -> str:
        """Stall check over the whole window; keeps the forecast if the novice may drive."""
        cfg = self.config
        start, end = forecast.positions[0], forecast.positions[-1]
        floor = cfg.min_progress_mps * (len(forecast.positions) - 1) * CONTROL_DT
        if cfg.min_progress_mps > 0 and path_progress(expert.path, start, end) < floor:
            return "stall"
        if cfg.reuse_forecast and cfg.rule == "lookahead":
            self.forecast = forecast
        return ""

    def _can_slide(self, sim: Sim, version: int | None) -> bool:
        f = self.forecast
        return (
            f is not None
            and version is not None
            and f.version == version
            and np.array_equal(np.asarray(sim.state().position, np.float64), f.positions[1])
        )

    def decide(
        self,
        sim: Sim,
        expert: ExpertLike,
        first_action: np.ndarray,
        policy: Callable[[dict], np.ndarray],
        version: int | None = None,
    ) -> str:
        """Reason the expert drives this step (``""``: the novice drives).

        ``version`` identifies the policy weights (e.g. the gradient-step count); a forecast
        is reused only under the same version. ``None`` disables reuse.
        """
        if self.latch_left > 0:
            self.latch_left -= 1
            self.forecast, self.last_positions = None, []
            return "latched"
        if self.hold_left > 0:
            self.hold_left -= 1
            self.last_positions = []
            return ""
        if self.config.rule == "reference":
            reason = self.predict_failure(sim, expert, first_action, policy)
            hold = self.config.decide_every - 1
            self.latch_left, self.hold_left = (hold, 0) if reason else (0, hold)
            return reason
        if self._can_slide(sim, version):
            reason = self._slide(sim, expert, policy)
        else:
            reason = self.predict_failure(sim, expert, first_action, policy, version)
        if reason:
            self.latch_left = self.config.latch_steps - 1
        return reason


def _copy(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: np.array(v, copy=True) for k, v in obs.items()}


@dataclass
class TakeoverOptions(MethodConfig):
    """The predictive takeover rule's options (part of the configs of the learners using it)."""

    POSITIVE: ClassVar[tuple[str, ...]] = (
        "lookahead",
        "latch_steps",
        "predict_steps",
        "decide_every",
    )

    takeover: TakeoverRule = option(
        "reference",
        "takeover rule: lookahead (predict every step, latch) | reference (decide every "
        "--decide-every steps from a --predict-steps prediction, hold it)",
    )
    lookahead: int = option(5, "lookahead takeover: H, control steps predicted ahead")
    latch_steps: int = option(5, "lookahead takeover: steps a takeover lasts")
    predict_steps: int = option(20, "reference takeover: control steps predicted ahead")
    decide_every: int = option(10, "reference takeover: steps between decisions")
    max_tilt_deg: float = option(30.0, "takeover: predicted |roll| or |pitch| limit (deg)")
    corridor_m: float = option(1.5, "takeover: predicted cross-track error limit (m)")
    min_progress_mps: float = option(
        0.1, "takeover: least mean progress along the path over a prediction (m/s)"
    )

    def takeover_config(self) -> TakeoverConfig:
        """The rule's settings."""
        return TakeoverConfig(
            rule=self.takeover,
            lookahead=self.lookahead,
            latch_steps=self.latch_steps,
            predict_steps=self.predict_steps,
            decide_every=self.decide_every,
            max_tilt_deg=self.max_tilt_deg,
            corridor_m=self.corridor_m,
            min_progress_mps=self.min_progress_mps,
        )


class TakeoverGate(PredictiveTakeover):
    """The rule as the learners drive with it: who drives this step, and the reasons counted
    (HG-DAgger, PPL, SC-PPL, PVP)."""

    def __init__(self, config: TakeoverConfig) -> None:
        super().__init__(config)
        self.reasons: dict[str, int] = {}

    def hand_over(
        self,
        ctx: StepContext,
        a_n: np.ndarray,
        policy: Callable[[dict], np.ndarray],
        version: int | None,
    ) -> Decision:
        """The novice's ``a_n`` unless the rule (or its latch) hands control to the expert."""
        with ctx.timer("prediction"):
            reason = self.decide(ctx.sim, ctx.expert, a_n, policy, version=version)
        if not reason:
            return Decision(action=a_n, expert_in_control=False, novice_action=a_n)
        self.reasons[reason] = self.reasons.get(reason, 0) + 1
        return Decision(ctx.expert_action, expert_in_control=True, novice_action=a_n, reason=reason)

    def stats(self) -> dict[str, Any]:
        """``takeover_reasons``, sorted."""
        return {"takeover_reasons": dict(sorted(self.reasons.items()))}

    def state(self) -> dict[str, Any]:
        """Latch, hold and reason counters (checkpoint data)."""
        return {"latch_left": self.latch_left, "hold_left": self.hold_left, "reasons": self.reasons}

    def load_state(self, meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state`."""
        self.latch_left = int(meta["latch_left"])
        self.hold_left = int(meta.get("hold_left", 0))
        self.reasons = {str(k): int(v) for k, v in meta["reasons"].items()}
