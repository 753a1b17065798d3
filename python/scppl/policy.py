"""The one multimodal policy architecture every learner uses (docs/architecture.md).

Per-modality encoders — a small CNN for the camera, a 1-D conv (or MLP) for the LiDAR, MLPs
for the IMU and the goal, and with ``proprio_features > 0`` one for the proprioception
(wheel odometry and the previous action) — are concatenated, passed through an MLP trunk,
and a tanh head gives the mean action ``μ(s)`` in normalised units ``[-1, 1]²`` (see
:mod:`scppl.preprocess`).
With ``num_heads > 1`` the head is a mixture: K tanh heads and a gating softmax over them
(the Mixture-of-Experts learner). :class:`EnsemblePolicy` holds K independent policies
(Ensemble DAgger). As in the PPL reference code the policy is a fixed-variance Gaussian,
``log π(a|s) = −‖μ(s) − a‖²`` (:func:`log_prob`), so BC is a squared error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from scppl.preprocess import GOAL_FEATURES, OBS_SHAPES, Obs, denormalize_action, is_batched
from scppl.preprocess import to_tensors as _to_tensors

PROPRIO_FEATURES = 32
"""Width of the proprioception embedding when a run turns it on (``--proprioception``; as
wide as the IMU's and the goal's)."""


@dataclass(frozen=True)
class PolicyConfig:
    """Architecture hyper-parameters (plain data, stored beside every checkpoint).

    Attributes:
        camera_channels: output channels of the four stride-2 camera convolutions.
        camera_features: width of the camera embedding.
        lidar_encoder: ``"conv"`` (three strided 1-D convolutions) or ``"mlp"``.
        lidar_features: width of the LiDAR embedding.
        imu_features: width of the IMU embedding.
        goal_features: width of the goal embedding.
        trunk_hidden: hidden widths of the MLP trunk after concatenation.
        num_heads: 1 for a single tanh head; K > 1 for K heads and a gating softmax.
        proprio_features: width of the proprioception embedding; 0 (the default, and what
            a spec written before it existed means) builds no such encoder and the policy
            ignores ``obs["proprio"]``: the module is then built exactly as before the
            option existed (same modules, same order, so the same initial weights for a
            torch seed).
        proprio_inputs: how many leading entries of ``obs["proprio"]`` its encoder reads: 4
            (odometry v, ω and the previous action) or 2 (odometry only).
    """

    camera_channels: tuple[int, int, int, int] = (8, 16, 32, 32)
    camera_features: int = 128
    lidar_encoder: Literal["conv", "mlp"] = "conv"
    lidar_features: int = 64
    imu_features: int = 32
    goal_features: int = 32
    trunk_hidden: tuple[int, ...] = (256, 256)
    num_heads: int = 1
    proprio_features: int = 0
    proprio_inputs: int = 4

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PolicyConfig:
        """Inverse of ``dataclasses.asdict`` (JSON turns tuples into lists)."""
        d = dict(d)
        for key in ("camera_channels", "trunk_hidden"):
            if key in d:
                d[key] = tuple(d[key])
        return cls(**d)


def log_prob(mu: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """``log π(a|s) = −‖μ(s) − a‖²`` over the last axis (normalised actions), shape (B,)."""
    return -((mu - action) ** 2).sum(dim=-1)


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers += [nn.Linear(sizes[i], sizes[i + 1]), nn.ReLU()]
    return nn.Sequential(*layers)


class MultimodalEncoder(nn.Module):
    """Camera CNN + LiDAR encoder + IMU/goal(/proprio) MLPs + trunk → (B, trunk_hidden[-1])."""

    nhwc_training: bool = True
    """Run the camera CNN channels-last (NHWC) when autograd records: oneDNN's kernels for these
    thin convolutions are ~20 % faster forward + backward that way
    (`benches/policy_latency.py --layout-ab`). Inference (acting, evaluation) keeps NCHW, so
    its outputs do not depend on this switch."""

    def __init__(self, cfg: PolicyConfig) -> None:
        super().__init__()
        c = cfg.camera_channels
        convs: list[nn.Module] = []
        in_ch, side = OBS_SHAPES["camera"][0], OBS_SHAPES["camera"][1]
        for i, out_ch in enumerate(c):
            k = 5 if i == 0 else 3
            convs += [nn.Conv2d(in_ch, out_ch, k, stride=2, padding=k // 2), nn.ReLU()]
            in_ch, side = out_ch, (side + 1) // 2
        self.camera = nn.Sequential(
            *convs, nn.Flatten(), nn.Linear(in_ch * side * side, cfg.camera_features), nn.ReLU()
        )
        n_rays = OBS_SHAPES["lidar"][0]
        if cfg.lidar_encoder == "conv":
            conv = nn.Sequential(
                nn.Unflatten(1, (1, n_rays)),
                nn.Conv1d(1, 8, 8, stride=4),
                nn.ReLU(),
                nn.Conv1d(8, 16, 5, stride=3),
                nn.ReLU(),
                nn.Conv1d(16, 16, 5, stride=3),
                nn.ReLU(),
                nn.Flatten(),
            )
            width = conv(torch.zeros(1, n_rays)).shape[1]
            self.lidar = nn.Sequential(conv, nn.Linear(width, cfg.lidar_features), nn.ReLU())
        elif cfg.lidar_encoder == "mlp":
            self.lidar = _mlp([n_rays, 256, cfg.lidar_features])
        else:
            raise ValueError(f"lidar_encoder must be 'conv' or 'mlp', got {cfg.lidar_encoder!r}")
        self.imu = _mlp([OBS_SHAPES["imu"][0], cfg.imu_features])
        self.goal = _mlp([GOAL_FEATURES, cfg.goal_features])
        fused = cfg.camera_features + cfg.lidar_features + cfg.imu_features + cfg.goal_features
        if cfg.proprio_features < 0:
            raise ValueError(f"proprio_features must be >= 0, got {cfg.proprio_features}")
        if cfg.proprio_inputs not in (2, OBS_SHAPES["proprio"][0]):
            raise ValueError(f"proprio_inputs must be 2 or 4, got {cfg.proprio_inputs}")
        self.proprio_inputs = cfg.proprio_inputs
        # Registered only when on: at 0 the modules (and the RNG draws of their init) are
        # exactly those of a policy built before proprioception existed.
        self.proprio: nn.Sequential | None = None
        if cfg.proprio_features > 0:
            self.proprio = _mlp([cfg.proprio_inputs, cfg.proprio_features])
            fused += cfg.proprio_features
        self.trunk = _mlp([fused, *cfg.trunk_hidden])
        self.out_features = cfg.trunk_hidden[-1] if cfg.trunk_hidden else fused

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Preprocessed batched observation tensors → features."""
        camera = obs["camera"]
        if self.nhwc_training and torch.is_grad_enabled():
            camera = camera.contiguous(memory_format=torch.channels_last)
        parts = [
            self.camera(camera),
            self.lidar(obs["lidar"]),
            self.imu(obs["imu"]),
            self.goal(obs["goal"]),
        ]
        if self.proprio is not None:
            parts.append(self.proprio(obs["proprio"][:, : self.proprio_inputs]))
        return self.trunk(torch.cat(parts, dim=1))


class MultimodalPolicy(nn.Module):
    """Encoder + tanh action head(s); ``forward`` gives the mean action μ(s), (B, 2) in [-1, 1]."""

    def __init__(self, cfg: PolicyConfig) -> None:
        super().__init__()
        if cfg.num_heads < 1:
            raise ValueError(f"num_heads must be >= 1, got {cfg.num_heads}")
        self.cfg = cfg
        self.encoder = MultimodalEncoder(cfg)
        self.head = nn.Linear(self.encoder.out_features, 2 * cfg.num_heads)  # K × (v, ω)
        width = self.encoder.out_features
        self.gate = nn.Linear(width, cfg.num_heads) if cfg.num_heads > 1 else None

    def heads(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-head means (B, K, 2) in [-1, 1] and gate weights (B, K) summing to 1."""
        f = self.encoder(obs)
        mus = torch.tanh(self.head(f)).view(f.shape[0], self.cfg.num_heads, 2)
        if self.gate is None:
            return mus, torch.ones(f.shape[0], 1, dtype=f.dtype, device=f.device)
        return mus, torch.softmax(self.gate(f), dim=-1)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Mean action μ(s): the gate-weighted sum of the heads, (B, 2)."""
        mus, w = self.heads(obs)
        return (w.unsqueeze(-1) * mus).sum(dim=1)


class EnsemblePolicy(nn.Module):
    """K independent :class:`MultimodalPolicy` members; the ensemble action is their mean."""

    def __init__(self, cfg: PolicyConfig, members: int) -> None:
        super().__init__()
        if members < 1:
            raise ValueError(f"members must be >= 1, got {members}")
        self.cfg = cfg
        self.members = nn.ModuleList(MultimodalPolicy(cfg) for _ in range(members))

    def heads(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Member means (B, K, 2) and uniform weights (B, K)."""
        mus = torch.stack([m(obs) for m in self.members], dim=1)
        w = torch.full(mus.shape[:2], 1.0 / len(self.members), dtype=mus.dtype, device=mus.device)
        return mus, w

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Mean of the members' actions, (B, 2)."""
        return self.heads(obs)[0].mean(dim=1)


def policy_spec(module: nn.Module) -> dict[str, Any]:
    """Plain-data description from which :func:`build_policy` rebuilds ``module``."""
    if isinstance(module, EnsemblePolicy):
        return {"kind": "ensemble", "members": len(module.members), "config": asdict(module.cfg)}
    if isinstance(module, MultimodalPolicy):
        return {"kind": "single", "config": asdict(module.cfg)}
    raise TypeError(f"not a scppl policy: {type(module).__name__}")


def build_policy(spec: dict[str, Any]) -> nn.Module:
    """Build an (untrained) policy from :func:`policy_spec` output."""
    cfg = PolicyConfig.from_dict(spec["config"])
    if spec["kind"] == "ensemble":
        return EnsemblePolicy(cfg, int(spec["members"]))
    if spec["kind"] == "single":
        return MultimodalPolicy(cfg)
    raise ValueError(f"unknown policy kind {spec['kind']!r}")


def parameter_count(module: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


class PolicyActor:
    """Deployable wrapper: raw observation dict(s) in, env-scale action(s) out.

    ``act(obs)`` accepts one observation (returns shape (2,)) or a batch with a leading axis
    (returns (B, 2)); actions are (v m/s, ω rad/s) within the action bounds, float32.
    """

    def __init__(
        self,
        module: nn.Module,
        device: torch.device | str = "cpu",
        meta: dict[str, Any] | None = None,
    ) -> None:
        self.device = torch.device(device)
        self.module = module.to(self.device).eval()
        self.meta: dict[str, Any] = dict(meta or {})
        """Plain data stored with the weights (method, seed, step) when loaded from a run."""

    @torch.inference_mode()
    def act(self, obs: Obs) -> np.ndarray:
        """Deterministic action μ(s) mapped to the env's action bounds."""
        mu = self.module(_to_tensors(obs, self.device)).cpu().numpy()
        action = denormalize_action(mu)
        return action if is_batched(obs) else action[0]

    def __call__(self, obs: Obs) -> np.ndarray:
        """Alias of :meth:`act`."""
        return self.act(obs)
