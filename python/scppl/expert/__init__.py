"""The privileged expert (docs/architecture.md): a slope/roughness/step cost map, A* (in Rust)
through every goalpoint, and terrain-aware pure pursuit.

>>> expert = Expert(env.unwrapped)        # or Expert.from_map(heights, cell_size, route)
>>> path = expert.plan()                  # (N, 3) on the terrain surface, cached
>>> action = expert.act(env.unwrapped.state())

``make_expert(env)`` builds the default expert, the cost-to-go field expert
(:class:`FieldExpert`, same interface, ``ExpertConfig(kind="field")``);
``ExpertConfig(kind="path")`` gives :class:`Expert`, which plans once and pursues that path.

``plan_route(heights, cell_size, start_xy, goalpoints)`` plans without an env (the
route sampler uses it to reject infeasible routes).
"""

from scppl.errors import PlanningError
from scppl.expert.expert import DEFAULT_EXPERT, EXPERT_KINDS, Expert, ExpertConfig
from scppl.expert.field_expert import FieldConfig, FieldExpert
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


def make_expert(env: object, config: ExpertConfig | None = None) -> Expert:
    """The expert that ``config.kind`` names (default ``"field"``: :class:`FieldExpert`;
    ``"path"``: :class:`Expert`) on ``env`` (``None`` binds none; use ``from_map`` then)."""
    cfg = config or ExpertConfig()
    if cfg.kind == "path":
        return Expert(env, cfg)
    if cfg.kind == "field":
        return FieldExpert(env, cfg)
    raise ValueError(f"unknown expert kind {cfg.kind!r}: expected one of {EXPERT_KINDS}")


__all__ = [
    "CostMap",
    "CostmapConfig",
    "DEFAULT_EXPERT",
    "EXPERT_KINDS",
    "Expert",
    "ExpertConfig",
    "FieldConfig",
    "FieldExpert",
    "PlannedPath",
    "PlannerConfig",
    "PlanningError",
    "PursuitConfig",
    "build_costmap",
    "make_expert",
    "plan_path",
    "plan_route",
]
