"""Critics shared by the value-learning baselines (ThriftyDAgger's risk critic, PVP's
proxy-value critics): twin Q heads, Polyak-averaged targets, and a peek at a step's outcome.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence

import numpy as np
import torch
from torch import nn

from scppl.algorithms.base import Sim


def peek_outcome(sim: Sim, action: np.ndarray) -> tuple[dict, bool, bool, str]:
    """``(obs′, terminated, truncated, event)`` of executing ``action`` now; world unchanged."""
    snap = sim.snapshot()
    try:
        obs, _, terminated, truncated, info = sim.step(np.asarray(action, np.float32))
    finally:
        sim.restore(snap)
    return obs, bool(terminated), bool(truncated), str(info.get("event", ""))


class TwinQ(nn.Module):
    """Two Q heads ``Q_j(f, a)`` on features f and a normalised action a; outputs (B,) each."""

    def __init__(self, in_features: int, hidden: Sequence[int], sigmoid: bool) -> None:
        super().__init__()

        def head() -> nn.Sequential:
            sizes, layers = [in_features + 2, *hidden], []
            for i in range(len(sizes) - 1):
                layers += [nn.Linear(sizes[i], sizes[i + 1]), nn.ReLU()]
            layers.append(nn.Linear(sizes[-1], 1))
            if sigmoid:
                layers.append(nn.Sigmoid())
            return nn.Sequential(*layers)

        self.q1, self.q2 = head(), head()

    def forward(self, features: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, ...]:
        x = torch.cat([features, action], dim=1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


def target_copy(module: nn.Module) -> nn.Module:
    """A frozen copy of ``module`` (a target network)."""
    return copy.deepcopy(module).requires_grad_(False)


@torch.no_grad()
def polyak_update(target: nn.Module, online: nn.Module, keep: float) -> None:
    """``target ← keep · target + (1 − keep) · online``, parameter by parameter."""
    for t, p in zip(target.parameters(), online.parameters(), strict=True):
        t.mul_(keep).add_(p, alpha=1.0 - keep)


def target_tensors(target: nn.Module, prefix: str) -> dict[str, torch.Tensor]:
    """``target``'s weights under ``prefix`` (checkpoint tensors)."""
    return {f"{prefix}{k}": v for k, v in target.state_dict().items()}


def load_target(target: nn.Module, tensors: Mapping[str, torch.Tensor], prefix: str) -> None:
    """Inverse of :func:`target_tensors`."""
    n = len(prefix)
    target.load_state_dict({k[n:]: v for k, v in tensors.items() if k.startswith(prefix)})
