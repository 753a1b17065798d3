//! Ray casting against the terrain and the scene.
//!
//! The terrain is the triangulated heightfield parry builds (every cell split along
//! the diagonal from sample `(r, c)` to `(r + 1, c + 1)`, see
//! [`Heightfield::to_parry`]). Along a ray, the height of that surface is linear
//! between the points where the ray crosses a cell edge or a diagonal, so the gap
//! `g(t) = z_ray(t) − surface(t)` is piecewise linear and its first zero is found
//! exactly by one interpolation per piece. A min/max pyramid skips every node the
//! ray passes wholly above or below, so open space costs a few steps per level.

use parry3d::math::{Vec4, Vector};

use crate::{Heightfield, Scene, Sphere};

/// What a ray hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HitKind {
    /// The terrain surface.
    Terrain,
    /// The scene's sphere at this index.
    Sphere(usize),
}

/// The first thing a ray hits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit: the point is `origin + t · dir` (metres when `dir` is unit).
    pub t: f32,
    /// Outward unit normal at the hit (world frame).
    pub normal: Vector,
    /// What was hit.
    pub kind: HitKind,
}

/// A terrain hit with what shading needs of the triangle it lies on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TerrainHit {
    pub t: f32,
    /// Row-major index of the sample nearest to the hit (for its surface class).
    pub nearest: usize,
    /// The hit triangle's height gradient (dz/du, dz/dv) per cell: the triangle on the
    /// `(r + 1, c)` side of the diagonal, else the `(r, c + 1)` side.
    pub grad: [f32; 2],
}

/// Slack (metres) on height-bound tests, so a ray that just touches a bound is
/// never skipped because of rounding.
pub(crate) const EPS: f32 = 1e-3;

/// First hit of the ray `origin + t · dir`, `0 ≤ t ≤ max_t`, with the terrain surface.
///
/// World frame, metres; `dir` need not be unit length (`t` is in units of `dir`).
/// Returns `None` when the ray misses the grid within `max_t` or is not finite.
/// Rays from below the surface hit it from below.
pub fn cast_ray(hf: &Heightfield, origin: Vector, dir: Vector, max_t: f32) -> Option<f32> {
    march(hf, origin, dir, max_t).map(|h| h.t)
}

/// First hit of the ray with the terrain or any sphere of the scene, with its normal.
///
/// Same conventions as [`cast_ray`]; a ray that starts inside a sphere does not hit it.
pub fn cast_scene(scene: &Scene, origin: Vector, dir: Vector, max_t: f32) -> Option<Hit> {
    let hf = &*scene.terrain;
    let mut best = march(hf, origin, dir, max_t).map(|h| Hit {
        t: h.t,
        normal: triangle_normal(hf, &h),
        kind: HitKind::Terrain,
    });
    for (i, s) in scene.spheres.iter().enumerate() {
        let limit = best.map_or(max_t, |b| b.t);
        if let Some(t) = ray_sphere(origin, dir, s, limit) {
            let normal = (origin + dir * t - s.center) / s.radius;
            best = Some(Hit {
                t,
                normal,
                kind: HitKind::Sphere(i),
            });
        }
    }
    best
}

/// Entry parameter of the ray into the sphere, if within `max_t`; `None` from inside.
pub(crate) fn ray_sphere(o: Vector, d: Vector, s: &Sphere, max_t: f32) -> Option<f32> {
    let oc = o - s.center;
    let b = oc.dot(d);
    let c = oc.dot(oc) - s.radius * s.radius;
    if c < 0.0 || b > 0.0 {
        return None; // inside, or moving away
    }
    let a = d.dot(d);
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    (t <= max_t).then_some(t)
}

/// Upward unit normal of the triangle a terrain hit lies on.
pub(crate) fn triangle_normal(hf: &Heightfield, hit: &TerrainHit) -> Vector {
    let [a, b] = hit.grad;
    Vector::new(-a, -b, hf.cell_size()).normalize()
}

/// Heights at (r, c), (r, c + 1), (r + 1, c), (r + 1, c + 1).
#[inline(always)]
fn corners(hf: &Heightfield, r: usize, c: usize) -> [f32; 4] {
    let (h, cols) = (hf.heights(), hf.cols());
    let i = r * cols + c;
    [h[i], h[i + 1], h[i + cols], h[i + cols + 1]]
}

/// The ray in grid units: `u`, `v` are continuous column/row coordinates, `z` metres.
struct GridRay {
    u0: f32,
    v0: f32,
    z0: f32,
    du: f32,
    dv: f32,
    dz: f32,
    /// `1 / (du − dv)`: where the ray crosses a cell diagonal.
    inv_diag: f32,
}

/// `min` without NaN handling: one instruction in the hot loop.
#[inline(always)]
fn fmin(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// `max` without NaN handling.
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// `if c { a } else { b }` by bit masks: the branch it would otherwise compile to
/// is taken at random (which triangle a point lies over), so mispredicts.
#[inline(always)]
fn select(c: bool, a: f32, b: f32) -> f32 {
    let m = (c as u32).wrapping_neg();
    f32::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// `d`, or a tiny positive number in its place when it is zero, so exit
/// parameters come out huge instead of NaN and the loop needs no special case.
#[inline(always)]
fn nonzero(d: f32) -> f32 {
    if d == 0.0 {
        1e-30
    } else {
        d
    }
}

/// Index of the node holding coordinate `x` (in node units) when moving with
/// sign `d`: on a boundary, the node ahead. Clamped to `0..n`.
#[inline(always)]
fn node_index(x: f32, d: f32, n: usize) -> i32 {
    let f = x.max(0.0) as i32; // floor, as x ≥ 0
    let f = if d < 0.0 && f as f32 == x {
        (f - 1).max(0)
    } else {
        f
    };
    f.min(n as i32 - 1)
}

/// Level the marcher starts at: near the sensor the ground is close, so coarse
/// nodes rarely clear; skipping climbs the pyramid from there.
const START_LEVEL: usize = 2;

/// The marcher behind [`cast_ray`]: walks the pyramid, skipping every node the
/// ray clears, and tests the triangles of each cell it cannot skip.
#[inline]
pub(crate) fn march(hf: &Heightfield, o: Vector, d: Vector, max_t: f32) -> Option<TerrainHit> {
    march_from::<true>(hf, o, d, 0.0, max_t)
}

/// [`march`] over `min_t ≤ t ≤ max_t` only. Without `SKIP` it walks the cells
/// one by one, never climbing the pyramid: cheapest when `min_t` is known to be
/// close to the hit.
///
/// Always inlined: in the camera's pixel loop the origin and range are the same for
/// every ray, so much of the set-up is hoisted out of the loop (15 % of a frame).
#[inline(always)]
pub(crate) fn march_from<const SKIP: bool>(
    hf: &Heightfield,
    o: Vector,
    d: Vector,
    min_t: f32,
    max_t: f32,
) -> Option<TerrainHit> {
    let pyr = hf.pyramid();
    let g = &pyr.grid;
    let (du, dv, dz) = (nonzero(d.x * g.inv_cell), nonzero(d.y * g.inv_cell), d.z);
    // Four of the set-up's five divisions in one SIMD division (the same bits as
    // one at a time): reciprocals for the DDA, and where the ray meets the z slab.
    let q = Vec4::new(1.0, 1.0, g.z_lo - o.z, g.z_hi - o.z) / Vec4::new(du, dv, dz, dz);
    let (iu, iv) = (q.x, q.y);
    let ray = GridRay {
        u0: (o.x - g.min_x) * g.inv_cell,
        v0: (o.y - g.min_y) * g.inv_cell,
        z0: o.z,
        du,
        dv,
        dz,
        inv_diag: 1.0 / (du - dv),
    };
    let (pu, pv) = ((du > 0.0) as i32, (dv > 0.0) as i32);
    // Index steps (±1), and node exits as `index · (size · iu) + cu`.
    let steps = Steps {
        iu,
        iv,
        cu: -ray.u0 * iu,
        cv: -ray.v0 * iv,
        pu,
        pv,
    };
    // A walk that never climbs and starts on the grid needs no clipping: it ends at
    // the cell edge where it leaves the grid, and the slabs would only spare it cells
    // it passes wholly above or below. That is most of the set-up of the camera's
    // rays lent a start, which hit a cell or two on.
    let (u, v) = (ray.u0 + du * min_t, ray.v0 + dv * min_t);
    if !SKIP && u >= 0.0 && v >= 0.0 && u <= g.max_u && v <= g.max_v && min_t <= max_t {
        let (nc, nr) = pyr.dims(0);
        let (i, j) = (node_index(u, du, nc), node_index(v, dv, nr));
        let za = ray.z0 + dz * min_t;
        return match walk_cells(hf, &ray, &steps, (i, j), (min_t, za), max_t, false) {
            Walk::Hit(hit) => Some(hit),
            Walk::Miss | Walk::Climb(..) => None,
        };
    }
    // Clip [min_t, max_t] to the grid's box (slabs in u, v and z).
    let (a, b) = (-ray.u0 * iu, (g.max_u - ray.u0) * iu);
    let (mut t0, mut t1) = (fmax(min_t, fmin(a, b)), fmin(max_t, fmax(a, b)));
    let (a, b) = (-ray.v0 * iv, (g.max_v - ray.v0) * iv);
    (t0, t1) = (fmax(t0, fmin(a, b)), fmin(t1, fmax(a, b)));
    if dz != 0.0 {
        let (a, b) = (q.z, q.w);
        (t0, t1) = (fmax(t0, fmin(a, b)), fmin(t1, fmax(a, b)));
    } else if !(g.z_lo..=g.z_hi).contains(&ray.z0) {
        return None;
    }
    if t0.is_nan() || t1.is_nan() || t0 > t1 {
        return None; // empty, or NaN input
    }
    let (su, sv) = (2 * pu - 1, 2 * pv - 1);
    let (cu, cv) = (steps.cu, steps.cv);
    let top = if SKIP { pyr.levels() - 1 } else { 0 };
    let mut t = t0;
    let mut za = ray.z0 + dz * t;
    let mut k = START_LEVEL.min(top);
    let (mut i, mut j) = {
        let (nc, nr) = pyr.dims(k);
        let size = node_size(k);
        let (u, v) = (ray.u0 + du * t, ray.v0 + dv * t);
        (node_index(u / size, du, nc), node_index(v / size, dv, nr))
    };
    loop {
        if k == 0 {
            match walk_cells(hf, &ray, &steps, (i, j), (t, za), t1, top > 0) {
                Walk::Hit(hit) => return Some(hit),
                Walk::Miss => return None,
                Walk::Climb(ij, tz) => {
                    (k, (i, j), (t, za)) = (1, ij, tz);
                    continue;
                }
            }
        }
        let size = node_size(k);
        // Parameters where the ray leaves node (i, j) through its u and v sides.
        let tu = (i + pu) as f32 * (size * iu) + cu;
        let tv = (j + pv) as f32 * (size * iv) + cv;
        let step_u = tu <= tv;
        let t_exit = fmax(fmin(if step_u { tu } else { tv }, t1), t);
        let zb = ray.z0 + dz * t_exit;
        let [lo, hi] = pyr.node(k, i as usize, j as usize);
        if fmin(za, zb) <= hi && fmax(za, zb) >= lo {
            // Descend into the child holding the ray at t; on a tie, the one ahead.
            k -= 1;
            let half = 0.5 * size;
            let (u, v) = (ray.u0 + du * t, ray.v0 + dv * t);
            let (mu, mv) = ((2 * i + 1) as f32 * half, (2 * j + 1) as f32 * half);
            let right = (u > mu) | ((u == mu) & (pu == 1));
            let up = (v > mv) | ((v == mv) & (pv == 1));
            let (nc, nr) = pyr.dims(k);
            i = (2 * i + right as i32).min(nc as i32 - 1);
            j = (2 * j + up as i32).min(nr as i32 - 1);
            continue;
        }
        if t_exit >= t1 {
            return None;
        }
        (t, za) = (t_exit, zb);
        let (di, dj) = if step_u { (su, 0) } else { (0, sv) };
        (i, j) = (i + di, j + dj);
        let (nc, nr) = pyr.dims(k);
        if i as u32 >= nc as u32 || j as u32 >= nr as u32 {
            return None;
        }
        let crossed = (if step_u { i ^ pu } else { j ^ pv }) & 1 == 1;
        let climb = (crossed & (k < top)) as u32;
        k += climb as usize;
        i >>= climb;
        j >>= climb;
    }
}

/// Where a ray leaves node `i` of its level: `(i + pu) · size · iu + cu` (likewise in v).
struct Steps {
    iu: f32,
    iv: f32,
    cu: f32,
    cv: f32,
    /// 1 when the ray moves up the axis, else 0.
    pu: i32,
    pv: i32,
}

/// How a walk along the cells ended.
enum Walk {
    Hit(TerrainHit),
    /// Past `t1`, or off the grid.
    Miss,
    /// Entered a new parent in open space: the parent's index, and (t, z) there.
    Climb((i32, i32), (f32, f32)),
}

/// The cell-by-cell DDA from cell `ij` at parameter `t` (ray height `z`) to `t1`,
/// testing the triangles of every cell whose bounds the ray's span meets. With
/// `climb`, it stops to climb the pyramid on entering a new parent in open space.
///
/// Cell exits are computed afresh from the cell index, never accumulated, so a cell's
/// [t, t_exit] (and so the hit) does not depend on where the march started: a start
/// bound only saves work.
#[inline(always)]
fn walk_cells(
    hf: &Heightfield,
    ray: &GridRay,
    s: &Steps,
    (mut i, mut j): (i32, i32),
    (mut t, mut za): (f32, f32),
    t1: f32,
    climb: bool,
) -> Walk {
    let (cells, nc, nr) = hf.pyramid().cells();
    let (su, sv) = (2 * s.pu - 1, 2 * s.pv - 1);
    let mut tu = (i + s.pu) as f32 * s.iu + s.cu;
    let mut tv = (j + s.pv) as f32 * s.iv + s.cv;
    loop {
        let step_u = tu <= tv;
        let t_exit = fmax(fmin(if step_u { tu } else { tv }, t1), t);
        let zb = ray.z0 + ray.dz * t_exit;
        let [lo, hi] = cells[j as usize * nc + i as usize];
        let overlap = fmin(za, zb) <= hi && fmax(za, zb) >= lo;
        if overlap {
            if let Some(hit) = cell_hit(hf, ray, j as usize, i as usize, t, t_exit) {
                return Walk::Hit(hit);
            }
        }
        if t_exit >= t1 {
            return Walk::Miss;
        }
        (t, za) = (t_exit, zb);
        if step_u {
            i += su;
            tu = (i + s.pu) as f32 * s.iu + s.cu;
        } else {
            j += sv;
            tv = (j + s.pv) as f32 * s.iv + s.cv;
        }
        if i as u32 >= nc as u32 || j as u32 >= nr as u32 {
            return Walk::Miss; // also catches stepping below 0
        }
        // In open space, entering a new parent (moving up an axis when the new index
        // is even, down when odd): try skipping a level up.
        let crossed = (if step_u { i ^ s.pu } else { j ^ s.pv }) & 1 == 1;
        if climb && !overlap && crossed {
            return Walk::Climb((i >> 1, j >> 1), (t, za));
        }
    }
}

/// Side of a level-`k` node in cells: 2^k.
#[inline(always)]
fn node_size(k: usize) -> f32 {
    f32::from_bits((127 + k as u32) << 23)
}

/// First zero of the gap `g` on the ray piece `[ta, tb]` inside cell (r, c).
#[inline(always)]
fn cell_hit(
    hf: &Heightfield,
    ray: &GridRay,
    r: usize,
    c: usize,
    ta: f32,
    tb: f32,
) -> Option<TerrainHit> {
    let [h00, h01, h10, h11] = corners(hf, r, c);
    // Ray origin in the cell's local (fu, fv) coordinates.
    let (cu, cv) = (ray.u0 - c as f32, ray.v0 - r as f32);
    let gap = |t: f32| {
        let (fu, fv) = (cu + ray.du * t, cv + ray.dv * t);
        // Both triangles' planes, then the one this point lies over.
        let lower = h00 + (h01 - h00) * fu + (h11 - h01) * fv;
        let upper = h00 + (h11 - h10) * fu + (h10 - h00) * fv;
        let s = select(fu >= fv, lower, upper);
        ray.z0 + ray.dz * t - s
    };
    let hit = |t: f32, tm: f32| {
        let (fu, fv) = (cu + ray.du * t, cv + ray.dv * t);
        let upper = cv + ray.dv * tm > cu + ray.du * tm;
        TerrainHit {
            t,
            nearest: (r + (fv >= 0.5) as usize) * hf.cols() + c + (fu >= 0.5) as usize,
            grad: if upper {
                [h11 - h10, h10 - h00]
            } else {
                [h01 - h00, h11 - h01]
            },
        }
    };
    let (ga, gb) = (gap(ta), gap(tb));
    // Where the ray crosses the diagonal fu = fv, the surface changes triangle.
    let td = (cv - cu) * ray.inv_diag;
    if td > ta && td < tb {
        let gd = gap(td);
        if let Some(t) = crossing(ta, ga, td, gd) {
            return Some(hit(t, 0.5 * (ta + td)));
        }
        crossing(td, gd, tb, gb).map(|t| hit(t, 0.5 * (td + tb)))
    } else {
        crossing(ta, ga, tb, gb).map(|t| hit(t, 0.5 * (ta + tb)))
    }
}

/// Zero of the linear gap between (ta, ga) and (tb, gb), if it changes sign there.
#[inline(always)]
fn crossing(ta: f32, ga: f32, tb: f32, gb: f32) -> Option<f32> {
    if ga == 0.0 {
        Some(ta)
    } else if (ga > 0.0) != (gb > 0.0) {
        Some(ta + (tb - ta) * (ga / (ga - gb)))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cell walk from a start (clipped or not) finds the hit the full pyramid
    /// march from 0 finds, for starts on and off the grid, before the hit or not.
    #[test]
    fn walking_from_a_start_agrees_with_the_full_march() {
        let n = 120;
        let h = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f32 * 0.5 - 30.0, (i / n) as f32 * 0.5 - 30.0);
                1.5 * (0.13 * x).sin() * (0.07 * y).cos() + 0.2 * (1.1 * x - 0.7 * y).sin()
            })
            .collect();
        let hf = Heightfield::new(n, n, 0.5, h).unwrap();
        let (mut on_grid, mut off_grid, mut misses) = (0, 0, 0);
        for k in 0..6000 {
            let f = |m: u32| ((k * m) % 1000) as f32 / 1000.0;
            // Origins inside the grid and up to 10 m beyond its ±29.75 m edges.
            let o = Vector::new(
                80.0 * f(7919) - 40.0,
                80.0 * f(104_729) - 40.0,
                3.0 + 4.0 * f(31),
            );
            let (az, el) = (std::f32::consts::TAU * f(613), -1.4 * f(389) - 0.05);
            let d = Vector::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let full = march(&hf, o, d, 80.0).map(|h| h.t);
            // Start at a fraction of the way to the hit (or anywhere, for a miss).
            let start = full.unwrap_or(80.0) * f(17);
            let walked = march_from::<false>(&hf, o, d, start, 80.0).map(|h| h.t);
            match (full, walked) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-4, "ray {k}: {a} vs {b}"),
                (None, None) => misses += 1,
                _ => panic!("ray {k} from {o:?} along {d:?}: {full:?} against {walked:?}"),
            }
            let (u, v) = ((o + d * start).x, (o + d * start).y);
            if u.abs() < 29.75 && v.abs() < 29.75 {
                on_grid += 1;
            } else {
                off_grid += 1;
            }
        }
        // Both paths of the set-up, and misses, are exercised.
        assert!(
            on_grid > 1000 && off_grid > 1000 && misses > 100,
            "{on_grid} {off_grid} {misses}"
        );
    }
}
