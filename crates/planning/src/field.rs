//! A cost-to-go field per goal: Dijkstra from the goal over the whole grid, and the descent
//! that follows it from any cell.
//!
//! The field is A*'s move model (`grid.rs`: 8-connected, a move costs
//! `step × (c_a + c_b) / 2` with step 1 or √2 cells, no diagonal squeeze between two
//! traversable cells past an untraversable corner) with one change: an untraversable cell
//! is not a wall but costs [`FieldConfig::untraversable_cost`] per cell. Every cell of the
//! grid therefore gets a finite value, and from a cell on untraversable ground the field
//! leads out by the way that crosses the least of it. A move with an untraversable end is
//! never refused, diagonals included: it already pays for the ground it crosses.
//!
//! The default untraversable cost, [`DEFAULT_UNTRAVERSABLE_COST`] = 1e3 per cell, is about
//! 100× the dearest traversable cell of the expert's cost map (1 on flat open ground,
//! ≈ 9.5 at the limits of slope, roughness, step and clearance). Entering and leaving even
//! one untraversable cell costs at least that 1e3: as much as 1000 cells of flat open
//! ground, nearly twice the diagonal of a 401 × 401 map, and the map's obstacles, inflated
//! by 0.3 m at 0.25 m cells, are mostly 3 or more cells across. So the field's descent takes
//! A*'s path wherever A* finds one that costs less than crossing, and on untraversable
//! ground one cell fewer to cross outweighs a detour of up to 1e3. A larger value makes
//! both stricter (at 1e6 they are strict on any practical map, as `field_tests.rs` checks
//! against A*); the values stay far inside f64's range either way.
//!
//! Values are in cost × cells (scale by the cell size for cost × metres), `0` at the goal.
//! They are deterministic: a cell's value is the smallest `value(n) + edge(n, cell)` over its
//! lower neighbours, which does not depend on the order in which cells of equal value are
//! settled, and that order is itself fixed by the inputs (no hashing, no threads). The same
//! grid and goal give the same field bit for bit.
//!
//! On a 401 × 401 grid (100 m at 0.25 m) a field takes 32–45 ms on a 2.4 GHz AMD EPYC VM
//! core shared with other work (`cargo bench -p planning --bench field`).

use crate::grid::{Cell, CostGrid, PlanError, NEIGHBOURS};

/// The default cost per untraversable cell (see the module docs).
pub const DEFAULT_UNTRAVERSABLE_COST: f64 = 1e3;

/// Settings of [`cost_to_go`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldConfig {
    /// Cost per cell of untraversable ground (`inf` in the grid): finite and > 0, and far
    /// above every traversable cost, so that the field leaves such ground by the shortest
    /// way and keeps to traversable ground where a way round exists (module docs).
    pub untraversable_cost: f64,
}

impl Default for FieldConfig {
    fn default() -> Self {
        Self {
            untraversable_cost: DEFAULT_UNTRAVERSABLE_COST,
        }
    }
}

impl FieldConfig {
    fn check(&self) -> Result<(), PlanError> {
        let value = self.untraversable_cost;
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(PlanError::BadUntraversableCost { value })
        }
    }
}

/// The cost-to-go of every cell of a grid to one goal cell, with the grid it was made on.
#[derive(Debug, Clone)]
pub struct Field<'a> {
    grid: CostGrid<'a>,
    values: Vec<f64>,
    goal: Cell,
    config: FieldConfig,
}

impl<'a> Field<'a> {
    /// Row-major values, `values[row * cols + col]`, in cost × cells; `0` at the goal.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The values, taking them out of the field.
    pub fn into_values(self) -> Vec<f64> {
        self.values
    }

    /// Value of one cell (panics outside the grid).
    pub fn value(&self, (row, col): Cell) -> f64 {
        assert!(
            self.grid.inside((row, col)),
            "cell ({row}, {col}) outside the grid"
        );
        self.values[row * self.grid.cols + col]
    }

    /// The goal cell.
    pub fn goal(&self) -> Cell {
        self.goal
    }

    /// The grid the field was computed on.
    pub fn grid(&self) -> &CostGrid<'a> {
        &self.grid
    }

    /// The settings it was computed with.
    pub fn config(&self) -> &FieldConfig {
        &self.config
    }
}

/// The field's move model over one grid: each cell's cost (untraversable → the
/// configured finite cost) and which moves are allowed.
struct Moves<'g, 'a> {
    grid: &'g CostGrid<'a>,
    untraversable_cost: f64,
}

impl Moves<'_, '_> {
    fn traversable(&self, i: usize) -> bool {
        self.grid.costs[i].is_finite()
    }

    fn cost(&self, i: usize) -> f64 {
        let c = self.grid.costs[i];
        if c.is_finite() {
            c as f64
        } else {
            self.untraversable_cost
        }
    }

    /// Calls `f(neighbour index, step length)` for every allowed move out of cell `i`.
    #[inline]
    fn for_each(&self, i: usize, mut f: impl FnMut(usize, f64)) {
        let cols = self.grid.cols;
        let (row, col) = (i / cols, i % cols);
        let here = self.traversable(i);
        for (k, &(dr, dc)) in NEIGHBOURS.iter().enumerate() {
            let (Some(r), Some(c)) = (row.checked_add_signed(dr), col.checked_add_signed(dc))
            else {
                continue;
            };
            if r >= self.grid.rows || c >= cols {
                continue;
            }
            let j = r * cols + c;
            let diagonal = k >= 4;
            if diagonal
                && here
                && self.traversable(j)
                && !(self.traversable(r * cols + col) && self.traversable(row * cols + c))
            {
                continue;
            }
            f(
                j,
                if diagonal {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                },
            );
        }
    }

    /// The cost of the move between neighbours `i` and `j` with the given step length:
    /// the same expression both ways round (f64 addition commutes), so the descent
    /// reproduces the values Dijkstra summed.
    #[inline]
    fn edge(&self, i: usize, j: usize, step: f64) -> f64 {
        step * 0.5 * (self.cost(i) + self.cost(j))
    }
}

/// The cost-to-go field to `goal` over `grid` (see the module docs for the model).
///
/// Errors: [`PlanError::GoalOutside`] or [`PlanError::GoalBlocked`] (index 0) when the goal
/// is off the grid or untraversable, [`PlanError::ZeroCost`] for a traversable cost of 0,
/// and [`PlanError::BadUntraversableCost`] for a bad setting.
pub fn cost_to_go<'a>(
    grid: &CostGrid<'a>,
    goal: Cell,
    config: &FieldConfig,
) -> Result<Field<'a>, PlanError> {
    config.check()?;
    let (rows, cols) = (grid.rows, grid.cols);
    if !grid.inside(goal) {
        return Err(PlanError::GoalOutside {
            index: 0,
            row: goal.0,
            col: goal.1,
            rows,
            cols,
        });
    }
    if grid.cost(goal).is_none() {
        return Err(PlanError::GoalBlocked {
            index: 0,
            row: goal.0,
            col: goal.1,
        });
    }
    if let Some(i) = grid.costs.iter().position(|&c| c == 0.0) {
        return Err(PlanError::ZeroCost {
            row: i / cols,
            col: i % cols,
        });
    }
    if (rows + 2)
        .checked_mul(cols + 2)
        .is_none_or(|n| n > u32::MAX as usize)
    {
        // The padded copy of `dijkstra` indexes its cells with `u32`.
        return Err(PlanError::BadGrid {
            rows,
            cols,
            got: grid.costs.len(),
        });
    }
    let values = dijkstra(grid, goal, config.untraversable_cost);
    Ok(Field {
        grid: *grid,
        values,
        goal,
        config: *config,
    })
}

/// Dijkstra from `goal` over the field's model (the moves of [`Moves`]), on a copy of the
/// grid padded by one cell all round so that no neighbour needs a bounds check.
fn dijkstra(grid: &CostGrid<'_>, goal: Cell, untraversable_cost: f64) -> Vec<f64> {
    let (rows, cols) = (grid.rows, grid.cols);
    let w = cols + 2;
    let np = (rows + 2) * w;
    let mut cost = vec![0.0f64; np];
    let mut free = vec![false; np];
    // The padding counts as done: never relaxed, never popped.
    let mut done = vec![true; np];
    for r in 0..rows {
        for c in 0..cols {
            let p = (r + 1) * w + c + 1;
            let raw = grid.costs[r * cols + c];
            free[p] = raw.is_finite();
            cost[p] = if free[p] {
                raw as f64
            } else {
                untraversable_cost
            };
            done[p] = false;
        }
    }
    let wi = w as isize;
    // (offset, row step, col step, length), in the order of `NEIGHBOURS`.
    let steps: [(isize, isize, isize, f64); 8] = NEIGHBOURS.map(|(dr, dc)| {
        let len = if dr != 0 && dc != 0 {
            std::f64::consts::SQRT_2
        } else {
            1.0
        };
        (dr * wi + dc, dr, dc, len)
    });
    let mut values = vec![f64::INFINITY; np];
    let mut open = Open::new();
    let g = (goal.0 + 1) * w + goal.1 + 1;
    values[g] = 0.0;
    open.push(0.0, g);
    while let Some((here, i)) = open.pop() {
        if done[i] {
            continue;
        }
        done[i] = true;
        let (ci, fi) = (cost[i], free[i]);
        for &(off, dr, dc, len) in &steps {
            let j = i.wrapping_add_signed(off);
            if done[j] {
                continue;
            }
            if dr != 0
                && dc != 0
                && fi
                && free[j]
                && !(free[i.wrapping_add_signed(dr * wi)] && free[i.wrapping_add_signed(dc)])
            {
                continue;
            }
            let v = here + len * 0.5 * (ci + cost[j]);
            if v < values[j] {
                values[j] = v;
                open.push(v, j);
            }
        }
    }
    let mut out = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        let p = (r + 1) * w + 1;
        out.extend_from_slice(&values[p..p + cols]);
    }
    out
}

/// Dijkstra's open set: a radix heap over the bit patterns of the values. The values are
/// non-negative, so their f64 bits order as the numbers do, and Dijkstra only pushes values
/// at least the last one popped: the heap keeps 65 buckets by the highest bit in which a
/// key differs from that last key, pops exactly in value order (among equal values, the
/// last pushed first), and moves each entry down at most 64 buckets in all. A cell lowered
/// again is pushed again; the stale entry is skipped when popped.
struct Open {
    last: u64,
    buckets: [Vec<(u64, u32)>; 65],
}

impl Open {
    fn new() -> Self {
        Self {
            last: 0,
            buckets: std::array::from_fn(|_| Vec::new()),
        }
    }

    #[inline]
    fn bucket(&self, key: u64) -> usize {
        64 - (key ^ self.last).leading_zeros() as usize
    }

    #[inline]
    fn push(&mut self, value: f64, cell: usize) {
        let key = value.to_bits();
        debug_assert!(key >= self.last, "a monotone queue");
        let b = self.bucket(key);
        self.buckets[b].push((key, cell as u32));
    }

    /// The entry with the smallest value (among equals, the last pushed).
    fn pop(&mut self) -> Option<(f64, usize)> {
        if self.buckets[0].is_empty() {
            let b = (1..65).find(|&b| !self.buckets[b].is_empty())?;
            let moved = std::mem::take(&mut self.buckets[b]);
            self.last = moved.iter().map(|e| e.0).min()?;
            for &(key, cell) in &moved {
                let to = self.bucket(key);
                self.buckets[to].push((key, cell));
            }
            self.buckets[b] = moved;
            self.buckets[b].clear();
        }
        let (key, cell) = self.buckets[0].pop()?;
        Some((f64::from_bits(key), cell as usize))
    }
}

/// Relative tolerance within which two next moves of the descent count as equally good.
const TIE: f64 = 1e-9;

/// The descent of `field` from `start`: see [`descend_values`].
pub fn descend(field: &Field<'_>, start: Cell, max_steps: usize) -> Result<Vec<Cell>, PlanError> {
    descend_values(&field.grid, &field.values, &field.config, start, max_steps)
}

/// Follows a field from `start` towards its goal: at most `max_steps` moves, the cells
/// visited returned with `start` first.
///
/// `values` (row-major, one per cell of `grid`) must be the field [`cost_to_go`] made on
/// this grid with this `config`. Each move goes to the allowed neighbour `n` of the current
/// cell `a` with `value(n) < value(a)` that minimises `edge(a, n) + value(n)`: the first
/// move of an optimal path from `a`, which Dijkstra's values make equal to `value(a)`.
/// Moves within a relative `1e-9` of the best count as ties, broken towards the lower value
/// (on a flat grid: diagonals first, then straight), then the lower cell index. The value
/// falls strictly at every move, so the descent visits no cell twice; it ends where no
/// neighbour is lower, which on a field from [`cost_to_go`] is only its goal (reached
/// from anywhere in at most `rows * cols - 1` moves).
///
/// Errors: [`PlanError::BadField`] when `values` does not fit the grid,
/// [`PlanError::StartOutside`] for a start off the grid, and
/// [`PlanError::BadUntraversableCost`] for a bad setting.
pub fn descend_values(
    grid: &CostGrid<'_>,
    values: &[f64],
    config: &FieldConfig,
    start: Cell,
    max_steps: usize,
) -> Result<Vec<Cell>, PlanError> {
    config.check()?;
    let (rows, cols) = (grid.rows, grid.cols);
    if values.len() != rows * cols {
        return Err(PlanError::BadField {
            rows,
            cols,
            got: values.len(),
        });
    }
    if !grid.inside(start) {
        return Err(PlanError::StartOutside {
            row: start.0,
            col: start.1,
            rows,
            cols,
        });
    }
    let moves = Moves {
        grid,
        untraversable_cost: config.untraversable_cost,
    };
    let mut path = vec![start];
    let mut a = start.0 * cols + start.1;
    let mut candidates: Vec<(f64, f64, usize)> = Vec::with_capacity(8);
    for _ in 0..max_steps {
        let va = values[a];
        candidates.clear();
        moves.for_each(a, |j, step| {
            let vj = values[j];
            if vj < va {
                candidates.push((moves.edge(a, j, step) + vj, vj, j));
            }
        });
        let Some(best) = candidates.iter().map(|c| c.0).min_by(f64::total_cmp) else {
            break;
        };
        let within = best + TIE * best.abs().max(1.0);
        let next = candidates
            .iter()
            .filter(|c| c.0 <= within)
            .min_by(|x, y| x.1.total_cmp(&y.1).then(x.2.cmp(&y.2)))
            .map(|c| c.2);
        let Some(next) = next else { break };
        path.push((next / cols, next % cols));
        a = next;
    }
    Ok(path)
}

#[cfg(test)]
#[path = "field_tests.rs"]
mod tests;
