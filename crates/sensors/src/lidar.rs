//! The planar LiDAR: `rays` beams evenly over `fov` in the sensor's x–y plane.

use std::sync::Arc;

use parry3d::math::{Mat3, Pose, Vector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::{check_len, check_pose, check_range};
use crate::slice::{crossings, Plane};
use crate::{Scene, SensorError};

/// LiDAR settings. Angles in radians, distances in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LidarConfig {
    /// Number of beams (default 675).
    pub rays: usize,
    /// Angular span of the fan, centred straight ahead (default 270° = 3π/2 rad).
    pub fov: f32,
    /// Maximum range in metres (default 30); readings are range / max_range.
    pub max_range: f32,
    /// Body → sensor pose (default 0.25 m above the chassis origin, level).
    pub mount: Pose,
    /// Standard deviation of the Gaussian range noise in metres (default 0 = off).
    pub noise_std: f32,
}

impl Default for LidarConfig {
    fn default() -> Self {
        Self {
            rays: 675,
            fov: 270f32.to_radians(),
            max_range: 30.0,
            mount: Pose::translation(0.0, 0.0, 0.25),
            noise_std: 0.0,
        }
    }
}

impl LidarConfig {
    /// Checks every field, naming the first bad one and its allowed range.
    pub fn validate(&self) -> Result<(), SensorError> {
        if !(2..=100_000).contains(&self.rays) {
            return Err(SensorError::InvalidConfig {
                field: "lidar.rays",
                value: self.rays.to_string(),
                allowed: "2..=100000",
            });
        }
        check_range(
            "lidar.fov",
            self.fov,
            1e-6,
            std::f32::consts::TAU,
            "(0, 2π] rad",
        )?;
        check_range(
            "lidar.max_range",
            self.max_range,
            1e-3,
            1e4,
            "[0.001, 10000] m",
        )?;
        check_range("lidar.noise_std", self.noise_std, 0.0, 1e3, "[0, 1000] m")?;
        check_pose("lidar.mount", &self.mount)
    }

    /// Body-frame yaw of beam `i`: `−fov/2 + i·fov/(rays − 1)` (0 = right, last = left).
    pub fn beam_yaw(&self, i: usize) -> f32 {
        -0.5 * self.fov + i as f32 * self.fov / (self.rays - 1) as f32
    }
}

/// A LiDAR with its beam directions precomputed and a seeded noise generator.
///
/// Cloning is cheap (the directions are shared), so snapshots copy the noise state.
#[derive(Clone, Debug)]
pub struct Lidar {
    config: LidarConfig,
    /// Unit beam directions in the sensor frame.
    dirs: Arc<[Vector]>,
    rng: ChaCha8Rng,
}

impl Lidar {
    /// Validates `config` and seeds the range noise with `seed`.
    pub fn new(config: LidarConfig, seed: u64) -> Result<Self, SensorError> {
        config.validate()?;
        let dirs = (0..config.rays)
            .map(|i| {
                let (s, c) = config.beam_yaw(i).sin_cos();
                Vector::new(c, s, 0.0)
            })
            .collect();
        Ok(Self {
            config,
            dirs,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The configuration this LiDAR was built with.
    pub fn config(&self) -> &LidarConfig {
        &self.config
    }

    /// The noise generator's state (for snapshots).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Restores the noise generator's state.
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// Scans the scene's terrain from the robot at `body_pose` (body → world).
    ///
    /// Writes range / max_range in [0, 1] per beam into `out` (`out.len() == rays`),
    /// 1.0 where nothing is hit within `max_range`. Beams tilt with the robot.
    /// Goal spheres are markers, not obstacles, and are not seen.
    pub fn scan(
        &mut self,
        scene: &Scene,
        body_pose: &Pose,
        out: &mut [f32],
    ) -> Result<(), SensorError> {
        check_len("lidar", self.config.rays, out.len())?;
        check_pose("body_pose", body_pose)?;
        let sensor = *body_pose * self.config.mount;
        let rot = Mat3::from_quat(sensor.rotation);
        let origin = sensor.translation;
        let (max_range, sigma) = (self.config.max_range, self.config.noise_std);
        // All beams lie in the sensor's x–y plane: cut the terrain with it once and
        // give each beam its nearest crossing (the same hit a ray cast finds).
        out.fill(f32::INFINITY);
        let (e1, e2) = (rot.x_axis, rot.y_axis);
        let (half, step) = (
            0.5 * self.config.fov,
            self.config.fov / (self.config.rays - 1) as f32,
        );
        // Behind a fan wider than 180° lies a convex wedge no beam covers: the part
        // counter-clockwise of the left edge and clockwise of the right one.
        let hidden = (std::f32::consts::FRAC_PI_2..std::f32::consts::PI)
            .contains(&half)
            .then(|| {
                let (s, c) = half.sin_cos();
                let (left, right) = (e1 * c + e2 * s, e1 * c - e2 * s);
                [rot.z_axis.cross(left), right.cross(rot.z_axis)]
            });
        let plane = Plane {
            origin,
            normal: rot.z_axis,
            range: max_range,
            hidden,
        };
        let fan = Fan {
            dirs: &self.dirs,
            half,
            step,
            frame: (origin, e1, e2),
        };
        crossings(&scene.terrain, &plane, |q0, q1| fan.record(q0, q1, out));
        for o in out.iter_mut() {
            *o = if *o > max_range {
                1.0
            } else if sigma > 0.0 {
                let n: f32 = StandardNormal.sample(&mut self.rng);
                (*o + sigma * n).clamp(0.0, max_range) / max_range
            } else {
                *o / max_range
            };
        }
        Ok(())
    }
}

/// The beams of one scan, for handing each terrain crossing to the beams it meets.
struct Fan<'a> {
    /// Unit beam directions in the sensor frame (z = 0).
    dirs: &'a [Vector],
    /// Half the field of view and the angle between beams (rad).
    half: f32,
    step: f32,
    /// Sensor origin and its x and y axes (world).
    frame: (Vector, Vector, Vector),
}

impl Fan<'_> {
    /// Lowers `out[i]` to the distance at which beam `i` meets segment `q0–q1`
    /// (world points on the beam plane), for every beam that does.
    #[inline]
    fn record(&self, q0: Vector, q1: Vector, out: &mut [f32]) {
        use std::f32::consts::{PI, TAU};
        let (o, e1, e2) = self.frame;
        let (d0, d1) = (q0 - o, q1 - o);
        let (a0, b0, a1, b1) = (e1.dot(d0), e2.dot(d0), e1.dot(d1), e2.dot(d1));
        // The segment misses the origin, so it subtends under 180°: the short way round.
        let (t0, t1) = (atan2(b0, a0), atan2(b1, a1));
        let span = t1 - t0;
        let span = if span > PI {
            span - TAU
        } else if span < -PI {
            span + TAU
        } else {
            span
        };
        // Beam-index window; the angles are approximate (≤ 1e-5 rad), so widen it
        // and test each beam in it exactly. It may wrap past ±180°: try it a turn
        // either way too.
        let x0 = (t0 + self.half) / self.step;
        let x1 = x0 + span / self.step;
        let widen = 1.0 + 1e-4 / self.step;
        let (lo, hi) = if x0 < x1 {
            (x0 - widen, x1 + widen)
        } else {
            (x1 - widen, x0 + widen)
        };
        let last = (self.dirs.len() - 1) as f32;
        let (ea, eb) = (a1 - a0, b1 - b0);
        for shift in [-TAU / self.step, 0.0, TAU / self.step] {
            let (l, h) = (lo + shift, hi + shift);
            let (l, h) = (
                if l > 0.0 { l } else { 0.0 },
                if h < last { h } else { last },
            );
            if l > h {
                continue;
            }
            let beams = l.ceil() as usize..=h as usize;
            for (d, o) in self.dirs[beams.clone()].iter().zip(&mut out[beams]) {
                // Solve t·dir = (q0 − sensor) + u·(q1 − q0) in the beam plane.
                let denom = d.x * eb - d.y * ea;
                let t = (a0 * eb - b0 * ea) / denom;
                let u = (a0 * d.y - b0 * d.x) / denom;
                if (0.0..=1.0).contains(&u) && t >= 0.0 && t < *o {
                    *o = t;
                }
            }
        }
    }
}

/// `atan2(y, x)` to within 1e-5 rad, without a libm call.
#[inline]
fn atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let a = ax.min(ay) / ax.max(ay).max(f32::MIN_POSITIVE);
    let s = a * a;
    let r = ((-0.046_496_475 * s + 0.159_314_22) * s - 0.327_622_76) * s * a + a;
    let r = if ay > ax {
        std::f32::consts::FRAC_PI_2 - r
    } else {
        r
    };
    let r = if x < 0.0 { std::f32::consts::PI - r } else { r };
    if y < 0.0 {
        -r
    } else {
        r
    }
}
