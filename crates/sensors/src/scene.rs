//! The static world the sensors look at: terrain plus goal-marker spheres.

use std::sync::Arc;

use parry3d::math::Vector;

use crate::Heightfield;

/// A sphere in the world frame (metres); the route's goal markers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre in world coordinates (metres).
    pub center: Vector,
    /// Radius in metres.
    pub radius: f32,
}

/// Everything the sensors can see. The terrain is shared (`Arc`) with the physics
/// world and with every snapshot, so cloning a scene is cheap.
///
/// Spheres are visual goal markers: the camera renders them (green), the LiDAR
/// ignores them because they are not physical obstacles.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The terrain heightfield with its surface map.
    pub terrain: Arc<Heightfield>,
    /// Goal-marker spheres.
    pub spheres: Vec<Sphere>,
}

impl Scene {
    /// A scene with this terrain and no spheres.
    pub fn new(terrain: Arc<Heightfield>) -> Self {
        Self {
            terrain,
            spheres: Vec::new(),
        }
    }

    /// The same scene with these spheres.
    pub fn with_spheres(mut self, spheres: Vec<Sphere>) -> Self {
        self.spheres = spheres;
        self
    }
}
