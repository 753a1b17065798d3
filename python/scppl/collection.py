"""Training collection's parts of the episode loop (:mod:`scppl.episode`), for
:class:`scppl.train.Trainer`, which observes every step itself (counters, episode log,
updates):

* :class:`LearnerDriver`, the driver: the learner acts, the expert takes over where the
  learner's rule says so, and every step is labelled and stored before the env steps;
* :class:`Progress`, an observer: the progress bar, ``metrics.csv`` rows and checkpoints.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scppl.algorithms import Algorithm, StepContext, Stopwatch
from scppl.episode import Episode, Observer, Step

__all__ = ["LearnerDriver", "Progress"]


class LearnerDriver:
    """The learner drives, handing over to the expert where its rule says so
    (``algo.act``); before the env steps, it stores what it learns from the step
    (``algo.record``, with the expert's label at the current state)."""

    def __init__(self, algo: Algorithm, sw: Stopwatch) -> None:
        self.algo, self.sw = algo, sw

    def reset(self, ep: Episode) -> None:
        """``algo.reset_episode()``."""
        self.algo.reset_episode()

    def act(self, ep: Episode) -> Any:
        """The learner's ``Decision`` for this step."""
        sim = ep.sim
        with self.sw("sim"):
            state = sim.state()
        with self.sw("expert"):
            a_h = np.asarray(ep.expert.act(state), np.float32)
        ctx = StepContext(ep.obs, state, a_h, sim, ep.expert, self.sw)
        decision = self.algo.act(ctx)
        self.algo.record(ctx, decision)
        return decision


class Progress(Observer):
    """A run's progress bar, its ``metrics.csv`` row every ``log_every`` steps and its
    checkpoint every ``checkpoint_every`` steps (after the ``Trainer`` saw the step)."""

    def __init__(self, trainer: Any, bar: Any) -> None:
        self.trainer, self.bar = trainer, bar

    def on_step(self, ep: Episode, step: Step) -> None:
        """Advance the bar; log and checkpoint when due."""
        t, cfg = self.trainer, self.trainer.config
        self.bar.update(1)
        if t.step % cfg.log_every == 0:
            row, o = t.log_row(), t.c["outcomes"]
            loss = " ".join(
                f"{k}={t.last_losses[k]:.4f}" for k in t.algo.loss_keys if k in t.last_losses
            )
            self.bar.set_postfix_str(
                f"expert={row['window_expert_share']:.0%} int={row['interventions']} "
                f"{loss} ep(S/R/St/T)={o['success']}/{o['rollover']}/{o['stuck']}/"
                f"{o['timeout']}",
                refresh=False,
            )
        if t.step % cfg.checkpoint_every == 0:
            t.save()
