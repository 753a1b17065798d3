"""``scppl showcase``: the committed study's policies on a few held-out routes, and where to look.

``make run`` ends with it, so a newcomer sees real policies drive (not only the smoke-sized
ones it has just trained) and learns where the figures and recordings are. Each method's
first-seed policy of a committed study (``results/full`` by default, named in its
``results.json``) is evaluated on the first ``routes`` held-out routes into a scratch
directory; the committed files are never changed.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from scppl.errors import CheckpointError
from scppl.evaluate import evaluate_run
from scppl.heldout import EvalRoute, heldout_routes, long_heldout_routes

DEFAULT_RESULTS = Path("results/full")


def first_seed_runs(results: Path) -> dict[str, Path]:
    """``{method: run directory}`` of each method's first seed in ``results/results.json``."""
    path = results / "results.json"
    if not path.exists():
        raise CheckpointError(f"{path} not found: give --results a study's output directory")
    runs: dict[str, Path] = {}
    for label, row in json.loads(path.read_text())["runs"].items():
        method = label.rsplit("-s", 1)[0]
        if method not in runs and (results / row["dir"] / "policy.safetensors").exists():
            runs[method] = results / row["dir"]
    return runs


def table(rows: dict[str, dict], title: str) -> str:
    """A Markdown Table I of ``{method: eval summary}``."""
    lines = [f"**{title}**", "", "| Method | Success | Route completion | Mean CTE (m) |"]
    lines.append("|---|---|---|---|")
    for method, s in rows.items():
        lines.append(
            f"| {method} | {s['success']:.2f} | {s['route_completion']:.2f} | {s['mean_cte']:.2f} |"
        )
    return "\n".join(lines)


def study_routes(results: Path) -> list[EvalRoute]:
    """The held-out routes of the study in ``results`` at the scale it was run at
    (studies from before route scales existed are of long routes)."""
    setting = json.loads((results / "results.json").read_text()).get("setting", {})
    scale = setting.get("route_scale", "long")
    return long_heldout_routes() if scale == "long" else heldout_routes(scale=scale)


def showcase(results: Path = DEFAULT_RESULTS, routes: int = 2, workers: int = 2) -> str:
    """Evaluate the committed first-seed policies on ``routes`` held-out routes; the report."""
    runs = first_seed_runs(results)
    route_set = study_routes(results)[:routes]
    rows: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for method, run_dir in runs.items():
            out = Path(scratch) / method
            ev = evaluate_run(
                run_dir, routes=route_set, workers=workers, out_dir=out, progress=False, log=None
            )
            rows[method] = ev["summary"]
    report = [
        table(rows, f"Committed policies of {results} on {routes} held-out routes (seed 0)"),
        "",
        f"Full tables (every seed, all held-out routes): {results}/table1.md, table2.md",
        f"Figures: {results}/fig3_success.png fig4_cte.png fig5_jitter.png fig6_radar.png",
    ]
    recordings = sorted((results / "recordings").glob("*.rrd"))
    if recordings:
        report.append(f"Recordings: {results}/recordings/ ({len(recordings)} files)")
        report.append(f"Open one:   rerun {recordings[-1]}")
    return "\n".join(report)
