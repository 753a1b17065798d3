"""Evaluation metrics of docs/architecture.md as pure numpy functions.

Every function takes plain arrays (SI units: metres, radians, m/s, rad/s) and
returns plain floats, so the numbers in Table I / Table II can be checked by
hand. :func:`episode_metrics` bundles them for one episode and
:func:`aggregate` turns per-seed values into ``mean ± std``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

CONTROL_DT = 0.1
"""Control period in seconds (10 Hz, docs/architecture.md): the Δt of the jitter metrics."""

EPISODE_METRICS = (
    "success",
    "route_completion",
    "mean_cte",
    "distance",
    "attitude_rms",
    "max_roll",
    "max_pitch",
    "v_jitter",
    "w_jitter",
)
"""Names of the per-episode metrics, in table order."""


def point_to_polyline_distance(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Euclidean distance from each point to the nearest point of a polyline.

    Vectorised point-to-segment distance over every (point, segment) pair.

    Args:
        points: shape (N, D), query points (D = 2 or 3, metres).
        path: shape (M, D), polyline vertices in order; M ≥ 1 (one vertex = a point).

    Returns:
        shape (N,), distance of each point to the polyline (m).
    """
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    q = np.atleast_2d(np.asarray(path, dtype=np.float64))
    if p.shape[1] != q.shape[1]:
        raise ValueError(f"points have dimension {p.shape[1]}, path has {q.shape[1]}")
    if len(q) == 0:
        raise ValueError("path must have at least one vertex")
    if len(q) == 1:
        return np.linalg.norm(p - q[0], axis=1)
    a, ab = q[:-1], np.diff(q, axis=0)  # (S, D)
    denom = np.einsum("sd,sd->s", ab, ab)
    safe = np.where(denom > 0.0, denom, 1.0)
    out = np.empty(len(p))
    chunk = max(1, 2_000_000 // max(len(a), 1))  # bound the (n, S, D) temporaries
    for i in range(0, len(p), chunk):
        ap = p[i : i + chunk, None, :] - a[None]  # (n, S, D)
        t = np.clip(np.einsum("nsd,sd->ns", ap, ab) / safe, 0.0, 1.0)
        t = np.where(denom > 0.0, t, 0.0)
        out[i : i + chunk] = np.linalg.norm(ap - t[..., None] * ab[None], axis=2).min(axis=1)
    return out


def mean_cross_track_error(positions: np.ndarray, path: np.ndarray) -> float:
    """Mean over steps of the 3-D distance from the robot to the reference path (m).

    Args:
        positions: shape (T, 3), robot positions at each step.
        path: shape (M, 3), the expert's path as a polyline on the terrain surface.
    """
    positions = np.asarray(positions, dtype=np.float64)
    if len(positions) == 0:
        return float("nan")
    return float(point_to_polyline_distance(positions, path).mean())


def distance_travelled(positions: np.ndarray) -> float:
    """Length of the driven 3-D trajectory (m): sum of the step-to-step distances."""
    positions = np.asarray(positions, dtype=np.float64)
    if len(positions) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())


def attitude_rms(roll: np.ndarray, pitch: np.ndarray) -> float:
    """Attitude RMS √(mean(φ² + θ²)) over the episode (rad)."""
    roll = np.asarray(roll, dtype=np.float64)
    pitch = np.asarray(pitch, dtype=np.float64)
    if roll.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean(roll**2 + pitch**2)))


def max_abs(values: np.ndarray) -> float:
    """Largest absolute value (e.g. max |roll|, max |pitch| in rad); 0 for no samples."""
    values = np.asarray(values, dtype=np.float64)
    return float(np.abs(values).max()) if values.size else 0.0


def jitter(actions: np.ndarray, dt: float = CONTROL_DT) -> tuple[float, float]:
    """V- and W-jitter: mean |Δv|/Δt (m/s²) and mean |Δω|/Δt (rad/s²) of the commands.

    Args:
        actions: shape (T, 2), commanded ``(v, ω)`` at each control step.
        dt: control period Δt in seconds.

    Returns:
        ``(v_jitter, w_jitter)``; both 0 for fewer than two actions.
    """
    actions = np.asarray(actions, dtype=np.float64).reshape(-1, 2)
    if len(actions) < 2:
        return 0.0, 0.0
    rate = np.abs(np.diff(actions, axis=0)) / dt
    return float(rate[:, 0].mean()), float(rate[:, 1].mean())


def route_completion(goalpoints_reached: int, num_goalpoints: int) -> float:
    """Fraction of the route's goalpoints reached, in [0, 1]."""
    if num_goalpoints <= 0:
        raise ValueError(f"num_goalpoints must be positive, got {num_goalpoints}")
    return float(min(max(goalpoints_reached, 0), num_goalpoints)) / num_goalpoints


def episode_metrics(
    *,
    positions: np.ndarray,
    rpy: np.ndarray,
    actions: np.ndarray,
    path: np.ndarray,
    goalpoints_reached: int,
    num_goalpoints: int,
    success: bool,
    cte_positions: np.ndarray | None = None,
    dt: float = CONTROL_DT,
) -> dict[str, float]:
    """Every per-episode metric of :data:`EPISODE_METRICS`.

    Args:
        positions: shape (T, 3), robot positions after each step (m); the distance.
        rpy: shape (T, 3), roll, pitch, yaw after each step (rad).
        actions: shape (T, 2), commanded ``(v, ω)``.
        path: shape (M, 3), the expert's reference path on the terrain surface.
        goalpoints_reached: goalpoints reached by the end of the episode.
        num_goalpoints: goalpoints on the route.
        success: whether the whole route was completed.
        cte_positions: points for the cross-track error (default ``positions``), e.g.
            the robot's footprint on the terrain surface, to compare like with like.
        dt: control period in seconds.
    """
    rpy = np.asarray(rpy, dtype=np.float64).reshape(-1, 3)
    v_jit, w_jit = jitter(actions, dt)
    cte_points = positions if cte_positions is None else cte_positions
    return {
        "success": float(bool(success)),
        "route_completion": route_completion(goalpoints_reached, num_goalpoints),
        "mean_cte": mean_cross_track_error(cte_points, path),
        "distance": distance_travelled(positions),
        "attitude_rms": attitude_rms(rpy[:, 0], rpy[:, 1]),
        "max_roll": max_abs(rpy[:, 0]),
        "max_pitch": max_abs(rpy[:, 1]),
        "v_jitter": v_jit,
        "w_jitter": w_jit,
    }


FAILURE_EVENTS = ("stuck", "rollover", "timeout")
"""How an episode can fail: the detector saw no progress, the robot tipped over, or the
step limit came first."""
LAST_STEPS = 50
"""Steps before a failure over which :func:`failure_taxonomy` averages the commanded speed."""


def failure_taxonomy(
    final_events: Sequence[str], actions: Sequence[np.ndarray], last: int = LAST_STEPS
) -> dict[str, dict[str, float]]:
    """Per failure kind: how many episodes ended that way, their share of all episodes, and
    the mean commanded forward speed over each one's last ``last`` steps (m/s, averaged
    over those episodes; NaN where none failed that way).

    A policy that drove into something and still commands 0.6 m/s reads very differently
    from one that stopped: the first is "stuck" at speed, the second is timid.

    Args:
        final_events: each episode's last event (``EpisodeTrace.final_event``).
        actions: each episode's commanded ``(v, ω)``, shape (T, 2).
        last: the window, in steps (≥ 1); a shorter episode averages all its steps.
    """
    if len(final_events) != len(actions):
        raise ValueError(
            f"final_events and actions need one entry per episode, got "
            f"{len(final_events)} and {len(actions)}"
        )
    if isinstance(last, bool) or not isinstance(last, int) or last < 1:
        raise ValueError(f"last must be an integer >= 1, got {last!r}")
    n = len(final_events)
    out: dict[str, dict[str, float]] = {}
    for kind in FAILURE_EVENTS:
        speeds = [
            float(np.asarray(a, np.float64).reshape(-1, 2)[-last:, 0].mean())
            for e, a in zip(final_events, actions, strict=True)
            if e == kind and len(a)
        ]
        count = sum(e == kind for e in final_events)
        out[kind] = {
            "count": count,
            "share": count / n if n else float("nan"),
            f"mean_speed_last_{last}": float(np.mean(speeds)) if speeds else float("nan"),
        }
    return out


def mean_std(values: Iterable[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof = 1; 0 for a single value), NaNs ignored."""
    arr = np.asarray(list(values), dtype=np.float64)
    arr = arr[~np.isnan(arr)]
    if arr.size == 0:
        return float("nan"), float("nan")
    std = float(arr.std(ddof=1)) if arr.size > 1 else 0.0
    return float(arr.mean()), std


def mean_over_episodes(episodes: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Per-run summary: the mean of every metric over that run's episodes (NaNs ignored)."""
    keys = [k for k in EPISODE_METRICS if any(k in e for e in episodes)]
    out: dict[str, float] = {}
    for key in keys:
        vals = np.asarray([e.get(key, np.nan) for e in episodes], dtype=np.float64)
        vals = vals[~np.isnan(vals)]
        out[key] = float(vals.mean()) if vals.size else float("nan")
    return out


def aggregate(per_seed: Sequence[Mapping[str, float]]) -> dict[str, tuple[float, float]]:
    """Aggregate per-seed summaries into ``{metric: (mean, std)}`` over seeds.

    Non-numeric entries (names, None) are skipped.

    Args:
        per_seed: one mapping per training seed (e.g. :func:`mean_over_episodes`).
    """
    keys: list[str] = []
    for summary in per_seed:
        keys += [k for k, v in summary.items() if _is_number(v) and k not in keys]
    return {k: mean_std(s[k] for s in per_seed if _is_number(s.get(k))) for k in keys}


def _is_number(value: object) -> bool:
    return isinstance(value, int | float | np.number) and not isinstance(value, bool)


def format_mean_std(mean: float, std: float, digits: int = 3) -> str:
    """``"0.500 ± 0.100"``; ``"n/a"`` for NaN."""
    if np.isnan(mean):
        return "n/a"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"
