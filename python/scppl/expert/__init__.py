"""The privileged expert (docs/architecture.md): a slope/roughness/step cost map, A* (in Rust)
through every goalpoint, and terrain-aware pure pursuit.

>>> expert = Expert(env.unwrapped)        # or Expert.from_map(heights, cell_size, route)
>>> path = expert.plan()                  # (N, 3) on the terrain surface, cached
>>> action = expert.act(env.unwrapped.state())

``plan_route(heights, cell_size, start_xy, goalpoints)`` plans without an env (the
route sampler uses it to reject infeasible routes).
"""

from scppl.errors import PlanningError
from scppl.expert.expert import Expert, ExpertConfig
from scppl.expert.pursuit import PursuitConfig
from scppl.planning import (  # the planning layer, re-exported for the expert's users
    CostMap,
    CostmapConfig,
    PlannedPath,
    PlannerConfig,
    build_costmap,
    plan_path,
    plan_route,
)

__all__ = [
    "CostMap",
    "CostmapConfig",
    "Expert",
    "ExpertConfig",
    "PlannedPath",
    "PlannerConfig",
    "PlanningError",
    "PursuitConfig",
    "build_costmap",
    "plan_path",
    "plan_route",
]
