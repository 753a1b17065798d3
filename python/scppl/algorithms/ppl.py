"""PPL and SC-PPL: one learner, two preference-label strategies (DESIGN.md §7).

The expert takes over when :class:`~scppl.algorithms.intervention.PredictiveTakeover`
predicts the novice fails. On every step the expert drives, with a_n the rejected novice
action, the physics engine predicts (s̃_1 … s̃_L) = ``sim.predict(a_n, L)`` and stores
(s̃_i, a⁺, a⁻ = a_n, i) in D_pref and (s, a_h) in D_h, where

- ``broadcast`` (PPL): a⁺ = a_h, the expert's action at the takeover state s;
- ``state_corrected`` (SC-PPL): a⁺ = π_h(s̃_i), the expert's action at each predicted state.

Loss = L_BC on D_h + λ · L_pref on D_pref with
L_pref = −log σ(β (log π(a⁺|s̃) − log π(a⁻|s̃))). Every pair also records its label error
‖a⁺ − π_h(s̃_i)‖ (env units), zero by construction for SC-PPL.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import numpy as np
import torch

from scppl.algorithms.base import (
    Algorithm,
    Decision,
    Learner,
    StepContext,
    batch_tensors,
    bc_loss,
    preference_loss,
)
from scppl.algorithms.intervention import PredictiveTakeover, TakeoverConfig
from scppl.buffers import DemoBuffer, PreferenceBuffer
from scppl.policy import MultimodalPolicy, PolicyConfig
from scppl.preprocess import denormalize_action

LabelStrategy = Literal["broadcast", "state_corrected"]
"""How a⁺ is chosen at predicted states: PPL broadcasts a_h, SC-PPL queries the expert."""
METHOD_NAMES: dict[str, str] = {"broadcast": "ppl", "state_corrected": "sc-ppl"}
"""Method name of each label strategy."""


class PredictivePreferenceLearning(Algorithm):
    """Predictive takeover + BC on D_h + preference loss on predicted states."""

    loss_keys: ClassVar[tuple[str, ...]] = ("loss", "bc_loss", "pref_loss")

    def __init__(
        self,
        *,
        policy_config: PolicyConfig,
        label_strategy: LabelStrategy,
        horizon: int,
        beta: float,
        takeover: TakeoverConfig,
        capacity: int,
        batch_size: int,
        grad_steps: int,
        lr: float,
        rng: np.random.Generator,
        device: torch.device,
        pref_weight: float = 1.0,
    ) -> None:
        if label_strategy not in METHOD_NAMES:
            raise ValueError(f"label_strategy must be one of {sorted(METHOD_NAMES)}")
        if horizon < 1:
            raise ValueError(f"horizon L must be >= 1, got {horizon}")
        self.name = METHOD_NAMES[label_strategy]
        self.label_strategy, self.horizon, self.beta = label_strategy, horizon, beta
        self.pref_weight = pref_weight
        self.learner = Learner(MultimodalPolicy(policy_config), lr=lr, device=device)
        self.takeover = PredictiveTakeover(takeover)
        self.demos = DemoBuffer(capacity)
        self.prefs = PreferenceBuffer(capacity * horizon)
        self.batch_size, self.grad_steps, self.rng = batch_size, grad_steps, rng
        self.reasons: dict[str, int] = {}

    def _novice(self, obs: dict) -> np.ndarray:
        return denormalize_action(self.learner.mean_action(obs))

    def reset_episode(self) -> None:
        """Clear the takeover latch."""
        self.takeover.reset()

    def act(self, ctx: StepContext) -> Decision:
        """Novice action unless the predictive rule (or its latch) hands control to the expert."""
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
        """On a takeover step: (s, a_h) → D_h and L predicted pairs (s̃_i, a⁺, a_n, i) → D_pref."""
        if not decision.expert_in_control or decision.novice_action is None:
            return
        a_h, a_n = ctx.expert_action, decision.novice_action
        anchor = self.demos.add_demo(ctx.obs, a_h)
        with ctx.timer("prediction"):
            future = ctx.sim.predict(a_n, self.horizon)
        for i, (obs_i, state_i) in enumerate(future[: self.horizon], start=1):
            with ctx.timer("expert"):
                a_star = np.asarray(ctx.expert.act(state_i), np.float32)
            a_pos = a_star if self.label_strategy == "state_corrected" else a_h
            err = float(np.linalg.norm(np.asarray(a_pos, np.float32) - a_star))
            self.prefs.add_pair(obs_i, a_pos, a_n, i, anchor, err)

    def update(self) -> dict[str, float]:
        """``grad_steps`` steps of L_BC(D_h) + λ L_pref(D_pref), one forward pass per step."""
        if len(self.demos) == 0:
            return {}
        dev = self.learner.device
        sums = {"loss": 0.0, "bc_loss": 0.0, "pref_loss": 0.0}
        for _ in range(self.grad_steps):
            obs, (a_h,) = batch_tensors(self.demos.sample(self.batch_size, self.rng), dev, "action")
            n_h = a_h.shape[0]
            if len(self.prefs) > 0:
                obs_p, (a_pos, a_neg) = batch_tensors(
                    self.prefs.sample(self.batch_size, self.rng), dev, "a_pos", "a_neg"
                )
                obs = {k: torch.cat([obs[k], obs_p[k]]) for k in obs}
            mu = self.learner.module(obs)
            l_bc = bc_loss(mu[:n_h], a_h)
            l_pref = (
                preference_loss(mu[n_h:], a_pos, a_neg, self.beta)
                if len(self.prefs) > 0
                else torch.zeros((), device=dev)
            )
            loss = l_bc + self.pref_weight * l_pref
            self.learner.step(loss)
            for k, v in (("loss", loss), ("bc_loss", l_bc), ("pref_loss", l_pref)):
                sums[k] += v.item()
        return {k: v / self.grad_steps for k, v in sums.items()}

    def label_error_by_horizon(self) -> list[float | None]:
        """Mean ‖a⁺ − π_h(s̃_i)‖ for i = 1…L over D_pref (``None`` where no pair exists)."""
        n = len(self.prefs)
        h, e = self.prefs.data["horizon"][:n], self.prefs.data["label_error"][:n]
        return [
            float(e[h == i].mean()) if (h == i).any() else None for i in range(1, self.horizon + 1)
        ]

    def stats(self) -> dict[str, Any]:
        """Buffer sizes, label error by horizon and takeover reasons."""
        return {
            "buffer_sizes": {"D_h": len(self.demos), "D_pref": len(self.prefs)},
            "label_strategy": self.label_strategy,
            "label_error_by_horizon": self.label_error_by_horizon(),
            "takeover_reasons": dict(sorted(self.reasons.items())),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner, D_h, D_pref, latch and reason counters."""
        tensors, meta = self.learner.state_dict("learner.")
        tensors.update(self.demos.state_dict("D_h."))
        tensors.update(self.prefs.state_dict("D_pref."))
        return tensors, {
            "learner": meta,
            "latch_left": self.takeover.latch_left,
            "reasons": self.reasons,
        }

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.learner.load_state_dict(tensors, meta["learner"], "learner.")
        self.demos.load_state_dict(tensors, "D_h.")
        self.prefs.load_state_dict(tensors, "D_pref.")
        self.takeover.latch_left = int(meta["latch_left"])
        self.reasons = {str(k): int(v) for k, v in meta["reasons"].items()}
