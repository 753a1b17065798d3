"""The planning layer, below both the environment and the expert: the slope/roughness/step
cost map of a heightfield and A* routes through goalpoints on it (the search itself runs in
Rust, in the ``planning`` crate).

>>> costmap = build_costmap(heights, cell_size)
>>> planned = plan_route(heights, cell_size, start_xy, goalpoints)   # PlannedPath
>>> planned.path                                                     # (N, 3) on the surface

A route that cannot be connected raises :class:`scppl.PlanningError` with ``goal_index``
naming the goalpoint (``None``: the start or the route as a whole). The route sampler
(:mod:`scppl.routes`) uses this layer to reject infeasible routes, and the expert
(:mod:`scppl.expert`) to plan the path it follows.
"""

from scppl.errors import PlanningError
from scppl.planning.costmap import CostMap, CostmapConfig, build_costmap
from scppl.planning.planner import (
    PlannedPath,
    PlannerConfig,
    cached_costmap,
    plan_path,
    plan_route,
)

__all__ = [
    "CostMap",
    "CostmapConfig",
    "PlannedPath",
    "PlannerConfig",
    "PlanningError",
    "build_costmap",
    "cached_costmap",
    "plan_path",
    "plan_route",
]
