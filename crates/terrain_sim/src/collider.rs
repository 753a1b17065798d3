//! The terrain as one rapier heightfield collider, and the frame bookkeeping that keeps
//! rapier's y-up heightfield convention inside this file.
//!
//! Our grid ([`Heightfield`]): `heights[row * cols + col]`, row ↔ world y, col ↔ world x,
//! origin at the grid centre, z up. Rapier's: an `Array2` (column-major) whose row index `i`
//! runs along local z and column index `j` along local x, heights along local y, and a
//! `scale` that is the *whole extent* `(size_x, 1, size_y)`, not the cell size; vertex
//! `(i, j)` sits at local `((j/(ncols−1) − ½)·size_x, h, (i/(nrows−1) − ½)·size_z)`.
//!
//! The collider is rotated by +90° about x, which maps local y → world z and local z →
//! world −y. So rapier row `i` holds our row `rows − 1 − i`, column `j` our column `j`.
//! `tests::single_raised_cell_lands_where_the_index_says` pins this.

use rapier3d::math::{Pose, Real, Rotation, Vector};
#[cfg(test)]
use rapier3d::parry::query::Ray;
use rapier3d::parry::shape::HeightFieldFlags;
use rapier3d::parry::utils::Array2;
use rapier3d::prelude::{
    CoefficientCombineRule, Collider, ColliderBuilder, Group, InteractionGroups,
};
use sensors::Heightfield;

/// Collision group of the terrain.
pub const TERRAIN_GROUP: Group = Group::GROUP_1;
/// Collision group of the robot's parts (they collide with the terrain only, never each other).
pub const ROBOT_GROUP: Group = Group::GROUP_2;

/// The world-from-local pose of the terrain collider: +90° about x (local y-up → world z-up).
pub fn terrain_pose() -> Pose {
    Pose::from_rotation(Rotation::from_rotation_x(core::f32::consts::FRAC_PI_2))
}

/// Our row-major grid as rapier's column-major, row-flipped height array (see the module docs).
pub fn rapier_heights(hf: &Heightfield) -> Array2<Real> {
    let (rows, cols) = (hf.rows(), hf.cols());
    let mut data = vec![0.0; rows * cols];
    let heights = hf.heights();
    for j in 0..cols {
        for i in 0..rows {
            // Array2::flat_index(i, j) = i + j * nrows.
            data[i + j * rows] = heights[(rows - 1 - i) * cols + j];
        }
    }
    Array2::new(rows, cols, data)
}

/// The terrain collider: one heightfield with internal-edge fixing, friction `friction`
/// (combined with the wheels' by the average rule; both use the same value).
pub fn terrain_collider(hf: &Heightfield, friction: f32) -> Collider {
    let scale = Vector::new(hf.size_x(), 1.0, hf.size_y());
    ColliderBuilder::heightfield_with_flags(
        rapier_heights(hf),
        scale,
        HeightFieldFlags::FIX_INTERNAL_EDGES,
    )
    .position(terrain_pose())
    .friction(friction)
    .friction_combine_rule(CoefficientCombineRule::Average)
    .restitution(0.0)
    .collision_groups(InteractionGroups::new(
        TERRAIN_GROUP,
        ROBOT_GROUP,
        rapier3d::prelude::InteractionTestMode::And,
    ))
    .build()
}

/// Height (m) of the physics surface at world `(x, y)`: the heightfield as rapier
/// triangulates it (two triangles per cell, split along the diagonal from `(row, col)` to
/// `(row + 1, col + 1)`), which differs from [`Heightfield::height_at`]'s bilinear patch
/// inside a cell. `None` off the grid. Computed from the grid (a vertical ray cast through
/// parry misses exactly at some vertices); `tests` pin it against rapier's ray cast.
pub fn surface_height(hf: &Heightfield, x: f32, y: f32) -> Option<f32> {
    if !hf.contains(x, y) {
        return None;
    }
    let (u, v) = hf.grid_coords(x, y);
    let c = (u.floor() as usize).min(hf.cols() - 2);
    let r = (v.floor() as usize).min(hf.rows() - 2);
    let (fu, fv) = (u - c as f32, v - r as f32);
    let h00 = hf.height(r, c);
    let h11 = hf.height(r + 1, c + 1);
    Some(if fu >= fv {
        let h01 = hf.height(r, c + 1);
        h00 + fu * (h01 - h00) + fv * (h11 - h01)
    } else {
        let h10 = hf.height(r + 1, c);
        h00 + fv * (h10 - h00) + fu * (h11 - h10)
    })
}

/// Where a nearly vertical ray dropped at `(x, y)` hits the collider (tests only). The ray
/// leans by 1e-3: parry's heightfield traversal misses exactly vertical rays at some points.
#[cfg(test)]
fn ray_hit(collider: &Collider, hf: &Heightfield, x: f32, y: f32) -> Option<Vector> {
    let top = hf.max_height() + 0.05;
    let depth = top - hf.min_height() + 1.0;
    let origin = Vector::new(x, y, top);
    let ray = Ray::new(origin, Vector::new(1e-3, 7e-4, -1.0).normalize());
    let toi = collider
        .shape()
        .cast_ray(collider.position(), &ray, depth, true)?;
    Some(ray.point_at(toi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_raised_cell_lands_where_the_index_says() {
        // 5 rows × 7 cols at 0.5 m: x ∈ [-1.5, 1.5], y ∈ [-1, 1]. Raise (row 1, col 5):
        // x = (5 − 3)·0.5 = 1.0, y = (1 − 2)·0.5 = −0.5.
        let (rows, cols) = (5, 7);
        let mut h = vec![0.0; rows * cols];
        h[cols + 5] = 2.0;
        let hf = Heightfield::new(rows, cols, 0.5, h).unwrap();
        assert_eq!((hf.x_of_col(5), hf.y_of_row(1)), (1.0, -0.5));
        let co = terrain_collider(&hf, 0.5);
        let at = |x: f32, y: f32| {
            ray_hit(&co, &hf, x, y)
                .unwrap_or_else(|| panic!("ray missed at ({x}, {y})"))
                .z
        };
        assert!((at(1.0, -0.5) - 2.0).abs() < 0.02, "{}", at(1.0, -0.5));
        // Its mirror images under each wrong convention are flat.
        assert!(at(1.0, 0.5).abs() < 1e-3);
        assert!(at(-1.0, -0.5).abs() < 1e-3);
        assert!(at(-0.5, 0.9).abs() < 1e-3);
        assert!(at(0.0, 0.0).abs() < 1e-3);
        // Halfway to a neighbour along x, the surface is halfway up (an edge of both triangulations).
        assert!((at(1.25, -0.5) - 1.0).abs() < 0.01);
        // Off the grid: no hit.
        assert!(ray_hit(&co, &hf, 1.6, 0.0).is_none());
        assert!(surface_height(&hf, 1.6, 0.0).is_none());
    }

    #[test]
    fn analytic_surface_matches_rapiers_triangles() {
        // A rough 9 × 12 grid: the analytic height at each ray's hit point equals the hit's z.
        let (rows, cols, cs) = (9, 12, 0.3);
        let h: Vec<f32> = (0..rows * cols)
            .map(|i| ((i * 7919) % 113) as f32 / 113.0 - 0.5)
            .collect();
        let hf = Heightfield::new(rows, cols, cs, h).unwrap();
        let co = terrain_collider(&hf, 0.5);
        let mut n = 0;
        for k in 0..500 {
            let x = hf.min_x() + (hf.size_x() - 0.01) * ((k * 37 % 499) as f32 + 0.5) / 499.0;
            let y = hf.min_y() + (hf.size_y() - 0.01) * ((k * 91 % 487) as f32 + 0.5) / 487.0;
            let Some(p) = ray_hit(&co, &hf, x, y) else {
                continue;
            };
            let a = surface_height(&hf, p.x, p.y).unwrap();
            assert!(
                (a - p.z).abs() < 1e-4,
                "({x}, {y}): analytic {a}, rapier {}",
                p.z
            );
            n += 1;
        }
        assert!(n > 450, "only {n} ray hits");
    }

    #[test]
    fn the_pose_is_a_proper_rotation_to_z_up() {
        let p = terrain_pose();
        let up = p.transform_vector(Vector::Y);
        let rows = p.transform_vector(Vector::Z);
        assert!((up - Vector::Z).length() < 1e-6);
        assert!((rows + Vector::Y).length() < 1e-6);
    }
}
