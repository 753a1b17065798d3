//! IMU noise: seeded, and exact when σ = 0.
use sensors::{Imu, ImuAccumulator, SensorError, DEFAULT_IMU_NOISE_STD};

const GYRO: [f32; 3] = [0.1, -0.2, 0.3];
const FORCE: [f32; 3] = [0.5, 0.0, 9.81];

fn readings(sigma: f32, seed: u64) -> Vec<[f32; 6]> {
    let mut imu = Imu::new(sigma, seed).unwrap();
    (0..100).map(|_| imu.read(GYRO, FORCE)).collect()
}

#[test]
fn same_seed_gives_same_noisy_readings() {
    assert_eq!(
        readings(DEFAULT_IMU_NOISE_STD, 9),
        readings(DEFAULT_IMU_NOISE_STD, 9)
    );
    assert_ne!(
        readings(DEFAULT_IMU_NOISE_STD, 9),
        readings(DEFAULT_IMU_NOISE_STD, 10)
    );
}

#[test]
fn zero_sigma_is_exact() {
    let exact = [0.1, -0.2, 0.3, 0.5, 0.0, 9.81];
    assert!(readings(0.0, 1).iter().all(|r| *r == exact));
}

#[test]
fn noise_has_the_configured_spread() {
    let n = 20_000;
    let mut imu = Imu::new(0.005, 3).unwrap();
    let (mut sum, mut sq) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let e = f64::from(imu.read([0.0; 3], [0.0; 3])[2]);
        sum += e;
        sq += e * e;
    }
    let mean = sum / n as f64;
    let std = (sq / n as f64 - mean * mean).sqrt();
    assert!(mean.abs() < 2e-4, "mean {mean}");
    assert!((std - 0.005).abs() < 2.5e-4, "std {std}");
}

#[test]
fn snapshotting_the_rng_replays_the_noise() {
    let mut imu = Imu::new(0.01, 5).unwrap();
    imu.read(GYRO, FORCE);
    let saved = imu.rng().clone();
    let a = imu.read(GYRO, FORCE);
    imu.set_rng(saved);
    assert_eq!(imu.read(GYRO, FORCE), a);
}

#[test]
fn accumulator_averages_substeps() {
    let mut acc = ImuAccumulator::new();
    acc.add([1.0, 0.0, 0.0], [0.0, 0.0, 9.0]);
    acc.add([3.0, 0.0, 2.0], [0.0, 0.0, 11.0]);
    assert_eq!(acc.count(), 2);
    assert_eq!(acc.mean(), ([2.0, 0.0, 1.0], [0.0, 0.0, 10.0]));
    acc.reset();
    assert_eq!(acc.mean(), ([0.0; 3], [0.0; 3]));
}

#[test]
fn negative_sigma_is_an_error() {
    assert!(matches!(
        Imu::new(-1.0, 0),
        Err(SensorError::InvalidConfig {
            field: "imu.noise_std",
            ..
        })
    ));
    assert!(Imu::new(f32::NAN, 0).is_err());
}
