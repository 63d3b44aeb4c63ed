//! What crosses the network between leader and follower. Both packets are small `Copy`
//! values; each is stamped with the *sender's* clock and a sequence number. Energies are
//! cumulative (monotone), so a lost packet loses no information: the next one carries the sum.

use nalgebra::{UnitQuaternion, Vector3, Vector6};

/// Leader → follower: the leader pose and clutch, and the energy the operator has put into
/// the teleoperator at the leader port so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetPacket {
    /// Increases by one per packet sent.
    pub seq: u64,
    /// Leader clock at sending [s] (diagnostics: the follower never compares it with its own clock).
    pub send_time: f64,
    /// Stylus position [m] and orientation in the leader base.
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
    /// Clutch (true = the operator is driving the follower).
    pub clutch: bool,
    /// The share (1 − σ) of the cumulative energy that entered the teleoperator at the leader
    /// port, passed on as the follower's credit, in follower units (α-scaled, see
    /// [`crate::passivity`]) [J].
    pub energy_in: f64,
}

/// Follower → leader: the measured wrench and the energy the environment has returned so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedbackPacket {
    pub seq: u64,
    /// Follower clock at sending [s].
    pub send_time: f64,
    /// Wrench of the environment on the follower, robot base axes, at the tool point [N, N·m].
    pub wrench: Vector6<f64>,
    /// The share (1 − σ) of the cumulative energy that entered the teleoperator at the
    /// environment port, passed on as the leader's credit [J].
    pub energy_in: f64,
}
