"""Behaviour cloning: the expert drives every step; the policy regresses its actions.

"Offline" in the study's sense: the novice never acts, so the data are exactly the expert's
20K-step demonstration. Gradient steps are interleaved on the trainer's common schedule so
every method gets the same gradient budget on the same number of environment steps.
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
    bc_updates,
)
from scppl.buffers import DemoBuffer
from scppl.policy import MultimodalPolicy, PolicyConfig


class BehaviorCloning(Algorithm):
    """BC on (s, a_h) pairs collected while the expert drives."""

    name = "bc"
    loss_keys: ClassVar[tuple[str, ...]] = ("loss", "bc_loss")

    def __init__(
        self,
        *,
        policy_config: PolicyConfig,
        capacity: int,
        batch_size: int,
        grad_steps: int,
        lr: float,
        rng: np.random.Generator,
        device: torch.device,
    ) -> None:
        self.learner = Learner(MultimodalPolicy(policy_config), lr=lr, device=device)
        self.demos = DemoBuffer(capacity)
        self.batch_size, self.grad_steps, self.rng = batch_size, grad_steps, rng

    def act(self, ctx: StepContext) -> Decision:
        """The expert always drives."""
        return Decision(action=ctx.expert_action, expert_in_control=True, reason="bc")

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """Store (s, a_h)."""
        self.demos.add_demo(ctx.obs, ctx.expert_action)

    def update(self) -> dict[str, float]:
        """``grad_steps`` BC steps on uniformly sampled batches."""
        return bc_updates(self.learner, self.demos, self.batch_size, self.grad_steps, self.rng)

    def stats(self) -> dict[str, Any]:
        """Buffer size; every stored state carries an expert label."""
        return {
            "buffer_sizes": {"D_h": len(self.demos)},
            "expert_labelled_states": len(self.demos),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner + D_h."""
        tensors, meta = self.learner.state_dict("learner.")
        tensors.update(self.demos.state_dict("D_h."))
        return tensors, {"learner": meta}

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.learner.load_state_dict(tensors, meta["learner"], "learner.")
        self.demos.load_state_dict(tensors, "D_h.")
