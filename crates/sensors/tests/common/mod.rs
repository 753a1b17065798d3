//! Shared test fixtures: a deterministic bumpy terrain.
#![allow(dead_code)]

use sensors::{Heightfield, SurfaceClass};

/// `n × n` samples at `cell` metres: a few sines (hills of ±2.5 m and ripples),
/// surface classes banded by height so every class appears.
pub fn bumpy(n: usize, cell: f32) -> Heightfield {
    let mut h = Vec::with_capacity(n * n);
    let half = 0.5 * (n - 1) as f32 * cell;
    for r in 0..n {
        for c in 0..n {
            let (x, y) = (c as f32 * cell - half, r as f32 * cell - half);
            h.push(
                1.5 * (0.09 * x).sin() * (0.07 * y).cos()
                    + 0.8 * (0.23 * x + 0.4).sin() * (0.19 * y - 0.3).sin()
                    + 0.25 * (0.9 * x + 1.3 * y).sin()
                    + 0.05 * (3.1 * x).cos() * (2.7 * y).sin(),
            );
        }
    }
    let surface = h
        .iter()
        .map(|&z: &f32| SurfaceClass::ALL[((z + 2.6) / 1.3).clamp(0.0, 3.0) as usize])
        .collect();
    Heightfield::new(n, n, cell, h)
        .unwrap()
        .with_surface(surface)
        .unwrap()
}
