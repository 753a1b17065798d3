//! Grid path planning for the expert, apart from the physics: an optimal, deterministic
//! 8-connected A* over a cost grid, and the route planner that chains it through a list of
//! goals. The binding (`scppl_py`) exposes [`plan_through`] to Python, where the cost map
//! is built (`scppl.planning`).
//!
//! Grid conventions: row-major `costs[row * cols + col]`, row ↔ world y, col ↔ world x
//! (docs/architecture.md).

mod astar;

pub use astar::{astar, octile, plan_through, Cell, CostGrid, PlanError};
