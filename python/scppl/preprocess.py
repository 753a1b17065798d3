"""Observation and action preprocessing: the one place raw env data becomes network input.

Raw observations (docs/architecture.md) are dicts ``camera`` uint8 (3, 64, 64), ``lidar`` float32
(675,) in [0, 1], ``imu`` float32 (6,) = (ωx, ωy, ωz rad/s, ax, ay, az m/s²), ``goal``
float32 (2,) = (distance m, heading rad), ``proprio`` float32 (4,) = (wheel-odometry
forward speed m/s, wheel-odometry yaw rate rad/s, previous commanded v m/s, previous commanded
ω rad/s; the previous action is the one requested at the last step, clamped to the action
bounds, zeros after reset). Buffers keep them raw (images stay uint8); this module turns a
batch of them into float tensors:

- camera → ``x / 255 − 0.5``;
- lidar → unchanged (already normalised ranges);
- imu → ``(imu − (0, 0, 0, 0, 0, 9.81)) / (1, 1, 1, 5, 5, 5)`` (gravity removed from az);
- goal → ``(min(d, 20) / 10, sin h, cos h)`` (3 features; no heading wrap discontinuity);
- proprio → ``proprio / (2, 2, 2, 2)``: the action bounds ±(2 m/s, 2 rad/s) map to ±1 (the
  odometry saturates at twice them, ±2 here). Only a policy built with
  ``PolicyConfig.proprio_features > 0`` reads it; every buffer stores it.

Actions are learnt in normalised units ``[-1, 1]²``: ``a_n = 2 (a − low) / (high − low) − 1``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch

from scppl.types import ACTION_HIGH, ACTION_LOW

OBS_KEYS: tuple[str, ...] = ("camera", "lidar", "imu", "goal", "proprio")
"""Observation keys, in the order the policy consumes them."""
OBS_SHAPES: dict[str, tuple[int, ...]] = {
    "camera": (3, 64, 64),
    "lidar": (675,),
    "imu": (6,),
    "goal": (2,),
    "proprio": (4,),
}
"""Per-sample shape of each raw observation entry."""
OBS_DTYPES: dict[str, np.dtype] = {
    "camera": np.dtype(np.uint8),
    "lidar": np.dtype(np.float32),
    "imu": np.dtype(np.float32),
    "goal": np.dtype(np.float32),
    "proprio": np.dtype(np.float32),
}
"""Storage dtype of each raw observation entry."""
GOAL_FEATURES = 3
"""Width of the preprocessed goal vector."""

_IMU_OFFSET = np.array([0, 0, 0, 0, 0, 9.81], dtype=np.float32)
_IMU_SCALE = np.array([1, 1, 1, 5, 5, 5], dtype=np.float32)
_GOAL_DIST_CLIP = 20.0
PROPRIO_SCALE = np.concatenate([ACTION_HIGH, ACTION_HIGH]).astype(np.float32)
"""Divisor of the proprioception vector: the action bounds (2, 2) for both its halves."""

Obs = Mapping[str, np.ndarray]
"""One observation or a batch of them (leading batch axis)."""


def is_batched(obs: Obs) -> bool:
    """True when ``obs`` carries a leading batch axis (camera of rank 4)."""
    return np.ndim(obs["camera"]) == len(OBS_SHAPES["camera"]) + 1


def as_batch(obs: Obs) -> dict[str, np.ndarray]:
    """Return ``obs`` as a batch of raw arrays in storage dtype, adding a batch axis if needed.

    Raises:
        KeyError: a key of :data:`OBS_KEYS` is missing.
        ValueError: an entry has the wrong per-sample shape or batch sizes disagree.
    """
    batched = is_batched(obs)
    out: dict[str, np.ndarray] = {}
    for key in OBS_KEYS:
        if key not in obs:
            raise KeyError(f"observation is missing {key!r}")
        arr = np.asarray(obs[key], dtype=OBS_DTYPES[key])
        if not batched:
            arr = arr[None]
        if arr.shape[1:] != OBS_SHAPES[key]:
            raise ValueError(f"obs[{key!r}] has shape {arr.shape[1:]}, expected {OBS_SHAPES[key]}")
        out[key] = arr
    if len({a.shape[0] for a in out.values()}) != 1:
        raise ValueError("observation entries have different batch sizes")
    return out


def stack(observations: Sequence[Obs]) -> dict[str, np.ndarray]:
    """Stack single observations into one raw batch."""
    return {k: np.stack([np.asarray(o[k], OBS_DTYPES[k]) for o in observations]) for k in OBS_KEYS}


def to_tensors(obs: Obs, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    """Preprocess raw observations (single or batched) into float32 network inputs (batched)."""
    b = as_batch(obs)
    goal = b["goal"]
    dist = np.minimum(goal[:, 0], _GOAL_DIST_CLIP) / (_GOAL_DIST_CLIP / 2)
    goal_f = np.stack([dist, np.sin(goal[:, 1]), np.cos(goal[:, 1])], axis=1).astype(np.float32)
    dev = torch.device(device)
    return {
        "camera": _tensor(b["camera"], dev).float().div_(255.0).sub_(0.5),
        "lidar": _tensor(b["lidar"], dev),
        "imu": _tensor((b["imu"] - _IMU_OFFSET) / _IMU_SCALE, dev),
        "goal": _tensor(goal_f, dev),
        "proprio": _tensor(b["proprio"] / PROPRIO_SCALE, dev),
    }


def _tensor(arr: np.ndarray, device: torch.device) -> torch.Tensor:
    """Zero-copy where numpy allows it (read-only arrays, e.g. from the simulator, are copied)."""
    if not (arr.flags.writeable and arr.flags.c_contiguous):
        arr = np.ascontiguousarray(arr).copy()
    return torch.from_numpy(arr).to(device)


def normalize_action(action: np.ndarray) -> np.ndarray:
    """Map env actions (v m/s, ω rad/s) to ``[-1, 1]²``, any leading shape."""
    a = np.asarray(action, dtype=np.float32)
    return (2.0 * (a - ACTION_LOW) / (ACTION_HIGH - ACTION_LOW) - 1.0).astype(np.float32)


def denormalize_action(action: np.ndarray) -> np.ndarray:
    """Inverse of :func:`normalize_action`, clipped to the action bounds."""
    a = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)
    return (ACTION_LOW + (a + 1.0) * 0.5 * (ACTION_HIGH - ACTION_LOW)).astype(np.float32)
