//! Grid path planning for the expert, apart from the physics: an optimal, deterministic
//! 8-connected A* over a cost grid and the route planner that chains it through a list of
//! goals (`astar.rs`), and a cost-to-go field per goal with its descent (`field.rs`), both
//! over the checked grid and move model of `grid.rs`; and the expert's terrain-aware pure
//! pursuit along a planned path (`pursuit.rs`, the bit-exact twin of
//! `scppl.expert.pursuit`). The binding (`scppl_py`) exposes [`plan_through`],
//! [`cost_to_go`], [`descend_values`] and [`pursuit_action`] to Python, where the cost map
//! is built (`scppl.planning`).
//!
//! Grid conventions: row-major `costs[row * cols + col]`, row ↔ world y, col ↔ world x
//! (docs/architecture.md).

mod astar;
mod field;
mod grid;
mod pursuit;

pub use astar::{astar, plan_through};
pub use field::{
    cost_to_go, descend, descend_values, Field, FieldConfig, DEFAULT_UNTRAVERSABLE_COST,
};
pub use grid::{octile, Cell, CostGrid, PlanError};
pub use pursuit::{
    interp, limit, pursuit_action, PursuitConfig, PursuitError, PursuitState, Track, TrackArrays,
};
