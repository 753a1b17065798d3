//! Sensor models for scppl: a 675-ray planar LiDAR, a 64×64 software camera and a
//! 6-axis IMU, as pure functions of a static [`Scene`] and a body pose.
//!
//! This crate knows nothing of rapier or Python: `terrain_sim` feeds it poses and
//! physics readings, and it returns sensor values into caller-provided buffers.
//! Frames follow docs/architecture.md: world ENU z-up, body x forward / y left / z up,
//! poses map body → world, SI units.
//!
//! Everything sees the terrain as parry's triangulation of the [`Heightfield`]
//! ([`Heightfield::to_parry`]), through a min/max pyramid over its cells:
//! - [`cast_ray`] marches a ray exactly, skipping every node it clears;
//! - the camera bounds each frame's rays by a polar horizon around its viewpoint,
//!   so sky pixels cost no marching and ground pixels start next to their hit;
//! - the LiDAR, whose beams share one plane, cuts the terrain with that plane once
//!   and gives every beam its nearest crossing.
//!
//! Each shortcut is tested against plain per-ray casting, and the marcher against
//! parry's own `HeightField` ray cast.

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
mod slice;

pub use camera::{
    Camera, CameraConfig, Frame, GOAL_COLOUR, GROUND_COLOURS, SKY_HORIZON, SKY_ZENITH,
};
pub use error::SensorError;
pub use heightfield::{Heightfield, HeightfieldError, SurfaceClass};
pub use imu::{Imu, ImuAccumulator, DEFAULT_IMU_NOISE_STD};
pub use lidar::{Lidar, LidarConfig};
pub use raycast::{cast_ray, cast_scene, Hit, HitKind};
pub use scene::{Scene, Sphere};
