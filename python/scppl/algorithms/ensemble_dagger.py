"""Ensemble DAgger (Menda et al., 2019): K bootstrap members and a doubly gated novice.

The novice (the members' mean) drives only while ‖mean − a_h‖ ≤ τ and the members' spread
≤ χ (normalised action units, :func:`~scppl.algorithms.base.gate`); otherwise the expert
drives. The expert labels every visited state. Each member trains on its own online
bootstrap resample (Poisson(1) multiplicities drawn when a state is stored).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from scppl.algorithms.base import (
    Algorithm,
    Decision,
    DemoLearner,
    GateOptions,
    StepContext,
    batch_tensors,
    bc_loss,
    gated_act,
    learner_kwargs,
)
from scppl.algorithms.registry import MethodSpec, register
from scppl.buffers import DemoBuffer
from scppl.policy import EnsemblePolicy, PolicyConfig


@dataclass
class EnsembleDAggerConfig(GateOptions):
    """Ensemble DAgger: K members (``ensemble_size``), τ and χ."""


class EnsembleDAgger(DemoLearner):
    """K = ``members`` independent policies, gated by τ (discrepancy) and χ (spread)."""

    name = "ensemble-dagger"
    BUFFER = ("data", "D_agg")

    def __init__(self, *, members: int, tau: float, chi: float, **common: Any) -> None:
        self.members, self.tau, self.chi = members, tau, chi
        super().__init__(**common)

    def make_module(self, policy_config: PolicyConfig) -> nn.Module:
        """K independent policies."""
        return EnsemblePolicy(policy_config, self.members)

    def make_buffer(self, capacity: int) -> DemoBuffer:
        """D_agg with each member's bootstrap multiplicities."""
        return DemoBuffer(capacity, bootstrap_members=self.members)

    def act(self, ctx: StepContext) -> Decision:
        """Novice (ensemble mean) iff within τ of the expert and spread ≤ χ."""
        return gated_act(self.learner, ctx, self.tau, self.chi)

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """The expert labels every visited state."""
        self.data.add_demo(ctx.obs, ctx.expert_action, self.rng)

    def update(self) -> dict[str, float]:
        """Each step: every member takes a BC step on a batch from its bootstrap resample."""
        if len(self.data) == 0:
            return {}
        total = 0.0
        for _ in range(self.grad_steps):
            losses = []
            for k, member in enumerate(self.learner.module.members):
                batch = self.data.sample_member(k, self.batch_size, self.rng)
                obs, (a,) = batch_tensors(self.learner, batch, self.rng, "action")
                losses.append(bc_loss(member(obs), a))
            loss = torch.stack(losses).sum()
            self.learner.step(loss)
            total += loss.item() / self.members
        mean = total / self.grad_steps
        return {"loss": mean, "bc_loss": mean}


def build(config: Any, rng: np.random.Generator) -> Algorithm:
    """Ensemble DAgger from a run's config."""
    c = config.learner
    return EnsembleDAgger(
        members=c.ensemble_size, tau=c.tau, chi=c.chi, **learner_kwargs(config, rng)
    )


register(
    MethodSpec(
        "ensemble-dagger",
        "Ensemble DAgger",
        "#4e79a7",
        EnsembleDAggerConfig,
        build,
        human_in_the_loop=True,
    )
)
