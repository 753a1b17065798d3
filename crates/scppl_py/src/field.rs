//! `cost_to_go_field` and `descend_field`: the cost-to-go field of the `planning` crate
//! (`field.rs` there) over a numpy cost grid.

use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use planning::{cost_to_go, descend_values, CostGrid, FieldConfig, DEFAULT_UNTRAVERSABLE_COST};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use crate::errors::{plan_to_py, raise, Kind};
use crate::planner::to_cell;

/// The cost-to-go field of every cell to `goal`: Dijkstra from the goal over A*'s move model,
/// with untraversable cells costing `untraversable_cost` each instead of being walls.
///
/// Args:
///     costs: float32 array (rows, cols), as for `plan_grid_path` (`inf` = untraversable);
///         every finite cost must be > 0.
///     goal: `(row, col)` of the goal cell, which must be traversable.
///     untraversable_cost: cost per untraversable cell, finite and > 0 (default 1e3).
///
/// Returns:
///     float64 array (rows, cols): each cell's cost to the goal in cost × cells, 0 at the
///     goal, finite everywhere; the same inputs give the same array bit for bit.
///
/// Raises:
///     ConfigError: a bad grid (shape, NaN, negative or zero cost), a goal outside the grid
///         or a bad `untraversable_cost`.
///     PlanningError: the goal is untraversable (`goal_index` 0).
#[pyfunction]
#[pyo3(signature = (costs, goal, untraversable_cost = DEFAULT_UNTRAVERSABLE_COST))]
pub fn cost_to_go_field<'py>(
    py: Python<'py>,
    costs: PyReadonlyArray2<'py, f32>,
    goal: (i64, i64),
    untraversable_cost: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let view = costs.as_array();
    let (rows, cols) = view.dim();
    let data: Vec<f32> = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    let goal = to_cell("goal", goal)?;
    let config = FieldConfig { untraversable_cost };
    let values = py
        .detach(move || {
            let grid = CostGrid::new(&data, rows, cols)?;
            cost_to_go(&grid, goal, &config).map(|f| f.into_values())
        })
        .map_err(plan_to_py)?;
    let values = numpy::ndarray::Array2::from_shape_vec((rows, cols), values)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(values.into_pyarray(py))
}

/// Follows a field of `cost_to_go_field` from `start` towards its goal, at most `max_steps`
/// moves: each to the neighbour that starts an optimal path under the field's model.
///
/// Args:
///     costs: the float32 (rows, cols) grid the field was made on.
///     field: the float64 (rows, cols) field.
///     start: `(row, col)` of the first cell.
///     max_steps: the most moves, >= 0 (`rows * cols` always reaches the goal).
///     untraversable_cost: the value the field was made with.
///
/// Returns:
///     int64 (N, 2), the `(row, col)` of the cells visited, `start` first; the value falls
///     at every move, and the last cell is the goal unless `max_steps` ran out first.
///
/// Raises:
///     ConfigError: a bad grid, a field of another shape, a start outside the grid, a
///         negative `max_steps` or a bad `untraversable_cost`.
///
/// The walk reads the arrays in place and keeps the GIL: it touches O(max_steps) cells,
/// and releasing the GIL would mean copying both arrays first.
#[pyfunction]
#[pyo3(signature = (costs, field, start, max_steps, untraversable_cost = DEFAULT_UNTRAVERSABLE_COST))]
pub fn descend_field<'py>(
    py: Python<'py>,
    costs: PyReadonlyArray2<'py, f32>,
    field: PyReadonlyArray2<'py, f64>,
    start: (i64, i64),
    max_steps: i64,
    untraversable_cost: f64,
) -> PyResult<Bound<'py, PyArray2<i64>>> {
    let (cview, fview) = (costs.as_array(), field.as_array());
    if cview.dim() != fview.dim() {
        return Err(raise(
            Kind::Config,
            format!(
                "field has shape {:?}, but costs has shape {:?}",
                fview.dim(),
                cview.dim()
            ),
        ));
    }
    let max_steps = usize::try_from(max_steps).map_err(|_| {
        raise(
            Kind::Config,
            format!("max_steps must be >= 0, got {max_steps}"),
        )
    })?;
    let start = to_cell("start", start)?;
    let (rows, cols) = cview.dim();
    let owned_costs: Vec<f32>;
    let costs = match cview.as_slice() {
        Some(s) => s,
        None => {
            owned_costs = cview.iter().copied().collect();
            &owned_costs
        }
    };
    let owned_values: Vec<f64>;
    let values = match fview.as_slice() {
        Some(s) => s,
        None => {
            owned_values = fview.iter().copied().collect();
            &owned_values
        }
    };
    let config = FieldConfig { untraversable_cost };
    let path = CostGrid::new(costs, rows, cols)
        .and_then(|grid| descend_values(&grid, values, &config, start, max_steps))
        .map_err(plan_to_py)?;
    let flat: Vec<i64> = path
        .iter()
        .flat_map(|&(r, c)| [r as i64, c as i64])
        .collect();
    let cells = numpy::ndarray::Array2::from_shape_vec((path.len(), 2), flat)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(cells.into_pyarray(py))
}
