"""The scppl exception hierarchy. The Rust core's errors are mapped onto these
classes in one place (crates/scppl_py/src/errors.rs)."""


class ScpplError(Exception):
    """Base class of every error scppl raises on purpose."""


class ConfigError(ScpplError, ValueError):
    """A configuration value or argument is outside its allowed range."""


class TerrainError(ScpplError, ValueError):
    """A heightfield is malformed, or a point lies off the terrain."""


class ActionError(ScpplError, ValueError):
    """An action has the wrong shape or dtype, or is not finite."""


class SimulationError(ScpplError, RuntimeError):
    """The simulation could not go on (diverged physics, an internal panic)."""


class PlanningError(ScpplError, RuntimeError):
    """The planner cannot connect the route.

    Attributes:
        goal_index: the goalpoint that cannot be reached or stands on untraversable
            ground; ``None`` for the start or the route as a whole.
    """

    goal_index: int | None

    def __init__(self, *args: object, goal_index: int | None = None) -> None:
        super().__init__(*args)
        self.goal_index = goal_index


class CheckpointError(ScpplError, RuntimeError):
    """A checkpoint or run directory is missing, corrupt or unsafe to load."""


class EvaluationError(ScpplError, RuntimeError):
    """An evaluation episode failed in a worker process (it raised, or the pool broke)."""


__all__ = [
    "ActionError",
    "CheckpointError",
    "ConfigError",
    "EvaluationError",
    "PlanningError",
    "ScpplError",
    "SimulationError",
    "TerrainError",
]
