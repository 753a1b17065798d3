"""Preallocated replay buffers: D_h (expert labels), the aggregated DAgger set, and D_pref.

Every buffer is a set of named numpy columns allocated once at ``capacity`` (``np.zeros`` is
lazily committed by the OS, so unused capacity costs no memory). Observations are stored raw
— the camera as uint8 — and turned into network input only at sampling time
(:mod:`scppl.preprocess`). Sampling is batched, with an explicit ``numpy.random.Generator``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch

from scppl.preprocess import OBS_DTYPES, OBS_KEYS, OBS_SHAPES, Obs

ColumnSpec = dict[str, tuple[tuple[int, ...], np.dtype]]
LEGACY_OBS_KEY = "proprio"
"""The observation column a checkpoint written before it existed lacks (loaded as zeros)."""


class ArrayBuffer:
    """Fixed-capacity columnar buffer; ``add`` raises when full (no silent overwrite)."""

    def __init__(self, capacity: int, columns: ColumnSpec) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.columns = columns
        self.data = {k: np.zeros((capacity, *shape), dt) for k, (shape, dt) in columns.items()}
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, **row: np.ndarray | float | int) -> int:
        """Append one row (every column by keyword); returns its index."""
        if self.size >= self.capacity:
            raise OverflowError(f"buffer full (capacity {self.capacity})")
        if row.keys() != self.columns.keys():
            raise KeyError(f"expected columns {sorted(self.columns)}, got {sorted(row)}")
        for k, v in row.items():
            self.data[k][self.size] = v
        self.size += 1
        return self.size - 1

    def reserve(self, extra: int) -> None:
        """Grow the capacity by ``extra`` rows, keeping the rows stored so far."""
        if extra < 0:
            raise ValueError(f"extra must be >= 0, got {extra}")
        if extra == 0:
            return
        self.capacity += extra
        for k, (shape, dt) in self.columns.items():
            grown = np.zeros((self.capacity, *shape), dt)
            grown[: self.size] = self.data[k][: self.size]
            self.data[k] = grown

    def get(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """Rows ``idx`` of every column (copies)."""
        return {k: v[idx] for k, v in self.data.items()}

    def sample(
        self, batch_size: int, rng: np.random.Generator, weights: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """``batch_size`` rows drawn with replacement, uniformly or ∝ ``weights[:size]``."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        if weights is None:
            idx = rng.integers(0, self.size, size=batch_size)
        else:
            w = np.asarray(weights[: self.size], dtype=np.float64)
            total = w.sum()
            if total <= 0:
                raise ValueError("bootstrap weights are all zero")
            idx = np.minimum(
                np.searchsorted(np.cumsum(w), rng.random(batch_size) * total, side="right"),
                self.size - 1,
            )
        return self.get(idx)

    def state_dict(self, prefix: str) -> dict[str, torch.Tensor]:
        """Filled part of every column as tensors named ``prefix + column``."""
        return {
            prefix + k: torch.from_numpy(np.ascontiguousarray(v[: self.size]))
            for k, v in self.data.items()
        }

    def load_state_dict(self, tensors: Mapping[str, torch.Tensor], prefix: str) -> None:
        """Restore from :meth:`state_dict` output (sizes must fit the capacity).

        A checkpoint written before the ``proprio`` observation existed has no such column;
        it loads as zeros. Its run cannot read them: its policy was built without a
        proprioception encoder, and a resumed run keeps its config.
        """
        legacy = {
            k for k in self.columns if prefix + k not in tensors and k.endswith(LEGACY_OBS_KEY)
        }
        present = [k for k in self.columns if k not in legacy]
        sizes = {tensors[prefix + k].shape[0] for k in present}
        if len(sizes) != 1:
            raise ValueError(f"buffer {prefix!r}: columns have different lengths {sizes}")
        (n,) = sizes
        if n > self.capacity:
            raise ValueError(f"buffer {prefix!r}: {n} rows exceed capacity {self.capacity}")
        for k in present:
            self.data[k][:n] = tensors[prefix + k].numpy()
        for k in legacy:
            self.data[k][:n] = 0
        self.size = n


def obs_columns(prefix: str = "") -> ColumnSpec:
    """One column per observation key (named ``prefix + key``), at its shape and dtype."""
    return {prefix + k: (OBS_SHAPES[k], OBS_DTYPES[k]) for k in OBS_KEYS}


def split_obs(batch: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The observation columns of a sampled batch."""
    return {k: batch[k] for k in OBS_KEYS}


class DemoBuffer(ArrayBuffer):
    """(s, a_h) pairs: D_h for BC/PPL and the aggregated DAgger set.

    Columns: the observation keys, ``action`` (env units, float32 (2,)) and, with
    ``bootstrap_members = K > 0``, ``bootstrap`` (K,) uint8 online-bootstrap multiplicities
    (Poisson(1) per member, Oza & Russell 2001) used to sample member-specific resamples.
    """

    def __init__(self, capacity: int, bootstrap_members: int = 0) -> None:
        cols = obs_columns()
        cols["action"] = ((2,), np.dtype(np.float32))
        if bootstrap_members > 0:
            cols["bootstrap"] = ((bootstrap_members,), np.dtype(np.uint8))
        super().__init__(capacity, cols)
        self.bootstrap_members = bootstrap_members

    def add_demo(self, obs: Obs, action: np.ndarray, rng: np.random.Generator | None = None) -> int:
        """Store one labelled state; draws bootstrap multiplicities from ``rng`` if enabled."""
        row: dict[str, np.ndarray] = {k: obs[k] for k in OBS_KEYS}
        row["action"] = np.asarray(action, np.float32)
        if self.bootstrap_members > 0:
            if rng is None:
                raise ValueError("a bootstrap buffer needs an rng to draw multiplicities")
            row["bootstrap"] = np.minimum(rng.poisson(1.0, self.bootstrap_members), 255)
        return self.add(**row)

    def add_demos(self, obs: Obs, actions: np.ndarray) -> None:
        """Store N labelled states at once (``obs[key]`` (N, …), ``actions`` (N, 2)), growing
        the capacity by N so the online budget stays free (no bootstrap buffers)."""
        if self.bootstrap_members > 0:
            raise ValueError("add_demos does not draw bootstrap multiplicities")
        n = len(actions)
        self.reserve(n)
        for k in OBS_KEYS:
            self.data[k][self.size : self.size + n] = obs[k]
        self.data["action"][self.size : self.size + n] = np.asarray(actions, np.float32)
        self.size += n

    def sample_member(self, member: int, batch_size: int, rng: np.random.Generator) -> dict:
        """A batch from member ``member``'s bootstrap resample (uniform while it is empty)."""
        w = self.data["bootstrap"][: self.size, member]
        return self.sample(batch_size, rng, weights=w if w.any() else None)


class PreferenceBuffer(ArrayBuffer):
    """D_pref: preference pairs (s⁺, a⁺) ≻ (s⁻, a⁻) at predicted states.

    Columns: observation keys of the positive state s⁺; with ``two_states`` also ``neg_`` +
    observation keys of the negative state s⁻ (the reference pairs put it one predicted step
    after s⁺; the study's pairs share one state, so they store it once); ``a_pos``/``a_neg``
    (env units); ``ref_pos``/``ref_neg`` (float32, a frozen reference policy's
    ``log π_ref(a⁺|s⁺)``, ``log π_ref(a⁻|s⁻)`` for DPO/IPO, 0 otherwise); ``horizon`` (int16,
    pair index i in 1…L); ``anchor`` (int32, index in D_h of the takeover state whose rejected
    novice action produced the pair); ``label_error`` (float32, ‖a⁺ − π_h(s⁺)‖ in env units,
    logged for analysis, never used by the loss).
    """

    NEG = "neg_"
    """Prefix of the negative state's observation columns."""

    def __init__(self, capacity: int, two_states: bool = False) -> None:
        cols = obs_columns()
        if two_states:
            cols.update({self.NEG + k: v for k, v in obs_columns().items()})
        cols.update(
            a_pos=((2,), np.dtype(np.float32)),
            a_neg=((2,), np.dtype(np.float32)),
            ref_pos=((), np.dtype(np.float32)),
            ref_neg=((), np.dtype(np.float32)),
            horizon=((), np.dtype(np.int16)),
            anchor=((), np.dtype(np.int32)),
            label_error=((), np.dtype(np.float32)),
        )
        super().__init__(capacity, cols)
        self.two_states = two_states

    def add_pair(
        self,
        obs: Obs,
        a_pos: np.ndarray,
        a_neg: np.ndarray,
        horizon: int,
        anchor: int,
        label_error: float,
        *,
        neg_obs: Obs | None = None,
        ref: tuple[float, float] = (0.0, 0.0),
    ) -> int:
        """Store one pair; ``neg_obs`` is required (and only allowed) with ``two_states``."""
        if (neg_obs is not None) != self.two_states:
            raise ValueError("neg_obs must be given exactly when the buffer has two states")
        row: dict[str, np.ndarray | float | int] = {k: obs[k] for k in OBS_KEYS}
        if neg_obs is not None:
            row.update({self.NEG + k: neg_obs[k] for k in OBS_KEYS})
        return self.add(
            **row,
            a_pos=a_pos,
            a_neg=a_neg,
            ref_pos=ref[0],
            ref_neg=ref[1],
            horizon=horizon,
            anchor=anchor,
            label_error=label_error,
        )

    def negative_obs(self, batch: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The negative state's observation columns of a sampled batch (s⁺'s without two states)."""
        prefix = self.NEG if self.two_states else ""
        return {k: batch[prefix + k] for k in OBS_KEYS}
