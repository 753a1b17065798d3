"""Interactive training loop shared by the five learners (``scppl train``).

``train(TrainConfig(method="sc-ppl", steps=20000, seed=0, out="runs/NAME"))`` runs one
learner for ``steps`` environment steps on the training routes, with a tqdm bar (steps/s,
expert share, interventions, losses, episode outcomes), ``metrics.csv``, checkpoints every
``checkpoint_every`` steps and on exit/Ctrl-C, and ``summary.json``. ``resume=True`` continues
from the last checkpoint with buffers, optimiser and RNG state; the interrupted episode is
rebuilt by replaying its actions (the env is deterministic given its reset seed), so a
resumed run ends bit-identical to one run straight through (CPU, same thread count).

Episodes cycle through the product of ``train_terrain_seeds`` × ``train_route_seeds`` (terrain
fastest); episode ``j`` resets with seed ``episode_seed(seed, j)`` (``seed · 1_000_003 + j``).
Evaluation must use other terrain seeds. Each episode runs through
:func:`scppl.episode.run_episode`: a :class:`LearnerDriver` acts (the learner, or the expert
where it takes over) and labels every step; the :class:`Trainer` observes (counters,
episode log, updates every ``update_every`` steps), and so does :class:`Progress` (bar,
``metrics.csv``, checkpoints).
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from scppl import checkpoint, episode
from scppl.algorithms import Algorithm, Stopwatch, registry
from scppl.collection import LearnerDriver, Progress
from scppl.episode import Episode, Observer, Step
from scppl.errors import ConfigError
from scppl.heldout import training_order
from scppl.machine import machine_info
from scppl.policy import parameter_count
from scppl.train_config import (  # re-exported: ``scppl.train.TrainConfig`` stays the name
    RESUME_MUTABLE,
    Method,
    TrainConfig,
    add_train_arguments,
    config_from_args,
)

__all__ = [
    "RESUME_MUTABLE",
    "Method",
    "TrainConfig",
    "Trainer",
    "add_train_arguments",
    "config_from_args",
    "make_algorithm",
    "train",
]

CHECKPOINT_NAME = "checkpoint"
OUTCOMES = ("success", "rollover", "stuck", "timeout")


def resolve(entry_point: str) -> Callable[..., Any]:
    """Import ``MODULE:ATTR`` (dotted attribute allowed)."""
    module, _, attr = entry_point.partition(":")
    if not attr:
        raise ConfigError(f"entry point must look like MODULE:CALLABLE, got {entry_point!r}")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def load_demos(algo: Algorithm, source: str) -> int:
    """Put the demonstrations of the Minari dataset ``source`` into ``algo``'s D_h (its
    capacity grows by as many rows); returns how many."""
    from scppl.buffers import DemoBuffer
    from scppl.datasets import load_demonstrations

    buffer = getattr(algo, "demos", None)
    if not isinstance(buffer, DemoBuffer):
        keeping = [m.name for m in registry.REGISTRY.values() if m.keeps_dh]
        raise ConfigError(
            f"--demos: method {algo.name!r} has no D_h to load into; use {', '.join(keeping)}"
        )
    demos = load_demonstrations(source)
    buffer.add_demos(demos.obs, demos.actions)
    return len(demos)


def make_algorithm(config: TrainConfig, rng: np.random.Generator) -> Algorithm:
    """The learner named by ``config.method``, built by its registry entry."""
    return registry.build(config, rng)


class Trainer(Observer):
    """One run's mutable state, and the observer of its episodes; :func:`train` is the
    public entry point."""

    def __init__(self, config: TrainConfig) -> None:
        self.config = config
        self.run_dir = config.run_dir
        torch.set_num_threads(config.inference_threads)
        torch.use_deterministic_algorithms(True)
        torch.manual_seed(config.seed)
        self.rng = np.random.default_rng(config.seed)
        self.algo = make_algorithm(config, self.rng)
        self.demonstrations = load_demos(self.algo, config.demos) if config.demos else 0
        self.make_env, self.make_expert = (
            resolve(config.env_entry_point),
            resolve(config.expert_entry_point),
        )
        self.pairs = training_order(config.train_terrain_seeds, config.train_route_seeds)
        self.env: Any = None
        self.env_key: tuple[int, int] | None = None
        self.ep: Episode | None = None
        self.sw = Stopwatch()
        self.driver = LearnerDriver(self.algo, self.sw)
        self.stop_requested = False
        self.step = 0
        self.episode = 0
        self.episode_active = False
        self.episode_actions: list[np.ndarray] = []
        self.c: dict[str, Any] = {
            "expert_steps": 0,
            "interventions": 0,
            "ep_steps": 0,
            "ep_expert": 0,
            "prev_expert": False,
            "grad_updates": 0,
            "log_step": 0,
            "log_expert": 0,
            "outcomes": dict.fromkeys(OUTCOMES, 0),
            "episodes": [],
        }
        self.last_losses: dict[str, float] = {}
        self.wall_before = 0.0
        self.t_start = time.perf_counter()
        self.rate_mark = (0, self.t_start)  # (step, time) of the last log row, for steps/s
        self.tb: Any = None

    # -- episodes --------------------------------------------------------------------------
    def _open_episode(self, hooked: bool = True) -> None:
        """Build (or reuse) the env of the current episode, reset it and build its expert;
        ``hooked``: reset the driver and this observer too (not when resuming)."""
        key = self.pairs[self.episode % len(self.pairs)]
        if key != self.env_key:
            if self.env is not None:
                self.env.close()
            overrides: dict[str, Any] = {"terrain_seed": key[0], "route_seed": key[1]}
            if self.config.difficulty is not None:
                overrides["difficulty"] = self.config.difficulty
            if self.config.max_episode_steps is not None:
                overrides["max_steps"] = self.config.max_episode_steps
            if self.config.route_scale is not None:
                overrides["route_scale"] = self.config.route_scale
            self.env, self.env_key = self.make_env(**overrides), key
        self.ep = episode.start_episode(
            self.env,
            episode.episode_seed(self.config.seed, self.episode),
            lambda env: self.make_expert(env.unwrapped),
            self.driver if hooked else None,
            [self] if hooked else [],
            timer=self.sw,
        )

    def on_reset(self, ep: Episode) -> None:
        """A fresh episode: its counters start at 0."""
        self.episode_active, self.episode_actions = True, []
        self.c.update(ep_steps=0, ep_expert=0, prev_expert=False)

    def on_step(self, ep: Episode, step: Step) -> None:
        """Count the step (expert share, interventions), close the episode if it ended, and
        update the learner when due."""
        self.episode_actions.append(step.action)
        expert = bool(step.decision.expert_in_control)
        if expert and not self.c["prev_expert"] and self.algo.name != "bc":
            self.c["interventions"] += 1
        self.c["prev_expert"] = expert
        self.c["expert_steps"] += expert
        self.c["ep_expert"] += expert
        self.c["ep_steps"] += 1
        self.step += 1
        if step.done:
            self._end_episode(step.info)
        if self.step % self.config.update_every == 0:
            with self.sw("update"):
                torch.set_num_threads(self.config.num_threads)
                try:
                    losses = self.algo.update()
                finally:
                    torch.set_num_threads(self.config.inference_threads)
            if losses:
                self.last_losses = losses
                self.c["grad_updates"] += 1

    def _end_episode(self, info: dict[str, Any]) -> None:
        event = str(info.get("event", "timeout"))
        self.c["outcomes"][event] = self.c["outcomes"].get(event, 0) + 1
        t, r = self.pairs[self.episode % len(self.pairs)]
        self.c["episodes"].append(
            {
                "episode": self.episode,
                "terrain_seed": t,
                "route_seed": r,
                "event": event,
                "steps": self.c["ep_steps"],
                "expert_share": self.c["ep_expert"] / self.c["ep_steps"],
                "route_completion": (
                    float(info["route_completion"]) if "route_completion" in info else None
                ),
            }
        )
        self.episode += 1
        self.episode_active = False

    # -- one environment step --------------------------------------------------------------
    def train_step(self) -> None:
        """One step of the episode loop (opening an episode first if none is open)."""
        if not self.episode_active:
            with self.sw("sim"):
                self._open_episode()
        episode.step_episode(self.ep, self.driver, [self])

    # -- checkpoints -----------------------------------------------------------------------
    def wall_time(self) -> float:
        """Seconds of training wall time, summed over resumed segments."""
        return self.wall_before + time.perf_counter() - self.t_start

    def save(self) -> None:
        """Write the resumable checkpoint and the deployable policy."""
        tensors, algo_meta = self.algo.state_dict()
        tensors = {f"algo.{k}": v for k, v in tensors.items()}
        tensors["trainer.torch_rng"] = torch.get_rng_state()
        acts = np.asarray(self.episode_actions, np.float32).reshape(-1, 2)
        tensors["trainer.episode_actions"] = torch.from_numpy(acts)
        pose = self.env.unwrapped.state().position.tolist() if self.episode_active else None
        meta = {
            "config": self.config.to_dict(),
            "step": self.step,
            "episode": self.episode,
            "episode_active": self.episode_active,
            "episode_position": pose,
            "counters": self.c,
            "timers": dict(self.sw.totals),
            "wall_time_s": self.wall_time(),
            "numpy_rng": self.rng.bit_generator.state,
            "last_losses": self.last_losses,
            "algo": algo_meta,
        }
        checkpoint.save(self.run_dir, CHECKPOINT_NAME, tensors, meta)
        checkpoint.save_policy(
            self.run_dir,
            self.algo.policy,
            {"method": self.config.method, "seed": self.config.seed, "step": self.step},
        )

    def load(self) -> None:
        """Restore everything :meth:`save` wrote; replays the interrupted episode."""
        tensors, meta = checkpoint.load(self.run_dir, CHECKPOINT_NAME)
        saved, now = meta["config"], self.config.to_dict()
        diff = sorted(k for k in now if k not in RESUME_MUTABLE and saved.get(k) != now[k])
        if diff:
            raise ConfigError(f"cannot resume {self.run_dir}: config differs in {diff}")
        self.step, self.episode = int(meta["step"]), int(meta["episode"])
        self.episode_active = bool(meta["episode_active"])
        self.c = meta["counters"]
        if self.episode_active:
            with self.sw("sim"):
                self._open_episode(hooked=False)
            acts = tensors["trainer.episode_actions"].numpy()
            episode.run_episode(self.ep, episode.Replay(acts), until=lambda: self.ep.t == len(acts))
            self.episode_actions = list(acts)
            pos = self.env.unwrapped.state().position.tolist()
            if pos != meta["episode_position"]:
                raise checkpoint.CheckpointError(
                    "replaying the interrupted episode did not reproduce its state "
                    f"({pos} != {meta['episode_position']}): the env is not deterministic"
                )
        self.algo.load_state_dict(
            {k[5:]: v for k, v in tensors.items() if k.startswith("algo.")}, meta["algo"]
        )
        torch.set_rng_state(tensors["trainer.torch_rng"])
        self.rng.bit_generator.state = meta["numpy_rng"]
        self.sw.totals.update(meta["timers"])
        self.last_losses = meta["last_losses"]
        self.wall_before, self.t_start = float(meta["wall_time_s"]), time.perf_counter()
        self.rate_mark = (self.step, self.t_start)

    # -- logging ---------------------------------------------------------------------------
    def csv_columns(self) -> list[str]:
        """Columns of ``metrics.csv``."""
        return [
            "step",
            "episode",
            "wall_time_s",
            "steps_per_s",
            "expert_share",
            "window_expert_share",
            "interventions",
            *OUTCOMES,
            "grad_updates",
            *self.algo.loss_keys,
        ]

    def open_csv(self, resumed: bool) -> None:
        """Create ``metrics.csv`` (or, when resuming, drop rows after the checkpoint)."""
        path = self.run_dir / "metrics.csv"
        rows: list[dict[str, str]] = []
        if resumed and path.exists():
            with path.open(newline="") as fh:
                rows = [r for r in csv.DictReader(fh) if int(r["step"]) <= self.step]
        with path.open("w", newline="") as fh:
            w = csv.DictWriter(fh, self.csv_columns())
            w.writeheader()
            w.writerows(rows)

    def log_row(self) -> dict[str, Any]:
        """Append one row to ``metrics.csv`` (and TensorBoard); returns it."""
        now = time.perf_counter()
        s0, t0 = self.rate_mark
        window = max(self.step - self.c["log_step"], 1)
        row = {
            "step": self.step,
            "episode": self.episode,
            "wall_time_s": round(self.wall_time(), 3),
            "steps_per_s": round((self.step - s0) / max(now - t0, 1e-9), 2),
            "expert_share": round(self.c["expert_steps"] / max(self.step, 1), 4),
            "window_expert_share": round(
                (self.c["expert_steps"] - self.c["log_expert"]) / window, 4
            ),
            "interventions": self.c["interventions"],
            **self.c["outcomes"],
            "grad_updates": self.c["grad_updates"],
            **{k: self.last_losses.get(k, "") for k in self.algo.loss_keys},
        }
        row = {k: row.get(k, "") for k in self.csv_columns()}
        with (self.run_dir / "metrics.csv").open("a", newline="") as fh:
            csv.DictWriter(fh, self.csv_columns()).writerow(row)
        if self.tb is not None:
            for k, v in row.items():
                if k != "step" and isinstance(v, int | float):
                    self.tb.add_scalar(k, v, self.step)
        self.rate_mark = (self.step, now)
        self.c.update(log_step=self.step, log_expert=self.c["expert_steps"])
        return row

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` document."""
        wall = self.wall_time()
        split = {k: round(v, 3) for k, v in sorted(self.sw.totals.items())}
        split["other"] = round(max(wall - sum(self.sw.totals.values()), 0.0), 3)
        return {
            "method": self.config.method,
            "seed": self.config.seed,
            "total_steps": self.step,
            "requested_steps": self.config.steps,
            "completed": self.step >= self.config.steps,
            "expert_data_percentage": 100.0 * self.c["expert_steps"] / max(self.step, 1),
            "expert_steps": self.c["expert_steps"],
            "total_data_usage": self.step,
            "interventions": self.c["interventions"],
            "episodes": self.episode,
            "outcomes": self.c["outcomes"],
            "wall_time_s": round(wall, 3),
            "steps_per_s": round(self.step / max(wall, 1e-9), 2),
            "time_split_s": split,
            "grad_updates": self.c["grad_updates"],
            "grad_steps": self.algo.learner.grad_steps,
            "final_losses": self.last_losses,
            "parameter_count": parameter_count(self.algo.policy),
            **({"demonstrations": self.demonstrations} if self.config.demos else {}),
            **self.algo.stats(),
            "episode_log": self.c["episodes"],
            "config": self.config.to_dict(),
        }

    # -- driver ----------------------------------------------------------------------------
    @contextmanager
    def stop_on_signals(self) -> Iterator[None]:
        """First SIGINT/SIGTERM: stop at the next step boundary; a second one: raise."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum: int, frame: Any) -> None:
            if self.stop_requested:
                raise KeyboardInterrupt
            self.stop_requested = True

        old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def run(self) -> None:
        """Step until ``config.steps`` or a stop request; checkpoint on the way and at exit."""
        cfg = self.config
        bar = tqdm(
            total=cfg.steps,
            initial=self.step,
            disable=not cfg.progress,
            unit="step",
            desc=f"{cfg.method} s{cfg.seed}",
            dynamic_ncols=True,
            smoothing=0.05,
        )
        observers = [self, Progress(self, bar)]

        def stop() -> bool:
            return self.step >= cfg.steps or self.stop_requested

        try:
            while not stop():
                if not self.episode_active:
                    with self.sw("sim"):
                        self._open_episode()
                episode.run_episode(self.ep, self.driver, observers, until=stop)
        finally:
            bar.close()


def train(config: TrainConfig, resume: bool = False) -> dict[str, Any]:
    """Run (or, with ``resume``, continue) one training run; returns the summary.

    Writes ``config.json``, ``metrics.csv``, ``checkpoint.*`` and ``policy.*`` into
    ``config.run_dir``, and ``summary.json`` once the run is complete (so its presence means
    "finished"). Ctrl-C/SIGTERM stops at the next step boundary, checkpoints and returns the
    summary with ``"interrupted": True`` without writing ``summary.json``; continue with
    ``resume=True``. ``resume`` on a directory without a checkpoint starts the run; on a
    finished run it only rewrites the summary. Without ``resume``, a directory holding a
    checkpoint is an error (never silently overwritten). Exceptions other than stop requests
    propagate without checkpointing a half-done step; the last periodic checkpoint stays
    valid.
    """
    trainer = Trainer(config)
    run_dir = trainer.run_dir
    has_ckpt = checkpoint.exists(run_dir, CHECKPOINT_NAME)
    if has_ckpt and not resume:
        raise FileExistsError(f"{run_dir} already holds a run; pass resume=True or another out")
    run_dir.mkdir(parents=True, exist_ok=True)
    resumed = resume and has_ckpt
    if resumed:
        trainer.load()
    (run_dir / "config.json").write_text(json.dumps(config.to_dict(), indent=1))
    if trainer.step < config.steps:
        (run_dir / "summary.json").unlink(missing_ok=True)  # stale once the run goes on
    trainer.open_csv(resumed)
    if config.tensorboard:
        try:
            from torch.utils.tensorboard import SummaryWriter

            trainer.tb = SummaryWriter(str(run_dir / "tensorboard"))
        except ImportError:
            print("tensorboard is not installed; logging to metrics.csv only", file=sys.stderr)
    try:
        with trainer.stop_on_signals():
            trainer.run()
            trainer.save()
    finally:
        if trainer.tb is not None:
            trainer.tb.close()
        if trainer.env is not None:
            trainer.env.close()
    summary = trainer.summary()
    summary["interrupted"] = not summary["completed"]
    summary["machine"] = machine_info()
    if summary["completed"]:
        (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    else:
        print(
            f"interrupted at step {trainer.step}; continue with --resume --out {run_dir}",
            file=sys.stderr,
        )
    return summary


def main(argv: list[str] | None = None) -> int:
    """``python -m scppl.train`` (the same flags as ``scppl train``)."""
    parser = argparse.ArgumentParser(prog="scppl train", description=__doc__.split("\n\n")[0])
    add_train_arguments(parser, argv=sys.argv[1:] if argv is None else argv)
    ns = parser.parse_args(argv)
    summary = train(config_from_args(ns), resume=ns.resume)
    return 130 if summary["interrupted"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
