"""Mixture of Experts: K tanh heads over one shared encoder, mixed by a gating softmax.

The action is Σ_k w_k(s) h_k(s). Interaction as in Ensemble DAgger: the novice drives only
while ‖Σ w_k h_k − a_h‖ ≤ τ and the gate-weighted spread of the heads
√(Σ w_k ‖h_k − mean‖²) ≤ χ; the expert labels every visited state. Trained by BC on the
mixture's output.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import torch

from scppl.algorithms.base import (
    Algorithm,
    Decision,
    Learner,
    StepContext,
    bc_updates,
    gated_act,
)
from scppl.buffers import DemoBuffer
from scppl.policy import MultimodalPolicy, PolicyConfig


class MixtureOfExperts(Algorithm):
    """One :class:`~scppl.policy.MultimodalPolicy` with ``heads`` heads and a gate."""

    name = "moe"
    loss_keys: ClassVar[tuple[str, ...]] = ("loss", "bc_loss")

    def __init__(
        self,
        *,
        policy_config: PolicyConfig,
        heads: int,
        tau: float,
        chi: float,
        capacity: int,
        batch_size: int,
        grad_steps: int,
        lr: float,
        rng: np.random.Generator,
        device: torch.device,
    ) -> None:
        if heads < 2:
            raise ValueError(f"a mixture needs at least 2 heads, got {heads}")
        cfg = dataclasses.replace(policy_config, num_heads=heads)
        self.learner = Learner(MultimodalPolicy(cfg), lr=lr, device=device)
        self.data = DemoBuffer(capacity)
        self.tau, self.chi = tau, chi
        self.batch_size, self.grad_steps, self.rng = batch_size, grad_steps, rng

    def act(self, ctx: StepContext) -> Decision:
        """Novice (mixture) iff within τ of the expert and head spread ≤ χ."""
        return gated_act(self.learner, ctx, self.tau, self.chi)

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """The expert labels every visited state."""
        self.data.add_demo(ctx.obs, ctx.expert_action)

    def update(self) -> dict[str, float]:
        """``grad_steps`` BC steps on the mixture output."""
        return bc_updates(self.learner, self.data, self.batch_size, self.grad_steps, self.rng)

    def stats(self) -> dict[str, Any]:
        """Buffer size; every stored state carries an expert label."""
        return {
            "buffer_sizes": {"D_agg": len(self.data)},
            "expert_labelled_states": len(self.data),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner + aggregated set."""
        tensors, meta = self.learner.state_dict("learner.")
        tensors.update(self.data.state_dict("D_agg."))
        return tensors, {"learner": meta}

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.learner.load_state_dict(tensors, meta["learner"], "learner.")
        self.data.load_state_dict(tensors, "D_agg.")
