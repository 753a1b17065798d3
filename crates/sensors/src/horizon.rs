//! Conservative elevation bounds of the terrain around one viewpoint, so rays
//! that share an origin (a camera frame, a LiDAR scan) can skip terrain they
//! provably cannot hit.
//!
//! Space around the origin is cut into azimuth wedges × distance rings. For each
//! sector the pyramid gives a height bound `H`, hence a bound on the slope
//! `(z − z₀) / s` of any terrain point in it. A ray can only meet the surface in a
//! sector whose bound reaches the ray's own slope `dz / |d_xy|`: before the first
//! such ring it cannot hit, and with no such ring it hits nothing in range. The
//! exact marcher then starts at that ring, so results are unchanged.

use parry3d::math::Vector;

use crate::Heightfield;

/// Azimuth wedges over the full circle (a multiple of 4, so no wedge straddles an axis).
/// Since the camera's lent rays skip these bounds, coarse sectors (cheaper to fill)
/// pay: 32 × 20 renders 4 % faster than 64 × 37 rings at 15 % growth.
const WEDGES: usize = 32;
/// Distance rings out to the range (the first ends at 0.4 m of 60).
const RINGS: usize = 20;
/// Growth of ring radii: each ring is 30 % farther out than the last.
const RING_GROWTH: f32 = 1.3;

/// A unit ray direction with its horizontal part: what the start bounds of
/// [`Horizon`] and the camera's column coherence need, computed once per ray.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Heading {
    /// The unit direction.
    pub d: Vector,
    /// `|d_xy|`, and its reciprocal.
    pub horiz: f32,
    pub inv_h: f32,
    /// Unit horizontal direction `d_xy / |d_xy|`.
    pub u: [f32; 2],
    /// Slope: rise per horizontal metre, `d_z / |d_xy|`.
    pub m: f32,
}

impl Heading {
    /// `None` for a (nearly) vertical ray, which has no azimuth to speak of.
    #[inline]
    pub fn new(d: Vector) -> Option<Self> {
        let horiz = (d.x * d.x + d.y * d.y).sqrt();
        if horiz < 1e-6 {
            return None;
        }
        let inv_h = 1.0 / horiz;
        Some(Self {
            d,
            horiz,
            inv_h,
            u: [d.x * inv_h, d.y * inv_h],
            m: d.z * inv_h,
        })
    }
}

/// Lazily filled sector bounds for one origin; lives on the caller's stack.
pub(crate) struct Horizon<'a> {
    hf: &'a Heightfield,
    origin: Vector,
    /// Ring edges (horizontal distance, metres): `edge[0] = 0`, last ≥ range.
    edge: [f32; RINGS + 1],
    /// Per wedge and ring: bound on the terrain slope in this ring and all nearer
    /// ones (a running maximum); valid where `done[wedge]`.
    slope: [[f32; RINGS]; WEDGES],
    done: [bool; WEDGES],
}

impl<'a> Horizon<'a> {
    /// Bounds for rays from `origin` out to `range` metres.
    pub fn new(hf: &'a Heightfield, origin: Vector, range: f32) -> Self {
        let mut edge = [0.0; RINGS + 1];
        let mut s = range * 1.001;
        for e in edge[1..].iter_mut().rev() {
            *e = s;
            s /= RING_GROWTH;
        }
        Self {
            hf,
            origin,
            edge,
            slope: [[0.0; RINGS]; WEDGES],
            done: [false; WEDGES],
        }
    }

    /// Smallest `t` at which the unit ray along `h` can meet the terrain, or
    /// `None` when it cannot within the range.
    #[inline]
    pub fn start(&mut self, h: &Heading) -> Option<f32> {
        let w =
            ((pseudo_angle(h.d.x, h.d.y) * (WEDGES as f32 / 4.0)) as i32 as usize).min(WEDGES - 1);
        if !self.done[w] {
            self.fill(w);
        }
        // The bounds are running maxima (sorted), so the first ring reaching m is the
        // number of rings below it: a branch-free count, which vectorises.
        let q: usize = self.slope[w].iter().map(|&b| (b < h.m) as usize).sum();
        (q < RINGS).then(|| self.edge[q] * h.inv_h)
    }

    /// Computes the ring bounds of wedge `w`.
    #[cold]
    fn fill(&mut self, w: usize) {
        let step = 4.0 / WEDGES as f32;
        let (a, b) = (unit_of(w as f32 * step), unit_of((w + 1) as f32 * step));
        let z0 = self.origin.z;
        let mut running = f32::NEG_INFINITY;
        for q in 0..RINGS {
            let (s0, s1) = (self.edge[q], self.edge[q + 1]);
            // Within one quadrant x and y are monotone along each arc, so the
            // sector's four corners bound it.
            let corners = [a * s0, b * s0, a * s1, b * s1];
            let (mut lo, mut hi) = (corners[0], corners[0]);
            for c in &corners[1..] {
                (lo, hi) = (lo.min(*c), hi.max(*c));
            }
            let h = max_height_in(
                self.hf,
                self.origin.x + lo.x,
                self.origin.x + hi.x,
                self.origin.y + lo.y,
                self.origin.y + hi.y,
            );
            let dz = h - z0;
            let bound = if dz >= 0.0 {
                if s0 > 0.0 {
                    dz / s0
                } else {
                    f32::INFINITY
                }
            } else {
                dz / s1
            };
            // Store running maxima: ring q's entry bounds every ring up to q.
            running = running.max(bound);
            self.slope[w][q] = running;
        }
        self.done[w] = true;
    }
}

/// A monotone stand-in for the azimuth of (x, y), in [0, 4) counter-clockwise
/// from +x (one unit per quadrant), without trigonometry.
#[inline(always)]
fn pseudo_angle(x: f32, y: f32) -> f32 {
    let p = y / (x.abs() + y.abs());
    if x < 0.0 {
        2.0 - p
    } else if y < 0.0 {
        4.0 + p
    } else {
        p
    }
}

/// Unit horizontal direction with pseudo-angle `q` (the inverse of [`pseudo_angle`]).
fn unit_of(q: f32) -> parry3d::math::Vec2 {
    let p = if q < 1.0 {
        q
    } else if q < 3.0 {
        2.0 - q
    } else {
        q - 4.0
    };
    let x = 1.0 - p.abs();
    let x = if (1.0..3.0).contains(&q) { -x } else { x };
    parry3d::math::Vec2::new(x, p).normalize()
}

/// Upper bound on the terrain height over the world box `[x0, x1] × [y0, y1]`
/// (−∞ when the box misses the grid), from at most 3 × 3 pyramid nodes.
fn max_height_in(hf: &Heightfield, x0: f32, x1: f32, y0: f32, y1: f32) -> f32 {
    let pyr = hf.pyramid();
    let g = &pyr.grid;
    let (u0, u1) = ((x0 - g.min_x) * g.inv_cell, (x1 - g.min_x) * g.inv_cell);
    let (v0, v1) = ((y0 - g.min_y) * g.inv_cell, (y1 - g.min_y) * g.inv_cell);
    if u1 < 0.0 || v1 < 0.0 || u0 > g.max_u || v0 > g.max_v {
        return f32::NEG_INFINITY;
    }
    let (nc, nr) = pyr.dims(0);
    let cell = |x: f32, n: usize| (x.max(0.0).min(n as f32 - 1.0) as i32) as usize;
    let (c0, c1, r0, r1) = (cell(u0, nc), cell(u1, nc), cell(v0, nr), cell(v1, nr));
    // The level whose nodes are at least half the box wide: ≤ 3 nodes per axis.
    let span = (c1 - c0).max(r1 - r0) + 1;
    let k = (usize::BITS - (span / 2).leading_zeros()) as usize;
    let k = k.min(pyr.levels() - 1);
    let mut h = f32::NEG_INFINITY;
    for j in r0 >> k..=r1 >> k {
        for i in c0 >> k..=c1 >> k {
            h = h.max(pyr.node(k, i, j)[1]);
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pseudo_angle_round_trips_and_is_monotone() {
        let mut last = -1.0;
        for i in 0..64 {
            let a = i as f32 / 64.0 * std::f32::consts::TAU + 0.01;
            let q = pseudo_angle(a.cos(), a.sin());
            assert!(q > last, "not monotone at {a}");
            last = q;
            let u = unit_of(q);
            assert!(
                (u.x - a.cos()).abs() < 1e-5 && (u.y - a.sin()).abs() < 1e-5,
                "{a}: {u:?}"
            );
        }
    }

    #[test]
    fn starting_at_the_bound_changes_no_hit() {
        // Bumpy 200 × 200 grid at 0.4 m; rays from three viewpoints in all directions.
        let n = 200;
        let h = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f32 * 0.4 - 40.0, (i / n) as f32 * 0.4 - 40.0);
                2.0 * (0.11 * x).sin() * (0.08 * y).cos() + 0.3 * (0.9 * x + 1.3 * y).sin()
            })
            .collect();
        let hf = Heightfield::new(n, n, 0.4, h).unwrap();
        let mut skipped = 0;
        for (x, y) in [(0.0, 0.0), (-25.0, 13.0), (30.0, -31.0)] {
            let origin = Vector::new(x, y, hf.height_at(x, y) + 0.4);
            let mut hz = Horizon::new(&hf, origin, 60.0);
            for k in 0..4000 {
                let (az, el) = (
                    k as f32 * 0.0157,
                    ((k * 7919) % 1000) as f32 / 1000.0 * 1.2 - 0.8,
                );
                let d = Vector::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                let exact = crate::raycast::cast_ray(&hf, origin, d, 60.0);
                let fast = Heading::new(d)
                    .map_or(Some(0.0), |h| hz.start(&h))
                    .inspect(|&t0| skipped += (t0 > 0.0) as usize)
                    .and_then(|t0| crate::raycast::march_from::<false>(&hf, origin, d, t0, 60.0))
                    .map(|h| h.t);
                match (exact, fast) {
                    (Some(a), Some(b)) => assert!((a - b).abs() < 1e-4, "{k}: {a} vs {b}"),
                    (None, None) => {}
                    _ => panic!("ray {k} from {origin:?}: exact {exact:?}, bounded {fast:?}"),
                }
            }
        }
        assert!(
            skipped > 3000,
            "the bound should let most rays start late ({skipped})"
        );
    }

    #[test]
    fn box_maximum_covers_every_sample_inside() {
        let h: Vec<f32> = (0..50 * 40)
            .map(|i| ((i * 37 % 101) as f32).sin())
            .collect();
        let hf = Heightfield::new(40, 50, 0.5, h).unwrap();
        for (x0, x1, y0, y1) in [
            (-3.0, 2.0, -1.0, 4.0),
            (0.1, 0.2, 0.1, 0.2),
            (-20.0, 20.0, -9.0, 9.0),
        ] {
            let bound = max_height_in(&hf, x0, x1, y0, y1);
            for r in 0..40 {
                for c in 0..50 {
                    let (x, y) = (hf.x_of_col(c), hf.y_of_row(r));
                    if (x0..=x1).contains(&x) && (y0..=y1).contains(&y) {
                        assert!(hf.height(r, c) <= bound);
                    }
                }
            }
        }
        assert_eq!(
            max_height_in(&hf, 100.0, 101.0, 0.0, 1.0),
            f32::NEG_INFINITY
        );
    }
}
