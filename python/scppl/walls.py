"""Rock walls of the perception benchmark: where they stand on a procedural terrain.

The ``"blocked"`` route preset (:data:`scppl.routes.ROUTE_SCALES`) lays
:data:`WALLS_PER_TERRAIN` walls over each procedural terrain and aims every leg of a route
across one of them. Where the walls stand is a pure function of the terrain seed and the
map size (drawn here, from their own stream, so the rest of the terrain is unchanged); the
Rust core shapes them (``crates/terrain_sim/src/walls.rs``: a 0.6 m flat top and 0.45 m
cosine flanks, faces steeper than 70°).
"""

from __future__ import annotations

import numpy as np

WALL_LENGTH_M = (6.0, 10.0)
"""Range of a wall's length (m)."""
WALL_HEIGHT_M = (0.9, 1.4)
"""Range of a wall's height above the ground beneath it (m): above the LiDAR's scan plane
(about 0.35 m) and far above what the Jackal climbs (its wheels are 0.098 m in radius)."""
WALL_MARGIN_M = 5.0
"""Wall centres keep this far inside the map edge (m)."""
WALL_JITTER = 0.2
"""A wall's centre moves up to this fraction of the grid pitch from its site."""
WALL_STREAM = 0x57A11
"""Mixed into the terrain seed, so the walls' draw is independent of the terrain's."""


def terrain_walls(seed: int, count: int, size: float) -> np.ndarray:
    """About ``count`` walls for the terrain of ``seed`` on a ``size``-metre square map.

    The walls stand on a jittered square grid of ``round(sqrt(count))²`` sites over the
    map (less :data:`WALL_MARGIN_M`), each at a random angle: spread evenly, so from any
    point a wall stands within a leg's length, with gaps between them to drive through.

    Returns:
        float64 ``(k², 5)``: ``(x0, y0, x1, y1, height)`` in metres, world frame (origin at
        the map centre), with ``k = round(sqrt(count))``.
    """
    rng = np.random.default_rng([int(seed), WALL_STREAM])
    k = int(round(np.sqrt(count)))
    lim = max(0.5 * size - WALL_MARGIN_M, 0.0)
    pitch = 2.0 * lim / max(k, 1)
    grid = -lim + pitch * (np.arange(k) + 0.5)
    gx, gy = np.meshgrid(grid, grid)
    centre = np.column_stack([gx.ravel(), gy.ravel()])
    centre += rng.uniform(-WALL_JITTER * pitch, WALL_JITTER * pitch, centre.shape)
    n = len(centre)
    angle = rng.uniform(0.0, np.pi, n)
    half = 0.5 * rng.uniform(*WALL_LENGTH_M, n)
    height = rng.uniform(*WALL_HEIGHT_M, n)
    d = half[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    return np.column_stack([centre - d, centre + d, height])


def as_tuples(walls: np.ndarray) -> list[tuple[float, float, float, float, float]]:
    """Walls as the list of 5-tuples ``scppl._native.Terrain.generate(walls=…)`` takes."""
    return [tuple(float(v) for v in w) for w in np.asarray(walls, np.float64)]  # type: ignore[misc]
