//! The planar LiDAR: `rays` beams evenly over `fov` in the sensor's x–y plane.

use std::sync::Arc;

use parry3d::math::{Mat3, Pose, Vector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::{check_len, check_pose, check_range};
use crate::raycast::cast_ray;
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
        let hf = &*scene.terrain;
        for (o, d) in out.iter_mut().zip(self.dirs.iter()) {
            *o = match cast_ray(hf, origin, rot * *d, max_range) {
                Some(t) if sigma > 0.0 => {
                    let n: f32 = StandardNormal.sample(&mut self.rng);
                    (t + sigma * n).clamp(0.0, max_range) / max_range
                }
                Some(t) => t / max_range,
                None => 1.0,
            };
        }
        Ok(())
    }
}
