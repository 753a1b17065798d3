//! The terrain grid every part of scppl shares: heights and surface classes on a
//! regular grid, with bilinear height and normal queries.
//!
//! Conventions (docs/architecture.md): `heights[row * cols + col]`, row ↔ world y,
//! col ↔ world x, origin at the grid centre, `cell_size` in metres, z up.
//! Column `c` sits at `x = (c − (cols − 1)/2) · cell_size`, row `r` at
//! `y = (r − (rows − 1)/2) · cell_size`.

use parry3d::math::{Pose, Rotation, Vector};
use parry3d::shape::HeightField;
use parry3d::utils::Array2;

use crate::pyramid::MinMaxPyramid;

/// What a patch of ground is made of; colours the camera and correlates with slope.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum SurfaceClass {
    /// Gentle, smooth ground.
    #[default]
    Grass = 0,
    /// Moderate slopes and bare soil.
    Dirt = 1,
    /// Rough ground.
    Gravel = 2,
    /// Steep or rocky ground.
    Rock = 3,
}

impl SurfaceClass {
    /// All classes, in the order of their `u8` codes.
    pub const ALL: [SurfaceClass; 4] = [Self::Grass, Self::Dirt, Self::Gravel, Self::Rock];

    /// The class with this code, or `None` past 3.
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(code as usize).copied()
    }
}

/// Why a heightfield could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HeightfieldError {
    /// Fewer than 2 rows or columns.
    #[error("heightfield must be at least 2x2, got {rows}x{cols}")]
    TooSmall {
        /// Rows given.
        rows: usize,
        /// Columns given.
        cols: usize,
    },
    /// The cell size is not a positive finite number.
    #[error("cell_size must be a positive finite number of metres, got {0}")]
    BadCellSize(f32),
    /// A height is NaN or infinite.
    #[error("heights must be finite, found {value} at row {row}, col {col}")]
    NonFinite {
        /// Row of the bad value.
        row: usize,
        /// Column of the bad value.
        col: usize,
        /// The bad value.
        value: f32,
    },
    /// A data array has the wrong length for `rows × cols`.
    #[error("{what} has {got} values, expected rows*cols = {expected}")]
    SizeMismatch {
        /// Which array.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
}

/// A regular height grid with a surface-class map.
#[derive(Clone, Debug, PartialEq)]
pub struct Heightfield {
    rows: usize,
    cols: usize,
    cell_size: f32,
    heights: Vec<f32>,
    surface: Vec<SurfaceClass>,
    min_height: f32,
    max_height: f32,
    /// Steepest triangle's gradient norm (m/m), see [`Heightfield::max_slope`].
    max_slope: f32,
    /// Min/max mip pyramid over the cells for the ray marcher; a pure function
    /// of the heights, which never change after construction.
    pyramid: MinMaxPyramid,
}

impl Heightfield {
    /// Builds a heightfield from row-major heights (metres), every cell grass.
    ///
    /// `cell_size` is the grid spacing in metres. Errors when the grid is smaller
    /// than 2×2, the cell size is not positive and finite, or a height is not finite.
    pub fn new(
        rows: usize,
        cols: usize,
        cell_size: f32,
        heights: Vec<f32>,
    ) -> Result<Self, HeightfieldError> {
        if rows < 2 || cols < 2 {
            return Err(HeightfieldError::TooSmall { rows, cols });
        }
        if !(cell_size.is_finite() && cell_size > 0.0) {
            return Err(HeightfieldError::BadCellSize(cell_size));
        }
        if heights.len() != rows * cols {
            return Err(HeightfieldError::SizeMismatch {
                what: "heights",
                expected: rows * cols,
                got: heights.len(),
            });
        }
        if let Some(i) = heights.iter().position(|h| !h.is_finite()) {
            return Err(HeightfieldError::NonFinite {
                row: i / cols,
                col: i % cols,
                value: heights[i],
            });
        }
        let min_height = heights.iter().copied().fold(f32::INFINITY, f32::min);
        let max_height = heights.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let pyramid = MinMaxPyramid::new(rows, cols, cell_size, &heights, crate::raycast::EPS);
        let max_slope = steepest_triangle(rows, cols, cell_size, &heights);
        Ok(Self {
            rows,
            cols,
            cell_size,
            heights,
            pyramid,
            surface: vec![SurfaceClass::Grass; rows * cols],
            min_height,
            max_height,
            max_slope,
        })
    }

    /// A flat grid at height `z` (handy for tests).
    pub fn flat(
        rows: usize,
        cols: usize,
        cell_size: f32,
        z: f32,
    ) -> Result<Self, HeightfieldError> {
        Self::new(rows, cols, cell_size, vec![z; rows * cols])
    }

    /// Replaces the surface-class map (row-major, same layout as the heights).
    pub fn with_surface(mut self, surface: Vec<SurfaceClass>) -> Result<Self, HeightfieldError> {
        if surface.len() != self.rows * self.cols {
            return Err(HeightfieldError::SizeMismatch {
                what: "surface",
                expected: self.rows * self.cols,
                got: surface.len(),
            });
        }
        self.surface = surface;
        Ok(self)
    }

    /// Number of rows (along y).
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// Number of columns (along x).
    pub fn cols(&self) -> usize {
        self.cols
    }
    /// Grid spacing in metres.
    pub fn cell_size(&self) -> f32 {
        self.cell_size
    }
    /// Row-major heights in metres.
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }
    /// Row-major surface classes.
    pub fn surface(&self) -> &[SurfaceClass] {
        &self.surface
    }
    /// Lowest height in the grid.
    pub fn min_height(&self) -> f32 {
        self.min_height
    }
    /// Highest height in the grid.
    pub fn max_height(&self) -> f32 {
        self.max_height
    }
    /// Largest gradient norm `|∇z|` (metres per metre) over the surface's
    /// triangles: a Lipschitz constant of the surface, so heights at two points a
    /// horizontal distance `δ` apart differ by at most `max_slope · δ`.
    pub fn max_slope(&self) -> f32 {
        self.max_slope
    }
    /// Extent in x (metres): `(cols − 1) · cell_size`.
    pub fn size_x(&self) -> f32 {
        (self.cols - 1) as f32 * self.cell_size
    }
    /// Extent in y (metres): `(rows − 1) · cell_size`.
    pub fn size_y(&self) -> f32 {
        (self.rows - 1) as f32 * self.cell_size
    }
    /// Smallest x on the grid (metres).
    pub fn min_x(&self) -> f32 {
        -0.5 * self.size_x()
    }
    /// Smallest y on the grid (metres).
    pub fn min_y(&self) -> f32 {
        -0.5 * self.size_y()
    }

    /// World x of column `col`.
    pub fn x_of_col(&self, col: usize) -> f32 {
        self.min_x() + col as f32 * self.cell_size
    }
    /// World y of row `row`.
    pub fn y_of_row(&self, row: usize) -> f32 {
        self.min_y() + row as f32 * self.cell_size
    }
    /// Height stored at (row, col).
    pub fn height(&self, row: usize, col: usize) -> f32 {
        self.heights[row * self.cols + col]
    }
    /// Surface class stored at (row, col).
    pub fn surface_class(&self, row: usize, col: usize) -> SurfaceClass {
        self.surface[row * self.cols + col]
    }

    /// Whether (x, y) lies on the grid.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        let (u, v) = self.grid_coords(x, y);
        (0.0..=(self.cols - 1) as f32).contains(&u) && (0.0..=(self.rows - 1) as f32).contains(&v)
    }

    /// Continuous (col, row) coordinates of a world point.
    pub fn grid_coords(&self, x: f32, y: f32) -> (f32, f32) {
        (
            (x - self.min_x()) / self.cell_size,
            (y - self.min_y()) / self.cell_size,
        )
    }

    /// Cell (row, col) holding (x, y) and the fractions inside it, clamped to the grid.
    fn cell(&self, x: f32, y: f32) -> (usize, usize, f32, f32) {
        let (u, v) = self.grid_coords(x, y);
        let u = u.clamp(0.0, (self.cols - 1) as f32);
        let v = v.clamp(0.0, (self.rows - 1) as f32);
        let c = (u.floor() as usize).min(self.cols - 2);
        let r = (v.floor() as usize).min(self.rows - 2);
        (r, c, u - c as f32, v - r as f32)
    }

    /// Bilinear height at (x, y); points off the grid take the nearest edge value.
    pub fn height_at(&self, x: f32, y: f32) -> f32 {
        let (r, c, fu, fv) = self.cell(x, y);
        let h00 = self.height(r, c);
        let h01 = self.height(r, c + 1);
        let h10 = self.height(r + 1, c);
        let h11 = self.height(r + 1, c + 1);
        let h0 = h00 + (h01 - h00) * fu;
        let h1 = h10 + (h11 - h10) * fu;
        h0 + (h1 - h0) * fv
    }

    /// Gradient (∂z/∂x, ∂z/∂y) of the bilinear surface at (x, y).
    pub fn gradient_at(&self, x: f32, y: f32) -> (f32, f32) {
        let (r, c, fu, fv) = self.cell(x, y);
        let h00 = self.height(r, c);
        let h01 = self.height(r, c + 1);
        let h10 = self.height(r + 1, c);
        let h11 = self.height(r + 1, c + 1);
        let dx = ((h01 - h00) * (1.0 - fv) + (h11 - h10) * fv) / self.cell_size;
        let dy = ((h10 - h00) * (1.0 - fu) + (h11 - h01) * fu) / self.cell_size;
        (dx, dy)
    }

    /// Upward unit normal of the bilinear surface at (x, y).
    pub fn normal_at(&self, x: f32, y: f32) -> Vector {
        let (dx, dy) = self.gradient_at(x, y);
        Vector::new(-dx, -dy, 1.0).normalize()
    }

    /// Surface class of the cell nearest to (x, y).
    pub fn surface_at(&self, x: f32, y: f32) -> SurfaceClass {
        let (u, v) = self.grid_coords(x, y);
        let c = (u.round().max(0.0) as usize).min(self.cols - 1);
        let r = (v.round().max(0.0) as usize).min(self.rows - 1);
        self.surface_class(r, c)
    }

    /// The min/max pyramid the ray marcher skips empty space with.
    pub(crate) fn pyramid(&self) -> &MinMaxPyramid {
        &self.pyramid
    }

    /// This grid as a parry [`HeightField`] plus the world pose of its local frame.
    ///
    /// Parry's local frame is y-up with rows along local z and `scale` the whole
    /// extent. The pose is a +90° rotation about x (local x → world x, local y →
    /// world z, local z → world −y), so parry row `i` holds our row `rows − 1 − i`.
    /// Parry splits every cell along the diagonal from sample `(r, c)` to
    /// `(r + 1, c + 1)`; the sensors' ray marcher uses the same triangles, and
    /// the physics must use this mapping too so both see one surface.
    pub fn to_parry(&self) -> (HeightField, Pose) {
        let (rows, cols) = (self.rows, self.cols);
        let heights = Array2::from_fn(rows, cols, |i, j| self.height(rows - 1 - i, j));
        let scale = Vector::new(self.size_x(), 1.0, self.size_y());
        let pose = Pose::from_rotation(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
        (HeightField::new(heights, scale), pose)
    }
}

/// Gradient norm of the steepest triangle (the split of [`Heightfield::to_parry`]:
/// each cell cut along the diagonal from `(r, c)` to `(r + 1, c + 1)`), rounded up
/// by a few ulp so it bounds the exact value.
fn steepest_triangle(rows: usize, cols: usize, cell: f32, h: &[f32]) -> f32 {
    let mut worst = 0.0f32;
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let i = r * cols + c;
            let (h00, h01, h10, h11) = (h[i], h[i + 1], h[i + cols], h[i + cols + 1]);
            // (dz/du, dz/dv) per cell of the two triangles, as `raycast::cell_hit` has them.
            let lower = (h01 - h00).hypot(h11 - h01);
            let upper = (h11 - h10).hypot(h10 - h00);
            worst = worst.max(lower).max(upper);
        }
    }
    worst / cell * (1.0 + 1e-5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_slope_of_a_plane_and_of_a_spike() {
        // z = 0.3 x + 0.4 y: every triangle has gradient norm 0.5.
        let (rows, cols, cell) = (6, 7, 0.5);
        let h = (0..rows * cols)
            .map(|i| 0.3 * (i % cols) as f32 * cell + 0.4 * (i / cols) as f32 * cell)
            .collect();
        let plane = Heightfield::new(rows, cols, cell, h).unwrap();
        assert!(
            (plane.max_slope() - 0.5).abs() < 1e-4,
            "{}",
            plane.max_slope()
        );
        // One sample 1 m up on flat ground: the steepest triangle is the one whose
        // diagonal runs away from it, rising 1 m along u and falling 1 m along v: √2 / cell.
        let mut h = vec![0.0; rows * cols];
        h[3 * cols + 3] = 1.0;
        let spike = Heightfield::new(rows, cols, cell, h).unwrap();
        let want = std::f32::consts::SQRT_2 / cell;
        assert!(
            (spike.max_slope() - want).abs() < 1e-4,
            "{}",
            spike.max_slope()
        );
    }

    #[test]
    fn max_slope_bounds_every_height_difference() {
        let (n, cell) = (40, 0.3);
        let h: Vec<f32> = (0..n * n)
            .map(|i| ((i * 7919 % 113) as f32 * 0.37).sin())
            .collect();
        let hf = Heightfield::new(n, n, cell, h).unwrap();
        // The triangulated surface the ray marcher sees (not the bilinear `height_at`).
        let tri = |x: f32, y: f32| {
            let (r, c, fu, fv) = hf.cell(x, y);
            let (h00, h01) = (hf.height(r, c), hf.height(r, c + 1));
            let (h10, h11) = (hf.height(r + 1, c), hf.height(r + 1, c + 1));
            if fu >= fv {
                h00 + (h01 - h00) * fu + (h11 - h01) * fv
            } else {
                h00 + (h11 - h10) * fu + (h10 - h00) * fv
            }
        };
        let g = hf.max_slope();
        let half = 0.5 * (n - 1) as f32 * cell;
        let mut tight = 0.0f32;
        for k in 0..20_000 {
            let f = |m: usize| ((k * m) % 1000) as f32 / 1000.0 * 2.0 * half - half;
            let (a, b) = ((f(17), f(31)), (f(53), f(71)));
            // Nearby pairs too, where a single triangle decides.
            let b = if k % 2 == 0 {
                (a.0 + 0.01 * b.0, a.1 + 0.01 * b.1)
            } else {
                b
            };
            let b = (b.0.clamp(-half, half), b.1.clamp(-half, half));
            let dz = (tri(a.0, a.1) - tri(b.0, b.1)).abs();
            let dxy = (a.0 - b.0).hypot(a.1 - b.1);
            assert!(dz <= g * dxy + 1e-5, "{a:?} {b:?}: {dz} > {g} * {dxy}");
            if dxy > 1e-3 {
                tight = tight.max(dz / dxy);
            }
        }
        // ... and is not a loose bound.
        assert!(tight > 0.8 * g, "steepest sampled {tight}, bound {g}");
    }

    #[test]
    fn index_to_world_mapping_is_centred() {
        // 3 rows × 5 cols at 0.5 m: x spans [-1, 1], y spans [-0.5, 0.5].
        let mut h = vec![0.0; 15];
        h[2 * 5 + 4] = 7.0; // last row (max y), last col (max x)
        let hf = Heightfield::new(3, 5, 0.5, h).unwrap();
        assert_eq!(hf.x_of_col(0), -1.0);
        assert_eq!(hf.x_of_col(4), 1.0);
        assert_eq!(hf.y_of_row(0), -0.5);
        assert_eq!(hf.y_of_row(2), 0.5);
        assert_eq!(hf.height_at(1.0, 0.5), 7.0);
        assert_eq!(hf.height_at(-1.0, -0.5), 0.0);
        // Halfway between the corner and its x-neighbour: bilinear mean.
        assert!((hf.height_at(0.75, 0.5) - 3.5).abs() < 1e-6);
    }

    #[test]
    fn normal_of_a_plane_is_exact() {
        // z = 0.5 x  → normal ∝ (-0.5, 0, 1).
        let (rows, cols, cs) = (4, 6, 0.25);
        let h: Vec<f32> = (0..rows * cols)
            .map(|i| 0.5 * (-(cols as f32 - 1.0) / 2.0 + (i % cols) as f32) * cs)
            .collect();
        let hf = Heightfield::new(rows, cols, cs, h).unwrap();
        let n = hf.normal_at(0.1, 0.05);
        let expect = Vector::new(-0.5, 0.0, 1.0).normalize();
        assert!((n - expect).length() < 1e-5, "{n:?}");
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        assert_eq!(
            Heightfield::new(1, 5, 1.0, vec![0.0; 5]),
            Err(HeightfieldError::TooSmall { rows: 1, cols: 5 })
        );
        assert!(matches!(
            Heightfield::new(2, 2, 0.0, vec![0.0; 4]),
            Err(HeightfieldError::BadCellSize(_))
        ));
        assert!(matches!(
            Heightfield::new(2, 2, 1.0, vec![0.0, f32::NAN, 0.0, 0.0]),
            Err(HeightfieldError::NonFinite { row: 0, col: 1, .. })
        ));
        assert!(matches!(
            Heightfield::new(2, 2, 1.0, vec![0.0; 3]),
            Err(HeightfieldError::SizeMismatch { .. })
        ));
    }
}
