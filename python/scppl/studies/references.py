"""The reference rows of the main study and its variants: the expert on the same routes,
and the blind agent at the speed the validation routes chose.

Neither trains: each is one evaluation, cached in a run directory named by the hash of its
routes (``runs/expert-<hash>/``, ``runs/blind-v<speed>-<hash>/``), through
:func:`scppl.jobs.ensure_evaluated`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from scppl.evaluate import BLIND_SPEEDS, AgentSpec, Backend
from scppl.heldout import EvalRoute, check_selection_routes, validation_routes
from scppl.jobs import ensure_evaluated
from scppl.studies.runs import Setting, config_hash
from scppl.tables import blind_label


@dataclasses.dataclass(frozen=True)
class BlindRow:
    """The blind reference row: its run directory and evaluation on the study's routes, the
    speed chosen on the validation routes, and each candidate speed's validation success."""

    run_dir: Path
    evaluation: dict
    speed: float
    validation_success: Mapping[float, float]
    validation_routes: int

    def note(self) -> str:
        """The line under Tables I and II that says what the row is and how it was chosen."""
        tried = ", ".join(f"{v} m/s {s:.2f}" for v, s in self.validation_success.items())
        return (
            f"{blind_label(self.speed)}: steers at the goalpoint from its distance and heading "
            f"alone (no camera, LiDAR or IMU). Its speed had the best success on "
            f"{self.validation_routes} validation routes ({tried})."
        )


def expert_row(out: Path, setting: Setting, backend: Backend | None) -> tuple[Path, dict]:
    """The expert's reference row: its run directory and evaluation on the study's routes."""
    names = [r.name for r in setting.routes]
    names += _expert_key(setting)
    expert_dir = out / "runs" / f"expert-{config_hash(names, route_scale=setting.route_scale)}"
    spec = AgentSpec(kind="expert")
    return expert_dir, ensure_evaluated(expert_dir, setting.evaluation, backend, spec)


def _expert_key(setting: Setting) -> list[str]:
    """What the expert adds to an evaluation's cache key: nothing for ``path``, whose
    evaluations the committed studies cached before ``field`` was the default."""
    return [] if setting.expert == "path" else ["--expert", setting.expert]


def blind_validation_routes(setting: Setting) -> list[EvalRoute]:
    """Where the blind agent's speed is chosen: the validation routes at the study's scale
    (``--quick``: only as many as the study has routes, so it stays quick)."""
    routes = validation_routes(scale=setting.route_scale)
    if setting.quick:
        routes = routes[: max(1, len(setting.routes))]
    check_selection_routes(routes)  # never a held-out route
    return routes


def blind_reference(
    out: Path, setting: Setting, backend: Backend | None
) -> tuple[dict[str, Any], BlindRow]:
    """The blind reference row: :class:`~scppl.rollout.BlindAgent` at each of
    :data:`~scppl.rollout.BLIND_SPEEDS` on the validation routes, the best one (success,
    then route completion, then the lower speed) on the study's routes.

    Every evaluation is cached in ``runs/blind-v<speed>-<hash of its routes>/``. Returns
    the choice for ``results.json`` and the row.
    """
    routes = blind_validation_routes(setting)
    scale = setting.route_scale

    def run_dir(speed: float, rs: list[EvalRoute]) -> Path:
        digest = config_hash(
            [r.name for r in rs] + ["--blind-speed", repr(speed)] + _expert_key(setting),
            route_scale=scale,
        )
        return out / "runs" / f"blind-v{speed}-{digest}"

    evaluation = dataclasses.replace(setting.evaluation, routes=routes)
    validation: dict[float, dict[str, Any]] = {}
    for speed in BLIND_SPEEDS:
        d, spec = run_dir(speed, routes), AgentSpec("blind", speed=speed)
        summary = ensure_evaluated(d, evaluation, backend, spec)["summary"]
        validation[speed] = {
            "success": summary.get("success"),
            "route_completion": summary.get("route_completion"),
            "dir": str(d.relative_to(out)),
        }

    def score(speed: float) -> tuple[float, float, float]:  # rates in [0, 1]: NaN never wins
        success, completion = (
            float(np.nan_to_num(_num(validation[speed][k]), nan=-1.0))
            for k in ("success", "route_completion")
        )
        return success, completion, -speed

    speed = max(BLIND_SPEEDS, key=score)
    chosen = run_dir(speed, list(setting.routes))
    ev = ensure_evaluated(chosen, setting.evaluation, backend, AgentSpec("blind", speed=speed))
    choice = {
        "speed": speed,
        "dir": str(chosen.relative_to(out)),
        "validation_routes": [r.name for r in routes],
        "validation": {str(v): row for v, row in validation.items()},
    }
    print(
        f"blind: {speed} m/s chosen on {len(routes)} validation routes ("
        + ", ".join(f"{v} m/s {_num(r['success']):.2f}" for v, r in validation.items())
        + f"); success {_num(ev['summary'].get('success')):.2f} on the study's routes"
    )
    success = {v: _num(row["success"]) for v, row in validation.items()}
    return choice, BlindRow(chosen, ev, speed, success, len(routes))


def _num(value: Any) -> float:
    """A summary value as a float (NaN for a missing one)."""
    return float("nan") if value is None else float(value)
