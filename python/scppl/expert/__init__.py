"""The privileged expert (docs/architecture.md): a slope/roughness/step cost map, A* (in Rust)
through every goalpoint, and terrain-aware pure pursuit.

>>> expert = Expert(env.unwrapped)        # or Expert.from_map(heights, cell_size, route)
>>> path = expert.plan()                  # (N, 3) on the terrain surface, cached
>>> action = expert.act(env.unwrapped.state())

``plan_route(heights, cell_size, start_xy, goalpoints)`` plans without an env (the
route sampler uses it to reject infeasible routes).
"""

from scppl.errors import PlanningError
from scppl.expert.costmap import CostMap, CostmapConfig, build_costmap
from scppl.expert.expert import Expert, ExpertConfig
from scppl.expert.planner import PlannedPath, PlannerConfig, plan_path, plan_route
from scppl.expert.pursuit import PursuitConfig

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
