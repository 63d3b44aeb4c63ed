//! The leader end: turns the latest feedback packet into the device force (restoring sign,
//! device axes, force scale, passivity controller, device force limit) and the stylus state
//! into the next target packet.

use crate::packet::{FeedbackPacket, TargetPacket};
use crate::passivity::{limit_output_force, PassivityConfig, PortLedger};
use crate::{check, ConfigError};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Leader settings (a 3-axis force device such as a Touch / Touch X).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeaderConfig {
    /// Rotation of the leader base in the robot base (as in `TeleopMapping`).
    pub base_rotation: Matrix3<f64>,
    /// Workspace position scale s_p of the mapping (only used for the power scaling α = s_p/k_f).
    pub position_scale: f64,
    /// Force scale k_f: device force = k_f · environment force (eq 3.19's K_m) [-].
    pub force_scale: f64,
    /// Local damping D_m on the stylus (eq 3.19) [N·s/m].
    pub device_damping: f64,
    /// Largest force the device renders (Touch: 3.3 N, `HD_NOMINAL_MAX_FORCE`) [N].
    pub max_force: f64,
    /// No feedback packet for this long → the feedback is withdrawn [s].
    pub feedback_timeout: f64,
    pub passivity: PassivityConfig,
}

impl LeaderConfig {
    /// A Touch-like device: 3.3 N, force scale 0.2, no extra damping, device axes = robot axes.
    pub fn touch() -> Self {
        LeaderConfig {
            base_rotation: Matrix3::identity(),
            position_scale: 1.0,
            force_scale: 0.2,
            device_damping: 0.0,
            max_force: 3.3,
            feedback_timeout: 0.1,
            passivity: PassivityConfig::default(),
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = self.base_rotation;
        if !r.iter().all(|v| v.is_finite()) || (r.transpose() * r - Matrix3::identity()).amax() > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
            return Err(ConfigError { field: "leader.base_rotation", reason: "must be a rotation matrix" });
        }
        check("leader.position_scale", self.position_scale, 0.0, true)?;
        check("leader.force_scale", self.force_scale, 0.0, true)?;
        check("leader.device_damping", self.device_damping, 0.0, false)?;
        check("leader.max_force", self.max_force, 0.0, true)?;
        check("leader.feedback_timeout", self.feedback_timeout, 0.0, true)?;
        self.passivity.validate()
    }

    /// Power scaling α = s_p / k_f between leader and follower ports.
    pub fn alpha(&self) -> f64 {
        self.position_scale / self.force_scale
    }
}

/// What one leader step produced (diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LeaderOutput {
    /// Force to render on the device [N, device axes] (send this).
    pub force: Vector3<f64>,
    /// Feedback force before the passivity controller and the clamp [N, device axes].
    pub force_requested: Vector3<f64>,
    /// The passivity controller removed energy this step.
    pub passivity_active: bool,
    /// The device force limit clipped the force this step.
    pub clamped: bool,
}

/// The leader end of the loop. Construction validates; [`Self::step`] and [`Self::receive`]
/// allocate nothing.
#[derive(Debug, Clone)]
pub struct LeaderSide {
    cfg: LeaderConfig,
    alpha: f64,
    seq: u64,
    /// Energy ledger of the leader port, follower units (α-scaled) [J].
    pub ledger: PortLedger,
    feedback: Option<FeedbackPacket>,
    feedback_arrival: f64,
    remote_energy_in: f64,
    /// Feedback packets refused (non-finite).
    pub rejected: u64,
}

impl LeaderSide {
    pub fn new(cfg: LeaderConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(LeaderSide { alpha: cfg.alpha(), cfg, seq: 0, ledger: PortLedger::default(), feedback: None, feedback_arrival: f64::NEG_INFINITY, remote_energy_in: 0.0, rejected: 0 })
    }

    pub fn config(&self) -> &LeaderConfig {
        &self.cfg
    }

    /// A feedback packet arrived at leader time `now`. Older packets than the newest seen
    /// (reordered by jitter) only contribute their energy.
    pub fn receive(&mut self, pkt: &FeedbackPacket, now: f64) {
        if !(pkt.wrench.iter().all(|v| v.is_finite()) && pkt.energy_in.is_finite()) {
            self.rejected += 1;
            return;
        }
        self.remote_energy_in = self.remote_energy_in.max(pkt.energy_in);
        if self.feedback.map_or(true, |f| pkt.seq > f.seq) {
            self.feedback = Some(*pkt);
            self.feedback_arrival = now;
        }
    }

    /// Energy the leader may still give the operator [J, follower units].
    pub fn available_energy(&self) -> f64 {
        let own = self.cfg.passivity.own_share;
        own * self.ledger.energy_in + self.remote_energy_in + self.cfg.passivity.initial_energy - self.ledger.energy_out
    }

    /// One leader cycle at leader time `now` (period `dt`): stylus pose in the leader base,
    /// stylus velocity `velocity` [m/s, leader base] and the clutch. Returns the device
    /// force (and diagnostics) and the packet to send to the follower.
    pub fn step(&mut self, now: f64, dt: f64, position: &Vector3<f64>, orientation: &UnitQuaternion<f64>, velocity: &Vector3<f64>, clutch: bool, out: &mut LeaderOutput) -> TargetPacket {
        let v = if velocity.iter().all(|x| x.is_finite()) { *velocity } else { Vector3::zeros() };
        let fresh = now - self.feedback_arrival <= self.cfg.feedback_timeout;
        let mut u_fb = match (self.feedback, clutch && fresh) {
            // restoring: +k_f·f_ext, rotated into the device axes
            (Some(f), true) => self.cfg.base_rotation.tr_mul(&Vector3::new(f.wrench[0], f.wrench[1], f.wrench[2])) * self.cfg.force_scale,
            _ => Vector3::zeros(),
        };
        out.force_requested = u_fb;
        out.passivity_active = false;
        if self.cfg.passivity.enabled {
            let available = self.available_energy() / self.alpha;
            let limited = limit_output_force(&u_fb, &v, available, dt);
            out.passivity_active = limited != u_fb;
            u_fb = limited;
        }
        let mut u = u_fb - v * self.cfg.device_damping;
        let n = u.norm();
        out.clamped = n > self.cfg.max_force;
        let scale = if out.clamped { self.cfg.max_force / n } else { 1.0 };
        u *= scale;
        out.force = u;
        // the operator's energy into the teleoperator: the feedback part that was applied
        self.ledger.add(-self.alpha * (u_fb * scale).dot(&v), dt);
        self.seq += 1;
        TargetPacket {
            seq: self.seq,
            send_time: now,
            position: *position,
            orientation: *orientation,
            clutch,
            energy_in: (1.0 - self.cfg.passivity.own_share) * self.ledger.energy_in,
        }
    }
}
