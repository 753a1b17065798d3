//! Sensor models for scppl: a 675-ray planar LiDAR, a 64×64 software camera and a
//! 6-axis IMU, as pure functions of a static [`Scene`] and a body pose.
//!
//! This crate knows nothing of rapier or Python: `terrain_sim` feeds it poses and
//! physics readings, and it returns sensor values into caller-provided buffers.

pub mod heightfield;

pub use heightfield::{Heightfield, HeightfieldError, SurfaceClass};
