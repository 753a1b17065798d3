"""Random-shift image augmentation of training batches (DrQ: Kostrikov, Yarats and Fergus
2020; RAD: Laskin et al. 2020).

Each camera image of a batch is padded by ``pad`` pixels on every side, replicating its
border, and cropped back to its size at an offset drawn uniformly from ``{0, …, 2·pad}`` in
each direction, so the policy sees the scene shifted by up to ``pad`` pixels. Only gradient
updates see shifted images; acting never does. The offsets come from the learner's own
generator, so a run stays deterministic, and ``pad = 0`` draws nothing (a run without
augmentation is unchanged bit for bit).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

MAX_SHIFT = 16
"""Largest allowed pad (pixels): a quarter of the 64-pixel image."""


def shift(camera: torch.Tensor, pad: int, dx: np.ndarray, dy: np.ndarray) -> torch.Tensor:
    """``camera`` (B, C, H, W) shifted per sample: replicate-padded by ``pad`` and cropped at
    column offset ``dx[i]`` and row offset ``dy[i]`` (each in ``[0, 2·pad]``; ``pad`` is no
    shift)."""
    b, c, h, w = camera.shape
    padded = F.pad(camera, (pad, pad, pad, pad), mode="replicate")
    rows = torch.arange(h)[None, :] + torch.as_tensor(dy, dtype=torch.long)[:, None]
    cols = torch.arange(w)[None, :] + torch.as_tensor(dx, dtype=torch.long)[:, None]
    batch = torch.arange(b)[:, None, None, None]
    channel = torch.arange(c)[None, :, None, None]
    return padded[batch, channel, rows[:, None, :, None], cols[:, None, None, :]]


def random_shift(camera: torch.Tensor, pad: int, rng: np.random.Generator) -> torch.Tensor:
    """:func:`shift` at offsets drawn from ``rng`` (``camera`` itself when ``pad`` is 0)."""
    if pad == 0:
        return camera
    dx, dy = rng.integers(0, 2 * pad + 1, size=(2, camera.shape[0]))
    return shift(camera, pad, dx, dy)
