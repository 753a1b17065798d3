"""Behaviour cloning: the expert drives every step; the policy regresses its actions.

"Offline" in the study's sense: the novice never acts, so the data are exactly the expert's
20K-step demonstration. Gradient steps are interleaved on the trainer's common schedule so
every method gets the same gradient budget on the same number of environment steps.

``dart_noise`` > 0 is DART (Laskey et al. 2017, "DART: Noise Injection for Robust Imitation
Learning"): the executed action is the expert's plus Gaussian noise, while the label stored
is the expert's clean action at the state reached. The demonstrations then cover the states
a slightly wrong policy drifts into, with the expert's correction at each. The noise is
drawn fresh every control step from the learner's generator, isotropic in env units.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from scppl.algorithms.base import Algorithm, Decision, DemoLearner, StepContext, learner_kwargs
from scppl.algorithms.registry import MethodConfig, MethodSpec, option, register
from scppl.errors import ConfigError
from scppl.types import ACTION_HIGH, ACTION_LOW

MAX_DART_NOISE = 2.0
"""Largest ``dart_noise`` (the action bound, m/s and rad/s)."""


@dataclass
class BCConfig(MethodConfig):
    """BC's one option: DART's noise on the expert's driving (0: plain BC)."""

    dart_noise: float = option(
        0.0,
        "DART: std of Gaussian noise (m/s, rad/s) added to the expert's executed action; "
        "the clean expert action is the label (0: off)",
    )

    def validate(self) -> None:
        """Raise ConfigError unless ``dart_noise`` is in [0, MAX_DART_NOISE]."""
        if not 0.0 <= self.dart_noise <= MAX_DART_NOISE:
            raise ConfigError(
                f"dart_noise must be in [0, {MAX_DART_NOISE}] (m/s, rad/s), got {self.dart_noise}"
            )
        super().validate()


class BehaviorCloning(DemoLearner):
    """BC on (s, a_h) pairs collected while the expert drives (with DART's noise, if set)."""

    name = "bc"

    def __init__(self, *, dart_noise: float = 0.0, **common: Any) -> None:
        self.dart_noise = float(dart_noise)
        super().__init__(**common)

    def act(self, ctx: StepContext) -> Decision:
        """The expert always drives (its action plus DART's noise, when set)."""
        action = ctx.expert_action
        if self.dart_noise > 0:
            noise = self.rng.normal(0.0, self.dart_noise, size=2).astype(np.float32)
            action = np.clip(action + noise, ACTION_LOW, ACTION_HIGH).astype(np.float32)
        return Decision(action=action, expert_in_control=True, reason="bc")

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """Store (s, a_h)."""
        self.demos.add_demo(ctx.obs, ctx.expert_action)


def build(config: Any, rng: np.random.Generator) -> Algorithm:
    """BC from a run's config."""
    return BehaviorCloning(dart_noise=config.learner.dart_noise, **learner_kwargs(config, rng))


register(MethodSpec("bc", "BC", "#9e9e9e", BCConfig, build, human_in_the_loop=False, keeps_dh=True))
