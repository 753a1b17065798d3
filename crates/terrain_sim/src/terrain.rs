//! Procedural uneven terrain: hills, ridges, a macro slope, pits and rocks, scaled by
//! one `difficulty` knob, plus a surface-class map correlated with slope and roughness.
//!
//! Everything is a pure function of `(seed, TerrainConfig)`: the same inputs give the
//! same grid bit for bit (Perlin noise from the `noise` crate, rocks and pits placed by
//! a seeded ChaCha8 stream).

use noise::{NoiseFn, Perlin};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sensors::{Heightfield, SurfaceClass};

use crate::error::{check_range, Result};
use crate::walls::{add_walls, Wall};

/// Parameters of procedural terrain. Every length is in metres.
#[derive(Clone, Debug, PartialEq)]
pub struct TerrainConfig {
    /// Side length of the square map (m); the grid has `size / cell_size + 1` samples a side.
    pub size: f32,
    /// Grid spacing (m).
    pub cell_size: f32,
    /// 0 = gentle rolling ground, 1 = steep hills, sharp ridges, deep pits and many rocks.
    pub difficulty: f32,
    /// Rock walls laid over the terrain ([`crate::walls`]); none (the default) leaves the
    /// terrain exactly as it was before walls existed.
    pub walls: Vec<Wall>,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            size: 100.0,
            cell_size: 0.25,
            difficulty: 1.0,
            walls: Vec::new(),
        }
    }
}

impl TerrainConfig {
    /// Checks every field against its allowed range.
    pub fn validate(&self) -> Result<()> {
        check_range("size", self.size, 5.0, 1000.0)?;
        check_range("cell_size", self.cell_size, 0.05, 2.0)?;
        check_range("difficulty", self.difficulty, 0.0, 1.0)?;
        for wall in &self.walls {
            wall.validate()?;
        }
        let samples = (self.size / self.cell_size).round() as usize + 1;
        if samples > 4097 {
            return Err(crate::SimError::Config {
                field: "cell_size",
                message: format!("size / cell_size gives {samples} samples a side, at most 4097"),
            });
        }
        Ok(())
    }

    /// Samples along each side of the grid.
    pub fn samples(&self) -> usize {
        (self.size / self.cell_size).round() as usize + 1
    }
}

/// Amplitudes and counts derived from `difficulty` (all linear in it; documented here
/// so a reader can see what "difficulty 0.5" means).
struct Recipe {
    hill_amp: f64,    // m, fBm hills of ~30 m wavelength
    ridge_amp: f64,   // m, ridged noise of ~20 m wavelength
    grade: f64,       // macro slope rise/run
    fine_amp: f64,    // m, ~1.5 m wavelength roughness
    pits: usize,      // Gaussian depressions
    pit_depth: f64,   // m, deepest pit
    rocks: usize,     // cosine bumps
    rock_height: f64, // m, tallest rock
}

impl Recipe {
    fn new(d: f64) -> Self {
        Self {
            hill_amp: 0.8 + 3.2 * d,
            ridge_amp: 0.2 + 1.6 * d,
            grade: 0.02 + 0.08 * d,
            fine_amp: 0.01 + 0.05 * d,
            pits: (2.0 + 10.0 * d).round() as usize,
            pit_depth: 0.3 + 1.2 * d,
            rocks: (10.0 + 110.0 * d).round() as usize,
            rock_height: 0.15 + 0.45 * d,
        }
    }
}

/// Generates a terrain from a seed. Errors only on an invalid config.
pub fn generate(seed: u64, config: &TerrainConfig) -> Result<Heightfield> {
    config.validate()?;
    let n = config.samples();
    let cs = config.cell_size as f64;
    let half = 0.5 * (n - 1) as f64 * cs;
    let recipe = Recipe::new(config.difficulty as f64);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let hills = Perlin::new(rng.random());
    let ridges = Perlin::new(rng.random());
    let fine = Perlin::new(rng.random());
    let dir = rng.random_range(0.0..std::f64::consts::TAU);
    let (gx, gy) = (recipe.grade * dir.cos(), recipe.grade * dir.sin());

    // Hills and ridges are smooth at the 0.5 m scale: sample them on every second grid
    // line and interpolate bilinearly (error < 1 cm), which halves generation time.
    let smooth = coarse_layer(n, cs, half, 2, |x, y| {
        recipe.hill_amp * fbm(&hills, x / 30.0, y / 30.0, 3)
            + recipe.ridge_amp * ridged(&ridges, x / 20.0, y / 20.0)
    });
    let mut heights = vec![0.0f32; n * n];
    for r in 0..n {
        let y = -half + r as f64 * cs;
        for c in 0..n {
            let x = -half + c as f64 * cs;
            let h = gx * x
                + gy * y
                + smooth[r * n + c]
                + recipe.fine_amp * fine.get([x / 1.5, y / 1.5]);
            heights[r * n + c] = h as f32;
        }
    }
    let mut rock_mask = vec![false; n * n];
    for _ in 0..recipe.pits {
        let (cx, cy) = (rng.random_range(-half..half), rng.random_range(-half..half));
        let radius = rng.random_range(2.0..5.0);
        let depth = rng.random_range(0.3..=recipe.pit_depth.max(0.3));
        stamp(&mut heights, n, cs, half, cx, cy, 2.5 * radius, |d2| {
            -depth * (-d2 / (2.0 * radius * radius / 4.0)).exp()
        });
    }
    for _ in 0..recipe.rocks {
        let (cx, cy) = (rng.random_range(-half..half), rng.random_range(-half..half));
        let radius: f64 = rng.random_range(0.3..0.9);
        let height = rng.random_range(0.1..=recipe.rock_height.max(0.1));
        stamp(&mut heights, n, cs, half, cx, cy, radius, |d2| {
            let t = (d2.sqrt() / radius).min(1.0);
            height * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
        });
        mark_disc(&mut rock_mask, n, cs, half, cx, cy, radius);
    }
    add_walls(&mut heights, &mut rock_mask, n, cs, &config.walls);
    let hf = Heightfield::new(n, n, config.cell_size, heights)?;
    let surface = surface_classes(&hf, &rock_mask, &fine);
    Ok(hf.with_surface(surface)?)
}

/// `f(x, y)` on an `n × n` grid, evaluated every `stride` samples and bilinearly
/// interpolated in between (the last row and column are always evaluated).
fn coarse_layer(
    n: usize,
    cs: f64,
    half: f64,
    stride: usize,
    f: impl Fn(f64, f64) -> f64,
) -> Vec<f64> {
    let knots: Vec<usize> = (0..n)
        .step_by(stride)
        .chain(std::iter::once(n - 1))
        .collect();
    let mut knots = knots;
    knots.dedup();
    let coord = |i: usize| -half + i as f64 * cs;
    let k = knots.len();
    let mut coarse = vec![0.0; k * k];
    for (a, &r) in knots.iter().enumerate() {
        for (b, &c) in knots.iter().enumerate() {
            coarse[a * k + b] = f(coord(c), coord(r));
        }
    }
    // For every fine index: the knot interval it falls in and its fraction along it.
    let span: Vec<(usize, f64)> = (0..n)
        .map(|i| {
            let j = knots
                .partition_point(|&kn| kn <= i)
                .saturating_sub(1)
                .min(k - 2);
            (j, (i - knots[j]) as f64 / (knots[j + 1] - knots[j]) as f64)
        })
        .collect();
    let mut out = vec![0.0; n * n];
    for r in 0..n {
        let (a, fr) = span[r];
        for c in 0..n {
            let (b, fc) = span[c];
            let top = coarse[a * k + b] * (1.0 - fc) + coarse[a * k + b + 1] * fc;
            let bottom = coarse[(a + 1) * k + b] * (1.0 - fc) + coarse[(a + 1) * k + b + 1] * fc;
            out[r * n + c] = top * (1.0 - fr) + bottom * fr;
        }
    }
    out
}

/// Fractal Brownian motion in [-1, 1]-ish: octaves of Perlin noise at doubling frequency.
/// Each octave is rotated against the last so the noise lattice never lines up into
/// visible axis-parallel creases.
fn fbm(p: &Perlin, x: f64, y: f64, octaves: u32) -> f64 {
    let (mut sum, mut amp, mut norm) = (0.0, 1.0, 0.0);
    let (mut u, mut v) = (x, y);
    for _ in 0..octaves {
        sum += amp * p.get([u, v]);
        norm += amp;
        amp *= 0.5;
        (u, v) = rotate(2.0 * u, 2.0 * v);
    }
    sum / norm
}

/// Rotation by ~36.87° (a 3-4-5 triangle) plus an offset off the integer lattice.
fn rotate(x: f64, y: f64) -> (f64, f64) {
    (0.8 * x - 0.6 * y + 0.317, 0.6 * x + 0.8 * y + 0.541)
}

/// Ridged noise in [0, 1]: sharp crests where the Perlin field crosses zero.
///
/// Perlin noise is zero on its integer lattice, so ridges pass through lattice points;
/// the domain is rotated off the map axes so they do not form straight lines.
fn ridged(p: &Perlin, x: f64, y: f64) -> f64 {
    let (u, v) = rotate(x, y);
    let r = 1.0 - p.get([u, v]).abs();
    r * r
}

/// Adds `f(distance²)` to every sample within `radius` of (cx, cy).
#[allow(clippy::too_many_arguments)]
fn stamp(
    heights: &mut [f32],
    n: usize,
    cs: f64,
    half: f64,
    cx: f64,
    cy: f64,
    radius: f64,
    f: impl Fn(f64) -> f64,
) {
    for_disc(n, cs, half, cx, cy, radius, |i, d2| {
        heights[i] += f(d2) as f32
    });
}

fn mark_disc(mask: &mut [bool], n: usize, cs: f64, half: f64, cx: f64, cy: f64, radius: f64) {
    for_disc(n, cs, half, cx, cy, radius, |i, _| mask[i] = true);
}

/// Calls `visit(index, distance²)` for every grid sample within `radius` of (cx, cy).
fn for_disc(
    n: usize,
    cs: f64,
    half: f64,
    cx: f64,
    cy: f64,
    radius: f64,
    mut visit: impl FnMut(usize, f64),
) {
    let to_idx = |v: f64| ((v + half) / cs).clamp(0.0, (n - 1) as f64);
    let (c0, c1) = (
        to_idx(cx - radius).floor() as usize,
        to_idx(cx + radius).ceil() as usize,
    );
    let (r0, r1) = (
        to_idx(cy - radius).floor() as usize,
        to_idx(cy + radius).ceil() as usize,
    );
    for r in r0..=r1 {
        let dy = -half + r as f64 * cs - cy;
        for c in c0..=c1 {
            let dx = -half + c as f64 * cs - cx;
            let d2 = dx * dx + dy * dy;
            if d2 <= radius * radius {
                visit(r * n + c, d2);
            }
        }
    }
}

/// Slope of every sample in radians (central differences; one-sided at the border).
pub fn slope_map(hf: &Heightfield) -> Vec<f32> {
    let (rows, cols, cs) = (hf.rows(), hf.cols(), hf.cell_size());
    let mut out = vec![0.0; rows * cols];
    for r in 0..rows {
        let (ra, rb) = (r.saturating_sub(1), (r + 1).min(rows - 1));
        for c in 0..cols {
            let (ca, cb) = (c.saturating_sub(1), (c + 1).min(cols - 1));
            let dx = (hf.height(r, cb) - hf.height(r, ca)) / ((cb - ca) as f32 * cs);
            let dy = (hf.height(rb, c) - hf.height(ra, c)) / ((rb - ra) as f32 * cs);
            out[r * cols + c] = (dx * dx + dy * dy).sqrt().atan();
        }
    }
    out
}

/// Roughness of every sample (m): |height − mean of its 3×3 neighbourhood|, the
/// residual of a local (constant-curvature-free) fit; zero on any plane.
pub fn roughness_map(hf: &Heightfield) -> Vec<f32> {
    let (rows, cols) = (hf.rows(), hf.cols());
    let mut out = vec![0.0; rows * cols];
    for r in 1..rows - 1 {
        for c in 1..cols - 1 {
            let mut sum = 0.0;
            for dr in 0..3 {
                for dc in 0..3 {
                    sum += hf.height(r + dr - 1, c + dc - 1);
                }
            }
            out[r * cols + c] = (hf.height(r, c) - sum / 9.0).abs();
        }
    }
    out
}

/// Surface classes: rock on rocks and slopes past 25°, gravel on rough ground, dirt on
/// slopes past 12° or in noise-shaped patches, grass elsewhere.
fn surface_classes(hf: &Heightfield, rock_mask: &[bool], patches: &Perlin) -> Vec<SurfaceClass> {
    let slope = slope_map(hf);
    let rough = roughness_map(hf);
    let (rows, cols) = (hf.rows(), hf.cols());
    // Patches are ~9 m blobs: smooth enough to sample every fourth grid line. (Generated
    // grids are square, which coarse_layer assumes.)
    debug_assert_eq!(rows, cols);
    let (cs, half) = (hf.cell_size() as f64, -hf.min_x() as f64);
    let patch_map = coarse_layer(cols, cs, half, 4, |x, y| {
        patches.get([x / 9.0 + 17.0, y / 9.0 - 5.0])
    });
    let mut out = vec![SurfaceClass::Grass; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let i = r * cols + c;
            let patch = patch_map[i];
            out[i] = if rock_mask[i] || slope[i] > 25f32.to_radians() {
                SurfaceClass::Rock
            } else if rough[i] > 0.02 || patch > 0.45 {
                SurfaceClass::Gravel
            } else if slope[i] > 12f32.to_radians() || patch < -0.3 {
                SurfaceClass::Dirt
            } else {
                SurfaceClass::Grass
            };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(difficulty: f32) -> TerrainConfig {
        TerrainConfig {
            size: 30.0,
            cell_size: 0.25,
            difficulty,
            walls: Vec::new(),
        }
    }

    #[test]
    fn same_seed_same_terrain_different_seed_different() {
        let a = generate(7, &small(0.5)).unwrap();
        let b = generate(7, &small(0.5)).unwrap();
        let c = generate(8, &small(0.5)).unwrap();
        assert_eq!(a, b);
        assert!(a.heights().iter().zip(c.heights()).any(|(x, y)| x != y));
    }

    #[test]
    fn default_grid_is_100m_at_quarter_metre() {
        let hf = generate(0, &TerrainConfig::default()).unwrap();
        assert_eq!((hf.rows(), hf.cols()), (401, 401));
        assert_eq!(hf.size_x(), 100.0);
        assert_eq!(hf.x_of_col(200), 0.0);
    }

    #[test]
    fn difficulty_makes_terrain_steeper_and_rockier() {
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        let rock = |hf: &Heightfield| {
            hf.surface()
                .iter()
                .filter(|s| **s == SurfaceClass::Rock)
                .count()
        };
        let easy = generate(3, &small(0.0)).unwrap();
        let hard = generate(3, &small(1.0)).unwrap();
        assert!(mean(&slope_map(&hard)) > 1.5 * mean(&slope_map(&easy)));
        assert!(rock(&hard) > rock(&easy));
    }

    #[test]
    fn slope_map_of_a_plane_is_its_angle_and_roughness_zero() {
        let (n, cs) = (8, 0.5);
        let h = (0..n * n).map(|i| (i % n) as f32 * cs * 0.25).collect();
        let hf = Heightfield::new(n, n, cs, h).unwrap();
        for s in slope_map(&hf) {
            assert!((s - 0.25f32.atan()).abs() < 1e-5);
        }
        assert!(roughness_map(&hf).iter().all(|r| *r < 1e-5));
    }

    #[test]
    fn coarse_layer_is_exact_on_knots_and_close_between() {
        let (n, cs, half) = (21, 0.25, 2.5);
        let f = |x: f64, y: f64| (x / 3.0).sin() + (y / 4.0).cos();
        let coarse = coarse_layer(n, cs, half, 2, f);
        for r in 0..n {
            for c in 0..n {
                let exact = f(-half + c as f64 * cs, -half + r as f64 * cs);
                // Bilinear error bound: (max|f_xx| + max|f_yy|) · Δ² / 8 with Δ = 0.5 m.
                let bound = (1.0 / 9.0 + 1.0 / 16.0) * 0.25 / 8.0;
                let tol = if r % 2 == 0 && c % 2 == 0 {
                    1e-12
                } else {
                    bound
                };
                assert!((coarse[r * n + c] - exact).abs() < tol, "({r}, {c})");
            }
        }
    }

    #[test]
    fn walls_add_rock_ridges_and_leave_the_terrain_as_it_was_without_them() {
        let plain = generate(5, &small(1.0)).unwrap();
        let wall = Wall {
            a: [-5.0, 1.0],
            b: [6.0, -2.0],
            height: 1.1,
        };
        let cfg = TerrainConfig {
            walls: vec![wall],
            ..small(1.0)
        };
        let walled = generate(5, &cfg).unwrap();
        let raised: Vec<usize> = (0..plain.heights().len())
            .filter(|&i| walled.heights()[i] > plain.heights()[i] + 0.05)
            .collect();
        assert!(!raised.is_empty());
        assert!(plain
            .heights()
            .iter()
            .zip(walled.heights())
            .all(|(p, w)| w >= p));
        assert!(raised
            .iter()
            .all(|&i| walled.surface()[i] == SurfaceClass::Rock));
        // Walls draw nothing from the seed's stream: the rest of the terrain is unchanged.
        let far: Vec<usize> = (0..plain.heights().len())
            .filter(|&i| {
                let (r, c) = (i / plain.cols(), i % plain.cols());
                wall.distance(plain.x_of_col(c) as f64, plain.y_of_row(r) as f64) > 1.0
            })
            .collect();
        assert!(far
            .iter()
            .all(|&i| walled.heights()[i] == plain.heights()[i]));
    }

    #[test]
    fn bad_config_names_the_field() {
        let bad = TerrainConfig {
            difficulty: 1.5,
            ..TerrainConfig::default()
        };
        match generate(0, &bad) {
            Err(crate::SimError::Config { field, .. }) => assert_eq!(field, "difficulty"),
            other => panic!("expected a config error, got {other:?}"),
        }
    }
}
