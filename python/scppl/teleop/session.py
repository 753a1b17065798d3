"""The teleop loop: a person drives or supervises at the env's 10 Hz, every step recorded.

One control step (:meth:`TeleopSession.control_step`):

1. read the person's :class:`~scppl.teleop.input.Command` from this frame's events;
2. the automated expert's action at the current state (stored, and SC-PPL's labels);
3. the novice's action (the learner's policy in ``supervise`` mode, ``--policy`` in
   ``drive`` mode) and its predicted closed-loop rollout, judged by the takeover rule
   (:class:`PredictiveTakeover`, the very code PPL/SC-PPL training runs, predicting every
   step, sliding its last forecast by one step while the novice keeps driving): the
   positions drawn are the ones the rule evaluated. Without a novice (``drive`` mode, no
   ``--policy``) the rollout holds the person's current command for H steps;
4. who drives: ``drive`` — the person, always; ``supervise`` — the novice, unless the
   person holds takeover, then the person. On a takeover step the learner records
   (s, a_human) in D_h (HG-DAgger, PPL, SC-PPL) and, for PPL/SC-PPL, its L pairs over the
   states the rejected novice action leads to. SC-PPL's positives at those predicted states
   come from the automated expert: a person cannot label states that never happen;
5. draw the window, step the env, append the step to the Minari dataset.

Each control step is one :func:`scppl.episode.step_episode`, called once per frame (the
frame loop owns the clock, pause, reset and quit): the session is the episode's driver
(:meth:`TeleopSession.act`: steps 2–4 and the drawing) and its observer
(:meth:`TeleopSession.on_step`: the dataset row, the counters). Episode ``j`` resets with
``episode_seed(seed, j)``.

The learner trains between episodes, as many updates as ``scppl train`` would have run
over those steps (one per ``update_every`` steps, ``grad_steps`` gradient steps each), so a
gradient update never stalls the 10 Hz loop.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from scppl import episode
from scppl.episode import Episode, Observer, Step
from scppl.teleop.config import TeleopConfig
from scppl.teleop.dataset import DriveRecorder
from scppl.teleop.input import Command, InputSource
from scppl.teleop.window import Frame, TeleopView

EnvFactory = Callable[..., Any]
ExpertFactory = Callable[[Any], Any]


def _default_env(**overrides: Any) -> Any:
    from scppl.env import TerrainNavEnv

    return TerrainNavEnv(**overrides)


def _default_expert(sim: Any) -> Any:
    from scppl.expert import make_expert

    return make_expert(sim)


class TeleopSession(Observer):
    """A window, an env, the expert, the person's input and (supervise) a learner; the
    driver and the observer of its episodes.

    Args:
        config: the session.
        source: the person's input (keyboard, gamepad, script).
        make_env, make_expert: builders (defaults: :class:`~scppl.TerrainNavEnv`,
            :class:`~scppl.expert.Expert`).
    """

    def __init__(
        self,
        config: TeleopConfig,
        source: InputSource,
        make_env: EnvFactory = _default_env,
        make_expert: ExpertFactory = _default_expert,
    ) -> None:
        import torch

        from scppl.algorithms.intervention import PredictiveTakeover, TakeoverConfig

        self.config, self.source, self.make_expert = config, source, make_expert
        overrides: dict[str, Any] = {
            "terrain_seed": config.terrain_seed,
            "route_seed": config.route_seed,
        }
        if config.difficulty is not None:
            overrides["difficulty"] = config.difficulty
        if config.max_steps is not None:
            overrides["max_steps"] = config.max_steps
        self.env = make_env(**overrides)
        torch.set_num_threads(1)  # batch-1 inference runs best on one thread (docs/benchmarks.md)
        torch.manual_seed(config.seed)
        self.algo: Any = None
        self.novice: Callable[[dict], np.ndarray] | None = None
        self.train_config: Any = None
        base = TakeoverConfig()
        if config.mode == "supervise":
            self._build_learner()
            base = self.algo.takeover.config
        elif config.policy:
            from scppl.checkpoint import load_policy

            actor = load_policy(config.policy)
            self.novice = lambda obs: np.asarray(actor.act(obs), np.float32)
        # The display rule: the run's thresholds, predicting H steps at every step.
        self.rule = PredictiveTakeover(
            TakeoverConfig(
                rule="lookahead",
                lookahead=config.horizon,
                latch_steps=1,
                max_tilt_deg=base.max_tilt_deg,
                corridor_m=base.corridor_m,
                min_progress_mps=base.min_progress_mps,
                reuse_forecast=True,
            )
        )
        sim = self.env.unwrapped
        self.view: TeleopView | None = None
        self._view_args = (sim.heightfield, float(sim.cell_size))
        label = config.method or "drive"
        self.recorder = DriveRecorder(
            config.dataset_id or f"scppl/teleop-{label}-v0",
            self.env.observation_space,
            self.env.action_space,
            datasets_path=config.datasets_path,
            algorithm_name=f"scppl-teleop-{label}",
            description=(
                f"scppl teleop --{config.mode}"
                + (f" --method {config.method}" if config.method else "")
                + f" on terrain {config.terrain_seed}, route {config.route_seed}"
            ),
        )
        self.ep: Episode | None = None
        """The open episode (``None`` between episodes)."""
        self.command = Command()
        """This frame's input, which :meth:`act` drives by."""
        self.episode = 0
        self.t = 0
        """Control steps executed in all."""
        self.ep_steps = 0
        self.paused = False
        self.quit = False
        self.decided = 0
        """Control steps whose driver was decided (the HUD's denominator)."""
        self.takeover_steps = 0
        self.interventions = 0
        self.prev_takeover = False
        self.pending_updates = 0
        self.losses: dict[str, float] = {}
        self.info: dict[str, Any] = {}
        """The env's info after the last executed step (the HUD's event and completion)."""
        self.last: dict[str, Any] = {}
        """What the last control step did (command, actions, rollout, reason, info)."""
        self.latency_ms: dict[str, list[float]] = {"predict": [], "draw": [], "step": []}
        self.episode_log: list[dict[str, Any]] = []

    # -- set-up ------------------------------------------------------------------------
    def _build_learner(self) -> None:
        from scppl.train import TrainConfig, make_algorithm

        cfg = self.config
        values = {"steps": cfg.steps, "seed": cfg.seed, "progress": False}
        if "L" in TrainConfig.field_names(cfg.method):  # the preference horizon (PPL, SC-PPL)
            values["L"] = cfg.L
        self.train_config = TrainConfig(cfg.method, **{**values, **cfg.train_overrides})
        self.algo = make_algorithm(self.train_config, np.random.default_rng(cfg.seed))
        if cfg.policy:
            from scppl.checkpoint import load_policy
            from scppl.errors import CheckpointError

            actor = load_policy(cfg.policy)
            try:
                self.algo.learner.module.load_state_dict(actor.module.state_dict(), strict=True)
            except RuntimeError as err:
                raise CheckpointError(
                    f"--policy {cfg.policy}: its network does not fit {cfg.method}'s: {err}"
                ) from None
        from scppl.preprocess import denormalize_action

        learner = self.algo.learner
        self.novice = lambda obs: denormalize_action(learner.mean_action(obs))

    @property
    def obs(self) -> dict[str, np.ndarray] | None:
        """The open episode's observation."""
        return None if self.ep is None else self.ep.obs

    @property
    def expert(self) -> Any:
        """The open episode's expert."""
        return None if self.ep is None else self.ep.expert

    def _start_episode(self) -> None:
        self.ep = episode.start_episode(
            self.env,
            episode.episode_seed(self.config.seed, self.episode),
            lambda env: self.make_expert(env.unwrapped),
            self,
            [self],
            timer=self._timed,
        )

    def reset(self, ep: Episode) -> None:
        """As the driver: the takeover rule and the learner start afresh."""
        self.rule.reset()
        if self.algo is not None:
            self.algo.reset_episode()

    def on_reset(self, ep: Episode) -> None:
        """As the observer: the episode's counters and its dataset episode start."""
        self.info, self.ep_steps, self.prev_takeover = ep.info, 0, False
        self.recorder.begin_episode(ep.obs, ep.seed)

    @contextmanager
    def _timed(self, name: str) -> Iterator[None]:
        """The episode's timer: the latency of each env step."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.latency_ms["step"].append((time.perf_counter() - t0) * 1e3)

    def _end_episode(self, info: dict[str, Any]) -> None:
        self.recorder.end_episode()
        self.episode_log.append(
            {
                "episode": self.episode,
                "event": str(info.get("event", "reset")),
                "steps": self.ep_steps,
                "route_completion": float(info.get("route_completion", 0.0)),
            }
        )
        self.episode += 1
        self.ep = None
        self._train_between_episodes()

    def _train_between_episodes(self) -> None:
        """The updates ``scppl train`` would have run over the episode's steps."""
        if self.algo is None:
            return
        every = self.train_config.update_every
        n, self.pending_updates = divmod(self.pending_updates, every)
        for _ in range(n):
            losses = self.algo.update()
            if losses:
                self.losses = losses

    # -- one control step --------------------------------------------------------------
    def _events(self) -> list[Any]:
        import pygame

        if self.view is None:
            self.view = TeleopView(*self._view_args, map_span_m=self.config.map_span_m)
        return pygame.event.get()

    def control_step(self) -> bool:
        """Poll input, predict, decide, draw, step and record; ``False`` once the session
        is over."""
        if self.quit or self.t >= self.config.steps or self.episode >= self.config.episodes:
            return False
        if self.ep is None:
            self._start_episode()
        cmd = self.source.read(self._events(), self.t)
        if cmd.quit:
            self.quit = True
            return False
        if cmd.pause:
            self.paused = not self.paused
        if cmd.reset:
            self._end_episode({"event": "reset"})
            return self.episode < self.config.episodes
        if self.paused:
            self._draw(cmd, np.zeros(2, np.float32), None, self.last.get("rollout"), False)
            return True
        self.command = cmd
        episode.step_episode(self.ep, self, [self])
        return True

    def act(self, ep: Episode) -> np.ndarray:
        """As the driver: steps 2–4 and the drawing; the action to execute."""
        cmd, sim, obs = self.command, ep.sim, ep.obs
        state = sim.state()
        a_expert = np.asarray(self.expert.act(state), np.float32)
        a_human = np.asarray(cmd.action, np.float32)
        t0 = time.perf_counter()
        a_novice = None if self.novice is None else np.asarray(self.novice(obs), np.float32)
        if a_novice is not None and self.novice is not None:
            # While the novice drives, the world follows the last forecast exactly, and the
            # rule slides it by one predicted step instead of re-predicting all H.
            version = self.algo.learner.grad_steps if self.algo is not None else 0
            reason = self.rule.decide(sim, self.expert, a_novice, self.novice, version=version)
        else:
            # The person's command held H steps; the forecast slides while it is unchanged
            # (its bytes are the "version": the same command, the same world).
            held = int.from_bytes(a_human.tobytes(), "little")
            reason = self.rule.decide(sim, self.expert, a_human, lambda _o: a_human, version=held)
        rollout = np.asarray(self.rule.last_positions, np.float64).reshape(-1, 3)
        takeover = True if self.config.mode == "drive" else bool(cmd.takeover)
        executed = a_human if takeover or a_novice is None else a_novice
        if self.algo is not None:
            self._record_learner(obs, state, a_human if takeover else a_expert, takeover, a_novice)
        t1 = time.perf_counter()
        self.latency_ms["predict"].append((t1 - t0) * 1e3)
        self._count(takeover)
        self.last = {
            "command": cmd,
            "state": state,
            "expert_action": a_expert,
            "human_action": a_human,
            "novice_action": a_novice,
            "executed": executed,
            "takeover": takeover,
            "rollout": rollout,
            "reason": reason,
        }
        self._draw(cmd, executed, a_novice, rollout, bool(reason))
        self.latency_ms["draw"].append((time.perf_counter() - t1) * 1e3)
        return executed

    def on_step(self, ep: Episode, step: Step) -> None:
        """As the observer: the dataset row and the counters; the episode closes when it
        ended or the session's step budget is spent."""
        last, info = self.last, step.info
        last["info"] = self.info = info
        self.recorder.record_step(
            step.next_obs,
            step.action,
            takeover=last["takeover"],
            human_action=last["human_action"],
            novice_action=last["novice_action"],
            expert_action=last["expert_action"],
            rollout_fails=bool(last["reason"]),
            terminated=step.terminated,
            truncated=step.truncated,
            info=info,
        )
        self.t += 1
        self.ep_steps += 1
        if step.done or self.t >= self.config.steps:
            self._end_episode(info)

    def _record_learner(
        self, obs: dict, state: Any, label: np.ndarray, takeover: bool, a_novice: Any
    ) -> None:
        """The learner stores what it learns from this step; a person's action stands in for
        the expert's where they hold takeover."""
        from scppl.algorithms.base import Decision, StepContext

        ctx = StepContext(obs, state, label, self.env.unwrapped, self.expert)
        decision = Decision(
            action=label if takeover else a_novice,
            expert_in_control=takeover,
            novice_action=a_novice,
            reason="human" if takeover else "",
        )
        self.algo.record(ctx, decision)
        self.pending_updates += 1

    def _count(self, takeover: bool) -> None:
        self.decided += 1
        self.takeover_steps += takeover
        self.interventions += takeover and not self.prev_takeover
        self.prev_takeover = takeover

    # -- drawing -----------------------------------------------------------------------
    def hud_lines(self, reason: str) -> list[str]:
        """The HUD's text: mode, episode, event, completion, takeover rate, the rollout."""
        info = self.info
        rate = self.takeover_steps / max(self.decided, 1)
        mode = self.config.mode + (f" {self.config.method}" if self.config.method else "")
        lines = [
            f"mode: {mode}" + ("  [PAUSED]" if self.paused else ""),
            f"episode {self.episode + 1}/{self.config.episodes}  step {self.ep_steps}",
            f"event: {info.get('event', 'running')}",
            f"route completion: {float(info.get('route_completion', 0.0)):.0%}",
            f"takeover: {rate:.0%} of steps, {self.interventions} interventions",
            f"rollout H={self.config.horizon}: " + (f"FAILS ({reason})" if reason else "ok"),
        ]
        if self.algo is not None:
            d_h = len(self.algo.demos)
            lines.append(
                f"D_h: {d_h}" + (f"  loss {self.losses['loss']:.3f}" if self.losses else "")
            )
        lines.append("W/S/A/D drive  SPACE take over")
        lines.append("E pause  R reset  Esc quit")
        return lines

    def _draw(
        self,
        cmd: Command,
        executed: np.ndarray,
        a_novice: Any,
        rollout: np.ndarray | None,
        fails: bool,
    ) -> None:
        assert self.view is not None and self.expert is not None and self.obs is not None
        sim = self.env.unwrapped
        state = sim.state()
        expert_rollout = self._expert_rollout() if self.config.show_expert else np.zeros((0, 3))
        self.view.draw(
            Frame(
                camera=self.obs["camera"],
                position=np.asarray(state.position),
                yaw=state.yaw,
                goalpoints=np.asarray(sim.route.goalpoints),
                waypoint_index=int(state.waypoint_index),
                reach_radius=float(sim.route.reach_radius),
                expert_path=np.asarray(self.expert.path),
                rollout=np.zeros((0, 3)) if rollout is None else rollout,
                rollout_fails=fails,
                expert_rollout=expert_rollout,
                hud=self.hud_lines(str(self.last.get("reason", ""))),
                takeover=bool(cmd.takeover) or self.config.mode == "drive",
                banner="you drive" if self.config.mode == "drive" else "",
            )
        )

    def _expert_rollout(self) -> np.ndarray:
        """The expert's own closed-loop prediction over H steps (world unchanged)."""
        sim = self.env.unwrapped
        snap, positions = sim.snapshot(), [np.asarray(sim.state().position, np.float64)]
        try:
            for _ in range(self.config.horizon):
                _, _, terminated, truncated, _ = sim.step(self.expert.act(sim.state()))
                positions.append(np.asarray(sim.state().position, np.float64))
                if terminated or truncated:
                    break
        finally:
            sim.restore(snap)
        return np.asarray(positions)

    # -- the whole session -------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Drive until the episodes or steps are done or the person quits; write the
        dataset (and, supervising, the policy); returns the summary."""
        import pygame

        clock = pygame.time.Clock()
        try:
            while self.control_step():
                if self.config.realtime:
                    clock.tick(10)
        finally:
            if self.ep is not None:
                self.recorder.end_episode()
                self._train_between_episodes()
            self.source.close()
            if self.view is not None:
                self.view.close()
            self.env.close()
        return self._finish()

    def _finish(self) -> dict[str, Any]:
        path = self.recorder.close()
        summary: dict[str, Any] = {
            "mode": self.config.mode,
            "method": self.config.method,
            "steps": self.t,
            "episodes": self.episode_log,
            "takeover_steps": self.takeover_steps,
            "interventions": self.interventions,
            "dataset_id": self.recorder.dataset_id if path else None,
            "dataset_path": str(path) if path else None,
            "latency_ms_median": {
                k: float(np.median(v)) if v else None for k, v in self.latency_ms.items()
            },
        }
        if self.algo is not None:
            summary.update(self.algo.stats())
            if self.config.out:
                from scppl import checkpoint

                out = Path(self.config.out)
                out.mkdir(parents=True, exist_ok=True)
                checkpoint.save_policy(
                    out, self.algo.policy, {"method": self.config.method, "seed": self.config.seed}
                )
                (out / "config.json").write_text(json.dumps(self.train_config.to_dict(), indent=1))
                summary["teleop_config"] = asdict(self.config)
                (out / "teleop.json").write_text(json.dumps(summary, indent=1, default=str))
        return summary
