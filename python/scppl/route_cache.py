"""A disk cache of generated ``blocked`` routes, so each is searched for once per machine.

A ``blocked`` route takes 0.3–40 s to find (legs are planned and driven blind in the
simulator while it is drawn), and every evaluation process would otherwise search for its
routes again. The route is a pure function of its inputs and of the generator's source,
so the key is a SHA-256 of both: editing ``routes.py``, ``blocking.py`` or ``walls.py``
starts a fresh cache. Entries are plain JSON (numbers only); loading one executes nothing,
and an unreadable entry is ignored and searched for again.

``SCPPL_CACHE_DIR`` sets the folder (default ``~/.cache/scppl``); ``SCPPL_ROUTE_CACHE=0``
turns the cache off.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from scppl.types import Route

_SOURCES = ("routes.py", "blocking.py", "walls.py", "route_cache.py")


def enabled() -> bool:
    """Whether the cache is on (``SCPPL_ROUTE_CACHE`` is not ``0``)."""
    return os.environ.get("SCPPL_ROUTE_CACHE", "1") != "0"


def folder() -> Path:
    """Where entries live: ``$SCPPL_CACHE_DIR/routes`` or ``~/.cache/scppl/routes``."""
    base = os.environ.get("SCPPL_CACHE_DIR") or Path.home() / ".cache" / "scppl"
    return Path(base) / "routes"


@functools.cache
def _source_digest() -> str:
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    return h.hexdigest()


def key(
    heights: np.ndarray,
    cell_size: float,
    route_seed: int,
    num_goalpoints: int | None,
    reach_radius: float,
    scale: str,
    walls: np.ndarray | None,
) -> str:
    """The entry name of a route: SHA-256 of every input and the generator's source."""
    h = hashlib.sha256(_source_digest().encode())
    h.update(np.ascontiguousarray(heights, np.float32).tobytes())
    h.update(
        repr(
            (float(cell_size), int(route_seed), num_goalpoints, float(reach_radius), scale)
        ).encode()
    )
    if walls is not None:
        h.update(np.ascontiguousarray(walls, np.float64).tobytes())
    return h.hexdigest()


def load(name: str) -> Route | None:
    """The cached route, or None (cache off, missing or unreadable)."""
    if not enabled():
        return None
    try:
        d: dict[str, Any] = json.loads((folder() / f"{name}.json").read_text())
        return Route(
            start_pose=tuple(float(v) for v in d["start_pose"]),
            goalpoints=np.asarray(d["goalpoints"], dtype=np.float64).reshape(-1, 2),
            reach_radius=float(d["reach_radius"]),
            meta={k: v for k, v in d["meta"].items() if isinstance(v, int | float | str)},
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def store(name: str, route: Route) -> None:
    """Writes the entry atomically; a read-only or full disk just skips caching."""
    if not enabled():
        return
    d = {
        "start_pose": [float(v) for v in route.start_pose],
        "goalpoints": np.asarray(route.goalpoints, np.float64).tolist(),
        "reach_radius": float(route.reach_radius),
        "meta": dict(route.meta),
    }
    try:
        folder().mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=folder(), delete=False, suffix=".tmp") as fh:
            json.dump(d, fh)
        os.replace(fh.name, folder() / f"{name}.json")
    except OSError:
        pass
