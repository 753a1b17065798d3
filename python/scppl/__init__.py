"""scppl: State-Corrected Predictive Preference Learning on uneven terrain.

A Rust simulator of a Clearpath Jackal on procedural terrain (``scppl._native``) with a
gymnasium front (:class:`TerrainNavEnv`, registered as ``scppl/UnevenTerrain-v0``), an
automated expert (:class:`FieldExpert`, the default of :func:`make_expert`, and the
path-following :class:`Expert`), five interactive imitation learners and the study's
evaluation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from scppl import _native
from scppl.config import EnvConfig
from scppl.env import TerrainNavEnv
from scppl.errors import (
    ActionError,
    CheckpointError,
    ConfigError,
    PlanningError,
    ScpplError,
    SimulationError,
    TerrainError,
)
from scppl.types import RobotState, Route

__version__ = _native.__version__

ENV_ID = "scppl/UnevenTerrain-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="scppl.env:TerrainNavEnv")

_LAZY = {
    "Expert": ("scppl.expert", "Expert"),
    "ExpertConfig": ("scppl.expert", "ExpertConfig"),
    "FieldExpert": ("scppl.expert", "FieldExpert"),
    "make_expert": ("scppl.expert", "make_expert"),
    "VecTerrainNavEnv": ("scppl.vector", "VecTerrainNavEnv"),
    "load_policy": ("scppl.checkpoint", "load_policy"),
}


def __getattr__(name: str) -> Any:
    """Imports the heavier parts (expert, torch policies) on first use."""
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'scppl' has no attribute {name!r}")


__all__ = [
    "ENV_ID",
    "ActionError",
    "CheckpointError",
    "ConfigError",
    "EnvConfig",
    "Expert",
    "ExpertConfig",
    "FieldExpert",
    "PlanningError",
    "RobotState",
    "Route",
    "ScpplError",
    "SimulationError",
    "TerrainError",
    "TerrainNavEnv",
    "VecTerrainNavEnv",
    "__version__",
    "load_policy",
    "make_expert",
]
