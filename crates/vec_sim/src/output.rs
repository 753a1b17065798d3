//! What a batch returns: every simulation's observation, and its info, in flat buffers
//! laid out as the batched numpy arrays (simulation-major).

/// The observations of a batch of `n` simulations.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchObservation {
    /// Simulations in the batch.
    pub n: usize,
    /// Camera rows.
    pub height: usize,
    /// Camera columns.
    pub width: usize,
    /// LiDAR rays.
    pub rays: usize,
    /// RGB frames, `(n, 3, height, width)`, channel-first.
    pub camera: Vec<u8>,
    /// Normalised LiDAR ranges, `(n, rays)`.
    pub lidar: Vec<f32>,
    /// IMU readings, `(n, 6)`.
    pub imu: Vec<f32>,
    /// Goal vectors (distance m, heading rad), `(n, 2)`.
    pub goal: Vec<f32>,
    /// Proprioception (odometry v m/s, ω rad/s, previous action v, ω), `(n, 4)`
    /// ([`terrain_sim::Sim::proprio`]).
    pub proprio: Vec<f32>,
}

impl BatchObservation {
    /// Zeroed buffers for `n` simulations.
    pub fn zeros(n: usize, (height, width): (usize, usize), rays: usize) -> Self {
        Self {
            n,
            height,
            width,
            rays,
            camera: vec![0; n * 3 * height * width],
            lidar: vec![0.0; n * rays],
            imu: vec![0.0; n * 6],
            goal: vec![0.0; n * 2],
            proprio: vec![0.0; n * 4],
        }
    }
}

/// The info of a batch of `n` simulations.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchInfo {
    /// `(n, 6)`: x, y, z, roll, pitch, yaw.
    pub pose: Vec<f32>,
    /// `(n, 6)`: body linear and angular velocity.
    pub twist: Vec<f32>,
    /// `(n,)`: goalpoints reached.
    pub waypoint_index: Vec<usize>,
    /// `(n,)`: fraction of goalpoints reached.
    pub route_completion: Vec<f32>,
}
