"""What every study reads from its finished runs, and the outputs more than one study writes.

A finished run directory holds ``summary.json`` (training) and ``eval.json`` /
``eval_cte.npz`` (evaluation): :func:`per_seed` makes its row of a table,
:func:`episodes_of` and :func:`cte_of` give its episodes and cross-track errors,
:func:`run_cost` its process time. :func:`terrain_maps` (Fig. 2) and
:func:`record_methods` (the rerun recordings) are the main study's and its variants'.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scppl import figures
from scppl.algorithms.registry import REGISTRY
from scppl.evaluate import EVAL_CTE, EVAL_JSON, AgentSpec, Backend
from scppl.heldout import EvalRoute
from scppl.tables import DISPLAY


def per_seed(run_dir: Path, evaluation: dict, summary: dict) -> dict[str, Any]:
    """A finished run's row: its evaluation summary and what training measured."""
    row: dict[str, Any] = dict(evaluation["summary"])
    row["expert_data_percentage"] = summary.get("expert_data_percentage", np.nan)
    row["total_data_usage"] = summary.get("total_data_usage", summary.get("total_steps", np.nan))
    row["interventions"] = summary.get("interventions", np.nan)
    row["expert_labels"] = summary.get("expert_labelled_states", np.nan)
    label_err = [e for e in summary.get("label_error_by_horizon") or [] if e is not None]
    row["label_error"] = float(np.mean(label_err)) if label_err else np.nan
    row["pref_loss"] = (summary.get("final_losses") or {}).get("pref_loss", np.nan)
    row["run"] = run_dir.name
    return row


def run_cost(run_dir: Path) -> tuple[float, float, int]:
    """``(training s, evaluation s, episodes)`` of a finished run, from its files: kept out of
    the per-seed rows, which two identical runs must share."""
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    episodes = episodes_of(run_dir)
    evaluation = sum(float(e.get("wall_time_s") or 0.0) for e in episodes)
    return float(summary.get("wall_time_s", np.nan)), evaluation, len(episodes)


def episodes_of(run_dir: Path) -> list[dict[str, Any]]:
    """The evaluated episodes of a run (``eval.json``), for per-route comparisons."""
    return json.loads((run_dir / EVAL_JSON).read_text())["episodes"]


def cte_of(run_dir: Path) -> np.ndarray:
    path = run_dir / EVAL_CTE
    if not path.exists():
        return np.zeros(0, np.float32)
    with np.load(path) as data:
        return np.concatenate([data[k] for k in data.files] or [np.zeros(0, np.float32)])


def terrain_maps(out: Path, routes: Sequence[EvalRoute], backend: Backend | None) -> list[Path]:
    """Fig. 2 for every evaluation terrain: elevation, routes and the expert's paths."""
    backend = backend or Backend()
    by_seed: dict[int, list[EvalRoute]] = {}
    for r in routes:
        by_seed.setdefault(r.terrain_seed, []).append(r)
    written = []
    for seed, rs in sorted(by_seed.items()):
        path = out / f"fig2_terrain_{seed}.png"
        if path.exists():
            written.append(path)
            continue
        infos, hf, cell = [], None, 1.0
        for r in rs:
            env = backend.make_env(r)
            try:
                env.reset(seed=r.route_seed)
                u = env.unwrapped
                hf, cell = np.asarray(u.heightfield), float(u.cell_size)
                try:
                    expert_path = np.asarray(backend.make_expert(env).path)
                except (ValueError, RuntimeError):
                    expert_path = None
                infos.append(
                    {
                        "name": r.name,
                        "start_pose": u.route.start_pose,
                        "goalpoints": u.route.goalpoints,
                        "expert_path": expert_path,
                    }
                )
            finally:
                env.close()
        written.append(figures.elevation_map(hf, cell, infos, path, f"terrain seed {seed}"))
    return written


def record_methods(
    out: Path,
    runs: dict[str, Path],
    route: EvalRoute,
    backend: Backend | None,
    specs: Mapping[str, AgentSpec] | None = None,
) -> dict[str, str]:
    """One rerun recording per method (its first seed) on ``route``; cached by run name.

    ``specs`` gives the agent of a row that is not a trained run or the expert (the blind
    agent; its run directory's name holds its speed, so the cache follows it).
    """
    from scppl import viz

    rec_dir = out / "recordings"
    manifest_path = rec_dir / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    for method, run_dir in runs.items():
        target = rec_dir / f"{method}.rrd"
        key = f"{run_dir.name}:{route.name}"
        if target.exists() and manifest.get(method) == key:
            continue
        spec = (specs or {}).get(method) or (
            AgentSpec(kind="expert") if method == "expert" else AgentSpec.parse(str(run_dir))
        )
        predictive = method in REGISTRY and REGISTRY[method].predictive
        monitor = viz.PredictiveMonitor.from_run(run_dir) if predictive else None
        viz.record_episode(
            spec.build(),
            route,
            target,
            backend=backend,
            monitor=monitor,
            name=f"{DISPLAY.get(method, method)} on {route.name}",
            sensor_every=2,
            lidar_stride=3,
        )  # a few MB per file
        manifest[method] = key
        rec_dir.mkdir(parents=True, exist_ok=True)
        manifest_path.write_text(json.dumps(manifest, indent=2))
    return manifest
