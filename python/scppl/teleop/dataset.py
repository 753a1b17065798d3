"""Every teleop run as a Minari dataset (gymnasium's standard format for offline data).

One dataset per session, one Minari episode per env episode, written as each episode ends
(so a crash loses at most the episode in progress). Layout, in Minari's own conventions:

- ``observations``: the env's Dict observation, T + 1 entries per episode (the reset
  observation first), the camera kept as uint8 (3, 64, 64) — stored raw: Minari's default
  JPEG encoding of image spaces is lossy and is turned off;
- ``actions``: the T executed actions ``(v, ω)`` (the person's on takeover steps);
- ``rewards`` (always 0: the env is reward-free), ``terminations``, ``truncations``;
- ``infos``, T + 1 entries like the observations (entry 0 belongs to the reset, entry
  t + 1 to step t, as :class:`minari.DataCollector` writes them):

  ``takeover`` (bool: the person's action was executed), ``human_action`` (what the person
  commanded, executed or not), ``novice_action`` (the policy's proposal; NaN in ``--drive``
  mode without a policy), ``expert_action`` (the automated expert's), ``rollout_fails``
  (bool: the predicted rollout on screen failed the takeover rule), ``event`` (str) and
  ``route_completion``. Entry 0 holds ``takeover = False``, zero actions and
  ``event = "reset"``.

Storage is Minari's ``arrow`` format (pyarrow; no h5py needed). Dataset ids resolve under
``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``), or under ``datasets_path``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scppl.errors import ConfigError

DATA_FORMAT = "arrow"
"""Minari storage format of teleop datasets."""
INFO_ACTION_KEYS = ("human_action", "novice_action", "expert_action")
"""Per-step (2,) action columns of ``infos``."""


@contextmanager
def datasets_root(path: str | Path | None) -> Iterator[None]:
    """Point Minari at ``path`` for the duration (``None``: leave its setting alone).

    Minari resolves dataset ids through the ``MINARI_DATASETS_PATH`` variable only.
    """
    if path is None:
        yield
        return
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(path).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def free_dataset_id(base: str) -> str:
    """``base`` (``[namespace/]name-vN``) or the same name at the first unused version."""
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage.datasets_root_dir import get_dataset_path

    try:
        namespace, name, version = parse_dataset_id(base)
    except ValueError as err:
        raise ConfigError(f"dataset id must look like [namespace/]name-vN, got {base!r}") from err
    prefix = f"{namespace}/{name}" if namespace else name
    while get_dataset_path(f"{prefix}-v{version}").exists():
        version += 1
    return f"{prefix}-v{version}"


@dataclass
class _Episode:
    seed: int | None
    observations: list[Mapping[str, np.ndarray]]
    actions: list[np.ndarray] = field(default_factory=list)
    terminations: list[bool] = field(default_factory=list)
    truncations: list[bool] = field(default_factory=list)
    infos: dict[str, list[Any]] = field(default_factory=dict)


class DriveRecorder:
    """Collects a session's steps and writes them as one Minari dataset.

    Args:
        dataset_id: ``[namespace/]name-vN``; the next free version is used if it exists.
        observation_space, action_space: the env's spaces (stored in the dataset).
        datasets_path: where datasets live (default: Minari's ``MINARI_DATASETS_PATH``).
        algorithm_name, description: stored in the dataset's metadata.
    """

    def __init__(
        self,
        dataset_id: str,
        observation_space: Any,
        action_space: Any,
        *,
        datasets_path: str | Path | None = None,
        algorithm_name: str = "scppl-teleop",
        description: str = "",
    ) -> None:
        import minari  # noqa: F401 - fail here, before anyone drives, if it is missing

        self.datasets_path = datasets_path
        with datasets_root(datasets_path):
            self.dataset_id = free_dataset_id(dataset_id)
        self.observation_space, self.action_space = observation_space, action_space
        self.algorithm_name, self.description = algorithm_name, description
        self.dataset: Any = None
        self.episodes_written = 0
        self.steps_written = 0
        self._episode: _Episode | None = None

    @property
    def path(self) -> Path:
        """The dataset's directory (holds ``data/``)."""
        from minari.storage.datasets_root_dir import get_dataset_path

        with datasets_root(self.datasets_path):
            return get_dataset_path(self.dataset_id)

    def begin_episode(self, obs: Mapping[str, np.ndarray], seed: int | None) -> None:
        """Start an episode at its reset observation (an unfinished one is written first,
        truncated)."""
        self.end_episode()
        self._episode = _Episode(seed, [_copy(obs)])
        zeros = np.zeros(2, np.float32)
        self._append_info(False, zeros, zeros, zeros, False, "reset", 0.0)

    def record_step(
        self,
        obs: Mapping[str, np.ndarray],
        executed: np.ndarray,
        *,
        takeover: bool,
        human_action: np.ndarray,
        novice_action: np.ndarray | None,
        expert_action: np.ndarray,
        rollout_fails: bool,
        terminated: bool,
        truncated: bool,
        info: Mapping[str, Any],
    ) -> None:
        """One executed step: the observation it led to and everything decided on the way."""
        ep = self._episode
        if ep is None:
            raise RuntimeError("record_step before begin_episode")
        ep.observations.append(_copy(obs))
        ep.actions.append(np.asarray(executed, np.float32).copy())
        ep.terminations.append(bool(terminated))
        ep.truncations.append(bool(truncated))
        novice = np.full(2, np.nan, np.float32) if novice_action is None else novice_action
        self._append_info(
            takeover,
            human_action,
            novice,
            expert_action,
            rollout_fails,
            str(info.get("event", "")),
            float(info.get("route_completion", 0.0)),
        )

    def _append_info(
        self,
        takeover: bool,
        human: np.ndarray,
        novice: np.ndarray,
        expert: np.ndarray,
        fails: bool,
        event: str,
        completion: float,
    ) -> None:
        assert self._episode is not None
        row = {
            "takeover": bool(takeover),
            "human_action": np.asarray(human, np.float32).copy(),
            "novice_action": np.asarray(novice, np.float32).copy(),
            "expert_action": np.asarray(expert, np.float32).copy(),
            "rollout_fails": bool(fails),
            "event": event,
            "route_completion": completion,
        }
        for k, v in row.items():
            self._episode.infos.setdefault(k, []).append(v)

    def end_episode(self) -> None:
        """Write the episode in progress (if it has a step); the last step is marked
        truncated when the episode did not end by itself."""
        ep, self._episode = self._episode, None
        if ep is None or not ep.actions:
            return
        if not (ep.terminations[-1] or ep.truncations[-1]):
            ep.truncations[-1] = True
        self._write(ep)

    def _write(self, ep: _Episode) -> None:
        import minari
        from minari.data_collector.episode_buffer import EpisodeBuffer

        infos: dict[str, Any] = {
            # Minari 0.5.4 reads a 1-D ndarray info back with a broken shape: scalars go as lists.
            k: (np.stack(v) if k in INFO_ACTION_KEYS else list(v))
            for k, v in ep.infos.items()
        }
        buffer = EpisodeBuffer(
            id=self.episodes_written,
            seed=ep.seed,
            observations={k: np.stack([o[k] for o in ep.observations]) for k in ep.observations[0]},
            actions=np.stack(ep.actions),
            rewards=[0.0] * len(ep.actions),
            terminations=ep.terminations,
            truncations=ep.truncations,
            infos=infos,
        )
        with datasets_root(self.datasets_path), warnings.catch_warnings():
            # Minari warns about the metadata it cannot have (no registered env spec here).
            warnings.simplefilter("ignore", UserWarning)
            if self.dataset is None:
                self.dataset = minari.create_dataset_from_buffers(
                    self.dataset_id,
                    [buffer],
                    observation_space=self.observation_space,
                    action_space=self.action_space,
                    algorithm_name=self.algorithm_name,
                    description=self.description or "scppl teleoperation",
                    author="scppl teleop",
                    data_format=DATA_FORMAT,
                    jpeg_encoding=False,
                )
            else:
                self.dataset.storage.update_episodes([buffer])
        self.episodes_written += 1
        self.steps_written += len(ep.actions)

    def close(self) -> Path | None:
        """Write the episode in progress; the dataset's directory, or ``None`` if no step
        was ever recorded."""
        self.end_episode()
        return self.path if self.dataset is not None else None


def _copy(obs: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: np.array(v, copy=True) for k, v in obs.items()}
