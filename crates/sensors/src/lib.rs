//! Sensor models for scppl: a 675-ray planar LiDAR, a 64×64 software camera and a
//! 6-axis IMU, as pure functions of a static [`Scene`] and a body pose.
//!
//! This crate knows nothing of rapier or Python: `terrain_sim` feeds it poses and
//! physics readings, and it returns sensor values into caller-provided buffers.
//! Frames follow DESIGN.md §2: world ENU z-up, body x forward / y left / z up,
//! poses map body → world, SI units.
//!
//! The LiDAR and the camera cast rays with [`cast_ray`]'s marcher: exact against
//! parry's triangulation of the [`Heightfield`], skipping empty space with a
//! min/max pyramid. The camera also bounds each frame's rays by a polar horizon
//! around its viewpoint, so sky pixels cost no marching at all.

#![warn(missing_docs)]

pub mod camera;
pub mod error;
pub mod heightfield;
mod horizon;
pub mod imu;
pub mod lidar;
mod pyramid;
pub mod raycast;
pub mod scene;

pub use camera::{Camera, CameraConfig, GOAL_COLOUR, GROUND_COLOURS, SKY_HORIZON, SKY_ZENITH};
pub use error::SensorError;
pub use heightfield::{Heightfield, HeightfieldError, SurfaceClass};
pub use imu::{Imu, ImuAccumulator, DEFAULT_IMU_NOISE_STD};
pub use lidar::{Lidar, LidarConfig};
pub use raycast::{cast_ray, cast_scene, Hit, HitKind};
pub use scene::{Scene, Sphere};
