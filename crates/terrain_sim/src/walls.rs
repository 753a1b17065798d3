//! Rock walls: long, steep ridges that a Jackal can neither climb nor push through.
//!
//! The perception benchmark (`route_scale="blocked"` in Python) lays them over the
//! procedural terrain, so that the straight line between goalpoints can be made to cross
//! one: a controller that never looks drives into the wall, one that sees it steers round.
//! Where the walls stand is decided by the caller (Python draws them from the terrain
//! seed); this file only shapes them. A wall is a segment with a flat top and cosine
//! flanks, following the ground below it (its height is added to the terrain's); where
//! walls overlap, the taller one counts.

use crate::error::Result;
use crate::SimError;

/// One wall: a segment from `a` to `b` (world x, y in metres) standing `height` metres
/// above the ground beneath it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall {
    /// First end (x, y), m.
    pub a: [f64; 2],
    /// Second end (x, y), m.
    pub b: [f64; 2],
    /// Height above the ground, m.
    pub height: f64,
}

/// Half-width of a wall's flat top (m).
pub const TOP: f64 = 0.3;
/// Width of each cosine flank, from the top's edge to the ground (m). A wall of 0.9 m
/// with 0.45 m flanks has faces steeper than 70° at their middle, far past the 20° the
/// planner allows and the ~27° the wheels can climb.
pub const FLANK: f64 = 0.45;

impl Wall {
    /// Checks that the ends are finite and the height in (0, 10] m.
    pub fn validate(&self) -> Result<()> {
        let finite = self.a.iter().chain(&self.b).all(|v| v.is_finite());
        if !(finite && self.height > 0.0 && self.height <= 10.0) {
            return Err(SimError::Config {
                field: "walls",
                message: format!(
                    "each wall needs finite ends and a height in (0, 10] m, got {self:?}"
                ),
            });
        }
        Ok(())
    }

    /// Distance (m) from world (x, y) to the wall's centre line.
    pub fn distance(&self, x: f64, y: f64) -> f64 {
        let (ux, uy) = (self.b[0] - self.a[0], self.b[1] - self.a[1]);
        let len2 = ux * ux + uy * uy;
        let t = if len2 > 0.0 {
            (((x - self.a[0]) * ux + (y - self.a[1]) * uy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (x - self.a[0] - t * ux).hypot(y - self.a[1] - t * uy)
    }
}

/// A wall's height profile at distance `d` (m) from its centre line.
pub fn profile(height: f64, d: f64) -> f64 {
    if d <= TOP {
        height
    } else if d < TOP + FLANK {
        height * 0.5 * (1.0 + (std::f64::consts::PI * (d - TOP) / FLANK).cos())
    } else {
        0.0
    }
}

/// Adds `walls` to an `n × n` grid of `heights` at spacing `cs` with its centre at the
/// origin, and marks every sample a wall raises by more than 5 cm in `rock_mask`.
pub fn add_walls(heights: &mut [f32], rock_mask: &mut [bool], n: usize, cs: f64, walls: &[Wall]) {
    if walls.is_empty() {
        return;
    }
    let half = 0.5 * (n - 1) as f64 * cs;
    let reach = TOP + FLANK;
    let to_idx = |v: f64| ((v + half) / cs).clamp(0.0, (n - 1) as f64);
    let mut layer = vec![0.0f64; n * n];
    for wall in walls {
        let (lo_x, hi_x) = (wall.a[0].min(wall.b[0]), wall.a[0].max(wall.b[0]));
        let (lo_y, hi_y) = (wall.a[1].min(wall.b[1]), wall.a[1].max(wall.b[1]));
        let (c0, c1) = (
            to_idx(lo_x - reach).floor() as usize,
            to_idx(hi_x + reach).ceil() as usize,
        );
        let (r0, r1) = (
            to_idx(lo_y - reach).floor() as usize,
            to_idx(hi_y + reach).ceil() as usize,
        );
        for r in r0..=r1 {
            let y = -half + r as f64 * cs;
            for c in c0..=c1 {
                let x = -half + c as f64 * cs;
                let i = r * n + c;
                layer[i] = layer[i].max(profile(wall.height, wall.distance(x, y)));
            }
        }
    }
    for (i, add) in layer.into_iter().enumerate() {
        heights[i] += add as f32;
        if add > 0.05 {
            rock_mask[i] = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_is_flat_on_top_half_way_mid_flank_and_zero_past_it() {
        assert_eq!(profile(1.2, 0.0), 1.2);
        assert_eq!(profile(1.2, TOP), 1.2);
        assert!((profile(1.2, TOP + 0.5 * FLANK) - 0.6).abs() < 1e-12);
        assert_eq!(profile(1.2, TOP + FLANK), 0.0);
    }

    #[test]
    fn flank_of_the_lowest_wall_is_steeper_than_seventy_degrees_at_its_middle() {
        // d/dd of h·(1 + cos(π (d − top)/flank))/2 at its middle is h·π / (2·flank).
        let slope = 0.9 * std::f64::consts::PI / (2.0 * FLANK);
        assert!(slope.atan().to_degrees() > 70.0);
    }

    #[test]
    fn a_wall_raises_exactly_its_footprint_by_its_profile() {
        let (n, cs) = (41, 0.25); // 10 m a side, centre at the origin
        let mut h = vec![0.5f32; n * n];
        let mut mask = vec![false; n * n];
        add_walls(&mut h, &mut mask, n, cs, &[]);
        assert!(h.iter().all(|v| *v == 0.5) && !mask.iter().any(|m| *m));
        let wall = Wall {
            a: [-2.0, 0.0],
            b: [2.0, 0.0],
            height: 1.0,
        };
        add_walls(&mut h, &mut mask, n, cs, &[wall]);
        let at = |x: f64, y: f64| {
            let (c, r) = ((x / cs) as i64 + 20, (y / cs) as i64 + 20);
            h[r as usize * n + c as usize] - 0.5
        };
        assert_eq!(at(0.0, 0.0), 1.0); // on the centre line
        assert_eq!(at(2.0, 0.25), 1.0); // on the top, at an end
        assert!((at(0.0, 0.5) as f64 - profile(1.0, 0.5)).abs() < 1e-6); // on the flank
        assert_eq!(at(0.0, 1.0), 0.0); // past the flank
        assert_eq!(at(3.0, 0.0), 0.0); // past the end
        assert!(mask[20 * n + 20] && !mask[24 * n + 20]);
    }

    #[test]
    fn bad_walls_name_the_field() {
        let bad = Wall {
            a: [0.0, f64::NAN],
            b: [1.0, 0.0],
            height: 1.0,
        };
        assert!(matches!(
            bad.validate(),
            Err(SimError::Config { field: "walls", .. })
        ));
        let flat = Wall { height: 0.0, ..bad };
        assert!(flat.validate().is_err());
    }
}
