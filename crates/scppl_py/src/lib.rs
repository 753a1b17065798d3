//! `scppl._native`: the thin pyo3 layer over `terrain_sim`, `vec_sim` and `planning`. No
//! simulation logic lives here: each file converts one concept (one config object,
//! `config.rs`, crosses into both `Sim` and `VecSim`), and every Rust error or panic
//! becomes a Python exception in `errors.rs`.

use pyo3::prelude::*;

mod config;
mod convert;
mod errors;
mod field;
mod planner;
mod pursuit;
mod sim;
mod terrain;
mod vec_sim;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<terrain::PyTerrain>()?;
    m.add_class::<config::PySimConfig>()?;
    m.add_class::<sim::PySim>()?;
    m.add_class::<sim::PySimSnapshot>()?;
    m.add_class::<vec_sim::PyVecSim>()?;
    m.add_class::<pursuit::PyPursuitTrack>()?;
    m.add_function(wrap_pyfunction!(planner::plan_grid_path, m)?)?;
    m.add_function(wrap_pyfunction!(field::cost_to_go_field, m)?)?;
    m.add_function(wrap_pyfunction!(field::descend_field, m)?)?;
    m.add(
        "DEFAULT_UNTRAVERSABLE_COST",
        planning::DEFAULT_UNTRAVERSABLE_COST,
    )?;
    Ok(())
}
