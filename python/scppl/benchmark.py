"""The benchmark's own numbers: the expert and the blind rule on every route split, and a
figure of what a route asks of a policy (``scppl benchmark``; docs/benchmark.md).

For each split — the default training routes (terrains 0–7 × route seeds 0–3), the
validation routes and the held-out routes — the expert and :class:`scppl.rollout.BlindAgent`
at each of :data:`scppl.rollout.BLIND_SPEEDS` are evaluated with
:func:`scppl.evaluate.evaluate_run` into ``OUT/<split>/<agent>/eval.json`` (cached: a
finished evaluation is not redone), and ``benchmark.md`` / ``benchmark.json`` tabulate
them, with the blind speed chosen on the validation routes. ``fig_routes.png`` draws three
validation routes: the straight legs, the expert's path and the blind rule's drive up to
where it fails.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scppl.evaluate import EVAL_JSON, evaluate_run
from scppl.expert.expert import DEFAULT_EXPERT
from scppl.heldout import EvalRoute, heldout_routes, validation_routes
from scppl.machine import cpu_model
from scppl.rollout import (
    BLIND_SPEEDS,
    AgentSpec,
    Backend,
    BlindAgent,
    ExpertAgent,
    run_episode,
)
from scppl.routes import DEFAULT_ROUTE_SCALE

SPLITS = ("train", "validation", "heldout")
"""The route splits, in the order the table lists them."""


def split_routes(split: str, scale: str = DEFAULT_ROUTE_SCALE) -> list[EvalRoute]:
    """The routes of a split: ``train`` is the learners' default training set (terrain seeds
    0–7 × route seeds 0–3, ``TrainConfig``'s defaults), the others :mod:`scppl.heldout`'s."""
    if split == "train":
        return [EvalRoute(t, r, scale) for r in range(4) for t in range(8)]
    if split == "validation":
        return validation_routes(scale=scale)
    if split == "heldout":
        return heldout_routes(scale=scale)
    raise ValueError(f"split must be one of {SPLITS}, got {split!r}")


def _agents() -> list[tuple[str, AgentSpec, str]]:
    """``(directory name, agent, expert kind)``: both experts, then the blind rule at each
    speed (its CTE reference is the default expert's path)."""
    experts = [(f"expert-{k}", AgentSpec(kind="expert"), k) for k in ("path", "field")]
    blind = [
        (f"blind-{v:g}", AgentSpec(kind="blind", speed=v), DEFAULT_EXPERT) for v in BLIND_SPEEDS
    ]
    return [*experts, *blind]


def measure(
    out: str | Path,
    *,
    splits: Sequence[str] = SPLITS,
    scale: str = DEFAULT_ROUTE_SCALE,
    workers: int = 2,
    progress: bool = True,
) -> dict[str, Any]:
    """Evaluate the expert and the blind rule on ``splits``; write the tables; return them."""
    out = Path(out)
    start = time.perf_counter()
    table: dict[str, dict[str, Any]] = {}
    for split in splits:
        routes = split_routes(split, scale)
        table[split] = {"routes": len(routes)}
        for name, spec, expert in _agents():
            run_dir = out / split / name
            if (run_dir / EVAL_JSON).exists():
                ev = json.loads((run_dir / EVAL_JSON).read_text())
            else:
                ev = evaluate_run(
                    run_dir,
                    routes=routes,
                    workers=workers,
                    spec=spec,
                    progress=progress,
                    backend=Backend(expert=expert),
                )
            table[split][name] = _row(ev)
    chosen = _chosen_speed(table)
    result = {
        "route_scale": scale,
        "splits": table,
        "blind_speed": chosen,
        "wall_time_s": round(time.perf_counter() - start, 1),
        "machine": platform.platform(),
        "processor": cpu_model(),
    }
    (out / "benchmark.json").write_text(json.dumps(result, indent=2))
    (out / "benchmark.md").write_text(markdown(result))
    return result


def _row(ev: dict[str, Any]) -> dict[str, Any]:
    events: dict[str, int] = {}
    for ep in ev["episodes"]:
        events[ep["final_event"]] = events.get(ep["final_event"], 0) + 1
    s = ev["summary"]
    return {
        "success": s["success"],
        "completion": s["route_completion"],
        "events": dict(sorted(events.items())),
    }


def _chosen_speed(table: dict[str, dict[str, Any]]) -> float | None:
    """The blind speed with the best validation success (then completion, then lower)."""
    valid = table.get("validation")
    if valid is None:
        return None
    keyed = [
        (valid[f"blind-{v:g}"]["success"], valid[f"blind-{v:g}"]["completion"], -v)
        for v in BLIND_SPEEDS
    ]
    return -max(keyed)[2]


def markdown(result: dict[str, Any]) -> str:
    """``benchmark.md``: success (route completion) per split and agent."""
    speed = result["blind_speed"]
    head = ["Split", "Routes", "Expert (path)", "Expert (field)"]
    head += [f"Blind {v:g} m/s" for v in BLIND_SPEEDS]
    lines = [
        f"# The `{result['route_scale']}` benchmark: expert and blind rule",
        "",
        "Success rate (route completion in brackets) per route split. The blind rule's speed"
        f" for the study tables is chosen on the validation routes: **{speed:g} m/s**."
        if speed is not None
        else "Success rate (route completion in brackets) per route split.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for split, row in result["splits"].items():
        cells = [split, str(row["routes"])]
        for name, _, _ in _agents():
            r = row[name]
            cells.append(f"{r['success']:.2f} ({r['completion']:.2f})")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Final events:", ""]
    for split, row in result["splits"].items():
        for name, _, _ in _agents():
            ev = ", ".join(f"{k} {v}" for k, v in row[name]["events"].items())
            lines.append(f"- {split}, {name}: {ev}")
    lines += ["", f"Measured on {result['processor']} in {result['wall_time_s']:.0f} s.", ""]
    return "\n".join(lines)


def routes_figure(
    path: str | Path, routes: Sequence[EvalRoute] | None = None, speed: float = 1.0
) -> Path:
    """Three routes from above: terrain, straight legs, expert path, blind drive to its end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource

    from scppl.rollout import Backend

    routes = list(routes or validation_routes()[:3])
    fig, axes = plt.subplots(1, len(routes), figsize=(5.2 * len(routes), 5.4))
    for ax, route in zip(np.atleast_1d(axes), routes, strict=True):
        backend = Backend()
        env = backend.make_env(route)
        env.reset(seed=route.route_seed)
        u = env.unwrapped
        expert_path = np.asarray(backend.make_expert(env).path)
        blind = run_episode(BlindAgent(speed), route)
        expert = run_episode(ExpertAgent(), route)
        pts = np.vstack([np.asarray(u.route.start_pose[:2])[None], u.route.goalpoints])
        lo = np.minimum(pts.min(0), expert_path[:, :2].min(0)) - 6.0
        hi = np.maximum(pts.max(0), expert_path[:, :2].max(0)) + 6.0
        h = np.asarray(u.heightfield, float)
        cs = u.cell_size
        half = (h.shape[1] - 1) / 2 * cs
        c0, c1 = (np.clip(((lo[0] + half) / cs, (hi[0] + half) / cs), 0, h.shape[1] - 1)).astype(
            int
        )
        r0, r1 = (np.clip(((lo[1] + half) / cs, (hi[1] + half) / cs), 0, h.shape[0] - 1)).astype(
            int
        )
        crop = h[r0 : r1 + 1, c0 : c1 + 1]
        extent = (c0 * cs - half, c1 * cs - half, r0 * cs - half, r1 * cs - half)
        shade = LightSource(azdeg=315, altdeg=45).hillshade(crop, vert_exag=2.0, dx=cs, dy=cs)
        ax.imshow(crop, origin="lower", extent=extent, cmap="terrain")
        ax.imshow(shade, origin="lower", extent=extent, cmap="gray", alpha=0.45)
        ax.plot(pts[:, 0], pts[:, 1], "--", color="black", lw=1.2, label="straight legs")
        ax.plot(
            expert_path[:, 0], expert_path[:, 1], color="#1f4e9c", lw=2.0, label="expert's path"
        )
        ax.plot(expert.positions[:, 0], expert.positions[:, 1], color="#1f4e9c", lw=0.8, ls=":")
        b = blind.positions
        ax.plot(b[:, 0], b[:, 1], color="#d62728", lw=2.0, label=f"blind rule, {speed:g} m/s")
        ax.plot(b[-1, 0], b[-1, 1], "X", color="#d62728", mec="black", ms=11)
        ax.annotate(
            blind.events[-1],
            (b[-1, 0], b[-1, 1]),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=9,
            color="#d62728",
            weight="bold",
        )
        ax.plot(pts[1:, 0], pts[1:, 1], "o", color="white", mec="black", ms=7)
        ax.plot(pts[0, 0], pts[0, 1], "*", color="white", mec="black", ms=14)
        ax.set_title(
            f"{route.name}: expert {expert.events[-1]}, blind {blind.events[-1]}", fontsize=10
        )
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
    np.atleast_1d(axes)[0].legend(fontsize=8, loc="best")
    fig.suptitle(
        "Perception benchmark: every straight leg is blocked by a rock wall (★ start, ● goalpoints)"
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
