"""Experts side by side (issue #29): the path expert (A* once + pure pursuit) against the
field expert (pure pursuit of each goalpoint's cost-to-go descent) on the validation routes
of the default ``blocked`` benchmark (never the held-out ones).

Per expert: success, route completion, mean CTE (footprint to that expert's own reference
path, m), V- and W-jitter, and the median ``expert.act`` time (µs) over the first 300
states of each of the first ``--time-routes`` episodes, re-played afterwards in the main
process alone (a first pass with the field expert's descent memo cold, then a warm one).
With ``--perturbed``, the same again from perturbed starts: each route's start moved
1–3 m in a random direction with a heading error in ±60° (seeded; the same starts for
both experts). A start whose plan fails (e.g. it lies on untraversable ground, which the
path expert cannot plan from) counts as a failure.

Usage::

    python benches/expert_compare.py                    # 20 validation routes, both experts
    python benches/expert_compare.py --perturbed        # plus perturbed starts
    python benches/expert_compare.py --routes 2         # smoke run
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import time
from typing import Any

import numpy as np

PERTURB_SEED = 29


class ExpertBackend:
    """A :class:`scppl.rollout.Backend` for one expert kind, optionally moving the start."""

    def __init__(self, expert: str, perturb: tuple[float, float, float] | None = None) -> None:
        from scppl.rollout import Backend

        self.inner = Backend(expert=expert)
        self.perturb = perturb

    def make_env(self, route: Any, max_steps: int | None = None) -> Any:
        import scppl

        if self.perturb is None:
            return self.inner.make_env(route, max_steps)
        env = self.inner.make_env(route, max_steps)
        x, y, yaw = env.unwrapped.route.start_pose
        goals = np.asarray(env.unwrapped.route.goalpoints)
        env.close()
        dx, dy, dyaw = self.perturb
        kw: dict[str, Any] = {"terrain_seed": route.terrain_seed, "route_seed": route.route_seed}
        kw["route_scale"] = route.scale
        if max_steps is not None:
            kw["max_steps"] = int(max_steps)
        return scppl.TerrainNavEnv(
            **kw,
            start_pose=(x + dx, y + dy, yaw + dyaw),
            goalpoints=goals.tolist(),
        )

    def make_expert(self, env: Any) -> Any:
        return self.inner.make_expert(env)


def perturbation(i: int) -> tuple[float, float, float]:
    """Route ``i``'s seeded start offset ``(dx, dy, dyaw)``: 1–3 m, heading error ±60°."""
    rng = np.random.default_rng([PERTURB_SEED, i])
    r = rng.uniform(1.0, 3.0)
    a = rng.uniform(-math.pi, math.pi)
    return r * math.cos(a), r * math.sin(a), math.radians(rng.uniform(-60.0, 60.0))


def run_one(job: tuple[str, int, Any, bool]) -> dict[str, Any]:
    """One episode; ``act_us`` holds the ``act`` time of each state (re-timed afterwards)."""
    from scppl.episode import Observer
    from scppl.rollout import ExpertAgent, run_episode

    kind, i, route, perturbed = job
    backend = ExpertBackend(kind, perturbation(i) if perturbed else None)
    states: list[Any] = []

    class Recorder(Observer):  # the state before each of the first 300 steps
        def on_reset(self, ep: Any) -> None:
            states.append(ep.sim.state())

        def on_step(self, ep: Any, step: Any) -> None:
            if len(states) < 300 and not step.done:
                states.append(ep.sim.state())

    row: dict[str, Any] = {"kind": kind, "route": route.name, "perturbed": perturbed}
    try:
        trace = run_episode(ExpertAgent(), route, backend=backend, observers=[Recorder()])
    except Exception as err:  # no plan from this start (run_episode warns why): a failure
        # ExpertAgent has no expert to ask when the plan failed: an AttributeError
        event = "no plan" if isinstance(err, AttributeError) else f"error: {err!r}"
        row.update(success=0.0, route_completion=0.0, event=event)
        return row
    m = trace.metrics
    row.update({k: float(m[k]) for k in ("success", "route_completion", "mean_cte")})
    row.update(v_jitter=float(m["v_jitter"]), w_jitter=float(m["w_jitter"]))
    row["event"] = trace.final_event
    row["states"] = states
    return row


def time_act(kind: str, route: Any, states: list[Any]) -> tuple[list[float], list[float]]:
    """``expert.act`` times (s) over ``states`` on a fresh expert: the first pass (the field
    expert's descent memo cold) and a second (warm). Run in the main process, alone."""
    from scppl.rollout import Backend

    backend = Backend(expert=kind)
    env = backend.make_env(route)
    env.reset(seed=route.route_seed)
    expert = backend.make_expert(env)
    passes = []
    for _ in range(2):
        times = []
        for s in states:
            t0 = time.perf_counter()
            expert.act(s)
            times.append(time.perf_counter() - t0)
        passes.append(times)
    env.close()
    return passes[0], passes[1]


def table(rows: list[dict[str, Any]], title: str) -> str:
    """A Markdown table, one line per expert kind."""
    out = [
        f"**{title}**",
        "",
        "| expert | routes | success | route completion | mean CTE (m) "
        "| V-jitter (m/s²) | W-jitter (rad/s²) | median act, cold / warm (µs) | states timed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for kind in ("path", "field"):
        rs = [r for r in rows if r["kind"] == kind]
        if not rs:
            continue
        ok = [r for r in rs if "mean_cte" in r]

        def mean(key: str, rs: list[dict[str, Any]] = ok) -> float:
            return float(np.mean([r[key] for r in rs])) if rs else float("nan")

        cold = [t for r in ok for t in r.get("act_cold", [])]
        warm = [t for r in ok for t in r.get("act_warm", [])]
        med = f"{np.median(cold) * 1e6:.0f} / {np.median(warm) * 1e6:.0f}" if cold else "–"
        succ = float(np.mean([r["success"] for r in rs]))
        comp = float(np.mean([r["route_completion"] for r in rs]))
        out.append(
            f"| {kind} | {len(rs)} | {succ:.2f} | {comp:.3f} | {mean('mean_cte'):.3f} "
            f"| {mean('v_jitter'):.3f} | {mean('w_jitter'):.3f} | {med} | {len(cold)} |"
        )
    fails = [f"{r['kind']} {r['route']}: {r['event']}" for r in rows if r["success"] < 1]
    out += ["", "Failures: " + ("; ".join(fails) if fails else "none"), ""]
    return "\n".join(out)


def main() -> None:
    from scppl.heldout import check_selection_routes, validation_routes
    from scppl.machine import cpu_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", type=int, default=20, help="first N validation routes")
    ap.add_argument("--perturbed", action="store_true", help="also from perturbed starts")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--time-routes", type=int, default=5, help="routes whose states are timed")
    args = ap.parse_args()
    routes = validation_routes()[: args.routes]
    check_selection_routes(routes)
    sets = [False, True] if args.perturbed else [False]
    jobs = [(k, i, r, p) for p in sets for k in ("path", "field") for i, r in enumerate(routes)]
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        rows = pool.map(run_one, jobs, chunksize=1)
    for r in rows:  # act timing: alone in this process, after the episodes
        states = r.pop("states", [])
        i = [q.name for q in routes].index(r["route"])
        if "mean_cte" in r and i < args.time_routes:
            r["act_cold"], r["act_warm"] = time_act(r["kind"], routes[i], states)
    print(f"machine: {cpu_model()}, {args.workers} processes")
    print(f"{len(routes)} validation routes ({routes[0].scale}), {time.perf_counter() - t0:.0f} s")
    print()
    print(table([r for r in rows if not r["perturbed"]], "From the routes' starts"))
    if args.perturbed:
        print(table([r for r in rows if r["perturbed"]], "From perturbed starts"))


if __name__ == "__main__":
    main()
