"""One episode loop: a driver chooses every step's action, observers record it.

Training collection (:mod:`scppl.train`), evaluation (:mod:`scppl.rollout`, and
:mod:`scppl.diagnose`'s drives) and teleoperation (:mod:`scppl.teleop.session`) all step
their episodes here::

    ep = start_episode(env, seed, make_expert, driver, observers)  # reset, expert, hooks
    run_episode(ep, driver, observers)  # step until the episode ends (or ``until()``)

* the **driver** chooses the action from the live :class:`Episode` (its observation, its
  simulator, its expert): a policy, the expert, a learner that hands over to the expert,
  a person. It returns the action ``(v, ω)``, or a decision that carries it as
  ``.action`` (a learner's ``Decision``), which observers then see as ``step.decision``;
* **observers** see the start (``on_reset``) and every executed :class:`Step`
  (``on_step``, in the order given; ``step.done`` on the episode's last): buffers and
  counters, metrics, per-step rows, rendering, progress, update schedules.

:func:`step_episode` is one step of :func:`run_episode`, for loops that own the clock
between steps (teleoperation's frames, ``Trainer.train_step``). Episode ``j`` of a run or
session seeded ``seed`` resets with :func:`episode_seed`; :class:`Replay` drives recorded
actions again. Nothing here knows learners, metrics or windows: this module sits just
above the environment.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

__all__ = [
    "SEED_STRIDE",
    "Driver",
    "Episode",
    "Observer",
    "Replay",
    "Step",
    "episode_seed",
    "run_episode",
    "start_episode",
    "step_episode",
]

SEED_STRIDE = 1_000_003
"""Reset seeds of consecutive runs' episodes stay apart by this prime."""


def episode_seed(seed: int, j: int) -> int:
    """The reset seed of episode ``j`` of a training run or teleop session seeded ``seed``:
    ``seed · 1_000_003 + j``."""
    return seed * SEED_STRIDE + j


@dataclass
class Episode:
    """One live episode: the env, its expert and where it stands.

    Attributes:
        env: the gymnasium env (``env.unwrapped`` is :attr:`sim`).
        seed: the reset seed.
        obs, info: the current observation and the info of the reset or the last step.
        expert: the episode's expert, built on the reset world (``None`` without one).
        t: steps executed so far.
        done: the last step terminated or truncated the episode.
        timer: ``timer("sim")`` wraps every ``env.step`` (a context manager; no timing by
            default).
    """

    env: Any
    seed: int | None
    obs: Any
    info: dict[str, Any]
    expert: Any = None
    t: int = 0
    done: bool = False
    timer: Callable[[str], AbstractContextManager[Any]] = nullcontext

    @property
    def sim(self) -> Any:
        """``env.unwrapped``: the simulator (state, snapshot/restore, route, heightfield)."""
        return self.env.unwrapped


@dataclass
class Step:
    """One executed step, as observers see it.

    Attributes:
        t: its index in the episode (0 for the first).
        obs: the observation the action was chosen on.
        decision: what the driver returned (the action itself, or a decision carrying it).
        action: what the env executed (float32 ``(v, ω)``).
        next_obs, info, terminated, truncated: what ``env.step`` returned.
    """

    t: int
    obs: Any
    decision: Any
    action: np.ndarray
    next_obs: Any
    info: dict[str, Any]
    terminated: bool
    truncated: bool

    @property
    def done(self) -> bool:
        """The episode ended with this step."""
        return self.terminated or self.truncated


class Driver(Protocol):
    """Who chooses the action."""

    def reset(self, ep: Episode) -> None:
        """A new episode starts (the env is reset, the expert built)."""

    def act(self, ep: Episode) -> Any:
        """The action for ``ep.obs`` (or a decision with it as ``.action``)."""


class Observer:
    """Who records what; override either hook (both do nothing here)."""

    def on_reset(self, ep: Episode) -> None:
        """A new episode starts (after the driver's reset)."""

    def on_step(self, ep: Episode, step: Step) -> None:
        """``step`` was executed; ``ep`` already stands after it."""


def start_episode(
    env: Any,
    seed: int | None,
    make_expert: Callable[[Any], Any] | None = None,
    driver: Driver | None = None,
    observers: Sequence[Observer] = (),
    timer: Callable[[str], AbstractContextManager[Any]] = nullcontext,
) -> Episode:
    """Reset ``env`` with ``seed``, build the expert (``make_expert(env)``) on the reset
    world, then reset the driver and the observers (in that order); returns the episode.

    Leave ``driver`` and ``observers`` out to reopen an episode whose driver and observers
    keep their state (a resumed training run replays its interrupted episode)."""
    obs, info = env.reset(seed=seed)
    ep = Episode(env, seed, obs, info, timer=timer)
    if make_expert is not None:
        ep.expert = make_expert(env)
    if driver is not None:
        driver.reset(ep)
    for observer in observers:
        observer.on_reset(ep)
    return ep


def step_episode(ep: Episode, driver: Driver, observers: Sequence[Observer] = ()) -> Step:
    """One step: the driver acts, the env steps, each observer sees the :class:`Step`."""
    decision = driver.act(ep)
    action = np.asarray(getattr(decision, "action", decision), np.float32)
    with ep.timer("sim"):
        next_obs, _, terminated, truncated, info = ep.env.step(action)
    step = Step(ep.t, ep.obs, decision, action, next_obs, info, bool(terminated), bool(truncated))
    ep.obs, ep.info, ep.t, ep.done = next_obs, info, ep.t + 1, step.done
    for observer in observers:
        observer.on_step(ep, step)
    return step


def run_episode(
    ep: Episode,
    driver: Driver,
    observers: Sequence[Observer] = (),
    until: Callable[[], bool] | None = None,
) -> Episode:
    """Step ``ep`` until it ends, or until ``until()`` holds before a step (then it stays
    open: a later call goes on where this one stopped)."""
    while not ep.done and not (until is not None and until()):
        step_episode(ep, driver, observers)
    return ep


class Replay:
    """Drives recorded actions again, ``actions[ep.t]`` at step ``t`` (the env is
    deterministic given its reset seed, so the episode comes back bit for bit)."""

    def __init__(self, actions: Sequence[np.ndarray]) -> None:
        self.actions = actions

    def reset(self, ep: Episode) -> None:
        """Nothing to reset."""

    def act(self, ep: Episode) -> np.ndarray:
        """The recorded action of step ``ep.t``."""
        return self.actions[ep.t]
