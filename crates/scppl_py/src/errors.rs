//! The one place where Rust errors and panics become Python exceptions: the simulator's
//! (`SimError`), the batch's (`BatchError`), the planner's (`PlanError`) and pursuit's
//! (`PursuitError`).
//!
//! The exception classes live in `scppl.errors` (so they can also derive from
//! `ValueError`/`RuntimeError`); they are looked up once and cached.

use planning::{PlanError, PursuitError};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;
use terrain_sim::SimError;
use vec_sim::{panic_message, BatchError};

/// The Python exception classes of `scppl.errors` that the core raises.
#[derive(Clone, Copy)]
pub enum Kind {
    /// `ConfigError`
    Config,
    /// `TerrainError`
    Terrain,
    /// `ActionError`
    Action,
    /// `SimulationError`
    Simulation,
    /// `PlanningError`
    Planning,
}

impl Kind {
    fn class_name(self) -> &'static str {
        match self {
            Kind::Config => "ConfigError",
            Kind::Terrain => "TerrainError",
            Kind::Action => "ActionError",
            Kind::Simulation => "SimulationError",
            Kind::Planning => "PlanningError",
        }
    }
}

/// Builds a `scppl.errors` exception of the given kind.
pub fn raise(kind: Kind, message: impl Into<String>) -> PyErr {
    static CLASSES: [PyOnceLock<Py<PyType>>; 5] = [const { PyOnceLock::new() }; 5];
    let message = message.into();
    Python::attach(|py| {
        let class = CLASSES[kind as usize].get_or_try_init(py, || {
            py.import("scppl.errors")?
                .getattr(kind.class_name())?
                .cast_into::<PyType>()
                .map(Bound::unbind)
                .map_err(PyErr::from)
        });
        match class {
            Ok(class) => PyErr::from_type(class.bind(py).clone(), message),
            Err(_) => PyRuntimeError::new_err(message),
        }
    })
}

/// Maps a simulator error onto the exception hierarchy.
pub fn to_py(err: SimError) -> PyErr {
    raise(sim_kind(&err), err.to_string())
}

fn sim_kind(err: &SimError) -> Kind {
    match err {
        SimError::Heightfield(_) | SimError::OffTerrain { .. } => Kind::Terrain,
        SimError::Config { .. } => Kind::Config,
        SimError::NonFiniteAction { .. } => Kind::Action,
        SimError::Diverged(_) => Kind::Simulation,
    }
}

/// Maps a batch error: a simulator error inside keeps its kind (an action's is an
/// `ActionError`), a bad index or setting is a `ConfigError`, a wrong number of
/// actions an `ActionError`, and a panicked job a `SimulationError`.
pub fn batch_to_py(err: BatchError) -> PyErr {
    let kind = match &err {
        BatchError::Config { .. } | BatchError::Index { .. } | BatchError::Unset(_) => Kind::Config,
        BatchError::ActionCount { .. } => Kind::Action,
        BatchError::Panicked(_) => Kind::Simulation,
        other => other.sim_error().map_or(Kind::Simulation, sim_kind),
    };
    raise(kind, err.to_string())
}

/// An error of the Rust core that the binding maps onto `scppl.errors`.
pub trait CoreError {
    /// The Python exception.
    fn into_py(self) -> PyErr;
}

impl CoreError for SimError {
    fn into_py(self) -> PyErr {
        to_py(self)
    }
}

impl CoreError for BatchError {
    fn into_py(self) -> PyErr {
        batch_to_py(self)
    }
}

/// A bad pursuit track or config is a `ConfigError`.
impl CoreError for PursuitError {
    fn into_py(self) -> PyErr {
        raise(Kind::Config, self.to_string())
    }
}

/// Maps a planner error: a bad grid or cell is a `ConfigError`; a blocked start or goal or
/// an unreachable goal is a `PlanningError` whose `goal_index` attribute names the goal
/// (`None` for the start), so Python never parses the message.
pub fn plan_to_py(err: PlanError) -> PyErr {
    let goal_index = match &err {
        PlanError::GoalBlocked { index, .. } | PlanError::Unreachable { index, .. } => Some(*index),
        _ => None,
    };
    let kind = match err {
        PlanError::StartBlocked { .. }
        | PlanError::GoalBlocked { .. }
        | PlanError::Unreachable { .. } => Kind::Planning,
        _ => Kind::Config,
    };
    let e = raise(kind, err.to_string());
    if matches!(kind, Kind::Planning) {
        Python::attach(|py| {
            // Setting an attribute on a fresh exception instance cannot fail in practice;
            // if it did, the message still names the goal.
            let _ = e.value(py).setattr("goal_index", goal_index);
        });
    }
    e
}

/// Runs `f`, turning a core error into its exception and a panic into
/// `SimulationError`: no Rust panic ever unwinds into Python.
pub fn guard<T, E: CoreError>(f: impl FnOnce() -> Result<T, E>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(e.into_py()),
        Err(panic) => Err(raise(
            Kind::Simulation,
            format!(
                "internal error in the simulator core: {}",
                panic_message(panic.as_ref())
            ),
        )),
    }
}
