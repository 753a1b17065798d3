//! The one error type of a batch; the Python binding maps it in one place.

use terrain_sim::SimError;

use crate::pool::Panicked;

/// Everything that can go wrong in a batch of simulations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BatchError {
    /// A batch setting is outside its allowed range.
    #[error("{field} must be in [{lo}, {hi}], got {got}")]
    Config {
        /// Name of the setting.
        field: &'static str,
        /// Smallest allowed value.
        lo: u64,
        /// Largest allowed value.
        hi: u64,
        /// The value given.
        got: u64,
    },
    /// A simulation index past the end of the batch.
    #[error("index must be in [0, {n}), got {index}")]
    Index {
        /// The index given.
        index: usize,
        /// The batch size.
        n: usize,
    },
    /// A simulation used before it was set.
    #[error("index {0} has no simulation; call set({0}, ...) first")]
    Unset(usize),
    /// A batched step got a different number of actions than it has simulations.
    #[error("actions must have shape ({n}, 2), got {got} actions")]
    ActionCount {
        /// The batch size.
        n: usize,
        /// The number of actions given.
        got: usize,
    },
    /// An action of a batched step is not a valid action (nothing was stepped).
    #[error("actions[{index}]: {source}")]
    Action {
        /// Which action.
        index: usize,
        /// Why the core refused it.
        source: SimError,
    },
    /// One simulation of the batch failed.
    #[error("simulation {index}: {source}")]
    Sim {
        /// Which simulation.
        index: usize,
        /// Its error.
        source: SimError,
    },
    /// A simulator error not tied to one simulation (the batch's config).
    #[error(transparent)]
    Core(#[from] SimError),
    /// A job panicked; the batch's simulations are then in an unknown state.
    #[error(transparent)]
    Panicked(#[from] Panicked),
}

impl BatchError {
    /// The simulator error underneath, where there is one: the binding maps it by kind.
    pub fn sim_error(&self) -> Option<&SimError> {
        match self {
            BatchError::Action { source, .. } | BatchError::Sim { source, .. } => Some(source),
            BatchError::Core(source) => Some(source),
            _ => None,
        }
    }
}

/// Shorthand for results in this crate.
pub type Result<T> = std::result::Result<T, BatchError>;
