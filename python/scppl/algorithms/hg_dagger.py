"""HG-DAgger (Kelly et al., ICRA 2019): the expert takes over, the novice imitates the takeovers.

Human-gated DAgger: the novice drives until the supervising expert judges it unsafe and
takes control; the expert then drives, and every state it drives from is stored with its
action in D_h. The novice is trained by behaviour cloning on D_h only — states where the
novice drove carry no label (unlike Ensemble DAgger, where the expert labels every visited
state). Kelly et al. §III.

The "human gate" here is the same rule PPL and SC-PPL use,
:class:`~scppl.algorithms.intervention.PredictiveTakeover` with the run's takeover settings
(``registry.takeover_config``), so that HG-DAgger against PPL isolates PPL's preference term:
the same takeover rule and the same kind of D_h, BC on D_h alone (PPL adds λ · L_pref).
With a novice the rule never flags, D_h stays empty and :meth:`HGDAgger.update` does nothing.

Hyper-parameters: none beyond BC's. The batch size, learning rate and the
``grad_steps`` / ``update_every`` schedule are the run's (the study's common budget);
Kelly et al. retrain after each epoch of data collection, which here is the trainer's
interleaved schedule shared by every method. The paper's learned doubt threshold τ (the
ensemble's variance at takeover states, for deployment-time risk estimates) is not part of
training and is left out.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import torch

from scppl.algorithms.base import Algorithm, Decision, Learner, StepContext, bc_updates
from scppl.algorithms.intervention import PredictiveTakeover, TakeoverConfig
from scppl.buffers import DemoBuffer
from scppl.policy import MultimodalPolicy, PolicyConfig
from scppl.preprocess import denormalize_action


class HGDAgger(Algorithm):
    """Predictive takeover (PPL's) + BC on the expert's intervention segments (D_h)."""

    name = "hg-dagger"
    loss_keys: ClassVar[tuple[str, ...]] = ("loss", "bc_loss")

    def __init__(
        self,
        *,
        policy_config: PolicyConfig,
        takeover: TakeoverConfig,
        capacity: int,
        batch_size: int,
        grad_steps: int,
        lr: float,
        rng: np.random.Generator,
        device: torch.device,
    ) -> None:
        self.learner = Learner(MultimodalPolicy(policy_config), lr=lr, device=device)
        self.takeover = PredictiveTakeover(takeover)
        self.demos = DemoBuffer(capacity)
        self.batch_size, self.grad_steps, self.rng = batch_size, grad_steps, rng
        self.reasons: dict[str, int] = {}

    def _novice(self, obs: dict) -> np.ndarray:
        return denormalize_action(self.learner.mean_action(obs))

    def reset_episode(self) -> None:
        """Clear the takeover latch/hold (episode start)."""
        self.takeover.reset()

    def act(self, ctx: StepContext) -> Decision:
        """The novice drives unless the predictive rule (or its latch) hands over."""
        with ctx.timer("inference"):
            a_n = self._novice(ctx.obs)
        with ctx.timer("prediction"):
            reason = self.takeover.decide(
                ctx.sim, ctx.expert, a_n, self._novice, version=self.learner.grad_steps
            )
        if not reason:
            return Decision(action=a_n, expert_in_control=False, novice_action=a_n)
        self.reasons[reason] = self.reasons.get(reason, 0) + 1
        return Decision(ctx.expert_action, expert_in_control=True, novice_action=a_n, reason=reason)

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """(s, a_h) → D_h on every step the expert drives; nothing otherwise."""
        if decision.expert_in_control:
            self.demos.add_demo(ctx.obs, ctx.expert_action)

    def update(self) -> dict[str, float]:
        """``grad_steps`` BC steps on D_h (``{}`` while it is empty)."""
        return bc_updates(self.learner, self.demos, self.batch_size, self.grad_steps, self.rng)

    def stats(self) -> dict[str, Any]:
        """Buffer size and takeover reasons."""
        return {
            "buffer_sizes": {"D_h": len(self.demos)},
            "expert_labelled_states": len(self.demos),
            "takeover_reasons": dict(sorted(self.reasons.items())),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner, D_h, the takeover's latch/hold and the reason counters."""
        tensors, meta = self.learner.state_dict("learner.")
        tensors.update(self.demos.state_dict("D_h."))
        return tensors, {
            "learner": meta,
            "latch_left": self.takeover.latch_left,
            "hold_left": self.takeover.hold_left,
            "reasons": self.reasons,
        }

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.learner.load_state_dict(tensors, meta["learner"], "learner.")
        self.demos.load_state_dict(tensors, "D_h.")
        self.takeover.latch_left = int(meta["latch_left"])
        self.takeover.hold_left = int(meta["hold_left"])
        self.reasons = {str(k): int(v) for k, v in meta["reasons"].items()}
