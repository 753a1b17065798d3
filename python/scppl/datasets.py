"""Demonstrations from Minari datasets, for ``scppl train --demos PATH``.

Reads any Minari dataset whose observations are this env's Dict (``camera`` uint8
(3, 64, 64), ``lidar``, ``imu``, ``goal``, ``proprio``) and whose actions are ``(v, ω)``: the
datasets ``scppl teleop`` writes (docs/teleop.md) and any other recorded the same way (an
expert's, a DataCollector's). A dataset recorded before the env had ``proprio`` loads with
it rebuilt as far as the recording allows (one warning line on stderr): the previous action
from the recorded actions (zeros at an episode's first step, clamped to the action bounds as
the simulator does) and zeros for the wheel odometry, which was not recorded. Which steps are
demonstrations:

- a dataset with a per-step ``takeover`` info (every teleop dataset): the steps where the
  person's action was executed — all of them in ``--drive`` mode, the taken-over ones in
  ``--supervise`` mode;
- any other dataset: every step.

Each demonstration is (s_t, a_t): the observation the action was chosen at and the executed
action. Minari (and pyarrow) are imported only when a dataset is read, so ``scppl train``
without ``--demos`` never needs them; this module sits below the learners and imports no
window code. Reading a dataset parses JSON metadata and Arrow/HDF5 arrays only: it never
executes code from the files (the dataset's env is never rebuilt).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scppl.errors import ConfigError
from scppl.preprocess import OBS_DTYPES, OBS_KEYS, OBS_SHAPES
from scppl.types import ACTION_HIGH, ACTION_LOW

LEGACY_MISSING = "proprio"
"""The observation key a dataset recorded before it existed lacks (rebuilt on loading)."""


@dataclass(frozen=True)
class Demonstrations:
    """Stacked (s, a) pairs: ``obs[key]`` (N, …) per observation key, ``actions`` (N, 2)."""

    obs: dict[str, np.ndarray]
    actions: np.ndarray
    episodes: int

    def __len__(self) -> int:
        return len(self.actions)


def open_dataset(source: str | Path) -> Any:
    """The :class:`minari.MinariDataset` at ``source``: a dataset directory (the one holding
    ``data/``), its ``data/`` directory, or a dataset id under ``MINARI_DATASETS_PATH``."""
    try:
        import minari
    except ImportError as err:
        raise ConfigError(f"--demos needs Minari (pip install 'scppl[teleop]'): {err}") from None
    path = Path(source)
    for candidate in (path / "data", path):
        if (candidate / "metadata.json").is_file():
            return minari.MinariDataset(str(candidate))
    try:
        return minari.load_dataset(str(source))
    except (FileNotFoundError, ValueError) as err:
        raise ConfigError(
            f"--demos {source}: not a Minari dataset directory nor a local dataset id ({err})"
        ) from None


def load_demonstrations(source: str | Path) -> Demonstrations:
    """Every demonstration step of the dataset at ``source`` (see the module docstring).

    Raises:
        ConfigError: ``source`` is not a dataset, or its observations or actions do not
            match this env's (naming the key, the expected and the found shape).
    """
    dataset = open_dataset(source)
    obs: dict[str, list[np.ndarray]] = {k: [] for k in OBS_KEYS}
    actions: list[np.ndarray] = []
    episodes = legacy = 0
    for ep in dataset.iterate_episodes():
        episodes += 1
        o = ep.observations
        required = set(OBS_KEYS) - {LEGACY_MISSING}
        if not isinstance(o, dict) or not required <= set(o):
            found = sorted(o) if isinstance(o, dict) else type(o).__name__
            raise ConfigError(
                f"--demos {source}: observations must be a dict with keys {list(OBS_KEYS)}, "
                f"found {found}"
            )
        a = np.asarray(ep.actions, np.float32)
        if a.ndim != 2 or a.shape[1] != 2:
            raise ConfigError(f"--demos {source}: actions must be (T, 2) = (v, ω), got {a.shape}")
        if LEGACY_MISSING not in o:
            o = {**o, LEGACY_MISSING: legacy_proprio(a)}
            legacy += 1
        steps = len(a)
        take = np.ones(steps, bool)
        if "takeover" in ep.infos:
            take = np.asarray(ep.infos["takeover"], bool).reshape(-1)[1 : steps + 1]
        for k in OBS_KEYS:
            arr = np.asarray(o[k])[:steps]
            if arr.shape[1:] != OBS_SHAPES[k]:
                raise ConfigError(
                    f"--demos {source}: observation {k!r} must be (T, {OBS_SHAPES[k]}), "
                    f"got {arr.shape}"
                )
            obs[k].append(arr[take].astype(OBS_DTYPES[k], copy=False))
        actions.append(a[take])
    if episodes == 0:
        raise ConfigError(f"--demos {source}: the dataset holds no episode")
    if legacy:
        print(
            f"warning: --demos {source}: {legacy} of {episodes} episodes have no 'proprio' "
            "observation (recorded before it existed): previous action rebuilt from the "
            "recorded actions, wheel odometry zeros",
            file=sys.stderr,
        )
    stacked = {k: np.concatenate(v) for k, v in obs.items()}
    return Demonstrations(stacked, np.concatenate(actions), episodes)


def legacy_proprio(actions: np.ndarray) -> np.ndarray:
    """``proprio`` (T, 4) for an episode recorded without it, from its actions (T, 2): at
    step t the previous action ``actions[t − 1]`` clamped to the action bounds (zeros at
    t = 0, as after a reset), and zeros for the unrecorded wheel odometry."""
    a = np.asarray(actions, np.float32).reshape(-1, 2)
    out = np.zeros((len(a), 4), np.float32)
    out[1:, 2:] = np.clip(a[:-1], ACTION_LOW, ACTION_HIGH)
    return out
