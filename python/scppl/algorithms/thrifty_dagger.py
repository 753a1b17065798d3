"""ThriftyDAgger (Hoque et al., CoRL 2021): the novice asks for help when novel or risky.

Robot-gated interactive imitation: the novice (an ensemble's mean action) drives while the
state is familiar and safe, and hands control to the expert when

- novelty — the ensemble's disagreement, mean over action dimensions of the members'
  variance (``Ensemble.variance`` in the authors' code) — exceeds δ_h, or
- risk — ``1 − Q(s, a_n)``, one minus a learned estimate of the probability that the novice
  completes the task from s after executing its own action a_n — exceeds β_h.

The expert then drives until the state is familiar and safe again: it hands back once the
novice's proposal is close to its own (‖a_n − a_h‖² < δ_r, the *observed* novelty while the
expert is present) and ``risk(s, a_n) < β_r``. As in the authors' code, the check happens on
every expert step, including the switching step, the novice resumes on the next step, and
every episode starts with the novice in control. The expert labels only the states it drives
(D_h); the novice's states are not labelled.

Novice: an :class:`~scppl.policy.EnsemblePolicy` of ``members`` (= ``TrainConfig.ensemble_size``,
3, shared with Ensemble DAgger and MoE; the code's ``num_nets`` is 5) policies, each trained by
BC on its own online bootstrap resample of D_h (Poisson(1) multiplicities, as
:mod:`scppl.algorithms.ensemble_dagger`; the authors resample D_h with replacement per member).

Risk critic (Q_risk): twin MLP heads, sigmoid output, on the ensemble members' encoder
features (concatenated, detached: the critic does not shape the policy's encoders) and the
normalised action; trained on every executed transition (s, a, s′, r, d) with the authors'
target ``r + γ (1 − d) min_j Q̄_j(s′, π(s′))`` (Q̄: Polyak-averaged target heads, π(s′): the
current ensemble mean). **Reward and terminal**: r = 1 on the transition that completes the
route (the env's ``success`` event: the final goalpoint reached), else 0; d = 1 on every
episode end — success, rollover, stuck and timeout alike (a failure or the step limit ends the
task with r = 0; the authors' code too marks the task horizon as terminal). So Q is the
(γ-discounted) probability of completing the route under the novice. The transition's outcome
is read by stepping the simulator once from a snapshot and restoring it (the world is
unchanged, the executed step replays exactly); s′ of a continuing transition is the next
stored row.

Thresholds, set online from the target context-switch rate α (see :func:`switch_thresholds`):
every update re-estimates δ_h, β_h (the quantile level at which a (novelty, risk) stream
asks for the expert at rate α) and β_r (the median risk) from the last
``threshold_window`` novice-driven states, as the authors do after every episode, and δ_r
(the mean ‖a_n − a_h‖² on a batch of D_h, the authors' switch-back estimate on the training
data). Until ``min_stream`` novice states exist, δ_h is the (1 − α) quantile of novelty
on that D_h batch and the risk thresholds are the authors' a-priori values. Before the first
update there are no thresholds: nothing is familiar yet, so the expert drives (reason
``untrained``) — the authors start from an offline BC policy, which the study's common
20K-step budget (no offline data for any method) does not provide.

**Budget**: α = ``target_rate`` = 0.01 switches to the expert per novice-driven step, the
authors' default (``target_rate=0.01``). It is the method's own operating point, fixed before
any run: matching another method's intervention count instead would tune ThriftyDAgger on
this study's results. At 20K steps it allows at most about 200 novice-initiated
interventions; each lasts until the hand-back condition holds, so the expert's share of the
steps is set by how quickly the novice becomes familiar and safe again, not by α alone.

Departures from the authors' code, all forced by the study's common protocol: one continual
learner updated on the trainer's schedule (the code retrains the ensemble from scratch each
iteration and fits Q for 12 500 steps after it), one Q step per BC step, the run's batch size
(BC: ``batch_size`` per member, Q: ``batch_size // 2``, 10 % of it successful transitions, as
``sample_batch(batch_size // 2, pos_fraction=0.1)``) and learning rate for both.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from scppl.algorithms import critics
from scppl.algorithms.base import (
    Algorithm,
    BufferedLearner,
    Decision,
    StepContext,
    bc_loss,
    learner_kwargs,
)
from scppl.algorithms.registry import MethodConfig, MethodSpec, option, register
from scppl.buffers import ArrayBuffer, obs_columns
from scppl.errors import ConfigError
from scppl.policy import EnsemblePolicy, PolicyConfig
from scppl.preprocess import (
    OBS_KEYS,
    Obs,
    denormalize_action,
    normalize_action,
    to_tensors,
)


@dataclass
class ThriftyConfig(MethodConfig):
    """ThriftyDAgger's hyper-parameters (the authors' defaults; ``code``: their names)."""

    POSITIVE: ClassVar[tuple[str, ...]] = ("ensemble_size", "target_every", "threshold_window")

    ensemble_size: int = option(3, "members of the novice ensemble (code: num_nets = 5)")
    target_rate: float = option(0.01, "α: target switches to the expert per novice step")
    gamma: float = option(0.9999, "discount of the risk critic's TD target")
    polyak: float = option(0.995, "target heads ← polyak · target + (1 − polyak) · online …")
    target_every: int = option(2, "… on every this many Q steps")
    pos_fraction: float = option(0.1, "share of successful (r = 1) transitions in a Q batch")
    q_hidden: tuple[int, ...] = option((256, 256), "hidden widths of each Q head")
    threshold_window: int = option(2000, "novice states the thresholds come from (obs_per_iter)")
    min_stream: int = option(25, "novice states needed before the thresholds come from them")
    prior_risk_switch: float = option(1.0 - 0.48, "β_h before novice states (switch2human)")
    prior_risk_back: float = option(1.0 - 0.495, "β_r before novice states (switch2robot)")

    def validate(self) -> None:
        """Also: 0 < target_rate < 1."""
        if not 0.0 < self.target_rate < 1.0:
            raise ConfigError(f"target_rate must be in (0, 1), got {self.target_rate}")
        super().validate()


@dataclass(frozen=True)
class Thresholds:
    """The switching thresholds (normalised-action units for novelty and discrepancy).

    Attributes:
        novelty: δ_h — switch to the expert when novelty > δ_h …
        risk: β_h — … or when risk > β_h.
        discrepancy: δ_r — hand back only when ‖a_n − a_h‖² < δ_r …
        risk_back: β_r — … and risk < β_r.
    """

    novelty: float
    risk: float
    discrepancy: float
    risk_back: float


def switch_thresholds(
    novelty: Sequence[float] | np.ndarray, risk: Sequence[float] | np.ndarray, alpha: float
) -> tuple[float, float, float]:
    """``(δ_h, β_h, β_r)`` from a stream of novelty and risk values at novice-driven states.

    δ_h and β_h are the novelty and risk quantiles at one common level q, chosen as the
    smallest q at which the stream would have asked for the expert (novelty > δ_h or
    risk > β_h) on at most a fraction ``alpha`` of its states — the target context-switch
    rate. The authors' code puts each threshold at its own (1 − α) quantile, which makes each
    condition fire at rate α and their union at up to 2α when the two signals disagree; the
    common level (between 1 − α and 1 − α/2) keeps the union at α, and equals the authors'
    choice when novelty and risk rank the states alike. β_r is the median risk (the code's
    ``switch2robot_thresh2``).
    """
    nov = np.asarray(novelty, np.float64)
    rsk = np.asarray(risk, np.float64)
    if nov.shape != rsk.shape or nov.ndim != 1 or len(nov) == 0:
        raise ValueError("novelty and risk must be non-empty 1-D streams of equal length")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")

    def at(q: float) -> tuple[float, float, float]:
        dn, br = float(np.quantile(nov, q)), float(np.quantile(rsk, q))
        return dn, br, float(np.mean((nov > dn) | (rsk > br)))

    lo, hi = 1.0 - alpha, 1.0 - alpha / 2  # rate(lo) ≳ α, rate(hi) ≤ α (union bound)
    if at(lo)[2] <= alpha:
        hi = lo
    for _ in range(40):  # the rate is non-increasing in q: bisect for the smallest q ≤ α
        mid = 0.5 * (lo + hi)
        if at(mid)[2] <= alpha:
            hi = mid
        else:
            lo = mid
    dn, br, _ = at(hi)
    return dn, br, float(np.median(rsk))


class ThriftyNet(nn.Module):
    """The novice ensemble and the risk critic (one module, one optimiser)."""

    def __init__(self, cfg: PolicyConfig, members: int, q_hidden: Sequence[int]) -> None:
        super().__init__()
        if cfg.num_heads != 1:
            raise ValueError("ThriftyDAgger's members have one head each")
        self.policy = EnsemblePolicy(cfg, members)
        width = self.policy.members[0].encoder.out_features * members
        self.critic = critics.TwinQ(width, q_hidden, sigmoid=True)

    def members(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Concatenated member features (B, K·F) and member means (B, K, 2)."""
        feats, mus = [], []
        for m in self.policy.members:  # MultimodalPolicy.forward with one head, keeping f
            f = m.encoder(obs)
            feats.append(f)
            mus.append(torch.tanh(m.head(f)))
        return torch.cat(feats, dim=1), torch.stack(mus, dim=1)


class Transitions(ArrayBuffer):
    """Every executed step: observation, executed action, expert label, success reward, done.

    Rows are stored in time order, so s′ of a row that is not ``done`` is the next row (every
    episode ends in a ``done`` row here). ``expert`` marks D_h; ``bootstrap`` holds the
    members' Poisson(1) multiplicities of the D_h rows (0 elsewhere).
    """

    def __init__(self, capacity: int, members: int) -> None:
        cols = obs_columns()
        cols.update(
            action=((2,), np.dtype(np.float32)),
            label=((2,), np.dtype(np.float32)),
            expert=((), np.dtype(np.uint8)),
            reward=((), np.dtype(np.float32)),
            done=((), np.dtype(np.uint8)),
            bootstrap=((members,), np.dtype(np.uint8)),
        )
        super().__init__(capacity, cols)
        self.members = members

    def add_step(
        self,
        obs: Obs,
        action: np.ndarray,
        label: np.ndarray,
        expert: bool,
        reward: float,
        done: bool,
        rng: np.random.Generator,
    ) -> int:
        """Store one step; D_h rows draw their bootstrap multiplicities from ``rng``."""
        boot = np.zeros(self.members, np.uint8)
        if expert:
            boot = np.minimum(rng.poisson(1.0, self.members), 255).astype(np.uint8)
        return self.add(
            **{k: obs[k] for k in OBS_KEYS},
            action=np.asarray(action, np.float32),
            label=np.asarray(label, np.float32),
            expert=int(expert),
            reward=reward,
            done=int(done),
            bootstrap=boot,
        )

    def demo_count(self) -> int:
        """|D_h|."""
        return int(self.data["expert"][: self.size].sum())

    def sample_member(self, member: int, batch_size: int, rng: np.random.Generator) -> dict:
        """A D_h batch from ``member``'s bootstrap resample (all of D_h while it is empty)."""
        w = self.data["bootstrap"][: self.size, member]
        return self.sample(batch_size, rng, weights=w if w.any() else self.data["expert"])

    def transition_rows(self) -> np.ndarray:
        """Rows whose successor is known: ``done`` rows and all but a trailing open one."""
        idx = np.arange(self.size)
        return idx[(self.data["done"][: self.size] == 1) | (idx + 1 < self.size)]


class ThriftyDAgger(BufferedLearner):
    """Novelty/risk-gated expert, bootstrap ensemble on D_h, success critic Q_risk."""

    name = "thrifty-dagger"
    loss_keys: ClassVar[tuple[str, ...]] = (
        "loss",
        "bc_loss",
        "q_loss",
        "novelty_threshold",
        "risk_threshold",
        "discrepancy_threshold",
        "risk_back_threshold",
    )

    BUFFER = ("data", "data")

    def __init__(
        self,
        *,
        members: int,
        target_rate: float | None = None,
        options: ThriftyConfig | None = None,
        **common: Any,
    ) -> None:
        opts = options or ThriftyConfig(ensemble_size=members)
        if target_rate is not None:
            opts = replace(opts, target_rate=target_rate)
        if not 0.0 < opts.target_rate < 1.0:
            raise ValueError(f"target_rate must be in (0, 1), got {opts.target_rate}")
        self.options, self.members, self.target_rate = opts, members, opts.target_rate
        super().__init__(**common)
        self.critic_target = critics.target_copy(self.net.critic)
        self.thresholds: Thresholds | None = None
        self.stream: deque[tuple[float, float]] = deque(maxlen=opts.threshold_window)
        """(novelty, risk) at the last novice-driven states."""
        self.expert_mode = False
        self.q_steps = 0
        self.reasons: dict[str, int] = {}
        self.hand_backs = 0

    def make_module(self, policy_config: PolicyConfig) -> nn.Module:
        """The novice ensemble and the risk critic."""
        self.net = ThriftyNet(policy_config, self.members, self.options.q_hidden)
        return self.net

    def make_buffer(self, capacity: int) -> Transitions:
        """Every executed transition (D_h: the expert's)."""
        return Transitions(capacity, self.members)

    @property
    def policy(self) -> nn.Module:
        """The novice ensemble (what ``policy.safetensors`` holds)."""
        return self.net.policy

    @torch.inference_mode()
    def assess(self, obs: Obs) -> tuple[np.ndarray, float, float]:
        """Normalised novice action a_n (2,), novelty and risk ``1 − min_j Q_j(s, a_n)``."""
        feats, mus = self.net.members(to_tensors(obs, self.learner.device))
        a_n = mus.mean(dim=1)
        novelty = float(mus.var(dim=1, unbiased=False).mean())
        q1, q2 = self.net.critic(feats, a_n)
        return a_n[0].cpu().numpy(), novelty, 1.0 - float(torch.minimum(q1, q2)[0])

    def reset_episode(self) -> None:
        """Every episode starts with the novice in control (as the authors')."""
        self.expert_mode = False

    def act(self, ctx: StepContext) -> Decision:
        """Novice unless novel or risky; once switched, the expert until familiar and safe."""
        with ctx.timer("inference"):
            mu, novelty, risk = self.assess(ctx.obs)
        a_n = denormalize_action(mu)
        th = self.thresholds
        if not self.expert_mode:
            reason = "untrained"
            if th is not None:
                self.stream.append((novelty, risk))
                reason = "novelty" if novelty > th.novelty else "risk" if risk > th.risk else ""
            if not reason:
                return Decision(action=a_n, expert_in_control=False, novice_action=a_n)
            self.expert_mode = True
        else:
            reason = "held"
        self.reasons[reason] = self.reasons.get(reason, 0) + 1
        gap = float(np.sum((mu - normalize_action(ctx.expert_action)) ** 2))
        if th is not None and gap < th.discrepancy and risk < th.risk_back:
            self.expert_mode = False  # familiar and safe again: the novice takes the next step
            self.hand_backs += 1
        return Decision(ctx.expert_action, expert_in_control=True, novice_action=a_n, reason=reason)

    def record(self, ctx: StepContext, decision: Decision) -> None:
        """Store the executed step with its outcome; expert steps are D_h (labelled a_h)."""
        with ctx.timer("sim"):
            _, terminated, truncated, event = critics.peek_outcome(ctx.sim, decision.action)
        self.data.add_step(
            ctx.obs,
            decision.action,
            ctx.expert_action,
            decision.expert_in_control,
            reward=float(event == "success"),
            done=terminated or truncated,
            rng=self.rng,
        )

    def _q_loss(self, rows: np.ndarray) -> torch.Tensor | None:
        """The authors' twin-Q TD loss on one batch (``None`` without transitions)."""
        if len(rows) == 0:
            return None
        n = max(self.batch_size // 2, 1)
        rew = self.data.data["reward"][rows] > 0
        pos, neg = rows[rew], rows[~rew]
        n_pos = min(len(pos), int(n * self.options.pos_fraction)) if len(neg) else n
        parts = [self.rng.choice(pos, n_pos, replace=n_pos > len(pos))] if n_pos else []
        if n - n_pos:
            parts.append(self.rng.choice(neg, n - n_pos, replace=n - n_pos > len(neg)))
        idx = np.concatenate(parts)
        done = self.data.data["done"][idx].astype(bool)
        nxt = np.where(done, idx, idx + 1)
        both = self.data.get(np.concatenate([idx, nxt]))
        dev = self.learner.device
        with torch.no_grad():
            feats, mus = self.net.members(to_tensors(both, dev))
            f, f2, a2 = feats[:n], feats[n:], mus[n:].mean(dim=1)
            t1, t2 = self.critic_target(f2, a2)
            r = torch.from_numpy(both["reward"][:n]).to(dev)
            d = torch.from_numpy(done.astype(np.float32)).to(dev)
            backup = r + self.options.gamma * (1.0 - d) * torch.minimum(t1, t2)
        a = torch.from_numpy(normalize_action(both["action"][:n])).to(dev)
        q1, q2 = self.net.critic(f, a)
        return F.mse_loss(q1, backup) + F.mse_loss(q2, backup)

    def update(self) -> dict[str, float]:
        """``grad_steps`` × (a BC step per member on its resample + a Q step); then thresholds."""
        if self.data.demo_count() == 0:
            return {}
        dev = self.learner.device
        rows = self.data.transition_rows()
        sums = {"loss": 0.0, "bc_loss": 0.0, "q_loss": 0.0}
        for _ in range(self.grad_steps):
            bc = []
            for k, member in enumerate(self.net.policy.members):
                batch = self.data.sample_member(k, self.batch_size, self.rng)
                obs = self.learner.inputs(batch, self.rng)
                a = torch.from_numpy(normalize_action(batch["label"])).to(dev)
                bc.append(bc_loss(member(obs), a))
            l_bc = torch.stack(bc).sum()
            l_q = self._q_loss(rows)
            loss = l_bc if l_q is None else l_bc + l_q
            self.learner.step(loss)
            if self.q_steps % self.options.target_every == 0:
                critics.polyak_update(self.critic_target, self.net.critic, self.options.polyak)
            self.q_steps += 1
            q = 0.0 if l_q is None else l_q.item()
            sums["bc_loss"] += l_bc.item() / self.members
            sums["q_loss"] += q
            sums["loss"] += l_bc.item() / self.members + q
        self.thresholds = self._estimate_thresholds()
        out = {k: v / self.grad_steps for k, v in sums.items()}
        th = self.thresholds
        out.update(
            novelty_threshold=th.novelty,
            risk_threshold=th.risk,
            discrepancy_threshold=th.discrepancy,
            risk_back_threshold=th.risk_back,
        )
        return out

    @torch.inference_mode()
    def _estimate_thresholds(self) -> Thresholds:
        """δ_r from a D_h batch; δ_h, β_h, β_r from the novice stream (or D_h and priors)."""
        demos = np.flatnonzero(self.data.data["expert"][: self.data.size])
        batch = self.data.get(self.rng.choice(demos, self.batch_size))
        feats, mus = self.net.members(to_tensors(batch, self.learner.device))
        a_n = mus.mean(dim=1).cpu().numpy()
        gap = float(np.mean(np.sum((a_n - normalize_action(batch["label"])) ** 2, axis=1)))
        if len(self.stream) > self.options.min_stream:
            nov, risk = np.asarray(self.stream, np.float64).T
            d_h, b_h, b_r = switch_thresholds(nov, risk, self.target_rate)
        else:
            nov = mus.var(dim=1, unbiased=False).mean(dim=1).double().cpu().numpy()
            d_h = float(np.quantile(nov, 1 - self.target_rate))
            b_h, b_r = self.options.prior_risk_switch, self.options.prior_risk_back
        return Thresholds(novelty=d_h, risk=b_h, discrepancy=gap, risk_back=b_r)

    def stats(self) -> dict[str, Any]:
        """Buffer sizes, switch reasons, hand-backs, target rate, current thresholds."""
        return {
            "buffer_sizes": {"D_h": self.data.demo_count(), "transitions": len(self.data)},
            "expert_labelled_states": self.data.demo_count(),
            "takeover_reasons": dict(sorted(self.reasons.items())),
            "hand_backs": self.hand_backs,
            "target_rate": self.target_rate,
            "thresholds": None if self.thresholds is None else asdict(self.thresholds),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner (ensemble + critic), target critic, transitions, stream, mode, counters."""
        tensors, meta = self.learner.state_dict("learner.")
        tensors.update(critics.target_tensors(self.critic_target, "critic_target."))
        tensors.update(self.data.state_dict("data."))
        tensors["stream"] = torch.tensor(list(self.stream), dtype=torch.float64).reshape(-1, 2)
        return tensors, {
            "learner": meta,
            "thresholds": None if self.thresholds is None else asdict(self.thresholds),
            "expert_mode": self.expert_mode,
            "q_steps": self.q_steps,
            "reasons": self.reasons,
            "hand_backs": self.hand_backs,
        }

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.learner.load_state_dict(tensors, meta["learner"], "learner.")
        critics.load_target(self.critic_target, tensors, "critic_target.")
        self.data.load_state_dict(tensors, "data.")
        self.stream.clear()
        self.stream.extend((float(a), float(b)) for a, b in tensors["stream"].tolist())
        th = meta["thresholds"]
        self.thresholds = None if th is None else Thresholds(**th)
        self.expert_mode = bool(meta["expert_mode"])
        self.q_steps = int(meta["q_steps"])
        self.reasons = {str(k): int(v) for k, v in meta["reasons"].items()}
        self.hand_backs = int(meta["hand_backs"])


def build(config: Any, rng: np.random.Generator) -> Algorithm:
    """ThriftyDAgger from a run's config."""
    c = config.learner
    return ThriftyDAgger(members=c.ensemble_size, options=c, **learner_kwargs(config, rng))


register(
    MethodSpec(
        "thrifty-dagger",
        "ThriftyDAgger",
        "#b07aa1",
        ThriftyConfig,
        build,
        human_in_the_loop=True,
        optional=True,
    )
)
