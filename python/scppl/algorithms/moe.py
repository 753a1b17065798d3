"""Mixture of Experts: K tanh heads over one shared encoder, mixed by a gating softmax.

The action is Σ_k w_k(s) h_k(s). Interaction as in Ensemble DAgger: the novice drives only
while ‖Σ w_k h_k − a_h‖ ≤ τ and the gate-weighted spread of the heads
√(Σ w_k ‖h_k − mean‖²) ≤ χ; the expert labels every visited state. Trained by BC on the
mixture's output.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from torch import nn

from scppl.algorithms.base import (
    Algorithm,
    Decision,
    DemoLearner,
    GateOptions,
    StepContext,
    gated_act,
    learner_kwargs,
)
from scppl.algorithms.registry import MethodSpec, register
from scppl.policy import MultimodalPolicy, PolicyConfig


@dataclass
class MoEConfig(GateOptions):
    """MoE: K heads (``ensemble_size``), τ and χ."""


class MixtureOfExperts(DemoLearner):
    """One :class:`~scppl.policy.MultimodalPolicy` with ``heads`` heads and a gate."""

    name = "moe"
    BUFFER = ("data", "D_agg")

    def __init__(self, *, heads: int, tau: float, chi: float, **common: Any) -> None:
        if heads < 2:
            raise ValueError(f"a mixture needs at least 2 heads, got {heads}")
        self.num_heads, self.tau, self.chi = heads, tau, chi
        super().__init__(**common)

    def make_module(self, policy_config: PolicyConfig) -> nn.Module:
        """One policy with K heads and a gate."""
        return MultimodalPolicy(dataclasses.replace(policy_config, num_heads=self.num_heads))

    def act(self, ctx: StepContext) -> Decision:
        """Novice (mixture) iff within τ of the expert and head spread ≤ χ."""
        return gated_act(self.learner, ctx, self.tau, self.chi)

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """The expert labels every visited state."""
        self.data.add_demo(ctx.obs, ctx.expert_action)


def build(config: Any, rng: np.random.Generator) -> Algorithm:
    """MoE from a run's config."""
    c = config.learner
    return MixtureOfExperts(
        heads=c.ensemble_size, tau=c.tau, chi=c.chi, **learner_kwargs(config, rng)
    )


register(MethodSpec("moe", "MoE", "#59a14f", MoEConfig, build, human_in_the_loop=True))
