"""The small interface every learner implements, and the pieces they are composed from.

One training step, driven by :mod:`scppl.train`::

    ctx = StepContext(obs, state, expert_action=expert.act(state), sim=env.unwrapped, ...)
    decision = algo.act(ctx)        # who drives this step, and with which action
    algo.record(ctx, decision)      # store whatever this method learns from (world unchanged)
    env.step(decision.action)
    if due: algo.update()           # a few gradient steps; returns mean losses

plus ``reset_episode()`` at every episode start and ``state_dict()``/``load_state_dict()``
(tensors + plain JSON data) for checkpoints. Shared parts: :func:`bc_loss`,
:func:`preference_loss`, :class:`Learner` (module + Adam + flat state), :func:`gate`
(the Ensemble-DAgger / MoE interaction rule), :func:`learner_kwargs` (the keywords every
learner's constructor takes, from a training config), :class:`BufferedLearner` (that
constructor: a network and a buffer) and :class:`DemoLearner` (a policy trained by BC on a
buffer of expert labels: its updates, stats and state, once).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections import defaultdict
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from scppl import augment
from scppl.algorithms.registry import MethodConfig, option
from scppl.buffers import DemoBuffer
from scppl.policy import (
    PROPRIO_FEATURES,
    MultimodalPolicy,
    PolicyActor,
    PolicyConfig,
    log_prob,
)
from scppl.preprocess import Obs, denormalize_action, normalize_action, to_tensors
from scppl.types import RobotState, Route


class Sim(Protocol):
    """What learners use of ``env.unwrapped`` (docs/architecture.md)."""

    route: Route

    def state(self) -> RobotState: ...
    def snapshot(self) -> Any: ...
    def restore(self, snap: Any) -> None: ...
    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]: ...
    def predict(self, action: np.ndarray, horizon: int) -> list[tuple[dict, RobotState]]: ...


class ExpertLike(Protocol):
    """What learners use of ``scppl.expert.Expert`` (docs/architecture.md)."""

    path: np.ndarray

    def act(self, state: RobotState) -> np.ndarray: ...
    def cross_track_error(self, xyz: np.ndarray) -> float: ...


class Stopwatch:
    """Accumulates wall time per named section: ``with sw("sim"): ...``."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = defaultdict(float)

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.totals[name] += time.perf_counter() - t0


@dataclass
class StepContext:
    """Everything a learner may look at on one control step (the world is at state ``s``)."""

    obs: Obs
    state: RobotState
    expert_action: np.ndarray
    sim: Sim
    expert: ExpertLike
    timer: Stopwatch = field(default_factory=Stopwatch)


@dataclass
class Decision:
    """Who drives this step: ``action`` is what the env executes (env units)."""

    action: np.ndarray
    expert_in_control: bool
    novice_action: np.ndarray | None = None
    reason: str = ""


def bc_loss(mu: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """``L_BC = mean −log π(a|s) = mean ‖μ(s) − a‖²`` (normalised actions)."""
    return -log_prob(mu, action).mean()


def preference_loss(
    mu: torch.Tensor, a_pos: torch.Tensor, a_neg: torch.Tensor, beta: float
) -> torch.Tensor:
    """``L_pref = mean −log σ(β (log π(a⁺|s̃) − log π(a⁻|s̃)))`` (normalised actions)."""
    return F.softplus(-beta * (log_prob(mu, a_pos) - log_prob(mu, a_neg))).mean()


def gate(
    heads: np.ndarray, weights: np.ndarray, expert_action: np.ndarray, tau: float, chi: float
) -> tuple[bool, float, float]:
    """The Ensemble-DAgger / MoE rule, on normalised actions.

    Args:
        heads: (K, 2) member or head means; weights: (K,) summing to 1.
        expert_action: (2,) the expert's action.
        tau: largest allowed discrepancy ‖Σ w_k h_k − a_h‖.
        chi: largest allowed spread √(Σ w_k ‖h_k − mean‖²).

    Returns:
        (novice may act, discrepancy, spread); the novice acts iff both are within bounds.
    """
    mean = weights @ heads
    discrepancy = float(np.linalg.norm(mean - expert_action))
    spread = float(np.sqrt(weights @ ((heads - mean) ** 2).sum(axis=1)))
    return discrepancy <= tau and spread <= chi, discrepancy, spread


@dataclass
class GateOptions(MethodConfig):
    """The Ensemble-DAgger / MoE rule's options (:func:`gate`)."""

    POSITIVE: ClassVar[tuple[str, ...]] = ("ensemble_size",)

    ensemble_size: int = option(3, "K: ensemble members / mixture heads")
    tau: float = option(0.3, "max ‖novice − expert‖ (normalised actions)")
    chi: float = option(0.1, "max ensemble/head spread (normalised actions)")


def gated_act(learner: Learner, ctx: StepContext, tau: float, chi: float) -> Decision:
    """Apply :func:`gate` to ``learner``'s heads at ``ctx.obs``; the expert drives if it fails.

    ``reason`` names the exceeded bound(s): ``"tau"``, ``"chi"`` or ``"tau+chi"``.
    """
    with ctx.timer("inference"):
        heads, w = learner.heads(ctx.obs)
    ok, disc, spread = gate(heads, w, normalize_action(ctx.expert_action), tau, chi)
    novice = denormalize_action(w @ heads)
    if ok:
        return Decision(action=novice, expert_in_control=False, novice_action=novice)
    reason = "+".join(name for name, bad in (("tau", disc > tau), ("chi", spread > chi)) if bad)
    return Decision(ctx.expert_action, expert_in_control=True, novice_action=novice, reason=reason)


def batch_tensors(
    learner: Learner, batch: Mapping[str, np.ndarray], rng: np.random.Generator, *action_keys: str
) -> tuple[dict[str, torch.Tensor], list[torch.Tensor]]:
    """Preprocess a sampled batch for ``learner``'s update: its observation tensors
    (:meth:`Learner.inputs`, augmented) and normalised action tensors."""
    obs = learner.inputs(batch, rng)
    dev = learner.device
    acts = [torch.from_numpy(normalize_action(batch[k])).to(dev) for k in action_keys]
    return obs, acts


class Learner:
    """A policy module with its Adam optimiser; flat tensor/JSON state for checkpoints.

    ``image_shift``: the random-shift augmentation (:mod:`scppl.augment`) its updates'
    camera batches get (:meth:`inputs`); 0 is none.
    """

    def __init__(
        self, module: nn.Module, *, lr: float, device: torch.device, image_shift: int = 0
    ) -> None:
        self.module = module.to(device)
        self.device = device
        self.optimizer = torch.optim.Adam(self.module.parameters(), lr=lr)
        self.grad_steps = 0
        self.image_shift = image_shift

    def inputs(self, batch: Obs, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """A sampled batch as the network inputs of one update: :func:`to_tensors`, the
        camera shifted at random offsets from ``rng`` when :attr:`image_shift` is set."""
        obs = to_tensors(batch, self.device)
        obs["camera"] = augment.random_shift(obs["camera"], self.image_shift, rng)
        return obs

    def step(self, loss: torch.Tensor) -> None:
        """One gradient step on ``loss``."""
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.grad_steps += 1

    @torch.inference_mode()
    def heads(self, obs: Obs) -> tuple[np.ndarray, np.ndarray]:
        """(K, 2) normalised head/member means and (K,) weights for one observation."""
        mus, w = self.module.heads(to_tensors(obs, self.device))
        return mus[0].cpu().numpy(), w[0].cpu().numpy()

    @torch.inference_mode()
    def mean_action(self, obs: Obs) -> np.ndarray:
        """Normalised mean action μ(s) for one observation, (2,)."""
        return self.module(to_tensors(obs, self.device))[0].cpu().numpy()

    def state_dict(self, prefix: str) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Weights and Adam moments as tensors; param groups and counters as JSON data."""
        tensors = {f"{prefix}model.{k}": v for k, v in self.module.state_dict().items()}
        opt = self.optimizer.state_dict()
        for pid, st in opt["state"].items():
            for k, v in st.items():
                tensors[f"{prefix}optim.{pid}.{k}"] = torch.as_tensor(v)
        meta = {
            "param_groups": opt["param_groups"],
            "grad_steps": self.grad_steps,
            "optim_state_keys": {str(p): sorted(s) for p, s in opt["state"].items()},
        }
        return tensors, meta

    def load_state_dict(
        self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any], prefix: str
    ) -> None:
        """Inverse of :meth:`state_dict`."""
        n = len(prefix) + len("model.")
        model = {k[n:]: v for k, v in tensors.items() if k.startswith(f"{prefix}model.")}
        self.module.load_state_dict(model, strict=True)
        state = {
            int(p): {k: tensors[f"{prefix}optim.{p}.{k}"].clone() for k in keys}
            for p, keys in meta["optim_state_keys"].items()
        }
        self.optimizer.load_state_dict({"state": state, "param_groups": meta["param_groups"]})
        self.grad_steps = int(meta["grad_steps"])


def bc_updates(
    learner: Learner, buffer: Any, batch_size: int, grad_steps: int, rng: np.random.Generator
) -> dict[str, float]:
    """``grad_steps`` BC steps on batches sampled uniformly from ``buffer`` (a
    :class:`~scppl.buffers.DemoBuffer`); the mean loss, or ``{}`` while it is empty."""
    if len(buffer) == 0:
        return {}
    total = 0.0
    for _ in range(grad_steps):
        obs, (a,) = batch_tensors(learner, buffer.sample(batch_size, rng), rng, "action")
        loss = bc_loss(learner.module(obs), a)
        learner.step(loss)
        total += loss.item()
    mean = total / grad_steps
    return {"loss": mean, "bc_loss": mean}


def learner_kwargs(config: Any, rng: np.random.Generator) -> dict[str, Any]:
    """The keywords every learner's constructor takes, from a run's
    :class:`~scppl.train_config.TrainConfig`: policy, capacity (the step budget), batch size,
    gradient steps, learning rate, image augmentation, generator and device. With
    ``proprioception`` the policy gets a :data:`~scppl.policy.PROPRIO_FEATURES`-wide
    proprioception encoder (reading the previous action too unless ``previous_action`` is
    off)."""
    proprio = PROPRIO_FEATURES if config.proprioception else 0
    policy = PolicyConfig(
        lidar_encoder=config.lidar_encoder,
        proprio_features=proprio,
        proprio_inputs=4 if config.previous_action else 2,
    )
    return {
        "policy_config": policy,
        "capacity": config.steps,
        "batch_size": config.batch_size,
        "grad_steps": config.grad_steps,
        "lr": config.lr,
        "image_shift": config.image_shift,
        "rng": rng,
        "device": torch.device(config.device),
    }


class Algorithm(ABC):
    """Base class of the learners (keyword-only constructors, explicit ``rng``)."""

    name: str
    """Method name as on the command line."""
    loss_keys: ClassVar[tuple[str, ...]]
    """Keys of the dict :meth:`update` returns (CSV columns)."""

    learner: Learner

    @abstractmethod
    def act(self, ctx: StepContext) -> Decision:
        """Choose who drives this step and the executed action."""

    @abstractmethod
    def record(self, ctx: StepContext, decision: Decision) -> None:
        """Store the data this method learns from; must leave the world at state ``s``."""

    @abstractmethod
    def update(self) -> dict[str, float]:
        """A few gradient steps; mean losses over them (empty dict when there is no data)."""

    def reset_episode(self) -> None:  # noqa: B027 - optional hook, a no-op by default
        """Called before the first step of every episode."""

    def stats(self) -> dict[str, Any]:
        """Method-specific summary entries (buffer sizes, label errors, …)."""
        return {}

    @abstractmethod
    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """All learning state: (named tensors, plain JSON data)."""

    @abstractmethod
    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""

    @property
    def policy(self) -> nn.Module:
        """The deployable policy module (what ``policy.safetensors`` holds)."""
        return self.learner.module

    def actor(self) -> PolicyActor:
        """The current policy as a :class:`~scppl.policy.PolicyActor` (shares weights)."""
        return PolicyActor(self.policy, self.learner.device)


class BufferedLearner(Algorithm):
    """A learner with one network (its :class:`Learner`) and one buffer, built from the
    common keywords (:func:`learner_kwargs`): the constructor every learner shares.

    ``BUFFER = (attribute, name)``: where the buffer lives and what stats and checkpoints
    call it. A subclass sets its own attributes first, then calls ``__init__``;
    :meth:`make_module` and :meth:`make_buffer` choose the network and the buffer.
    """

    BUFFER: ClassVar[tuple[str, str]] = ("demos", "D_h")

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
        image_shift: int = 0,
    ) -> None:
        self.learner = Learner(
            self.make_module(policy_config), lr=lr, device=device, image_shift=image_shift
        )
        setattr(self, self.BUFFER[0], self.make_buffer(capacity))
        self.batch_size, self.grad_steps, self.rng = batch_size, grad_steps, rng

    def make_module(self, policy_config: PolicyConfig) -> nn.Module:
        """The network (a one-head :class:`~scppl.policy.MultimodalPolicy`)."""
        return MultimodalPolicy(policy_config)

    def make_buffer(self, capacity: int) -> Any:
        """The buffer (a :class:`~scppl.buffers.DemoBuffer`)."""
        return DemoBuffer(capacity)

    @property
    def labels(self) -> Any:
        """The buffer (``BUFFER[0]``)."""
        return getattr(self, self.BUFFER[0])


class DemoLearner(BufferedLearner):
    """A policy trained by BC on a buffer of expert labels (BC, Ensemble DAgger, MoE,
    HG-DAgger, PPL): its updates, stats and state written once (``BUFFER``: ``D_h``, the
    expert labels of takeover or demonstration steps, or ``D_agg``, every visited state)."""

    loss_keys: ClassVar[tuple[str, ...]] = ("loss", "bc_loss")

    def update(self) -> dict[str, float]:
        """``grad_steps`` BC steps on batches sampled uniformly from the buffer."""
        return bc_updates(self.learner, self.labels, self.batch_size, self.grad_steps, self.rng)

    def stats(self) -> dict[str, Any]:
        """Buffer size; every stored state carries an expert label."""
        return {
            "buffer_sizes": {self.BUFFER[1]: len(self.labels)},
            "expert_labelled_states": len(self.labels),
        }

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """Learner + the buffer."""
        tensors, meta = self.learner.state_dict("learner.")
        tensors.update(self.labels.state_dict(f"{self.BUFFER[1]}."))
        return tensors, {"learner": meta}

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], meta: Mapping[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        self.learner.load_state_dict(tensors, meta["learner"], "learner.")
        self.labels.load_state_dict(tensors, f"{self.BUFFER[1]}.")
