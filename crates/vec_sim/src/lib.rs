//! A batch of `terrain_sim` simulations stepped in one call across cores, for the
//! vector environment: [`VecSim`] steps and observes them with gymnasium's next-step
//! autoreset, writing every observation straight into batched buffers.
//!
//! One concept per file: the worker pool and its scheduler ([`run_all`], `pool.rs`),
//! keeping its workers awake between batches ([`KeepWarm`], `warm.rs`), one
//! simulation's share of a batched step (`job.rs`), one slot and its autoreset
//! (`slot.rs`), the batched outputs (`output.rs`), the batch itself (`vec_sim.rs`) and
//! its errors (`error.rs`). No pyo3: the binding (`scppl_py`) only converts.

mod error;
mod job;
mod output;
mod pool;
mod slot;
mod vec_sim;
mod warm;

pub use error::{BatchError, Result};
pub use output::{BatchInfo, BatchObservation};
pub use pool::{panic_message, run_all, Panicked};
pub use vec_sim::{VecSim, MAX_SIMS};
pub use warm::{KeepWarm, MAX_SPIN_US};
