//! The cost-to-go field on the expert's grid size: 401 × 401 cells (100 m at 0.25 m),
//! the budget being ≤ 50 ms per goalpoint.
//!
//! `cargo bench -p planning --bench field`. The grid is a seeded stand-in for a cost map:
//! costs 1–4 varying smoothly, about 12 % of the cells untraversable in round blobs
//! (rocks and pits, at least 3 cells across) and a 4-cell untraversable border, as
//! `build_costmap` makes them. Also times A* across the map and a descent along it.
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use planning::{astar, cost_to_go, descend, CostGrid, FieldConfig};

const N: usize = 401;

fn cost_map() -> Vec<f32> {
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let blobs: Vec<(f64, f64, f64)> = (0..400)
        .map(|_| (rnd() * N as f64, rnd() * N as f64, 1.5 + 6.0 * rnd()))
        .collect();
    (0..N * N)
        .map(|i| {
            let (r, c) = ((i / N) as f64, (i % N) as f64);
            let edge = r < 4.0 || c < 4.0 || r >= (N - 4) as f64 || c >= (N - 4) as f64;
            let blocked = blobs
                .iter()
                .any(|&(br, bc, rad)| (r - br).powi(2) + (c - bc).powi(2) <= rad * rad);
            if edge || blocked {
                f32::INFINITY
            } else {
                (2.5 + 0.8 * (r / 17.0).sin() + 0.7 * (c / 23.0).cos()) as f32
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let costs = cost_map();
    let grid = CostGrid::new(&costs, N, N).unwrap();
    let blocked = costs.iter().filter(|c| c.is_infinite()).count() as f64 / costs.len() as f64;
    eprintln!("401x401 grid, {:.1} % untraversable", 100.0 * blocked);
    // A traversable goal near the centre and a start near a corner.
    let free = |from: (usize, usize)| {
        (0..N * N)
            .map(|i| (i / N, i % N))
            .filter(|&p| grid.cost(p).is_some())
            .min_by_key(|&(r, c)| r.abs_diff(from.0) + c.abs_diff(from.1))
            .unwrap()
    };
    let goal = free((200, 200));
    let start = free((30, 30));
    let config = FieldConfig::default();
    let mut g = c.benchmark_group("field_401");
    g.sample_size(20);
    g.bench_function("cost_to_go", |b| {
        b.iter(|| cost_to_go(black_box(&grid), goal, &config).unwrap())
    });
    let field = cost_to_go(&grid, goal, &config).unwrap();
    g.bench_function("descend_corner_to_centre", |b| {
        b.iter(|| descend(black_box(&field), start, N * N).unwrap())
    });
    g.bench_function("astar_corner_to_centre", |b| {
        b.iter(|| astar(black_box(&grid), start, goal).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
