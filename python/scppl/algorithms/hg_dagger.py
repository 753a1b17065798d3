"""HG-DAgger (Kelly et al., ICRA 2019): the expert takes over, the novice imitates the takeovers.

Human-gated DAgger: the novice drives until the supervising expert judges it unsafe and
takes control; the expert then drives, and every state it drives from is stored with its
action in D_h. The novice is trained by behaviour cloning on D_h only — states where the
novice drove carry no label (unlike Ensemble DAgger, where the expert labels every visited
state). Kelly et al. §III.

The "human gate" here is the same component PPL and SC-PPL use,
:class:`~scppl.algorithms.intervention.TakeoverGate` with the run's takeover settings
(:class:`HGDAggerConfig`), so that HG-DAgger against PPL isolates PPL's preference term:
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
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from scppl.algorithms.base import Algorithm, Decision, DemoLearner, StepContext, learner_kwargs
from scppl.algorithms.intervention import TakeoverConfig, TakeoverGate, TakeoverOptions
from scppl.algorithms.registry import MethodSpec, register
from scppl.preprocess import denormalize_action


@dataclass
class HGDAggerConfig(TakeoverOptions):
    """HG-DAgger: the takeover rule's options; nothing beyond BC's otherwise."""


class HGDAgger(DemoLearner):
    """Predictive takeover (PPL's) + BC on the expert's intervention segments (D_h)."""

    name = "hg-dagger"

    def __init__(self, *, takeover: TakeoverConfig, **common: Any) -> None:
        super().__init__(**common)
        self.takeover = TakeoverGate(takeover)

    def _novice(self, obs: dict) -> np.ndarray:
        return denormalize_action(self.learner.mean_action(obs))

    def reset_episode(self) -> None:
        """Clear the takeover latch/hold (episode start)."""
        self.takeover.reset()

    def act(self, ctx: StepContext) -> Decision:
        """The novice drives unless the predictive rule (or its latch) hands over."""
        with ctx.timer("inference"):
            a_n = self._novice(ctx.obs)
        return self.takeover.hand_over(ctx, a_n, self._novice, self.learner.grad_steps)

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """(s, a_h) → D_h on every step the expert drives; nothing otherwise."""
        if decision.expert_in_control:
            self.demos.add_demo(ctx.obs, ctx.expert_action)

    def stats(self) -> dict[str, Any]:
        """Buffer size and takeover reasons."""
        return {**super().stats(), **self.takeover.stats()}

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner, D_h, the takeover's latch/hold and the reason counters."""
        tensors, meta = super().state_dict()
        return tensors, {**meta, **self.takeover.state()}

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        super().load_state_dict(tensors, meta)
        self.takeover.load_state(meta)


def build(config: Any, rng: np.random.Generator) -> Algorithm:
    """HG-DAgger from a run's config."""
    return HGDAgger(takeover=config.learner.takeover_config(), **learner_kwargs(config, rng))


register(
    MethodSpec(
        "hg-dagger",
        "HG-DAgger",
        "#76b7b2",
        HGDAggerConfig,
        build,
        human_in_the_loop=True,
        supervisable=True,
        predictive=True,
        keeps_dh=True,
        optional=True,
    )
)
