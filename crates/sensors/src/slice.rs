//! Cross-sections of the terrain with a plane through a sensor.
//!
//! A LiDAR's beams, and one image row of camera rays, all lie in one plane through
//! the sensor. Where the triangulated surface crosses that plane it leaves a set of
//! straight segments (the surface and the plane are both flat on each triangle), and
//! a beam's first hit is its nearest crossing of those segments. Walking the min/max
//! pyramid top-down visits only nodes the plane cuts, so a whole fan of rays costs
//! about as much as the length of the cross-section, not rays × distance.

use parry3d::math::Vector;

use crate::Heightfield;

/// A plane through `origin` and what part of it to walk.
pub(crate) struct Plane {
    /// A point of the plane: the sensor (world, metres).
    pub origin: Vector,
    /// Unit normal.
    pub normal: Vector,
    /// Only crossings within this distance of the origin (metres) are wanted.
    pub range: f32,
    /// Nodes wholly inside both half-spaces `m · (p − origin) > 0` are skipped: the
    /// convex wedge behind a LiDAR that no beam covers.
    pub hidden: Option<[Vector; 2]>,
}

/// Calls `emit(q0, q1)` for every segment (end points in world coordinates, on the
/// plane) where the terrain surface crosses `plane` within its range and outside
/// its hidden wedge: one segment per triangle the plane cuts.
pub(crate) fn crossings(hf: &Heightfield, plane: &Plane, mut emit: impl FnMut(Vector, Vector)) {
    let pyr = hf.pyramid();
    let g = &pyr.grid;
    let cs = hf.cell_size();
    let o = plane.origin;
    let (max_x, max_y) = (g.min_x + g.max_u * cs, g.min_y + g.max_v * cs);
    let range2 = plane.range * plane.range;
    // Depth-first over (level, col, row); each level pushes at most 3 pending siblings.
    let mut stack = [(0u32, 0u32, 0u32); 4 * 32];
    let mut len = 1;
    stack[0] = ((pyr.levels() - 1) as u32, 0, 0);
    while len > 0 {
        len -= 1;
        let (k, i, j) = stack[len];
        let [lo, hi] = pyr.node(k as usize, i as usize, j as usize);
        // The node's box in world coordinates.
        let size = cs * (1u32 << k) as f32;
        let (x0, y0) = (g.min_x + i as f32 * size, g.min_y + j as f32 * size);
        let (x1, y1) = (fmin(x0 + size, max_x), fmin(y0 + size, max_y));
        let dx = fmax(fmax(x0 - o.x, o.x - x1), 0.0);
        let dy = fmax(fmax(y0 - o.y, o.y - y1), 0.0);
        if dx * dx + dy * dy > range2 {
            continue;
        }
        let (lo3, hi3) = (Vector::new(x0, y0, lo) - o, Vector::new(x1, y1, hi) - o);
        let (f_lo, f_hi) = interval(plane.normal, lo3, hi3);
        if f_lo > 0.0 || f_hi < 0.0 {
            continue; // wholly on one side of the plane
        }
        if let Some([m1, m2]) = plane.hidden {
            if interval(m1, lo3, hi3).0 > 0.0 && interval(m2, lo3, hi3).0 > 0.0 {
                continue;
            }
        }
        if k == 0 {
            cell_crossings(hf, plane, j as usize, i as usize, &mut emit);
            continue;
        }
        let (nc, nr) = pyr.dims(k as usize - 1);
        let (ci, cj) = (2 * i, 2 * j);
        let (right, up) = (((ci + 1) as usize) < nc, ((cj + 1) as usize) < nr);
        stack[len] = (k - 1, ci, cj);
        len += 1;
        if right {
            stack[len] = (k - 1, ci + 1, cj);
            len += 1;
        }
        if up {
            stack[len] = (k - 1, ci, cj + 1);
            len += 1;
        }
        if right && up {
            stack[len] = (k - 1, ci + 1, cj + 1);
            len += 1;
        }
    }
}

/// Range of `m · p` over the box with corners `lo`, `hi`.
#[inline(always)]
fn interval(m: Vector, lo: Vector, hi: Vector) -> (f32, f32) {
    let near = Vector::new(
        pick(m.x, lo.x, hi.x),
        pick(m.y, lo.y, hi.y),
        pick(m.z, lo.z, hi.z),
    );
    let far = Vector::new(
        pick(m.x, hi.x, lo.x),
        pick(m.y, hi.y, lo.y),
        pick(m.z, hi.z, lo.z),
    );
    (m.dot(near), m.dot(far))
}

/// `lo` where `m ≥ 0`, else `hi`: the box corner coordinate minimising `m · p`.
#[inline(always)]
fn pick(m: f32, lo: f32, hi: f32) -> f32 {
    if m >= 0.0 {
        lo
    } else {
        hi
    }
}

/// `min` without NaN handling.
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

/// The (up to two) segments of cell (r, c): one per triangle the plane cuts.
fn cell_crossings(
    hf: &Heightfield,
    plane: &Plane,
    r: usize,
    c: usize,
    emit: &mut impl FnMut(Vector, Vector),
) {
    let (x, y) = (hf.x_of_col(c), hf.y_of_row(r));
    let cs = hf.cell_size();
    let p = |dr: usize, dc: usize| {
        Vector::new(
            x + dc as f32 * cs,
            y + dr as f32 * cs,
            hf.height(r + dr, c + dc),
        )
    };
    let (p00, p01, p10, p11) = (p(0, 0), p(0, 1), p(1, 0), p(1, 1));
    let f = |q: Vector| plane.normal.dot(q - plane.origin);
    let (f00, f01, f10, f11) = (f(p00), f(p01), f(p10), f(p11));
    // Lower triangle holds (r, c + 1), upper holds (r + 1, c): the marcher's split.
    for (a, b, fa, fb) in [(p01, p00, f01, f00), (p10, p00, f10, f00)] {
        // Triangle (a, b = p00, p11); a vertex counts as "above" when f ≥ 0, so
        // neighbouring triangles agree on every shared crossing point.
        let mut pts = [Vector::ZERO; 2];
        let mut m = 0;
        for (u, v, fu, fv) in [(a, b, fa, fb), (b, p11, fb, f11), (p11, a, f11, fa)] {
            if (fu >= 0.0) != (fv >= 0.0) && m < 2 {
                pts[m] = u + (v - u) * (fu / (fu - fv));
                m += 1;
            }
        }
        if m == 2 {
            emit(pts[0], pts[1]);
        }
    }
}
