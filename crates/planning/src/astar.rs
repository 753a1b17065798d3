//! Grid path planning for the expert: 8-connected A* over a cost grid.
//!
//! The grid and its move model are in `grid.rs`: row-major `costs[row * cols + col]`,
//! row ↔ world y and col ↔ world x; `f32::INFINITY` marks an untraversable cell, which A*
//! never enters; a move costs `step_length × (cost_a + cost_b) / 2` (step 1 or √2 cells),
//! and a diagonal move needs both edge neighbours it passes between to be traversable.
//!
//! The heuristic is the octile distance times the smallest finite cell cost on the
//! grid: a lower bound on any remaining path cost, so A* returns an optimal path.
//! Ties in `f` break towards larger `g` (deeper nodes) and then by cell index, so the
//! result is deterministic.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::grid::{octile, Cell, CostGrid, PlanError, NEIGHBOURS};

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    g: f64,
    idx: usize,
}

impl Eq for Open {}

impl Ord for Open {
    // BinaryHeap is a max-heap: the "greatest" entry is the one with the smallest f,
    // then the largest g, then the smallest index.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| self.g.total_cmp(&other.g))
            .then_with(|| other.idx.cmp(&self.idx))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Reusable A* buffers, so a multi-goal plan allocates once.
struct Search {
    g: Vec<f64>,
    parent: Vec<u32>,
    closed: Vec<bool>,
    touched: Vec<usize>,
    heap: BinaryHeap<Open>,
}

const NO_PARENT: u32 = u32::MAX;

impl Search {
    fn new(n: usize) -> Self {
        Self {
            g: vec![f64::INFINITY; n],
            parent: vec![NO_PARENT; n],
            closed: vec![false; n],
            touched: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    fn reset(&mut self) {
        for &i in &self.touched {
            self.g[i] = f64::INFINITY;
            self.parent[i] = NO_PARENT;
            self.closed[i] = false;
        }
        self.touched.clear();
        self.heap.clear();
    }

    /// Optimal path from `start` to `goal` (both traversable), or `None`.
    fn run(&mut self, grid: &CostGrid<'_>, start: Cell, goal: Cell) -> Option<(Vec<Cell>, f64)> {
        self.reset();
        let cols = grid.cols;
        let h = |c: Cell| octile(c, goal) * grid.min_cost;
        let s = start.0 * cols + start.1;
        let t = goal.0 * cols + goal.1;
        self.g[s] = 0.0;
        self.touched.push(s);
        self.heap.push(Open {
            f: h(start),
            g: 0.0,
            idx: s,
        });
        while let Some(Open { g, idx, .. }) = self.heap.pop() {
            if self.closed[idx] || g > self.g[idx] {
                continue;
            }
            if idx == t {
                return Some((self.trace(t, cols), g));
            }
            self.closed[idx] = true;
            let cell = (idx / cols, idx % cols);
            let here = grid.cost(cell).unwrap_or(f64::INFINITY);
            for (k, &(dr, dc)) in NEIGHBOURS.iter().enumerate() {
                let (Some(r), Some(c)) =
                    (cell.0.checked_add_signed(dr), cell.1.checked_add_signed(dc))
                else {
                    continue;
                };
                let next = (r, c);
                if !grid.inside(next) {
                    continue;
                }
                let Some(there) = grid.cost(next) else {
                    continue;
                };
                let diagonal = k >= 4;
                if diagonal
                    && (grid.cost((r, cell.1)).is_none() || grid.cost((cell.0, c)).is_none())
                {
                    continue;
                }
                let ni = r * cols + c;
                if self.closed[ni] {
                    continue;
                }
                let len = if diagonal {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                let ng = g + len * 0.5 * (here + there);
                if ng < self.g[ni] {
                    if self.g[ni].is_infinite() {
                        self.touched.push(ni);
                    }
                    self.g[ni] = ng;
                    self.parent[ni] = idx as u32;
                    self.heap.push(Open {
                        f: ng + h(next),
                        g: ng,
                        idx: ni,
                    });
                }
            }
        }
        None
    }

    fn trace(&self, goal: usize, cols: usize) -> Vec<Cell> {
        let mut path = vec![(goal / cols, goal % cols)];
        let mut i = goal;
        while self.parent[i] != NO_PARENT {
            i = self.parent[i] as usize;
            path.push((i / cols, i % cols));
        }
        path.reverse();
        path
    }
}

/// An optimal 8-connected path from `start` to `goal`, both ends included, and its
/// cost (in cost × cells). See the module docs for the cost model.
pub fn astar(grid: &CostGrid<'_>, start: Cell, goal: Cell) -> Result<(Vec<Cell>, f64), PlanError> {
    let mut legs = plan_through(grid, start, &[goal])?;
    legs.pop().ok_or(PlanError::NoGoals)
}

/// Plans from `start` through every cell of `goals` in order: one optimal leg per
/// goal, each leg starting at the previous goal (or `start`) and including both
/// ends. Fails on the first goal that is outside, blocked or unreachable.
pub fn plan_through(
    grid: &CostGrid<'_>,
    start: Cell,
    goals: &[Cell],
) -> Result<Vec<(Vec<Cell>, f64)>, PlanError> {
    let (rows, cols) = (grid.rows, grid.cols);
    if goals.is_empty() {
        return Err(PlanError::NoGoals);
    }
    if !grid.inside(start) {
        return Err(PlanError::StartOutside {
            row: start.0,
            col: start.1,
            rows,
            cols,
        });
    }
    if grid.cost(start).is_none() {
        return Err(PlanError::StartBlocked {
            row: start.0,
            col: start.1,
        });
    }
    for (index, &(row, col)) in goals.iter().enumerate() {
        if !grid.inside((row, col)) {
            return Err(PlanError::GoalOutside {
                index,
                row,
                col,
                rows,
                cols,
            });
        }
        if grid.cost((row, col)).is_none() {
            return Err(PlanError::GoalBlocked { index, row, col });
        }
    }
    let mut search = Search::new(rows * cols);
    let mut legs = Vec::with_capacity(goals.len());
    let mut from = start;
    for (index, &goal) in goals.iter().enumerate() {
        let leg = search.run(grid, from, goal).ok_or(PlanError::Unreachable {
            index,
            row: goal.0,
            col: goal.1,
        })?;
        legs.push(leg);
        from = goal;
    }
    Ok(legs)
}

#[cfg(test)]
mod tests {
    use super::*;

    const INF: f32 = f32::INFINITY;

    /// Plain Dijkstra over the same move model, for optimality checks.
    fn dijkstra(grid: &CostGrid<'_>, start: Cell, goal: Cell) -> Option<f64> {
        let n = grid.rows * grid.cols;
        let mut dist = vec![f64::INFINITY; n];
        let mut done = vec![false; n];
        dist[start.0 * grid.cols + start.1] = 0.0;
        loop {
            let mut best = None;
            for i in 0..n {
                if !done[i] && dist[i].is_finite() && best.is_none_or(|b: usize| dist[i] < dist[b])
                {
                    best = Some(i);
                }
            }
            let u = best?;
            done[u] = true;
            let cell = (u / grid.cols, u % grid.cols);
            if cell == goal {
                return Some(dist[u]);
            }
            for (k, &(dr, dc)) in NEIGHBOURS.iter().enumerate() {
                let r = cell.0 as isize + dr;
                let c = cell.1 as isize + dc;
                if r < 0 || c < 0 || r >= grid.rows as isize || c >= grid.cols as isize {
                    continue;
                }
                let (r, c) = (r as usize, c as usize);
                let Some(there) = grid.cost((r, c)) else {
                    continue;
                };
                if k >= 4 && (grid.cost((r, cell.1)).is_none() || grid.cost((cell.0, c)).is_none())
                {
                    continue;
                }
                let len = if k >= 4 {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                let nd = dist[u] + len * 0.5 * (grid.cost(cell).unwrap() + there);
                let v = r * grid.cols + c;
                if nd < dist[v] {
                    dist[v] = nd;
                }
            }
        }
    }

    fn path_cost(grid: &CostGrid<'_>, path: &[Cell]) -> f64 {
        path.windows(2)
            .map(|w| {
                let diag = w[0].0 != w[1].0 && w[0].1 != w[1].1;
                let len = if diag { std::f64::consts::SQRT_2 } else { 1.0 };
                len * 0.5 * (grid.cost(w[0]).unwrap() + grid.cost(w[1]).unwrap())
            })
            .sum()
    }

    #[test]
    fn straight_line_on_uniform_grid() {
        let costs = vec![1.0; 5 * 7];
        let grid = CostGrid::new(&costs, 5, 7).unwrap();
        let (path, cost) = astar(&grid, (2, 0), (2, 6)).unwrap();
        assert_eq!(path, (0..7).map(|c| (2, c)).collect::<Vec<_>>());
        assert!((cost - 6.0).abs() < 1e-12);
    }

    #[test]
    fn hand_made_grid_is_optimal() {
        // A cheap detour around an expensive middle column.
        #[rustfmt::skip]
        let costs = vec![
            1.0, 1.0, 1.0, 1.0, 1.0,
            1.0, 9.0, 9.0, 9.0, 1.0,
            1.0, 9.0, INF, 9.0, 1.0,
            1.0, 9.0, 9.0, 9.0, 1.0,
            1.0, 1.0, 1.0, 1.0, 1.0,
        ];
        let grid = CostGrid::new(&costs, 5, 5).unwrap();
        let (path, cost) = astar(&grid, (2, 0), (2, 4)).unwrap();
        // Around the outer ring: 1 up, a diagonal, 2 across, a diagonal, 1 down.
        let expected = 2.0 * std::f64::consts::SQRT_2 + 4.0;
        assert!(
            (cost - expected).abs() < 1e-9,
            "cost {cost} vs {expected}, path {path:?}"
        );
        assert!((path_cost(&grid, &path) - cost).abs() < 1e-9);
        assert!(path.iter().all(|&c| grid.cost(c) == Some(1.0)));
    }

    #[test]
    fn matches_dijkstra_on_random_grids() {
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for trial in 0..40 {
            let (rows, cols) = (6 + trial % 5, 7 + trial % 4);
            let costs: Vec<f32> = (0..rows * cols)
                .map(|_| {
                    let u = rnd();
                    if u < 0.2 {
                        INF
                    } else {
                        (0.5 + 4.0 * rnd()) as f32
                    }
                })
                .collect();
            let mut costs = costs;
            costs[0] = 1.0;
            costs[rows * cols - 1] = 1.0;
            let grid = CostGrid::new(&costs, rows, cols).unwrap();
            let goal = (rows - 1, cols - 1);
            let truth = dijkstra(&grid, (0, 0), goal);
            match (astar(&grid, (0, 0), goal), truth) {
                (Ok((path, cost)), Some(best)) => {
                    assert!(
                        (cost - best).abs() < 1e-9,
                        "trial {trial}: {cost} vs {best}"
                    );
                    assert!((path_cost(&grid, &path) - cost).abs() < 1e-9);
                    assert_eq!(path.first(), Some(&(0, 0)));
                    assert_eq!(path.last(), Some(&goal));
                }
                (Err(PlanError::Unreachable { index: 0, .. }), None) => {}
                (got, want) => panic!("trial {trial}: got {got:?}, want {want:?}"),
            }
        }
    }

    #[test]
    fn no_corner_cutting_between_blocked_cells() {
        #[rustfmt::skip]
        let costs = vec![
            1.0, INF,
            INF, 1.0,
        ];
        let grid = CostGrid::new(&costs, 2, 2).unwrap();
        assert_eq!(
            astar(&grid, (0, 0), (1, 1)),
            Err(PlanError::Unreachable {
                index: 0,
                row: 1,
                col: 1
            })
        );
    }

    #[test]
    fn walled_off_goal_names_its_index() {
        #[rustfmt::skip]
        let costs = vec![
            1.0, 1.0, 1.0, 1.0, 1.0,
            1.0, 1.0, INF, INF, INF,
            1.0, 1.0, INF, 1.0, INF,
            1.0, 1.0, INF, INF, INF,
        ];
        let grid = CostGrid::new(&costs, 4, 5).unwrap();
        let err = plan_through(&grid, (0, 0), &[(3, 0), (2, 3)]).unwrap_err();
        assert_eq!(
            err,
            PlanError::Unreachable {
                index: 1,
                row: 2,
                col: 3
            }
        );
        assert!(err.to_string().contains("goal 1"));
    }

    #[test]
    fn multi_goal_legs_chain() {
        let costs = vec![1.0; 6 * 6];
        let grid = CostGrid::new(&costs, 6, 6).unwrap();
        let legs = plan_through(&grid, (0, 0), &[(0, 5), (5, 5), (5, 0)]).unwrap();
        assert_eq!(legs.len(), 3);
        assert_eq!(legs[0].0.first(), Some(&(0, 0)));
        for w in legs.windows(2) {
            assert_eq!(w[0].0.last(), w[1].0.first());
        }
        assert_eq!(legs[2].0.last(), Some(&(5, 0)));
    }

    #[test]
    fn rejects_bad_input() {
        assert!(matches!(
            CostGrid::new(&[1.0; 5], 2, 3),
            Err(PlanError::BadGrid { .. })
        ));
        assert!(matches!(
            CostGrid::new(&[1.0, f32::NAN, 1.0, 1.0], 2, 2),
            Err(PlanError::BadCost { row: 0, col: 1, .. })
        ));
        assert!(matches!(
            CostGrid::new(&[1.0, -1.0, 1.0, 1.0], 2, 2),
            Err(PlanError::BadCost { .. })
        ));
        let costs = [1.0, 1.0, INF, 1.0];
        let grid = CostGrid::new(&costs, 2, 2).unwrap();
        assert!(matches!(
            astar(&grid, (1, 0), (0, 0)),
            Err(PlanError::StartBlocked { .. })
        ));
        assert!(matches!(
            astar(&grid, (0, 0), (1, 0)),
            Err(PlanError::GoalBlocked { .. })
        ));
        assert!(matches!(
            astar(&grid, (0, 0), (2, 0)),
            Err(PlanError::GoalOutside { .. })
        ));
        assert!(matches!(
            astar(&grid, (5, 0), (0, 0)),
            Err(PlanError::StartOutside { .. })
        ));
        assert_eq!(plan_through(&grid, (0, 0), &[]), Err(PlanError::NoGoals));
    }

    #[test]
    fn start_equal_to_goal() {
        let costs = [1.0; 4];
        let grid = CostGrid::new(&costs, 2, 2).unwrap();
        assert_eq!(astar(&grid, (1, 1), (1, 1)).unwrap(), (vec![(1, 1)], 0.0));
    }
}
