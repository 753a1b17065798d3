//! Hand-truth tests of the cost-to-go field and its descent (`field.rs`).

use super::*;
use crate::{astar, octile};
use std::f64::consts::SQRT_2;

const INF: f32 = f32::INFINITY;

fn field_of<'a>(grid: &CostGrid<'a>, goal: Cell) -> Field<'a> {
    cost_to_go(grid, goal, &FieldConfig::default()).unwrap()
}

/// The cost of a cell path under the field's model (untraversable cells at `u`).
fn path_cost(grid: &CostGrid<'_>, path: &[Cell], u: f64) -> f64 {
    let c = |cell: Cell| grid.cost(cell).unwrap_or(u);
    path.windows(2)
        .map(|w| {
            let diag = w[0].0 != w[1].0 && w[0].1 != w[1].1;
            let len = if diag { SQRT_2 } else { 1.0 };
            len * 0.5 * (c(w[0]) + c(w[1]))
        })
        .sum()
}

/// Every move goes to one of the 8 neighbours and lowers the value.
fn assert_falls(field: &Field<'_>, path: &[Cell]) {
    for w in path.windows(2) {
        assert!(w[0].0.abs_diff(w[1].0) <= 1 && w[0].1.abs_diff(w[1].1) <= 1);
        assert_ne!(w[0], w[1]);
        assert!(field.value(w[1]) < field.value(w[0]), "{path:?}");
    }
}

#[test]
fn flat_field_is_the_octile_distance() {
    let (rows, cols) = (9, 13);
    let costs = vec![1.0; rows * cols];
    let grid = CostGrid::new(&costs, rows, cols).unwrap();
    for goal in [(2, 9), (0, 0), (8, 12), (4, 6)] {
        let field = field_of(&grid, goal);
        assert_eq!(field.value(goal), 0.0);
        for r in 0..rows {
            for c in 0..cols {
                let want = octile((r, c), goal);
                let got = field.value((r, c));
                assert!(
                    (got - want).abs() < 1e-9,
                    "{goal:?} ({r}, {c}): {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn flat_descent_is_a_staircase_to_the_goal() {
    let (rows, cols) = (9, 13);
    let costs = vec![1.0; rows * cols];
    let grid = CostGrid::new(&costs, rows, cols).unwrap();
    let goal = (2, 9);
    let field = field_of(&grid, goal);
    for r in 0..rows {
        for c in 0..cols {
            let path = descend(&field, (r, c), rows * cols).unwrap();
            assert_eq!(path.first(), Some(&(r, c)));
            assert_eq!(path.last(), Some(&goal));
            // The fewest moves: the Chebyshev distance.
            assert_eq!(path.len() - 1, r.abs_diff(goal.0).max(c.abs_diff(goal.1)));
            for w in path.windows(2) {
                let drop = octile(w[0], goal) - octile(w[1], goal);
                let diag = w[0].0 != w[1].0 && w[0].1 != w[1].1;
                let want = if diag { SQRT_2 } else { 1.0 };
                assert!((drop - want).abs() < 1e-9, "({r}, {c}): {path:?}");
            }
        }
    }
    // Ties go to the larger drop: diagonals first, then straight.
    assert_eq!(
        descend(&field, (7, 2), 100).unwrap(),
        vec![
            (7, 2),
            (6, 3),
            (5, 4),
            (4, 5),
            (3, 6),
            (2, 7),
            (2, 8),
            (2, 9)
        ]
    );
}

/// An 11 × 15 grid of ones with a one-cell wall down column 7, open at `gaps`.
fn wall_grid(gaps: &[usize]) -> Vec<f32> {
    let (rows, cols) = (11, 15);
    let mut costs = vec![1.0; rows * cols];
    for r in 0..rows {
        if !gaps.contains(&r) {
            costs[r * cols + 7] = INF;
        }
    }
    costs
}

/// Hand truth: through a one-cell gap at row `g` of the wall in column 7, a path enters
/// and leaves the gap straight across (a diagonal would squeeze past a wall cell), so it
/// costs `octile(start, (g, 6)) + 2 + octile((g, 8), goal)`.
fn via_gap(start: Cell, g: usize, goal: Cell) -> f64 {
    octile(start, (g, 6)) + 2.0 + octile((g, 8), goal)
}

#[test]
fn descent_goes_through_the_gap_in_a_wall() {
    let costs = wall_grid(&[2]);
    let grid = CostGrid::new(&costs, 11, 15).unwrap();
    let (start, goal) = ((5, 2), (5, 12));
    let field = field_of(&grid, goal);
    // octile((5,2),(2,6)) = 4 + 3(√2−1) on each side, + 2 through the gap: 4 + 6√2.
    let want = 4.0 + 6.0 * SQRT_2;
    assert!((via_gap(start, 2, goal) - want).abs() < 1e-12);
    assert!(
        (field.value(start) - want).abs() < 1e-9,
        "{}",
        field.value(start)
    );
    let path = descend(&field, start, 1000).unwrap();
    assert_eq!(path.last(), Some(&goal));
    assert_falls(&field, &path);
    for cell in [(2, 6), (2, 7), (2, 8)] {
        assert!(path.contains(&cell), "{path:?}");
    }
    assert!(path.iter().all(|&c| grid.cost(c).is_some()));
    assert!((path_cost(&grid, &path, 1e3) - want).abs() < 1e-9);
}

#[test]
fn descent_takes_the_gap_on_the_shorter_side() {
    // Gaps at rows 2 and 9 of an 11-row wall: off-centre, so each start has a nearer one.
    let costs = wall_grid(&[2, 9]);
    let grid = CostGrid::new(&costs, 11, 15).unwrap();
    let goal = (4, 12);
    let field = field_of(&grid, goal);
    // From (4, 2): via row 2, 2·(2 + 2√2) + 2 = 6 + 4√2 ≈ 11.66; via row 9,
    // (5 + 4(√2−1)) + 2 + (5 + 4(√2−1)) = 4 + 8√2 ≈ 15.31.
    // From (9, 1): via row 9 straight along it, 5 + 2 + octile((9, 8), (4, 12)) =
    // 7 + (5 + 4(√2−1)) = 8 + 4√2 ≈ 13.66; via row 2, octile((9, 1), (2, 6)) =
    // 7 + 5(√2−1) = 2 + 5√2, + 2 + (2 + 2√2) = 6 + 7√2 ≈ 15.90.
    let cases = [
        ((4, 2), 2, 6.0 + 4.0 * SQRT_2, 4.0 + 8.0 * SQRT_2),
        ((9, 1), 9, 8.0 + 4.0 * SQRT_2, 6.0 + 7.0 * SQRT_2),
    ];
    for (start, gap, short, long) in cases {
        let other = if gap == 2 { 9 } else { 2 };
        assert!((via_gap(start, gap, goal) - short).abs() < 1e-12);
        assert!((via_gap(start, other, goal) - long).abs() < 1e-12);
        assert!((field.value(start) - short).abs() < 1e-9);
        let path = descend(&field, start, 1000).unwrap();
        assert!(
            path.contains(&(gap, 7)) && !path.contains(&(other, 7)),
            "{path:?}"
        );
        assert!((path_cost(&grid, &path, 1e3) - short).abs() < 1e-9);
    }
}

/// A 10 × 12 map, costs 1 and 2 in stripes, with a solid untraversable block at rows
/// 2..=6, cols 3..=7 (and the goal beyond it).
const BLOCK: (usize, usize, usize, usize) = (2, 6, 3, 7);

fn block_grid() -> Vec<f32> {
    let (rows, cols) = (10, 12);
    let (r0, r1, c0, c1) = BLOCK;
    (0..rows * cols)
        .map(|i| {
            let (r, c) = (i / cols, i % cols);
            if (r0..=r1).contains(&r) && (c0..=c1).contains(&c) {
                INF
            } else if c % 3 == 0 {
                2.0
            } else {
                1.0
            }
        })
        .collect()
}

#[test]
fn descent_reaches_the_goal_from_every_cell_and_leaves_blocked_ground_the_shortest_way() {
    let (rows, cols) = (10, 12);
    let costs = block_grid();
    let grid = CostGrid::new(&costs, rows, cols).unwrap();
    let goal = (4, 10);
    let field = field_of(&grid, goal);
    let (r0, r1, c0, c1) = BLOCK;
    for r in 0..rows {
        for c in 0..cols {
            let path = descend(&field, (r, c), rows * cols).unwrap();
            assert_eq!(path.last(), Some(&goal), "from ({r}, {c}): {path:?}");
            assert_falls(&field, &path);
            let blocked = path.iter().filter(|&&p| grid.cost(p).is_none()).count();
            if grid.cost((r, c)).is_some() {
                assert_eq!(blocked, 0, "from ({r}, {c}): {path:?}");
            } else {
                // The fewest blocked cells to leave by: straight out through the nearest
                // side of the block, the start included.
                let depth = 1 + (r - r0).min(r1 - r).min(c - c0).min(c1 - c);
                assert_eq!(blocked, depth, "from ({r}, {c}): {path:?}");
                assert!(path[..depth].iter().all(|&p| grid.cost(p).is_none()));
            }
            assert!((path_cost(&grid, &path, 1e3) - field.value((r, c))).abs() < 1e-9);
        }
    }
}

#[test]
fn cells_reachable_only_through_blocked_ground_get_finite_values() {
    // A ring of untraversable cells two thick around a traversable 2 × 2 pocket.
    let (rows, cols) = (10, 10);
    let mut costs = vec![1.0f32; rows * cols];
    for r in 2..8 {
        for c in 2..8 {
            if !((4..6).contains(&r) && (4..6).contains(&c)) {
                costs[r * cols + c] = INF;
            }
        }
    }
    let grid = CostGrid::new(&costs, rows, cols).unwrap();
    let goal = (0, 7);
    let field = field_of(&grid, goal);
    assert!(field.values().iter().all(|v| v.is_finite()));
    assert!(astar(&grid, (4, 4), goal).is_err());
    for r in 0..rows {
        for c in 0..cols {
            let path = descend(&field, (r, c), rows * cols).unwrap();
            assert_eq!(path.last(), Some(&goal), "from ({r}, {c})");
            assert_falls(&field, &path);
        }
    }
    // Out of the pocket straight up through the ring, two cells: a diagonal through
    // blocked ground costs √2 per cell, and the way out to the right ends farther from
    // the goal. 0.5(1 + U) + U + 0.5(U + 1) = 2U + 1, then octile((1, 5), (0, 7)) = 1 + √2.
    let path = descend(&field, (4, 5), 100).unwrap();
    let ring: Vec<Cell> = path
        .iter()
        .copied()
        .filter(|&p| grid.cost(p).is_none())
        .collect();
    assert_eq!(ring, vec![(3, 5), (2, 5)], "{path:?}");
    assert_eq!(path[..4], [(4, 5), (3, 5), (2, 5), (1, 5)]);
    let u = 1e3;
    let want = 2.0 * u + 2.0 + SQRT_2;
    assert!(
        (field.value((4, 5)) - want).abs() < 1e-9,
        "{}",
        field.value((4, 5))
    );
}

#[test]
fn no_squeeze_between_blocked_corners() {
    // A* finds no path here; the field crosses one blocked cell: 0.5(1+U) twice.
    #[rustfmt::skip]
    let costs = [
        1.0, INF,
        INF, 1.0,
    ];
    let grid = CostGrid::new(&costs, 2, 2).unwrap();
    let field = field_of(&grid, (1, 1));
    assert_eq!(field.value((0, 0)), 1.0 + 1e3);
    let path = descend(&field, (0, 0), 10).unwrap();
    assert_eq!(path.len(), 3);
    assert_eq!(path.last(), Some(&(1, 1)));
}

#[test]
fn agrees_with_astar_where_it_finds_a_path() {
    let mut seed = 987_654_321u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let config = FieldConfig {
        untraversable_cost: 1e6,
    };
    for trial in 0..20 {
        let (rows, cols) = (6 + trial % 5, 7 + trial % 4);
        let mut costs: Vec<f32> = (0..rows * cols)
            .map(|_| {
                if rnd() < 0.25 {
                    INF
                } else {
                    (0.5 + 4.0 * rnd()) as f32
                }
            })
            .collect();
        let goal = (rows / 2, cols / 2);
        costs[goal.0 * cols + goal.1] = 1.0;
        let grid = CostGrid::new(&costs, rows, cols).unwrap();
        let field = cost_to_go(&grid, goal, &config).unwrap();
        for r in 0..rows {
            for c in 0..cols {
                let v = field.value((r, c));
                let path = descend(&field, (r, c), rows * cols).unwrap();
                assert_eq!(path.last(), Some(&goal), "trial {trial} ({r}, {c})");
                assert!((path_cost(&grid, &path, 1e6) - v).abs() < 1e-9 * v.max(1.0));
                if grid.cost((r, c)).is_none() {
                    assert!(v > 0.5e6, "trial {trial} ({r}, {c}): {v}");
                    continue;
                }
                match astar(&grid, (r, c), goal) {
                    Ok((_, cost)) => {
                        assert!((v - cost).abs() < 1e-9, "trial {trial}: {v} vs {cost}");
                        assert!(path.iter().all(|&p| grid.cost(p).is_some()));
                    }
                    Err(_) => assert!(v > 1e6, "trial {trial} ({r}, {c}): {v}"),
                }
            }
        }
    }
}

#[test]
fn same_inputs_same_field_bit_for_bit() {
    let costs = block_grid();
    let grid = CostGrid::new(&costs, 10, 12).unwrap();
    let a = field_of(&grid, (4, 10));
    let b = field_of(&grid, (4, 10));
    let bits = |f: &Field<'_>| f.values().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(descend(&a, (9, 0), 500), descend(&b, (9, 0), 500));
}

#[test]
fn an_untraversable_goal_is_named() {
    let costs = block_grid();
    let grid = CostGrid::new(&costs, 10, 12).unwrap();
    let err = cost_to_go(&grid, (3, 4), &FieldConfig::default()).unwrap_err();
    assert_eq!(
        err,
        PlanError::GoalBlocked {
            index: 0,
            row: 3,
            col: 4
        }
    );
    assert!(err.to_string().contains("goal 0 at cell (3, 4)"), "{err}");
    assert!(matches!(
        cost_to_go(&grid, (10, 0), &FieldConfig::default()),
        Err(PlanError::GoalOutside { index: 0, .. })
    ));
}

#[test]
fn rejects_bad_input() {
    let costs = [1.0, 0.0, 1.0, 1.0];
    let grid = CostGrid::new(&costs, 2, 2).unwrap();
    assert_eq!(
        cost_to_go(&grid, (0, 0), &FieldConfig::default()).unwrap_err(),
        PlanError::ZeroCost { row: 0, col: 1 }
    );
    let costs = [1.0; 4];
    let grid = CostGrid::new(&costs, 2, 2).unwrap();
    for value in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let config = FieldConfig {
            untraversable_cost: value,
        };
        assert!(matches!(
            cost_to_go(&grid, (0, 0), &config),
            Err(PlanError::BadUntraversableCost { .. })
        ));
    }
    let config = FieldConfig::default();
    assert!(matches!(
        descend_values(&grid, &[0.0; 3], &config, (0, 0), 5),
        Err(PlanError::BadField { got: 3, .. })
    ));
    let field = field_of(&grid, (0, 0));
    assert!(matches!(
        descend(&field, (2, 0), 5),
        Err(PlanError::StartOutside { .. })
    ));
}

#[test]
fn descent_stops_after_max_steps() {
    let costs = vec![1.0; 5 * 9];
    let grid = CostGrid::new(&costs, 5, 9).unwrap();
    let field = field_of(&grid, (2, 8));
    assert_eq!(descend(&field, (2, 0), 0).unwrap(), vec![(2, 0)]);
    assert_eq!(
        descend(&field, (2, 0), 2).unwrap(),
        vec![(2, 0), (2, 1), (2, 2)]
    );
    assert_eq!(descend(&field, (2, 8), 5).unwrap(), vec![(2, 8)]);
}
