"""The settings of one teleop session (``scppl teleop``'s options)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from scppl.errors import ConfigError


def supervise_methods() -> tuple[str, ...]:
    """Learners a person can supervise: the registry's ``supervisable`` ones (HG-DAgger, PPL,
    SC-PPL: the predictive-takeover ones with a D_h)."""
    from scppl.algorithms.registry import REGISTRY

    return tuple(m.name for m in REGISTRY.values() if m.supervisable)


Mode = Literal["drive", "supervise"]


@dataclass
class TeleopConfig:
    """One teleop session.

    Attributes:
        mode: ``drive`` (the person drives; every step a demonstration) or ``supervise``
            (a learner drives; the person takes over).
        method: ``supervise``: the learner, one of :func:`supervise_methods`.
        terrain_seed, route_seed, difficulty, max_steps: the route (env overrides).
        episodes: episodes to drive; steps: stop after this many control steps in all (and
            the learner's buffer budget).
        seed: weights, sampling and episode resets (episode j resets with seed·1 000 003 + j).
        horizon: H, control steps of the predicted rollout (the takeover rule's lookahead);
            5 by default, the lookahead rule's H in training (``scppl train --lookahead``),
            and the longest at which a takeover step, which re-predicts all H steps, keeps
            within 30 ms on a 2-core CPU (docs/teleop.md, "Latency"); 10 takes about 38 ms.
        L: PPL/SC-PPL preference horizon.
        policy: a run directory: the novice in ``drive`` mode, the learner's initial
            weights in ``supervise`` mode.
        out: ``supervise``: directory for the trained policy and ``teleop.json``.
        dataset_id: Minari id ``[namespace/]name-vN`` (the next free version is taken);
            datasets_path: where Minari datasets live (default ``MINARI_DATASETS_PATH``).
        realtime: hold 10 Hz (off for tests and benchmarks).
        show_expert: also draw the expert's own predicted rollout (blue).
        map_span_m: metres across the map panel.
    """

    mode: Mode = "drive"
    method: str | None = None
    terrain_seed: int = 0
    route_seed: int = 0
    difficulty: float | None = None
    max_steps: int | None = None
    episodes: int = 1
    steps: int = 20000
    seed: int = 0
    horizon: int = 5
    L: int = 2
    policy: str | None = None
    out: str | None = None
    dataset_id: str | None = None
    datasets_path: str | None = None
    realtime: bool = True
    show_expert: bool = False
    map_span_m: float = 16.0
    train_overrides: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in ("drive", "supervise"):
            raise ConfigError(f"mode must be 'drive' or 'supervise', got {self.mode!r}")
        if self.mode == "supervise" and self.method not in supervise_methods():
            raise ConfigError(
                f"--supervise needs --method in {supervise_methods()}, got {self.method!r}"
            )
        if self.mode == "drive" and self.method is not None:
            raise ConfigError("--method is for --supervise; --drive has no learner")
        for name, lo, hi in (
            ("episodes", 1, 10**6),
            ("steps", 1, 10**8),
            ("horizon", 1, 200),
            ("L", 1, 100),
        ):
            v = getattr(self, name)
            if not lo <= v <= hi:
                raise ConfigError(f"{name} must be in [{lo}, {hi}], got {v}")
