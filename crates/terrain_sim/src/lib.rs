//! The scppl simulator core: procedural uneven terrain, a rapier3d Clearpath
//! Jackal with skid-steer wheels, bit-exact snapshot/restore, and [`Sim`], the
//! world plus its sensor rig.
//!
//! Frames follow docs/architecture.md: world ENU with z up, body x forward / y left / z up.

pub mod action;
pub mod collider;
pub mod error;
pub mod events;
pub mod robot;
pub mod sim;
pub mod snapshot;
pub mod state;
pub mod terrain;
pub mod walls;
pub mod world;

pub use action::{Action, IntoAction};
pub use error::{Result, SimError};
pub use sensors::{Heightfield, HeightfieldError, SurfaceClass};
pub use sim::{Event, Observation, Sim, SimConfig, SimSnapshot};
pub use snapshot::Snapshot;
pub use state::{PhysicsEvent, RobotState};
pub use world::{JointModel, World, WorldConfig};
