"""How closely a policy imitates the expert (issue #32's run diagnostics).

- :func:`open_loop_fit`: the expert drives routes; on every state it visited, how far the
  policy's action is from the expert's (RMS) and how well they move together (Pearson
  correlation), for v and for ω. High correlation here with poor closed-loop driving means
  errors compound, not that the policy failed to fit.
- :func:`run_diagnostics`: that fit on the run's own training routes and on validation
  routes, and the policy's closed-loop success on its own training routes.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scppl.episode import Episode, Observer, Step
from scppl.heldout import EvalRoute, training_order, validation_routes
from scppl.rollout import Backend, ExpertAgent, run_episode
from scppl.routes import DEFAULT_ROUTE_SCALE

FIT_ROUTES = 8
"""Routes of each set the expert drives for the open-loop fit."""
TRAIN_SUCCESS_ROUTES = 32
"""Most training routes the closed-loop check drives: the first ones in the order training
visits them (route-major), which a 20K-step run drives about once each. With the default 8
terrains × 4 routes that is all of them."""


class _States(Observer):
    """Keeps every observation an episode's driver acted on, and the action."""

    def __init__(self) -> None:
        self.obs: list[dict[str, np.ndarray]] = []
        self.actions: list[np.ndarray] = []

    def on_step(self, ep: Episode, step: Step) -> None:
        self.obs.append({k: np.array(v, copy=True) for k, v in step.obs.items()})
        self.actions.append(np.asarray(step.action, np.float32).copy())


def expert_states(
    routes: Sequence[EvalRoute], backend: Backend | None = None, max_steps: int | None = None
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Every state the expert visits driving ``routes`` (batched observations) and its
    actions there, shape (N, 2)."""
    backend = backend or Backend()
    states = _States()
    for route in routes:
        run_episode(ExpertAgent(), route, backend=backend, max_steps=max_steps, observers=[states])
    if not states.obs:
        raise ValueError("the expert took no step on these routes")
    obs = {k: np.stack([o[k] for o in states.obs]) for k in states.obs[0]}
    return obs, np.stack(states.actions)


def open_loop_fit(
    act: Callable[[dict[str, np.ndarray]], np.ndarray],
    obs: dict[str, np.ndarray],
    actions: np.ndarray,
    chunk: int = 256,
) -> dict[str, float]:
    """RMS error and Pearson correlation of ``act``'s actions against ``actions`` on the
    batched observations ``obs``: ``v_rms``, ``w_rms`` (m/s, rad/s), ``v_corr``, ``w_corr``
    (NaN where either side is constant), and ``states`` (how many)."""
    actions = np.asarray(actions, np.float64).reshape(-1, 2)
    n = len(actions)
    pred = np.concatenate(
        [
            np.asarray(act({k: v[i : i + chunk] for k, v in obs.items()}), np.float64)
            for i in range(0, n, chunk)
        ]
    ).reshape(-1, 2)
    out: dict[str, float] = {"states": float(n)}
    for j, name in enumerate(("v", "w")):
        a, b = pred[:, j], actions[:, j]
        out[f"{name}_rms"] = float(np.sqrt(np.mean((a - b) ** 2)))
        out[f"{name}_corr"] = (
            float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else float("nan")
        )
    return out


def _route_scale(config: dict[str, Any]) -> str:
    """A run's training route scale from its ``config.json`` data: ``null`` is the env's
    default (``blocked``), and a config without the field predates route scales, whose
    routes were ``long``."""
    return (config["route_scale"] or DEFAULT_ROUTE_SCALE) if "route_scale" in config else "long"


def visited_routes(config: dict[str, Any], limit: int = TRAIN_SUCCESS_ROUTES) -> list[EvalRoute]:
    """The first ``limit`` training routes in the order training episodes visit them
    (:func:`scppl.heldout.training_order`)."""
    order = training_order(config["train_terrain_seeds"], config["train_route_seeds"])
    return [EvalRoute(t, r, _route_scale(config)) for t, r in order[:limit]]


def training_routes(config: dict[str, Any]) -> list[EvalRoute]:
    """A run's own training routes (terrain-major) at its route scale, from its
    ``config.json`` data."""
    scale = _route_scale(config)
    return [
        EvalRoute(int(t), int(r), scale)
        for t in config["train_terrain_seeds"]
        for r in config["train_route_seeds"]
    ]


def run_diagnostics(
    run_dir: str | Path,
    *,
    backend: Backend | None = None,
    workers: int = 2,
    fit_routes: int = FIT_ROUTES,
    progress: bool = False,
) -> dict[str, Any]:
    """The open-loop fit on the first ``fit_routes`` training and validation routes, and
    closed-loop success on the first :data:`TRAIN_SUCCESS_ROUTES` training routes it visited
    (:func:`visited_routes`) of the run in ``run_dir``."""
    from scppl.evaluate import evaluate_routes
    from scppl.rollout import AgentSpec, load_policy

    run_dir = Path(run_dir)
    config = json.loads((run_dir / "config.json").read_text())
    train = training_routes(config)
    valid = validation_routes(scale=train[0].scale)
    policy = load_policy(run_dir)
    fit = {
        name: open_loop_fit(policy.act, *expert_states(routes[:fit_routes], backend))
        for name, routes in (("train", train), ("validation", valid))
    }
    spec = AgentSpec(kind="run", run_dir=str(run_dir))
    driven = visited_routes(config)
    traces = evaluate_routes(
        spec, driven, backend=backend, workers=workers, progress=progress, desc="train routes"
    )
    return {
        "open_loop": fit,
        "train_routes": len(driven),
        "train_success": float(np.mean([t.success for t in traces])),
    }


def diagnostics_line(d: dict[str, Any]) -> str:
    """One printed line of :func:`run_diagnostics`."""
    fit = " | ".join(
        f"{name}: v rms {f['v_rms']:.3f} r {f['v_corr']:.2f}, ω rms {f['w_rms']:.3f} "
        f"r {f['w_corr']:.2f}"
        for name, f in d["open_loop"].items()
    )
    return (
        f"open-loop fit on expert states ({fit}) | success on its "
        f"{d['train_routes']} training routes {d['train_success']:.2f}"
    )
