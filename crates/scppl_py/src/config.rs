//! `SimConfig`: the one config object that crosses the boundary, converted once into
//! `terrain_sim::SimConfig` and handed to `Sim` and `VecSim` alike.

use pyo3::prelude::*;
use terrain_sim::SimConfig;

use crate::errors::to_py;

/// The settings of a simulation besides its terrain and route; see `scppl._native.pyi`.
#[pyclass(name = "SimConfig", module = "scppl._native", frozen)]
#[derive(Clone)]
pub struct PySimConfig {
    pub(crate) inner: SimConfig,
}

#[pymethods]
impl PySimConfig {
    /// Every argument left out (or None) keeps the core's default; the whole config is
    /// validated here, once, naming the first bad field.
    #[new]
    #[pyo3(signature = (*, friction=None, imu_noise=None, lidar_noise=None, sensor_seed=None,
        reach_radius=None, max_steps=None, camera_height=None, camera_width=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        friction: Option<f32>,
        imu_noise: Option<f32>,
        lidar_noise: Option<f32>,
        sensor_seed: Option<u64>,
        reach_radius: Option<f32>,
        max_steps: Option<u64>,
        camera_height: Option<usize>,
        camera_width: Option<usize>,
    ) -> PyResult<Self> {
        let mut cfg = SimConfig::default();
        set(&mut cfg.world.friction, friction);
        set(&mut cfg.imu_noise, imu_noise);
        set(&mut cfg.lidar.noise_std, lidar_noise);
        set(&mut cfg.sensor_seed, sensor_seed);
        set(&mut cfg.reach_radius, reach_radius);
        set(&mut cfg.max_steps, max_steps);
        set(&mut cfg.camera.height, camera_height);
        set(&mut cfg.camera.width, camera_width);
        cfg.validate().map_err(to_py)?;
        Ok(Self { inner: cfg })
    }

    /// Wheel–ground friction coefficient.
    #[getter]
    fn friction(&self) -> f32 {
        self.inner.world.friction
    }

    /// IMU noise σ (rad/s and m/s²).
    #[getter]
    fn imu_noise(&self) -> f32 {
        self.inner.imu_noise
    }

    /// LiDAR range noise σ (m).
    #[getter]
    fn lidar_noise(&self) -> f32 {
        self.inner.lidar.noise_std
    }

    /// Seed of the sensor-noise streams.
    #[getter]
    fn sensor_seed(&self) -> u64 {
        self.inner.sensor_seed
    }

    /// A goalpoint counts as reached within this distance (m).
    #[getter]
    fn reach_radius(&self) -> f32 {
        self.inner.reach_radius
    }

    /// Step limit of an episode.
    #[getter]
    fn max_steps(&self) -> u64 {
        self.inner.max_steps
    }

    /// Camera rows.
    #[getter]
    fn camera_height(&self) -> usize {
        self.inner.camera.height
    }

    /// Camera columns.
    #[getter]
    fn camera_width(&self) -> usize {
        self.inner.camera.width
    }

    fn __repr__(&self) -> String {
        format!(
            "SimConfig(friction={}, imu_noise={}, lidar_noise={}, sensor_seed={}, \
             reach_radius={}, max_steps={}, camera_height={}, camera_width={})",
            self.friction(),
            self.imu_noise(),
            self.lidar_noise(),
            self.sensor_seed(),
            self.reach_radius(),
            self.max_steps(),
            self.camera_height(),
            self.camera_width()
        )
    }
}

/// Overrides a default where a value was given.
fn set<T>(field: &mut T, value: Option<T>) {
    if let Some(v) = value {
        *field = v;
    }
}
