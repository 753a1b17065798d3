"""PPL and SC-PPL: one learner, two preference-label strategies (docs/architecture.md).

The expert takes over when :class:`~scppl.algorithms.intervention.PredictiveTakeover`
predicts the novice fails. On every step the expert drives, with a_n the rejected novice
action, the physics engine predicts (s̃_1 … s̃_L) = ``sim.predict(a_n, L)`` (s̃_0 = s, the
takeover state), (s, a_h) goes to D_h and L pairs go to D_pref:

- ``pairs="study"`` (the study's Alg. 1–2): (s̃_i, a⁺_i) ≻ (s̃_i, a_n), i = 1…L, one state;
- ``pairs="reference"`` (the PPL code): (s̃_k, a⁺_k) ≻ (s̃_{k+1}, a_n), k = 0…L−1: the
  positive at a predicted state, the negative at the state the rejected action leads to.

where a⁺ is

- ``broadcast`` (PPL): a_h, the expert's action at the takeover state s;
- ``state_corrected`` (SC-PPL): π_h(s̃_k), the expert's action at the positive's own state.

Loss = w_BC · L_BC(D_h) + λ · L_pref(D_pref) with L_pref one of
:data:`scppl.algorithms.objectives.OBJECTIVES`. DPO and IPO compare against a frozen
reference policy: the novice as it was at the first takeover, the policy whose actions the
pairs reject (DPO's "SFT model"); a BC warm start would need expert data the other methods do
not get. Every pair also records its label error ‖a⁺ − π_h(s⁺)‖ (env units), zero by
construction for SC-PPL. ``pair_ablation`` replaces a⁺ or a⁻ by a uniformly random action
(the PPL paper's "random a⁺ / a⁻" rows).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
import torch

from scppl.algorithms import objectives
from scppl.algorithms.base import (
    Algorithm,
    Decision,
    DemoLearner,
    StepContext,
    bc_loss,
    learner_kwargs,
)
from scppl.algorithms.intervention import TakeoverConfig, TakeoverGate, TakeoverOptions
from scppl.algorithms.registry import MethodSpec, option, register
from scppl.buffers import PreferenceBuffer
from scppl.errors import ConfigError
from scppl.metrics import CONTROL_DT
from scppl.policy import log_prob
from scppl.preprocess import (
    OBS_KEYS,
    denormalize_action,
    normalize_action,
    to_tensors,
)
from scppl.types import ACTION_HIGH, ACTION_LOW

LabelStrategy = Literal["broadcast", "state_corrected"]
"""How a⁺ is chosen at predicted states: PPL broadcasts a_h, SC-PPL queries the expert."""
PairConstruction = Literal["study", "reference"]
"""Where the positive and the negative of a pair sit (see the module docstring)."""
PairAblation = Literal["none", "random-pos", "random-neg"]
"""Replace a⁺ or a⁻ by a uniform random action (ablation only)."""
METHOD_NAMES: dict[str, str] = {"broadcast": "ppl", "state_corrected": "sc-ppl"}
"""Method name of each label strategy."""


@dataclass
class PPLConfig(TakeoverOptions):
    """PPL's and SC-PPL's hyper-parameters: the preference term's and the takeover rule's."""

    POSITIVE: ClassVar[tuple[str, ...]] = ("L", *TakeoverOptions.POSITIVE)

    L: int = option(
        2, "preference horizon: predicted states per takeover step", flags=("--L", "--pref-horizon")
    )
    beta: float = option(0.1, "preference temperature β")
    pref_weight: float = option(1.0, "weight λ of L_pref relative to L_BC")
    pref_objective: str = option(
        "reference",
        "preference objective: study | reference | dpo | ipo | slic",
        choices=tuple(objectives.OBJECTIVES),
    )
    pref_bias: float = option(0.5, "bias b of the reference objective (b · log π(a⁻))")
    pairs: PairConstruction = option(
        "reference", "pairs: study (s̃_i, a⁺ ≻ a_n) | reference (s̃_k, a⁺ ≻ s̃_k+1, a_n)"
    )
    bc_weight: float = option(1.0, "weight of L_BC (0: preference loss only)")
    pair_ablation: PairAblation = option(
        "none", "ablation: replace a⁺ or a⁻ by a uniform random action"
    )

    def validate(self) -> None:
        """Also: a known preference objective."""
        if self.pref_objective not in objectives.OBJECTIVES:
            raise ConfigError(
                f"pref_objective must be one of {sorted(objectives.OBJECTIVES)}, "
                f"got {self.pref_objective!r}"
            )
        super().validate()


class PredictivePreferenceLearning(DemoLearner):
    """Predictive takeover + BC on D_h + a preference objective on predicted states."""

    loss_keys: ClassVar[tuple[str, ...]] = (
        "loss",
        "bc_loss",
        "pref_loss",
        "pref_acc",
        "pref_margin",
        "pos_err",
        "novice_v_jitter",
        "novice_w_jitter",
    )

    def __init__(
        self,
        *,
        label_strategy: LabelStrategy,
        horizon: int,
        beta: float,
        takeover: TakeoverConfig,
        capacity: int,
        pref_weight: float = 1.0,
        bc_weight: float = 1.0,
        objective: str = "study",
        bias: float = objectives.REFERENCE_BIAS,
        pairs: PairConstruction = "study",
        pair_ablation: PairAblation = "none",
        **common: Any,
    ) -> None:
        if label_strategy not in METHOD_NAMES:
            raise ValueError(f"label_strategy must be one of {sorted(METHOD_NAMES)}")
        if horizon < 1:
            raise ValueError(f"horizon L must be >= 1, got {horizon}")
        if pairs not in ("study", "reference"):
            raise ValueError(f"pairs must be 'study' or 'reference', got {pairs!r}")
        if pair_ablation not in ("none", "random-pos", "random-neg"):
            raise ValueError(f"pair_ablation must be none|random-pos|random-neg: {pair_ablation!r}")
        self.name = METHOD_NAMES[label_strategy]
        self.label_strategy, self.horizon, self.beta = label_strategy, horizon, beta
        self.pref_weight, self.bc_weight = pref_weight, bc_weight
        self.objective_name, self.objective = objective, objectives.get(objective)
        self.bias, self.pairs, self.pair_ablation = bias, pairs, pair_ablation
        super().__init__(capacity=capacity, **common)
        self.reference_policy: torch.nn.Module | None = None
        self.takeover = TakeoverGate(takeover)
        self.prefs = PreferenceBuffer(capacity * horizon, two_states=pairs == "reference")
        # Novice jitter: |Δv|, |Δω| sums and counts, over the run and since the last update.
        self.jitter = {"run": [0.0, 0.0, 0], "window": [0.0, 0.0, 0]}
        self.prev_novice: np.ndarray | None = None

    def _novice(self, obs: dict) -> np.ndarray:
        return denormalize_action(self.learner.mean_action(obs))

    def reset_episode(self) -> None:
        """Clear the takeover latch and the jitter's previous action."""
        self.takeover.reset()
        self.prev_novice = None

    def act(self, ctx: StepContext) -> Decision:
        """Novice action unless the predictive rule (or its latch) hands control to the expert."""
        with ctx.timer("inference"):
            a_n = self._novice(ctx.obs)
        if self.prev_novice is not None:
            dv, dw = (float(x) for x in np.abs(np.asarray(a_n, np.float64) - self.prev_novice))
            for acc in self.jitter.values():
                acc[0], acc[1], acc[2] = acc[0] + dv, acc[1] + dw, acc[2] + 1
        self.prev_novice = np.asarray(a_n, np.float64)
        return self.takeover.hand_over(ctx, a_n, self._novice, self.learner.grad_steps)

    def _random_action(self) -> np.ndarray:
        return self.rng.uniform(ACTION_LOW, ACTION_HIGH).astype(np.float32)

    @torch.inference_mode()
    def _reference_log_probs(
        self, pos_obs: dict, a_pos: np.ndarray, neg_obs: dict, a_neg: np.ndarray
    ) -> tuple[float, float]:
        """``log π_ref(a⁺|s⁺), log π_ref(a⁻|s⁻)`` under the frozen reference policy."""
        assert self.reference_policy is not None
        dev = self.learner.device
        mu = self.reference_policy(to_tensors(_stack(pos_obs, neg_obs), dev))
        acts = torch.from_numpy(normalize_action(np.stack([a_pos, a_neg]))).to(dev)
        lp = log_prob(mu, acts)
        return float(lp[0]), float(lp[1])

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """On a takeover step: (s, a_h) → D_h and L pairs over the predicted states → D_pref."""
        if not decision.expert_in_control or decision.novice_action is None:
            return
        a_h, a_n = ctx.expert_action, decision.novice_action
        if self.objective_name in objectives.NEEDS_REFERENCE_POLICY and not self.reference_policy:
            self.reference_policy = copy.deepcopy(self.learner.module).eval()
        anchor = self.demos.add_demo(ctx.obs, a_h)
        with ctx.timer("prediction"):
            future = ctx.sim.predict(a_n, self.horizon)[: self.horizon]
        states = [(ctx.obs, ctx.state), *future]  # s̃_0 = s, s̃_1 … s̃_L
        if self.pairs == "reference":  # (s̃_k, a⁺) ≻ (s̃_{k+1}, a_n), k = 0 … L−1
            pairs = [(states[k], states[k + 1][0]) for k in range(len(states) - 1)]
        else:  # (s̃_i, a⁺) ≻ (s̃_i, a_n), i = 1 … L
            pairs = [(states[i], None) for i in range(1, len(states))]
        for i, ((pos_obs, pos_state), neg_obs) in enumerate(pairs, start=1):
            with ctx.timer("expert"):
                is_now = pos_state is ctx.state
                a_star = a_h if is_now else np.asarray(ctx.expert.act(pos_state), np.float32)
            a_pos = a_star if self.label_strategy == "state_corrected" else a_h
            a_neg = a_n
            if self.pair_ablation == "random-pos":
                a_pos = self._random_action()
            elif self.pair_ablation == "random-neg":
                a_neg = self._random_action()
            err = float(np.linalg.norm(np.asarray(a_pos, np.float32) - a_star))
            ref = (0.0, 0.0)
            if self.reference_policy is not None:
                ref = self._reference_log_probs(
                    pos_obs, a_pos, pos_obs if neg_obs is None else neg_obs, a_neg
                )
            self.prefs.add_pair(pos_obs, a_pos, a_neg, i, anchor, err, neg_obs=neg_obs, ref=ref)

    def update(self) -> dict[str, float]:
        """``grad_steps`` steps of w_BC L_BC(D_h) + λ L_pref(D_pref), one forward pass each."""
        if len(self.demos) == 0:
            return {}
        dev = self.learner.device
        sums: dict[str, float] = {}
        for _ in range(self.grad_steps):
            demo = self.demos.sample(self.batch_size, self.rng)
            parts = [demo]
            p: dict[str, np.ndarray] | None = None
            if len(self.prefs) > 0:
                p = self.prefs.sample(self.batch_size, self.rng)
                parts.append(p)
                if self.prefs.two_states:
                    parts.append(self.prefs.negative_obs(p))
            n_h = len(demo["action"])
            mu = self.learner.module(self.learner.inputs(_cat(parts), self.rng))
            a_h = torch.from_numpy(normalize_action(demo["action"])).to(dev)
            l_bc = bc_loss(mu[:n_h], a_h)
            l_pref = torch.zeros((), device=dev)
            stats: dict[str, float] = {}
            if p is not None:
                n_p = len(p["a_pos"])
                mu_pos = mu[n_h : n_h + n_p]
                mu_neg = mu[n_h + n_p :] if self.prefs.two_states else mu_pos
                a_pos, a_neg = (
                    torch.from_numpy(normalize_action(p[k])).to(dev) for k in ("a_pos", "a_neg")
                )
                ref = (
                    {k: torch.from_numpy(p[k]).to(dev) for k in ("ref_pos", "ref_neg")}
                    if self.reference_policy is not None
                    else {}
                )
                l_pref = self.objective(
                    mu_pos, mu_neg, a_pos, a_neg, self.beta, bias=self.bias, **ref
                ).mean()
                stats = objectives.pair_stats(mu_pos, mu_neg, a_pos, a_neg)
            loss = self.bc_weight * l_bc + self.pref_weight * l_pref
            self.learner.step(loss)
            step = {"loss": loss.item(), "bc_loss": l_bc.item(), "pref_loss": l_pref.item()}
            for k, v in {**step, **stats}.items():
                sums[k] = sums.get(k, 0.0) + v
        out = {k: v / self.grad_steps for k, v in sums.items()}
        out.update(self._jitter("window"))
        self.jitter["window"] = [0.0, 0.0, 0]
        return out

    def _jitter(self, key: str) -> dict[str, float]:
        """Novice V/W-jitter (mean |Δv|/Δt, |Δω|/Δt over consecutive novice proposals)."""
        dv, dw, n = self.jitter[key]
        if n == 0:
            return {}
        return {"novice_v_jitter": dv / n / CONTROL_DT, "novice_w_jitter": dw / n / CONTROL_DT}

    def label_error_by_horizon(self) -> list[float | None]:
        """Mean ‖a⁺ − π_h(s⁺)‖ for pair index i = 1…L over D_pref (``None`` where none exists)."""
        n = len(self.prefs)
        h, e = self.prefs.data["horizon"][:n], self.prefs.data["label_error"][:n]
        return [
            float(e[h == i].mean()) if (h == i).any() else None for i in range(1, self.horizon + 1)
        ]

    def stats(self) -> dict[str, Any]:
        """Buffer sizes, label error by horizon, takeover reasons, novice jitter."""
        return {
            "buffer_sizes": {"D_h": len(self.demos), "D_pref": len(self.prefs)},
            "expert_labelled_states": len(self.demos) + len(self.prefs),
            "label_strategy": self.label_strategy,
            "pref_objective": self.objective_name,
            "pairs": self.pairs,
            "label_error_by_horizon": self.label_error_by_horizon(),
            **self.takeover.stats(),
            **self._jitter("run"),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner, reference policy, D_h, D_pref, latch/hold, reason and jitter counters."""
        tensors, meta = super().state_dict()
        tensors.update(self.prefs.state_dict("D_pref."))
        if self.reference_policy is not None:
            tensors.update({f"ref.{k}": v for k, v in self.reference_policy.state_dict().items()})
        prev = None if self.prev_novice is None else self.prev_novice.tolist()
        return tensors, {
            **meta,
            **self.takeover.state(),
            "jitter": self.jitter,
            "prev_novice": prev,
            "has_reference_policy": self.reference_policy is not None,
        }

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        super().load_state_dict(tensors, meta)
        self.prefs.load_state_dict(tensors, "D_pref.")
        if meta.get("has_reference_policy"):
            self.reference_policy = copy.deepcopy(self.learner.module).eval()
            ref = {k[4:]: v for k, v in tensors.items() if k.startswith("ref.")}
            self.reference_policy.load_state_dict(ref, strict=True)
        self.takeover.load_state(meta)
        self.jitter = {k: [float(v[0]), float(v[1]), int(v[2])] for k, v in meta["jitter"].items()}
        prev = meta.get("prev_novice")
        self.prev_novice = None if prev is None else np.asarray(prev, np.float64)


def _stack(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: np.stack([a[k], b[k]]) for k in a}


def _cat(parts: list[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([p[k] for p in parts]) for k in OBS_KEYS}


def _builder(strategy: LabelStrategy) -> Any:
    def build(config: Any, rng: np.random.Generator) -> Algorithm:
        c = config.learner
        return PredictivePreferenceLearning(
            label_strategy=strategy,
            horizon=c.L,
            beta=c.beta,
            takeover=c.takeover_config(),
            pref_weight=c.pref_weight,
            bc_weight=c.bc_weight,
            objective=c.pref_objective,
            bias=c.pref_bias,
            pairs=c.pairs,
            pair_ablation=c.pair_ablation,
            **learner_kwargs(config, rng),
        )

    return build


for _name, _display, _colour, _strategy in (
    ("ppl", "PPL", "#f28e2b", "broadcast"),
    ("sc-ppl", "SC-PPL", "#e15759", "state_corrected"),
):
    register(
        MethodSpec(
            _name,
            _display,
            _colour,
            PPLConfig,
            _builder(_strategy),  # type: ignore[arg-type]
            human_in_the_loop=True,
            supervisable=True,
            predictive=True,
            keeps_dh=True,
        )
    )
