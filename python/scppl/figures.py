"""Figures of the study (docs/architecture.md) with matplotlib's Agg backend.

Every function takes plain per-method data and writes one PNG:

* :func:`success_bars` — Fig. 3, success rate and route completion (mean ± std over seeds);
* :func:`cte_distribution` — Fig. 4, per-step cross-track error per method;
* :func:`jitter_bars` — Fig. 5, V- and W-jitter;
* :func:`radar` — Fig. 6, every metric normalised to the worst method (smaller is better);
* :func:`elevation_map` — Fig. 2, a terrain with its routes and the expert's path;
* :func:`horizon_study` — success and preference-label error against the horizon L;
* :func:`label_efficiency` — success against expert labels: BC's curve, the others' points.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

from scppl.algorithms.registry import LazyMapping

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _colours() -> dict[str, str]:
    """Each registered method's colour (its registry entry), then the reference rows'."""
    from scppl.algorithms.registry import REGISTRY

    return {
        **{m.display: m.colour for m in REGISTRY.values()},
        "Expert": "#222222",
        "Blind": "#bcbd22",
    }


PALETTE: Mapping[str, str] = LazyMapping(_colours)
"""One colour per method, shared by every figure (the optional baselines' too, so no two
methods of one figure share a colour)."""

MeanStd = Mapping[str, tuple[float, float]]
"""``{metric: (mean, std)}`` for one method (see :func:`scppl.metrics.aggregate`)."""


def _color(name: str, i: int) -> str:
    return PALETTE.get(name.split(" (")[0], f"C{i}")


def _save(fig: Any, path: str | Path, dpi: int = 130) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return path


def _bars(ax: Any, agg: Mapping[str, MeanStd], key: str, title: str, ylabel: str) -> None:
    names = list(agg)
    means = [agg[n].get(key, (np.nan, 0.0))[0] for n in names]
    stds = [agg[n].get(key, (np.nan, 0.0))[1] for n in names]
    x = np.arange(len(names))
    bars = ax.bar(
        x,
        np.nan_to_num(means),
        yerr=stds,
        capsize=4,
        color=[_color(n, i) for i, n in enumerate(names)],
        edgecolor="black",
        lw=0.6,
    )
    for bar, m, s in zip(bars, means, stds, strict=True):
        label = "n/a" if np.isnan(m) else f"{m:.2f}"
        ax.annotate(  # above the error bar's cap, where the cap cannot strike it through
            label,
            (bar.get_x() + bar.get_width() / 2, bar.get_height() + np.nan_to_num(s)),
            ha="center",
            va="bottom",
            fontsize=9,
            xytext=(0, 2),
            textcoords="offset points",
        )
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)


def success_bars(agg: Mapping[str, MeanStd], path: str | Path) -> Path:
    """Fig. 3: success rate and route completion per method, mean ± std over seeds."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    _bars(axes[0], agg, "success", "Success rate (held-out routes)", "success rate")
    _bars(axes[1], agg, "route_completion", "Route completion", "fraction of goalpoints")
    for ax in axes:
        ax.set_ylim(0, 1.1)
    return _save(fig, path)


def cte_distribution(cte: Mapping[str, np.ndarray], path: str | Path) -> Path:
    """Fig. 4: distribution of the per-step cross-track error (m) per method."""
    names = [n for n in cte if np.isfinite(np.asarray(cte[n], float)).any()]
    data = [np.asarray(cte[n], float)[np.isfinite(np.asarray(cte[n], float))] for n in names]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    if names:
        parts = ax.violinplot(data, showextrema=False, widths=0.8)
        for i, body in enumerate(parts["bodies"]):
            body.set_facecolor(_color(names[i], i))
            body.set_alpha(0.55)
        ax.boxplot(data, widths=0.15, showfliers=False, medianprops={"color": "black"})
        for i, d in enumerate(data):
            ax.annotate(
                f"mean {d.mean():.2f}",
                (i + 1, np.percentile(d, 95)),
                ha="center",
                va="bottom",
                fontsize=8,
                xytext=(0, 4),
                textcoords="offset points",
            )
        ax.set_xticks(np.arange(1, len(names) + 1), names, rotation=20, ha="right")
    ax.set_ylabel("cross-track error to the expert path (m)")
    ax.set_title("Cross-track error over all held-out steps")
    ax.set_ylim(bottom=0)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def jitter_bars(agg: Mapping[str, MeanStd], path: str | Path) -> Path:
    """Fig. 5: V-jitter (m/s²) and W-jitter (rad/s²) per method, mean ± std over seeds."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    _bars(axes[0], agg, "v_jitter", "V-jitter  mean |Δv|/Δt", "m/s²")
    _bars(axes[1], agg, "w_jitter", "W-jitter  mean |Δω|/Δt", "rad/s²")
    return _save(fig, path)


RADAR_AXES = (
    ("failure rate", "success", True),
    ("1 − completion", "route_completion", True),
    ("mean CTE", "mean_cte", False),
    ("attitude RMS", "attitude_rms", False),
    ("V-jitter", "v_jitter", False),
    ("W-jitter", "w_jitter", False),
    ("max |roll|", "max_roll", False),
    ("max |pitch|", "max_pitch", False),
)
"""(label, metric, invert): inverted metrics are plotted as 1 − value."""


def radar_values(agg: Mapping[str, MeanStd]) -> dict[str, np.ndarray]:
    """Per-method radar coordinates: each axis divided by its largest value (so in [0, 1])."""
    raw = {
        n: np.array(
            [
                (1.0 - a.get(k, (np.nan, 0))[0]) if inv else a.get(k, (np.nan, 0))[0]
                for _, k, inv in RADAR_AXES
            ]
        )
        for n, a in agg.items()
    }
    if not raw:
        return {}
    scale = np.nanmax(np.vstack(list(raw.values())), axis=0)
    scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
    return {n: np.nan_to_num(v / scale) for n, v in raw.items()}


def radar(agg: Mapping[str, MeanStd], path: str | Path) -> Path:
    """Fig. 6: normalised radar chart; every axis is 'smaller is better'."""
    values = radar_values(agg)
    angles = np.linspace(0, 2 * np.pi, len(RADAR_AXES), endpoint=False)
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(projection="polar")
    for i, (name, v) in enumerate(values.items()):
        ax.plot(np.r_[angles, angles[:1]], np.r_[v, v[:1]], color=_color(name, i), lw=2, label=name)
        ax.fill(np.r_[angles, angles[:1]], np.r_[v, v[:1]], color=_color(name, i), alpha=0.08)
    ax.set_xticks(angles, [label for label, _, _ in RADAR_AXES])
    ax.tick_params(axis="x", pad=6)
    for label, angle in zip(ax.get_xticklabels(), angles, strict=True):
        c = np.cos(angle)
        label.set_horizontalalignment("center" if abs(c) < 0.3 else "left" if c > 0 else "right")
    ax.set_rlabel_position(180 / len(RADAR_AXES))  # radial labels between two axes
    ax.set_yticks([0.25, 0.5, 0.75, 1.0], ["0.25", "0.5", "0.75", "1"], fontsize=8, color="0.4")
    ax.set_ylim(0, 1.05)
    ax.set_title("Normalised metrics (÷ worst method; smaller is better)", pad=20)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=9)
    return _save(fig, path)


def elevation_map(
    heightfield: np.ndarray,
    cell_size: float,
    routes: Sequence[Mapping[str, Any]],
    path: str | Path,
    title: str = "",
) -> Path:
    """Fig. 2: hill-shaded elevation with each route's start, goalpoints and expert path.

    Args:
        heightfield: ``heights[row, col]`` (m), row ↔ y, col ↔ x, origin at the grid centre.
        cell_size: grid spacing in metres.
        routes: per route ``{"name", "start_pose" (x, y, yaw), "goalpoints" (N, 2),
            "expert_path" (M, 3) or None}``.
    """
    from matplotlib.colors import LightSource

    h = np.asarray(heightfield, dtype=float)
    rows, cols = h.shape
    half_x, half_y = (cols - 1) / 2 * cell_size, (rows - 1) / 2 * cell_size
    extent = (-half_x, half_x, -half_y, half_y)
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    shade = LightSource(azdeg=315, altdeg=45).hillshade(
        h, vert_exag=2.0, dx=cell_size, dy=cell_size
    )
    im = ax.imshow(h, origin="lower", extent=extent, cmap="terrain")
    ax.imshow(shade, origin="lower", extent=extent, cmap="gray", alpha=0.35)
    fig.colorbar(im, ax=ax, label="elevation (m)", shrink=0.8)
    for i, r in enumerate(routes):
        c = f"C{i % 10}"
        if r.get("expert_path") is not None:
            p = np.asarray(r["expert_path"], float).reshape(-1, 3)
            ax.plot(p[:, 0], p[:, 1], color=c, lw=1.8, label=f"{r['name']} expert path")
        g = np.asarray(r["goalpoints"], float).reshape(-1, 2)
        ax.plot(g[:, 0], g[:, 1], "o", color=c, mec="black", ms=7)
        for j, (gx, gy) in enumerate(g):
            ax.annotate(str(j + 1), (gx, gy), fontsize=7, ha="center", va="center")
        sx, sy = r["start_pose"][:2]
        ax.plot(sx, sy, "*", color=c, mec="black", ms=14)
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    relief = f"relief {h.max() - h.min():.1f} m"
    ax.set_title(f"{title}  ({relief}; ★ start, ● goalpoints)")
    if routes:
        ax.legend(fontsize=7, loc="lower left")
    return _save(fig, path, dpi=100)


def horizon_study(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Success and mean preference-label error against the horizon L, PPL vs SC-PPL.

    Args:
        rows: ``{"method", "L", "success": (mean, std), "label_error": (mean, std)}``.
    """
    fig, axes = _sweep_panels(rows, "L", ("success", "label_error"))
    axes[0].set_title("Success rate vs preference horizon L")
    axes[1].set_title("Label error ‖a⁺ − π_h(s̃_i)‖ vs L")
    axes[1].set_ylabel("mean label error over i = 1…L")
    for ax in axes:
        ax.set_xscale("log", base=2)
        ax.set_xticks([1, 2, 4, 8], ["1", "2", "4", "8"])
        ax.set_xlabel("L (predicted steps)")
    return _save(fig, path)


def beta_study(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Success and final preference loss against the preference temperature β.

    Args:
        rows: ``{"method", "beta", "success": (mean, std), "pref_loss": (mean, std)}``.
    """
    fig, axes = _sweep_panels(rows, "beta", ("success", "pref_loss"))
    axes[0].set_title("Success rate vs β")
    axes[1].set_title("Final preference loss vs β")
    axes[1].set_ylabel("preference loss (log 2 = chance)")
    axes[1].axhline(np.log(2), color="grey", ls="--", lw=1)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("β (preference temperature)")
    return _save(fig, path)


def _sweep_panels(
    rows: Sequence[Mapping[str, Any]], x: str, keys: tuple[str, str]
) -> tuple[Any, Any]:
    """Two panels, one per metric in ``keys`` (the first the success rate), each with
    one mean ± std line per method against the swept value ``x``; the caller titles them."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for i, method in enumerate(sorted({r["method"] for r in rows})):
        sel = sorted((r for r in rows if r["method"] == method), key=lambda r: r[x])
        xs = [r[x] for r in sel]
        for ax, key in zip(axes, keys, strict=True):
            m = np.array([r[key][0] for r in sel], float)
            s = np.array([r[key][1] for r in sel], float)
            ax.errorbar(
                xs, m, yerr=s, marker="o", capsize=4, lw=2, color=_color(method, i), label=method
            )
    axes[0].set_ylabel("success rate")
    axes[0].set_ylim(-0.05, 1.05)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend()
    return fig, axes


def ablation_bars(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Validation success per ablation row: a bar (mean ± std) and a dot per seed.

    Args:
        rows: ``{"row", "factor", "success": (mean, std), "success_per_seed": [...]}``,
            in table order (drawn top to bottom).
    """
    fig, ax = plt.subplots(figsize=(8, 0.32 * max(len(rows), 4) + 1.2))
    ys = np.arange(len(rows))[::-1]
    factors = list(dict.fromkeys(r["factor"] for r in rows))
    for y, r in zip(ys, rows, strict=True):
        mean, std = r["success"]
        color = _color(r["factor"], factors.index(r["factor"]))
        ax.barh(
            y,
            0.0 if np.isnan(mean) else mean,
            xerr=0.0 if np.isnan(std) else std,
            color=color,
            alpha=0.75,
            capsize=3,
        )
        seeds = np.asarray(r.get("success_per_seed", []), float)
        ax.plot(seeds, np.full(len(seeds), y), "k.", ms=5)
    ax.set_yticks(ys, [f"{r['row']} ({r['factor']})" for r in rows], fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_xlabel("validation success rate (bar: mean ± std over seeds; dots: seeds)")
    ax.set_title("Ablation around the chosen configuration")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def factor_effects(
    rows: Sequence[Mapping[str, Any]],
    path: str | Path,
    title: str,
    marks: Mapping[str, float] | None = None,
) -> Path:
    """Validation success per factor row (left: mean ± std over seeds, a dot per seed) and its
    paired gap to the row it is compared with (right: mean and 95 % interval; none for a row
    without one).

    Args:
        rows: :func:`scppl.studies.ablation.table_rows` entries, drawn top to bottom.
        marks: labelled success levels drawn as dashed lines on the left (the blind rule).
    """
    fig, (ax, dx) = plt.subplots(
        1, 2, figsize=(10, 0.34 * max(len(rows), 4) + 1.3), sharey=True, width_ratios=(1, 1)
    )
    ys = np.arange(len(rows))[::-1]
    factors = list(dict.fromkeys(r["factor"] for r in rows))
    for y, r in zip(ys, rows, strict=True):
        color = _color(r["factor"], factors.index(r["factor"]))
        mean, std = r["success"]
        ax.barh(y, np.nan_to_num(mean), xerr=np.nan_to_num(std), color=color, alpha=0.75)
        seeds = np.asarray(r.get("success_per_seed", []), float)
        ax.plot(seeds, np.full(len(seeds), y), "k.", ms=5)
        d, lo, hi = r["delta"]
        if not np.isnan(d):
            dx.errorbar(d, y, xerr=[[d - lo], [hi - d]], fmt="o", color=color, capsize=3)
    for i, (label, level) in enumerate((marks or {}).items()):
        ax.axvline(level, color=f"C{i + 7}", ls="--", lw=1.2, label=label)
    if marks:
        ax.legend(fontsize=7, loc="lower right")
    ax.set_yticks(ys, [f"{r['row']} ({r['factor']})" for r in rows], fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_xlabel("validation success (mean ± std over seeds; dots: seeds)")
    dx.axvline(0.0, color="k", lw=0.8)
    dx.set_xlabel("Δ success vs its reference row (paired, 95 % interval)")
    for a in (ax, dx):
        a.grid(axis="x", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def label_efficiency(
    curve: Mapping[int, tuple[float, float, float]],
    points: Mapping[str, tuple[float, float, float, float]],
    path: str | Path,
) -> Path:
    """Held-out success against the expert labels a method consumed.

    Args:
        curve: BC's ``{expert labels: (success, lo, hi)}``, drawn as a line with its band.
        points: ``{method: (expert labels, success, lo, hi)}``, one marker each with its
            interval (the interactive methods).
    """
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    if curve:
        xs = sorted(curve)
        ys = np.array([curve[x] for x in xs])
        ax.plot(xs, ys[:, 0], "-o", color=PALETTE["BC"], label="BC (expert steps)")
        ax.fill_between(xs, ys[:, 1], ys[:, 2], color=PALETTE["BC"], alpha=0.2)
    for i, (name, (x, y, lo, hi)) in enumerate(points.items()):
        ax.errorbar(
            [x],
            [y],
            yerr=[[y - lo], [hi - y]],
            fmt="s",
            capsize=4,
            color=_color(name, i),
            label=name,
        )
    ax.set_xscale("log")
    ax.set_xlabel("expert-labelled states (log scale)")
    ax.set_ylabel("held-out success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title("Label efficiency (95 % bootstrap intervals over routes and seeds)")
    return _save(fig, path)
