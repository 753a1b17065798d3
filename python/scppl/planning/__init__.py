"""The planning layer, below both the environment and the expert: the slope/roughness/step
cost map of a heightfield, A* routes through goalpoints on it, and a cost-to-go field per
goalpoint (the searches themselves run in Rust, in the ``planning`` crate).

>>> costmap = build_costmap(heights, cell_size)
>>> planned = plan_route(heights, cell_size, start_xy, goalpoints)   # PlannedPath
>>> planned.path                                                     # (N, 3) on the surface
>>> ctg = cost_to_go(costmap, goalpoints[0], goal_index=0)           # CostToGo
>>> ctg.descent(xy)                                                  # (N, 2) towards it

A route that cannot be connected raises :class:`scppl.PlanningError` with ``goal_index``
naming the goalpoint (``None``: the start or the route as a whole). The route sampler
(:mod:`scppl.routes`) uses this layer to reject infeasible routes, and the expert
(:mod:`scppl.expert`) to plan the path it follows.
"""

from scppl.errors import PlanningError
from scppl.planning.costmap import CostMap, CostmapConfig, build_costmap
from scppl.planning.field import CostToGo, cost_to_go
from scppl.planning.planner import (
    PlannedPath,
    PlannerConfig,
    cached_costmap,
    plan_path,
    plan_route,
)

__all__ = [
    "CostMap",
    "CostToGo",
    "CostmapConfig",
    "PlannedPath",
    "PlannerConfig",
    "PlanningError",
    "build_costmap",
    "cached_costmap",
    "cost_to_go",
    "plan_path",
    "plan_route",
]
