//! The checked cost grid that both searches share (A*, `astar.rs`; the cost-to-go field,
//! `field.rs`), their move model and the planner's errors.
//!
//! The grid is row-major, `costs[row * cols + col]`, row ↔ world y and col ↔ world x
//! (docs/architecture.md). A cell's cost is a dimensionless traversal weight ≥ 0 per metre;
//! `f32::INFINITY` (or any non-finite value) marks it untraversable. Moving between
//! two neighbouring cells costs `step_length × (cost_a + cost_b) / 2`, with
//! `step_length` 1 for an edge neighbour and √2 for a diagonal one (in cells; scale
//! by the cell size for metres). A diagonal move between two traversable cells is
//! allowed only when both edge neighbours it passes between are traversable, so a path
//! never squeezes through the corner between two blocked cells.

/// A grid cell as `(row, col)`.
pub type Cell = (usize, usize);

/// Why a grid plan could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The grid is empty, has `u32::MAX` cells or more, or `costs.len() != rows * cols`.
    #[error("cost grid has {got} values, expected rows*cols = {rows}*{cols} (non-empty)")]
    BadGrid {
        /// Rows given.
        rows: usize,
        /// Columns given.
        cols: usize,
        /// Values given.
        got: usize,
    },
    /// A cost is negative or NaN (only non-negative costs or +inf are allowed).
    #[error("cost at row {row}, col {col} is {value}; costs must be >= 0 or +inf")]
    BadCost {
        /// Row of the bad value.
        row: usize,
        /// Column of the bad value.
        col: usize,
        /// The bad value.
        value: f32,
    },
    /// The start cell is outside the grid.
    #[error("start cell ({row}, {col}) is outside the {rows}x{cols} grid")]
    StartOutside {
        /// Row.
        row: usize,
        /// Column.
        col: usize,
        /// Grid rows.
        rows: usize,
        /// Grid columns.
        cols: usize,
    },
    /// The start cell is untraversable.
    #[error("start cell ({row}, {col}) is untraversable")]
    StartBlocked {
        /// Row.
        row: usize,
        /// Column.
        col: usize,
    },
    /// Goal number `index` is outside the grid.
    #[error("goal {index} at cell ({row}, {col}) is outside the {rows}x{cols} grid")]
    GoalOutside {
        /// Index of the goal in the list.
        index: usize,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
        /// Grid rows.
        rows: usize,
        /// Grid columns.
        cols: usize,
    },
    /// Goal number `index` lies on an untraversable cell.
    #[error("goal {index} at cell ({row}, {col}) is untraversable")]
    GoalBlocked {
        /// Index of the goal in the list.
        index: usize,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
    },
    /// No traversable path reaches goal number `index` from the previous goal (or start).
    #[error("goal {index} at cell ({row}, {col}) is unreachable from the previous point")]
    Unreachable {
        /// Index of the goal in the list.
        index: usize,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
    },
    /// No goals were given.
    #[error("at least one goal cell is required")]
    NoGoals,
    /// A traversable cell costs 0: a cost-to-go field over it would be flat there, and
    /// its descent could stall short of the goal (A* accepts zero costs; the field does not).
    #[error("cost at row {row}, col {col} is 0; a cost-to-go field needs every finite cost > 0")]
    ZeroCost {
        /// Row of the zero cost.
        row: usize,
        /// Column of the zero cost.
        col: usize,
    },
    /// The cost a field gives untraversable cells is not a finite number > 0.
    #[error("untraversable_cost is {value}; it must be finite and > 0")]
    BadUntraversableCost {
        /// The value given.
        value: f64,
    },
    /// A field to descend does not match its grid: `values.len() != rows * cols`.
    #[error("field has {got} values, expected rows*cols = {rows}*{cols} as its cost grid")]
    BadField {
        /// Grid rows.
        rows: usize,
        /// Grid columns.
        cols: usize,
        /// Values given.
        got: usize,
    },
}

/// A checked, row-major cost grid borrowed from the caller.
#[derive(Debug, Clone, Copy)]
pub struct CostGrid<'a> {
    pub(crate) costs: &'a [f32],
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    pub(crate) min_cost: f64,
}

/// Grids hold fewer cells than this, so a cell index fits a `u32` with `u32::MAX` spare.
const MAX_CELLS: usize = u32::MAX as usize;

impl<'a> CostGrid<'a> {
    /// Checks the grid: `rows * cols` values (fewer than `u32::MAX`), each `>= 0` or +inf.
    pub fn new(costs: &'a [f32], rows: usize, cols: usize) -> Result<Self, PlanError> {
        let cells = rows.checked_mul(cols);
        if rows == 0 || cols == 0 || cells != Some(costs.len()) || costs.len() >= MAX_CELLS {
            return Err(PlanError::BadGrid {
                rows,
                cols,
                got: costs.len(),
            });
        }
        let mut min_cost = f64::INFINITY;
        for (i, &c) in costs.iter().enumerate() {
            if c.is_nan() || c < 0.0 {
                return Err(PlanError::BadCost {
                    row: i / cols,
                    col: i % cols,
                    value: c,
                });
            }
            if c.is_finite() {
                min_cost = min_cost.min(c as f64);
            }
        }
        Ok(Self {
            costs,
            rows,
            cols,
            min_cost,
        })
    }

    /// Grid rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Grid columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Cost of a cell, `None` when untraversable.
    pub fn cost(&self, (row, col): Cell) -> Option<f64> {
        let c = self.costs[row * self.cols + col];
        c.is_finite().then_some(c as f64)
    }

    pub(crate) fn inside(&self, (row, col): Cell) -> bool {
        row < self.rows && col < self.cols
    }
}

/// Octile distance between two cells, in cells.
pub fn octile(a: Cell, b: Cell) -> f64 {
    let dr = a.0.abs_diff(b.0) as f64;
    let dc = a.1.abs_diff(b.1) as f64;
    let (lo, hi) = if dr < dc { (dr, dc) } else { (dc, dr) };
    hi + (std::f64::consts::SQRT_2 - 1.0) * lo
}

/// The 8 neighbour offsets `(d_row, d_col)`: the 4 edge neighbours, then the 4 diagonals.
pub(crate) const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (-1, 1),
    (1, -1),
    (1, 1),
];
