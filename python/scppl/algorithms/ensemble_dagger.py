"""Ensemble DAgger (Menda et al., 2019): K bootstrap members and a doubly gated novice.

The novice (the members' mean) drives only while ‖mean − a_h‖ ≤ τ and the members' spread
≤ χ (normalised action units, :func:`~scppl.algorithms.base.gate`); otherwise the expert
drives. The expert labels every visited state. Each member trains on its own online
bootstrap resample (Poisson(1) multiplicities drawn when a state is stored).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import torch

from scppl.algorithms.base import (
    Algorithm,
    Decision,
    Learner,
    StepContext,
    batch_tensors,
    bc_loss,
    gated_act,
)
from scppl.buffers import DemoBuffer
from scppl.policy import EnsemblePolicy, PolicyConfig


class EnsembleDAgger(Algorithm):
    """K = ``members`` independent policies, gated by τ (discrepancy) and χ (spread)."""

    name = "ensemble-dagger"
    loss_keys: ClassVar[tuple[str, ...]] = ("loss", "bc_loss")

    def __init__(
        self,
        *,
        policy_config: PolicyConfig,
        members: int,
        tau: float,
        chi: float,
        capacity: int,
        batch_size: int,
        grad_steps: int,
        lr: float,
        rng: np.random.Generator,
        device: torch.device,
    ) -> None:
        self.learner = Learner(EnsemblePolicy(policy_config, members), lr=lr, device=device)
        self.data = DemoBuffer(capacity, bootstrap_members=members)
        self.members, self.tau, self.chi = members, tau, chi
        self.batch_size, self.grad_steps, self.rng = batch_size, grad_steps, rng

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
        device = self.learner.device
        for _ in range(self.grad_steps):
            losses = []
            for k, member in enumerate(self.learner.module.members):
                batch = self.data.sample_member(k, self.batch_size, self.rng)
                obs, (a,) = batch_tensors(batch, device, "action")
                losses.append(bc_loss(member(obs), a))
            loss = torch.stack(losses).sum()
            self.learner.step(loss)
            total += loss.item() / self.members
        mean = total / self.grad_steps
        return {"loss": mean, "bc_loss": mean}

    def stats(self) -> dict[str, Any]:
        """Buffer size; every stored state carries an expert label."""
        return {
            "buffer_sizes": {"D_agg": len(self.data)},
            "expert_labelled_states": len(self.data),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner + aggregated set (with bootstrap multiplicities)."""
        tensors, meta = self.learner.state_dict("learner.")
        tensors.update(self.data.state_dict("D_agg."))
        return tensors, {"learner": meta}

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.learner.load_state_dict(tensors, meta["learner"], "learner.")
        self.data.load_state_dict(tensors, "D_agg.")
