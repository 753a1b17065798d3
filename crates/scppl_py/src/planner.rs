//! `plan_grid_path`: the expert's A* (the `planning` crate) over a numpy cost grid.

use numpy::{IntoPyArray, PyReadonlyArray2};
use planning::{plan_through, Cell, CostGrid};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use crate::errors::{plan_to_py, raise, Kind};

type PlanResult<'py> = (
    Bound<'py, numpy::PyArray2<i64>>,
    Bound<'py, numpy::PyArray1<i64>>,
    Bound<'py, numpy::PyArray1<f64>>,
);

pub(crate) fn to_cell(what: &str, (row, col): (i64, i64)) -> PyResult<Cell> {
    if row < 0 || col < 0 {
        return Err(raise(
            Kind::Config,
            format!("{what} cell ({row}, {col}) has a negative index"),
        ));
    }
    Ok((row as usize, col as usize))
}

/// Optimal 8-connected A* from `start` through every cell of `goals` in order.
///
/// Args:
///     costs: float32 array (rows, cols), `costs[row, col]` with row ↔ world y and
///         col ↔ world x; a traversal weight >= 0 per cell, `inf` = untraversable.
///         An edge between neighbours costs `step × (c_a + c_b) / 2`, step 1 or √2 cells.
///     start: `(row, col)` of the start cell.
///     goals: list of `(row, col)` goal cells, visited in order.
///
/// Returns:
///     `(cells, leg_ends, leg_costs)`: `cells` int64 (N, 2) of `(row, col)` from the start
///     to the last goal (shared cells between legs appear once); `leg_ends` int64 (M,)
///     the index in `cells` of each goal; `leg_costs` float64 (M,) each leg's cost in
///     cost × cells.
///
/// Raises:
///     ConfigError: bad grid (shape, NaN or negative cost), an index outside the grid or
///         no goals.
///     PlanningError: the start or a goal is untraversable or a goal is unreachable; its
///         `goal_index` attribute names the goal (`None` for the start).
#[pyfunction]
#[pyo3(signature = (costs, start, goals))]
pub fn plan_grid_path<'py>(
    py: Python<'py>,
    costs: PyReadonlyArray2<'py, f32>,
    start: (i64, i64),
    goals: Vec<(i64, i64)>,
) -> PyResult<PlanResult<'py>> {
    let view = costs.as_array();
    let (rows, cols) = view.dim();
    let data: Vec<f32> = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    let start = to_cell("start", start)?;
    let goals = goals
        .into_iter()
        .enumerate()
        .map(|(i, g)| to_cell(&format!("goal {i}"), g))
        .collect::<PyResult<Vec<_>>>()?;
    let result = py.detach(move || {
        let grid = CostGrid::new(&data, rows, cols)?;
        plan_through(&grid, start, &goals)
    });
    let legs = result.map_err(plan_to_py)?;
    let mut cells: Vec<i64> = Vec::new();
    let mut leg_ends = Vec::with_capacity(legs.len());
    let mut leg_costs = Vec::with_capacity(legs.len());
    for (k, (path, cost)) in legs.iter().enumerate() {
        let skip = usize::from(k > 0);
        for &(r, c) in &path[skip..] {
            cells.push(r as i64);
            cells.push(c as i64);
        }
        leg_ends.push((cells.len() / 2 - 1) as i64);
        leg_costs.push(*cost);
    }
    let n = cells.len() / 2;
    let cells = numpy::ndarray::Array2::from_shape_vec((n, 2), cells)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((
        cells.into_pyarray(py),
        leg_ends.into_pyarray(py),
        leg_costs.into_pyarray(py),
    ))
}
