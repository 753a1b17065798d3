"""The files of ``scppl diagnose`` (:mod:`scppl.diagnose`): ``diagnose.json`` (the result
as it is) and ``diagnose.md`` (the recovery table in the style of the repository's other
result tables, the final events, one row per failure, the provenance)."""

from __future__ import annotations

import datetime
import json
import subprocess
from pathlib import Path
from typing import Any

from scppl.machine import cpu_model

DIAGNOSE_JSON = "diagnose.json"
DIAGNOSE_MD = "diagnose.md"


def provenance(command: str | None, workers: int, wall_time_s: float) -> dict[str, Any]:
    """The command, git commit, date (UTC), CPU, worker count and wall time of a run."""
    return {
        "command": command or "scppl.diagnose.diagnose (Python)",
        "git_commit": _git_commit(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu": cpu_model(),
        "workers": workers,
        "wall_time_s": round(wall_time_s, 1),
    }


def _git_commit() -> str:
    """The checkout's ``HEAD`` (``+dirty`` when tracked files differ), or ``unknown``."""
    out = []
    for args in (["rev-parse", "HEAD"], ["status", "--porcelain", "--untracked-files=no"]):
        try:
            run = subprocess.run(["git", *args], cwd=Path(__file__).parent, capture_output=True)
        except OSError:
            return "unknown"
        if run.returncode:
            return "unknown"
        out.append(run.stdout.decode().strip())
    return out[0] + ("+dirty" if out[1] else "")


def _cell(success: float | None, completion: float | None) -> str:
    return "–" if success is None else f"{success:.2f} ({completion:.2f})"


def _outcome(x: dict[str, Any]) -> str:
    mark = "*" if x["short"] else ""
    if x["success"]:
        return f"success{mark}"
    return f"{x['final_event']} {x['route_completion']:.2f}{mark}"


def markdown(result: dict[str, Any]) -> str:
    """``diagnose.md``: the recovery table per expert and ``k``, and one row per failure."""
    pol, ks, experts = result["policy"], result["ks"], result["experts"]
    name = result["agent"].get("run_dir") or result["agent"]["kind"]
    scale = ", ".join(result["route_scale"])
    events = ", ".join(f"{e} {n}" for e, n in pol["events"].items())
    head = ["Expert"] + [f"k = {k}" for k in ks]
    lines = [
        f"# Can the expert drive on from the policy's failures? `{name}`",
        "",
        f"The policy on {result['num_routes']} {result['route_set']} routes (`{scale}`):"
        f" success {pol['success']:.2f}, route completion {pol['route_completion']:.2f};"
        f" final events {events}. From each of its **{pol['failures']}** failures"
        " (rollover or stuck) the state k control steps before the failing step is restored"
        " and the expert drives on, with a fresh budget of the route's step limit.",
        "",
        "Success rate of the expert's drive (mean route completion in brackets), over the"
        " failures:",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for e in experts:
        cells = [_cell(s["success"], s["route_completion"]) for s in result["summary"][e].values()]
        lines.append("| " + " | ".join([e, *cells]) + " |")
    lines += ["", "Final events of the expert's drives:", ""]
    for e in experts:
        for k in ks:
            s = result["summary"][e][str(k)]
            ev = ", ".join(f"{n} {c}" for n, c in s["events"].items()) or "none"
            short = f" ({s['short']} short)" if s["short"] else ""
            lines.append(f"- {e}, k = {k}: {ev}{short}")
    failed = [r for r in result["routes"] if r["recoveries"]]
    if failed:
        cols = [f"{e} k={k}" for e in experts for k in ks]
        lines += [
            "",
            "Per failure: the policy's final event at its step (goalpoints reached), then"
            " each drive's final event and route completion (* short: the episode was"
            " shorter than k, so it restarted from the route's start):",
            "",
            "| Route | Policy | " + " | ".join(cols) + " |",
            "|" + "---|" * (len(cols) + 2),
        ]
        for r in failed:
            policy = f"{r['final_event']} @ {r['steps']} ({r['goalpoints_reached']}/"
            policy += f"{r['num_goalpoints']})"
            cells = [_outcome(x) for x in r["recoveries"]]
            lines.append("| " + " | ".join([r["route"], policy, *cells]) + " |")
    p = result["provenance"]
    lines += [
        "",
        f"Measured on {p['cpu']} with {p['workers']} worker(s) in {p['wall_time_s']:.0f} s,"
        f" {p['date']}, at commit {p['git_commit']}: `{p['command']}`.",
        "",
    ]
    return "\n".join(lines)


def write(out_dir: str | Path, result: dict[str, Any]) -> Path:
    """Write ``diagnose.json`` and ``diagnose.md`` into ``out_dir``; returns the markdown's
    path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / DIAGNOSE_JSON).write_text(json.dumps(result, indent=2) + "\n")
    (out / DIAGNOSE_MD).write_text(markdown(result))
    return out / DIAGNOSE_MD
