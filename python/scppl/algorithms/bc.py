"""Behaviour cloning: the expert drives every step; the policy regresses its actions.

"Offline" in the study's sense: the novice never acts, so the data are exactly the expert's
20K-step demonstration. Gradient steps are interleaved on the trainer's common schedule so
every method gets the same gradient budget on the same number of environment steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from scppl.algorithms.base import Algorithm, Decision, DemoLearner, StepContext, learner_kwargs
from scppl.algorithms.registry import MethodConfig, MethodSpec, register


@dataclass
class BCConfig(MethodConfig):
    """BC has no hyper-parameters beyond the common ones (batch size, learning rate, schedule)."""


class BehaviorCloning(DemoLearner):
    """BC on (s, a_h) pairs collected while the expert drives."""

    name = "bc"

    def act(self, ctx: StepContext) -> Decision:
        """The expert always drives."""
        return Decision(action=ctx.expert_action, expert_in_control=True, reason="bc")

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """Store (s, a_h)."""
        self.demos.add_demo(ctx.obs, ctx.expert_action)


def build(config: Any, rng: np.random.Generator) -> Algorithm:
    """BC from a run's config."""
    return BehaviorCloning(**learner_kwargs(config, rng))


register(MethodSpec("bc", "BC", "#9e9e9e", BCConfig, build, human_in_the_loop=False, keeps_dh=True))
