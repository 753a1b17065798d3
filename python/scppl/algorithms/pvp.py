"""PVP, Proxy Value Propagation (Peng et al., NeurIPS 2023): reward-free RL from takeovers.

The expert takes over when :class:`~scppl.algorithms.intervention.PredictiveTakeover` (PPL's
rule, the run's takeover settings) predicts the novice fails. Every executed step is a
reward-free transition (s, a_b, a_n, s′) with a_b the executed ("behaviour") action and a_n the
novice's proposal (a_b = a_n where the novice drove). A TD3-style learner (the PVP-TD3 of the
authors' code, ``pvp/pvp_td3``) fits

- twin critics Q_1, Q_2 with the **proxy value** loss on intervention steps,
  ``I(s) · [(Q(s, a_h) − 1)² + (Q(s, a_n) + 1)²]`` (the expert's action is worth +1, the
  rejected novice action −1), plus the **TD** loss ``½ (Q(s, a_b) − γ (1 − d) min_j
  Q̄_j(s′, μ̄(s′)))²`` on every transition with reward 0 — the proxy values propagate through
  the TD backups to the states the novice drives. TD is skipped on the first step of each
  intervention (``intervention_start_stop_td=True``); d = 1 only when the episode terminates
  (success, rollover, stuck), a timeout bootstraps from s′ (SB3's timeout handling); no
  target-policy noise (removed in the authors' code);
- the deterministic actor μ — the shared :class:`~scppl.policy.MultimodalPolicy` mean — by
  maximising Q_1(s, μ(s)) every ``policy_delay`` critic steps, followed by a Polyak
  update of the target networks (τ = ``polyak_tau``).

Each batch is balanced (``use_balance_sample=True``): half from intervention steps, half
from novice steps (all from one kind while the other has none).

Shared encoder: the critics are two MLP heads on the policy's
:class:`~scppl.policy.MultimodalEncoder` features + the normalised action; the encoder is
trained by the critic loss only and the actor loss reaches the action head only (features
detached), as in image-based TD3/DDPG (DrQ-v2, Yarats et al. 2021). The authors' vector
observations need no encoder; three camera/LiDAR encoders (actor and two critics, plus their
targets) would cost several times PPL's gradient step, this about 0.6× of it (measured on CPU,
batch 64, against PPL's reference pairs): one encoder forward+backward on the batch and one
target-encoder forward on s′ per step. The outcome of
each executed step (s′ at a timeout, terminated/truncated) is read by stepping the simulator
once from a snapshot and restoring it; s′ of any other step is the next stored row.

Hyper-parameters from the authors (``pvp/experiments/metadrive/train_pvp_metadrive.py`` and
``pvp_td3.py``, :class:`PVPConfig`): γ = ``gamma``, τ = ``polyak_tau``, proxy targets
±``q_bound``, critic widths ``critic_hidden``, reward discarded. The study's common budget
replaces the authors' batch size 100, learning rate 1e-4 and one gradient step per environment step:
``batch_size``, ``lr`` and ``grad_steps`` per ``update_every`` come from the run's config.
The proxy loss is the paper's per-sample indicator form; the released code multiplies
a batch-mean squared error by the intervention flag, which also pulls novice steps' Q to 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from scppl.algorithms import critics
from scppl.algorithms.base import Algorithm, BufferedLearner, Decision, StepContext, learner_kwargs
from scppl.algorithms.intervention import TakeoverConfig, TakeoverGate, TakeoverOptions
from scppl.algorithms.registry import MethodSpec, option, register
from scppl.buffers import ArrayBuffer, obs_columns
from scppl.policy import MultimodalPolicy, PolicyConfig
from scppl.preprocess import (
    OBS_KEYS,
    Obs,
    denormalize_action,
    normalize_action,
    to_tensors,
)


@dataclass
class PVPConfig(TakeoverOptions):
    """PVP's hyper-parameters (the authors' defaults) and the takeover rule's options."""

    POSITIVE: ClassVar[tuple[str, ...]] = ("policy_delay", *TakeoverOptions.POSITIVE)

    gamma: float = option(0.99, "discount (authors' config: gamma=0.99)")
    polyak_tau: float = option(
        0.005, "Polyak rate τ of the target actor and critics (authors' config: tau=0.005)"
    )
    q_bound: float = option(
        1.0, "proxy values: +q_bound for a_h, −q_bound for a_n (authors': q_value_bound=1)"
    )
    policy_delay: int = option(2, "critic steps per actor step and target update (TD3's)")
    critic_hidden: tuple[int, ...] = option(
        (256, 256), "hidden widths of each critic head (authors' config: net_arch=[256, 256])"
    )


class PVPNet(nn.Module):
    """The actor (a :class:`MultimodalPolicy`) and twin critic heads on its encoder."""

    def __init__(self, cfg: PolicyConfig, critic_hidden: Sequence[int] = (256, 256)) -> None:
        super().__init__()
        if cfg.num_heads != 1:
            raise ValueError("PVP's actor has one head")
        self.policy = MultimodalPolicy(cfg)
        self.critic = critics.TwinQ(self.policy.encoder.out_features, critic_hidden, sigmoid=False)

    def actor(self, features: torch.Tensor) -> torch.Tensor:
        """μ from encoder features (``MultimodalPolicy.forward`` with one head), (B, 2)."""
        return torch.tanh(self.policy.head(features))


class PVPBuffer(ArrayBuffer):
    """Every executed step in time order: s, a_b, a_n, intervention, start, done, timeout.

    s′ of a row is the next row unless the episode ended there: ``done`` rows need none and a
    ``timeout`` row's s′ is row ``tail`` of :attr:`tails`.
    """

    def __init__(self, capacity: int) -> None:
        cols = obs_columns()
        cols.update(
            a_behavior=((2,), np.dtype(np.float32)),
            a_novice=((2,), np.dtype(np.float32)),
            intervention=((), np.dtype(np.uint8)),
            start=((), np.dtype(np.uint8)),
            done=((), np.dtype(np.uint8)),
            timeout=((), np.dtype(np.uint8)),
            tail=((), np.dtype(np.int32)),
        )
        super().__init__(capacity, cols)
        self.tails = ArrayBuffer(capacity, obs_columns())

    def add_step(
        self,
        obs: Obs,
        a_behavior: np.ndarray,
        a_novice: np.ndarray,
        intervention: bool,
        start: bool,
        done: bool,
        next_obs: Obs | None,
    ) -> int:
        """Store a step; ``next_obs`` (only for a timeout) goes to :attr:`tails`."""
        tail = -1 if next_obs is None else self.tails.add(**{k: next_obs[k] for k in OBS_KEYS})
        return self.add(
            **{k: obs[k] for k in OBS_KEYS},
            a_behavior=np.asarray(a_behavior, np.float32),
            a_novice=np.asarray(a_novice, np.float32),
            intervention=int(intervention),
            start=int(start),
            done=int(done),
            timeout=int(next_obs is not None),
            tail=tail,
        )

    def transition_rows(self) -> np.ndarray:
        """Rows whose successor is known (all but a trailing open one)."""
        n = self.size
        idx = np.arange(n)
        ended = (self.data["done"][:n] == 1) | (self.data["timeout"][:n] == 1)
        return idx[ended | (idx + 1 < n)]

    def next_obs(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """s′ of rows ``idx`` (any observation for ``done`` rows: it is masked)."""
        d = self.data
        timeout, done = d["timeout"][idx] == 1, d["done"][idx] == 1
        out = {k: d[k][np.where(done | timeout, idx, idx + 1)] for k in OBS_KEYS}
        if timeout.any():
            tails = self.tails.get(d["tail"][idx[timeout]])
            for k in OBS_KEYS:
                out[k][timeout] = tails[k]
        return out

    def state_dict(self, prefix: str) -> dict[str, torch.Tensor]:
        """Both column sets."""
        return {**super().state_dict(prefix), **self.tails.state_dict(prefix + "tails.")}

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], prefix: str) -> None:
        """Inverse of :meth:`state_dict`."""
        super().load_state_dict(tensors, prefix)
        self.tails.load_state_dict(tensors, prefix + "tails.")


class ProxyValuePropagation(BufferedLearner):
    """Predictive takeover + PVP-TD3 (proxy values at interventions, reward-free TD)."""

    name = "pvp"
    loss_keys: ClassVar[tuple[str, ...]] = (
        "loss",
        "td_loss",
        "proxy_loss",
        "actor_loss",
        "q_expert",
        "q_novice",
    )

    BUFFER = ("data", "data")

    def __init__(
        self, *, takeover: TakeoverConfig, options: PVPConfig | None = None, **common: Any
    ) -> None:
        self.options = options or PVPConfig()
        super().__init__(**common)
        self.target = critics.target_copy(self.net)
        self.takeover = TakeoverGate(takeover)
        self.critic_steps = 0
        self.prev_expert = False

    def make_module(self, policy_config: PolicyConfig) -> nn.Module:
        """The actor and the twin critics on its encoder."""
        self.net = PVPNet(policy_config, self.options.critic_hidden)
        return self.net

    def make_buffer(self, capacity: int) -> PVPBuffer:
        """Every executed step."""
        return PVPBuffer(capacity)

    @property
    def policy(self) -> nn.Module:
        """The actor (what ``policy.safetensors`` holds)."""
        return self.net.policy

    @torch.inference_mode()
    def _novice(self, obs: dict) -> np.ndarray:
        mu = self.net.policy(to_tensors(obs, self.learner.device))[0]
        return denormalize_action(mu.cpu().numpy())

    def reset_episode(self) -> None:
        """Clear the takeover latch/hold and the previous step's controller."""
        self.takeover.reset()
        self.prev_expert = False

    def act(self, ctx: StepContext) -> Decision:
        """The novice's μ(s) unless the predictive rule (or its latch) hands over."""
        with ctx.timer("inference"):
            a_n = self._novice(ctx.obs)
        return self.takeover.hand_over(ctx, a_n, self._novice, self.learner.grad_steps)

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """Store (s, a_b, a_n, intervention, start, done) and s′ where the next row lacks it."""
        with ctx.timer("sim"):
            obs2, terminated, truncated, _ = critics.peek_outcome(ctx.sim, decision.action)
        expert = bool(decision.expert_in_control)
        a_n = decision.action if decision.novice_action is None else decision.novice_action
        self.data.add_step(
            ctx.obs,
            decision.action,
            a_n,
            intervention=expert,
            start=expert and not self.prev_expert,
            done=terminated,
            next_obs=obs2 if truncated and not terminated else None,
        )
        self.prev_expert = expert

    def _batch_rows(self, rows: np.ndarray) -> np.ndarray:
        """Balanced sample: half intervention steps, half novice steps (uniform, replacement)."""
        human = self.data.data["intervention"][rows] == 1
        groups = [g for g in (rows[human], rows[~human]) if len(g)]
        if len(groups) == 1:
            return self.rng.choice(groups[0], self.batch_size)
        half = self.batch_size // 2
        return np.concatenate(
            [self.rng.choice(groups[0], half), self.rng.choice(groups[1], self.batch_size - half)]
        )

    def update(self) -> dict[str, float]:
        """``grad_steps`` critic steps, an actor step + target update every ``policy_delay``."""
        rows = self.data.transition_rows()
        if len(rows) == 0:
            return {}
        dev, d = self.learner.device, self.data.data
        opt = self.learner.optimizer
        gamma, bound = self.options.gamma, self.options.q_bound
        sums: dict[str, list[float]] = {}  # key → [total, count]
        for _ in range(self.grad_steps):
            idx = self._batch_rows(rows)
            obs = self.learner.inputs(self.data.get(idx), self.rng)
            obs2 = self.learner.inputs(self.data.next_obs(idx), self.rng)
            a_b, a_n = (
                torch.from_numpy(normalize_action(d[k][idx])).to(dev)
                for k in ("a_behavior", "a_novice")
            )
            done, inter, start = (
                torch.from_numpy(d[k][idx].astype(np.float32)).to(dev)
                for k in ("done", "intervention", "start")
            )
            with torch.no_grad():
                f2 = self.target.policy.encoder(obs2)
                t1, t2 = self.target.critic(f2, self.target.actor(f2))
                y = gamma * (1.0 - done) * torch.minimum(t1, t2)  # reward-free: r = 0
            f = self.net.policy.encoder(obs)
            q_b, q_n = self.net.critic(f, a_b), self.net.critic(f, a_n)
            keep = 1.0 - start  # no TD on the first step of an intervention
            td = sum(0.5 * ((keep * (q - y)) ** 2).mean() for q in q_b)
            proxy = sum(
                (inter * ((qb - bound) ** 2 + (qn + bound) ** 2)).mean()
                for qb, qn in zip(q_b, q_n, strict=True)
            )
            critic_loss = td + proxy
            opt.zero_grad(set_to_none=True)
            critic_loss.backward()
            opt.step()  # encoder + critic heads (the actor head has no gradient)
            self.critic_steps += 1
            step = {"loss": critic_loss.item(), "td_loss": td.item(), "proxy_loss": proxy.item()}
            n_int = float(inter.sum())
            if n_int > 0:
                step["q_expert"] = float((q_b[0].detach() * inter).sum()) / n_int
                step["q_novice"] = float((q_n[0].detach() * inter).sum()) / n_int
            if self.critic_steps % self.options.policy_delay == 0:
                feats = f.detach()
                self.net.critic.requires_grad_(False)
                try:
                    actor_loss = -self.net.critic(feats, self.net.actor(feats))[0].mean()
                    opt.zero_grad(set_to_none=True)
                    actor_loss.backward()
                    opt.step()  # the action head only
                finally:
                    self.net.critic.requires_grad_(True)
                critics.polyak_update(self.target, self.net, 1.0 - self.options.polyak_tau)
                step["actor_loss"] = actor_loss.item()
            for k, v in step.items():
                acc = sums.setdefault(k, [0.0, 0.0])
                acc[0], acc[1] = acc[0] + v, acc[1] + 1
            self.learner.grad_steps += 1
        return {k: total / count for k, (total, count) in sums.items()}

    def stats(self) -> dict[str, Any]:
        """Buffer sizes and takeover reasons."""
        n = len(self.data)
        n_h = int(self.data.data["intervention"][:n].sum())
        return {
            "buffer_sizes": {"D_h": n_h, "D_n": n - n_h},
            "expert_labelled_states": n_h,
            **self.takeover.stats(),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner (actor + critics + Adam), targets, transitions, latch/hold, counters."""
        tensors, meta = self.learner.state_dict("learner.")
        tensors.update(critics.target_tensors(self.target, "target."))
        tensors.update(self.data.state_dict("data."))
        return tensors, {
            "learner": meta,
            **self.takeover.state(),
            "critic_steps": self.critic_steps,
            "prev_expert": self.prev_expert,
        }

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.learner.load_state_dict(tensors, meta["learner"], "learner.")
        critics.load_target(self.target, tensors, "target.")
        self.data.load_state_dict(tensors, "data.")
        self.takeover.load_state(meta)
        self.critic_steps = int(meta["critic_steps"])
        self.prev_expert = bool(meta["prev_expert"])


def build(config: Any, rng: np.random.Generator) -> Algorithm:
    """PVP from a run's config."""
    c = config.learner
    return ProxyValuePropagation(
        takeover=c.takeover_config(), options=c, **learner_kwargs(config, rng)
    )


register(
    MethodSpec(
        "pvp",
        "PVP",
        "#9c755f",
        PVPConfig,
        build,
        human_in_the_loop=True,
        predictive=True,
        optional=True,
    )
)
