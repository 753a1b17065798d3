"""The study's tables as Markdown and CSV: Table I, Table II and the sweeps' tables.

Every table is written twice: ``.md`` with mean ± std cells for people, ``.csv`` with mean
and std columns (NaN as empty) for programs.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scppl import metrics
from scppl.algorithms.registry import REGISTRY
from scppl.paired import PairedDiff

DISPLAY = {
    **{m.name: m.display for m in REGISTRY.values()},
    "expert": "Expert (oracle)",
    "blind": "Blind (no perception)",
}
"""Table name of each method (and of the expert's and the blind agent's reference rows)."""


def blind_label(speed: float) -> str:
    """The blind row's name with its chosen speed: ``Blind (no perception, 1.0 m/s)``."""
    return f"Blind (no perception, {speed:.1f} m/s)"


HUMAN_IN_LOOP = {m.name: m.human_in_the_loop for m in REGISTRY.values()}
"""Table I's "Human-in-the-loop" column."""

TABLE2 = (
    ("mean_cte", "Mean CTE (m)"),
    ("distance", "Avg distance (m)"),
    ("attitude_rms", "Attitude RMS (rad)"),
    ("v_jitter", "V-jitter (m/s²)"),
    ("w_jitter", "W-jitter (rad/s²)"),
    ("max_roll", "Max roll (rad)"),
    ("max_pitch", "Max pitch (rad)"),
)


def fmt(ms: tuple[float, float], digits: int = 3) -> str:
    return metrics.format_mean_std(ms[0], ms[1], digits)


def write_tables(
    out: Path,
    agg: dict[str, dict],
    methods: Sequence[str],
    labels: Mapping[str, str] | None = None,
    notes: Sequence[str] = (),
) -> None:
    """Write ``table1.md/.csv`` and ``table2.md/.csv`` from ``{method: aggregate}``.

    Args:
        labels: a row's Markdown name where it is not :data:`DISPLAY`'s (the CSVs keep
            the method's key).
        notes: lines written under both Markdown tables (what a reference row is).
    """
    nan = (np.nan, np.nan)
    names = {m: (labels or {}).get(m, DISPLAY.get(m, m)) for m in methods}
    t1_head = [
        "Method",
        "Human-in-the-loop",
        "Expert data (%)",
        "Expert labels",
        "Total data usage",
        "Success rate",
        "Route completion",
    ]
    t1_md, t1_csv = [], []
    t2_md, t2_csv = [], []
    for m in methods:
        a = agg[m]
        hil = {True: "yes", False: "no"}.get(HUMAN_IN_LOOP.get(m), "—")
        usage = a.get("total_data_usage", nan)
        labels = a.get("expert_labels", nan)
        t1_md.append(
            [
                names[m],
                hil,
                fmt(a.get("expert_data_percentage", nan), 1),
                "—" if np.isnan(labels[0]) else f"{labels[0]:,.0f} ± {labels[1]:,.0f}",
                "—" if np.isnan(usage[0]) else f"{usage[0]:,.0f}",
                fmt(a.get("success", nan), 2),
                fmt(a.get("route_completion", nan), 2),
            ]
        )
        t1_csv.append(
            [
                m,
                hil,
                *a.get("expert_data_percentage", nan),
                *labels,
                usage[0],
                *a.get("success", nan),
                *a.get("route_completion", nan),
            ]
        )
        t2_md.append([names[m]] + [fmt(a.get(k, nan)) for k, _ in TABLE2])
        t2_csv.append([m] + [v for k, _ in TABLE2 for v in a.get(k, nan)])
    write_md(
        out / "table1.md",
        "Table I — held-out success (mean ± std over seeds)",
        t1_head,
        t1_md,
        notes,
    )
    write_csv(
        out / "table1.csv",
        [
            "method",
            "human_in_the_loop",
            "expert_data_pct_mean",
            "expert_data_pct_std",
            "expert_labels_mean",
            "expert_labels_std",
            "total_data_usage",
            "success_mean",
            "success_std",
            "route_completion_mean",
            "route_completion_std",
        ],
        t1_csv,
    )
    write_md(
        out / "table2.md",
        "Table II — driving quality (mean ± std over seeds)",
        ["Method"] + [h for _, h in TABLE2],
        t2_md,
        notes,
    )
    write_csv(
        out / "table2.csv",
        ["method"] + [f"{k}_{s}" for k, _ in TABLE2 for s in ("mean", "std")],
        t2_csv,
    )


PAIRED_METRICS = {"success": "Success rate", "route_completion": "Route completion"}


def write_paired(out: Path, diffs: Sequence[PairedDiff]) -> None:
    """``paired.md/.csv`` (A − B per route, bootstrap interval), also appended to table1.md."""
    if not diffs:
        return
    title = _paired_title(diffs[0], "")
    write_md(out / "paired.md", title, PAIRED_HEAD, [_paired_cells(d) for d in diffs])
    table1 = out / "table1.md"
    if table1.exists():
        table1.write_text(table1.read_text() + "\n" + (out / "paired.md").read_text())
    write_csv(out / "paired.csv", PAIRED_CSV, [_paired_values(d) for d in diffs])


def write_sweep_paired(
    stem: Path, key: str, header: str, diffs: Sequence[tuple[float, PairedDiff]]
) -> None:
    """``<stem>.md/.csv``: a sweep's paired gaps, one row per (swept value, pair, metric)."""
    if not diffs:
        return
    write_md(
        stem.with_suffix(".md"),
        _paired_title(diffs[0][1], f" per {header}"),
        [header, *PAIRED_HEAD],
        [[f"{v:g}", *_paired_cells(d)] for v, d in diffs],
    )
    write_csv(
        stem.with_suffix(".csv"), [key, *PAIRED_CSV], [[v, *_paired_values(d)] for v, d in diffs]
    )


PAIRED_HEAD = ["A − B", "Metric", "Difference", "Interval", "Seeds (A, B)", "Verdict"]
PAIRED_CSV = ["a", "b", "metric", "mean", "lo", "hi", "level", "routes", "seeds_a", "seeds_b"]


def _paired_title(d: PairedDiff, per: str) -> str:
    return (
        f"Paired differences{per} — A − B on the same {d.routes} routes, "
        f"{d.level:.0%} bootstrap interval over routes and seeds"
    )


def _paired_cells(d: PairedDiff) -> list[str]:
    """One Markdown row of a paired difference (:data:`PAIRED_HEAD`)."""
    a, b = DISPLAY.get(d.a, d.a), DISPLAY.get(d.b, d.b)
    verdict = {1: f"{a} wins", -1: f"{b} wins", 0: "no decision (interval holds 0)"}[d.sign]
    return [
        f"{a} − {b}",
        PAIRED_METRICS.get(d.metric, d.metric),
        f"{d.mean:+.3f}",
        f"[{d.lo:+.3f}, {d.hi:+.3f}]",
        f"{d.seeds_a}, {d.seeds_b}",
        verdict,
    ]


def _paired_values(d: PairedDiff) -> list[Any]:
    """One CSV row of a paired difference (:data:`PAIRED_CSV`)."""
    return [d.a, d.b, d.metric, d.mean, d.lo, d.hi, d.level, d.routes, d.seeds_a, d.seeds_b]


def write_md(
    path: Path, title: str, head: list[str], rows: list[list[str]], notes: Sequence[str] = ()
) -> None:
    """A bold title, a Markdown table and optional note lines under it."""
    lines = [
        f"**{title}**",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---" for _ in head) + "|",
    ]
    lines += ["| " + " | ".join(map(str, r)) + " |" for r in rows]
    lines += ["", *notes] if notes else []
    path.write_text("\n".join(lines) + "\n")


def write_csv(path: Path, head: list[str], rows: list[list[Any]]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        w.writerows(
            [[("" if isinstance(v, float) and np.isnan(v) else v) for v in r] for r in rows]
        )


def sweep_tables(
    stem: Path, title: str, key: str, header: str, rows: list[dict], columns: Mapping[str, str]
) -> None:
    """``<stem>.md`` (mean ± std) and ``<stem>.csv`` (mean and std columns) of a sweep."""
    write_md(
        stem.with_suffix(".md"),
        title,
        ["Method", header, "Seeds", *columns.values()],
        [
            [r["method"], f"{r[key]:g}", r["seeds"]]
            + [fmt(r[k], 2 if k == "success" else 3) for k in columns]
            for r in rows
        ],
    )
    write_csv(
        stem.with_suffix(".csv"),
        ["method", key, "seeds"] + [f"{k}_{x}" for k in columns for x in ("mean", "std")],
        [[r["method"], r[key], r["seeds"], *(v for k in columns for v in r[k])] for r in rows],
    )


def write_cost(out: Path, runs: Sequence[tuple[str, float, float, int]]) -> dict[str, float]:
    """``cost.md/.csv``: what the study cost in process time, per method and in all.

    Args:
        runs: one ``(row name, training s, evaluation s, episodes)`` per finished run:
            the training's wall time (``summary.json``) and the sum of its episodes'
            (``eval.json``).

    Returns the totals (``runs``, ``episodes``, ``train_s``, ``eval_s``).
    """
    names = list(dict.fromkeys(name for name, *_ in runs))

    def total(rows: Sequence[tuple[str, float, float, int]]) -> list[float]:
        train, evaluate = sum(r[1] for r in rows), sum(r[2] for r in rows)
        return [len(rows), sum(r[3] for r in rows), train, evaluate]

    per = {n: total([r for r in runs if r[0] == n]) for n in names}
    per["All"] = total(runs)

    def hours(seconds: float) -> str:
        return f"{seconds / 3600:.2f}"

    write_md(
        out / "cost.md",
        "Compute — process time of the finished runs (a run's training wall time plus its "
        "episodes'); runs side by side share the wall clock",
        ["Row", "Runs", "Episodes", "Training (h)", "Evaluation (h)", "Total (h)"],
        [
            [DISPLAY.get(n, n), f"{k:.0f}", f"{e:.0f}", hours(t), hours(v), hours(t + v)]
            for n, (k, e, t, v) in per.items()
        ],
    )
    write_csv(
        out / "cost.csv",
        ["row", "runs", "episodes", "train_s", "eval_s"],
        [[n, *vals] for n, vals in per.items()],
    )
    k, e, t, v = per["All"]
    return {"runs": k, "episodes": e, "train_s": t, "eval_s": v}
