//! The scppl simulator core: procedural uneven terrain, a rapier3d Clearpath
//! Jackal with skid-steer wheels, bit-exact snapshot/restore, and [`Sim`], the
//! world plus its sensor rig.
//!
//! Frames follow DESIGN.md §2: world ENU with z up, body x forward / y left / z up.

pub mod error;
pub mod state;

pub use error::{Result, SimError};
pub use sensors::{Heightfield, HeightfieldError, SurfaceClass};
pub use state::{PhysicsEvent, RobotState};
