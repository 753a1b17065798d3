//! Bit-exact snapshot/restore of a [`World`].
//!
//! A [`Snapshot`] clones every rapier container the step mutates (bodies, colliders,
//! impulse and multibody joints, soft bodies, islands, broad phase, narrow phase with its
//! contact manifolds and warm-start impulses, CCD solver, integration parameters) plus our
//! own controller and detector state. Collider shapes are `Arc`-shared, so the terrain
//! heightfield is never copied, and the [`Heightfield`] itself is shared by `Arc`.
//!
//! The [`PhysicsPipeline`] holds only workspace buffers, but some of them are memoized
//! against the joint and contact sets (e.g. the joint-constraint selection); `restore`
//! therefore starts a fresh pipeline so nothing from the abandoned future leaks in.

use std::sync::Arc;

use rapier3d::prelude::PhysicsPipeline;
use sensors::Heightfield;

use crate::world::{Control, Handles, Physics, World, WorldConfig};

/// The whole dynamic state of a [`World`]; restore it with [`World::restore`] to replay
/// exactly. Cheap to keep many: the terrain is shared, not copied.
#[derive(Clone)]
pub struct Snapshot {
    pub(crate) terrain: Arc<Heightfield>,
    pub(crate) config: WorldConfig,
    pub(crate) physics: Physics,
    pub(crate) control: Control,
    pub(crate) handles: Handles,
}

impl Snapshot {
    /// Control steps the world had taken when this snapshot was made.
    pub fn step(&self) -> u64 {
        self.control.step
    }

    /// The terrain the snapshot's world runs on.
    pub fn terrain(&self) -> &Arc<Heightfield> {
        &self.terrain
    }
}

impl World {
    /// Captures the whole dynamic state (see [`Snapshot`]).
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            terrain: Arc::clone(&self.terrain),
            config: self.config.clone(),
            physics: self.physics.clone(),
            control: self.control.clone(),
            handles: self.handles,
        }
    }

    /// Puts the world back to `snap`: stepping afterwards reproduces, bit for bit, what
    /// stepping from the moment of the snapshot did. A snapshot may be restored any number
    /// of times, and into any world (it carries its own terrain and config).
    pub fn restore(&mut self, snap: &Snapshot) {
        if !Arc::ptr_eq(&self.terrain, &snap.terrain) {
            self.terrain = Arc::clone(&snap.terrain);
        }
        self.config.clone_from(&snap.config);
        self.physics.clone_from(&snap.physics);
        self.control.clone_from(&snap.control);
        self.handles = snap.handles;
        self.pipeline = PhysicsPipeline::new();
    }
}
