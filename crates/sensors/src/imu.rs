//! The 6-axis IMU: body-frame angular velocity and specific force, averaged over
//! the control period by the physics world, plus seeded Gaussian noise.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::check_range;
use crate::SensorError;

/// Default noise standard deviation (rad/s for the gyro, m/s² for the accelerometer).
pub const DEFAULT_IMU_NOISE_STD: f32 = 0.005;

/// Noise model of the IMU: `[ωx, ωy, ωz, ax, ay, az]` plus i.i.d. N(0, σ²) per channel.
#[derive(Clone, Debug, PartialEq)]
pub struct Imu {
    noise_std: f32,
    rng: ChaCha8Rng,
}

impl Imu {
    /// An IMU with noise σ = `noise_std` (0 = exact readings), seeded with `seed`.
    pub fn new(noise_std: f32, seed: u64) -> Result<Self, SensorError> {
        check_range("imu.noise_std", noise_std, 0.0, 1e3, "[0, 1000]")?;
        Ok(Self {
            noise_std,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The noise standard deviation.
    pub fn noise_std(&self) -> f32 {
        self.noise_std
    }

    /// The noise generator's state (for snapshots).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Restores the noise generator's state.
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// One reading from the period's mean body-frame angular velocity (rad/s) and
    /// specific force (m/s², +9.81 on z at rest): `[ωx, ωy, ωz, ax, ay, az]`.
    /// With σ = 0 the means come back unchanged and the generator is not advanced.
    pub fn read(
        &mut self,
        mean_gyro_body: [f32; 3],
        mean_specific_force_body: [f32; 3],
    ) -> [f32; 6] {
        let [gx, gy, gz] = mean_gyro_body;
        let [ax, ay, az] = mean_specific_force_body;
        let mut out = [gx, gy, gz, ax, ay, az];
        if self.noise_std > 0.0 {
            for o in &mut out {
                let n: f32 = StandardNormal.sample(&mut self.rng);
                *o += self.noise_std * n;
            }
        }
        out
    }
}

/// Running mean of per-substep IMU samples over one control period.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuAccumulator {
    sum: [f64; 6],
    count: u32,
}

impl ImuAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one substep's body-frame angular velocity (rad/s) and specific force (m/s²).
    pub fn add(&mut self, gyro_body: [f32; 3], specific_force_body: [f32; 3]) {
        for (s, v) in self
            .sum
            .iter_mut()
            .zip(gyro_body.iter().chain(&specific_force_body))
        {
            *s += f64::from(*v);
        }
        self.count += 1;
    }

    /// Number of samples added since the last reset.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Mean `(gyro, specific_force)` of the samples; zeros when empty.
    pub fn mean(&self) -> ([f32; 3], [f32; 3]) {
        let n = f64::from(self.count.max(1));
        let m = self.sum.map(|s| (s / n) as f32);
        ([m[0], m[1], m[2]], [m[3], m[4], m[5]])
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}
