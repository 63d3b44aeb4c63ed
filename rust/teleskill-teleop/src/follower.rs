//! The follower end: leader packets → mapping (scale, clutch, leader-to-robot frame) →
//! passivity controller → the impedance controller's target; silence handling; the feedback
//! packet back.
//!
//! **Delay is not loss.** The follower never compares the leader's send stamp with its own
//! clock (the two clocks are not synchronised and the delay varies): the controller's
//! `target_time` is the *arrival* time of the newest packet on the follower's clock, so a
//! steady stream under any delay never trips the stale-target watchdog. A leader silent for
//! `silence_timeout` makes the follower hold the pose it has at that moment; when packets
//! return, the mapping re-indexes from the held pose (like a clutch re-grip), so the robot
//! does not jump by the leader motion made during the gap.
//!
//! **No velocity feed-forward.** The target twist and acceleration given to the controller
//! are zero: the impedance damps the robot's own velocity (eq 3.18, −D_r·ẋ_r); a twist
//! differentiated from a delayed, jittered, lossy stream is noise that the controller would
//! turn into force chatter.

use crate::packet::{FeedbackPacket, TargetPacket};
use crate::passivity::{PassivityConfig, PortLedger};
use crate::{check, ConfigError};
use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector6};
use teleskill_control::teleop::TeleopMapping;
use teleskill_control::ControlInput;

/// Follower settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerConfig {
    /// Rotation of the leader base in the robot base.
    pub base_rotation: Matrix3<f64>,
    /// Workspace scales of the mapping.
    pub position_scale: f64,
    pub orientation_scale: f64,
    /// No packet for this long → hold [s].
    pub silence_timeout: f64,
    pub passivity: PassivityConfig,
}

impl Default for FollowerConfig {
    fn default() -> Self {
        FollowerConfig { base_rotation: Matrix3::identity(), position_scale: 1.0, orientation_scale: 1.0, silence_timeout: 0.1, passivity: PassivityConfig::default() }
    }
}

impl FollowerConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = self.base_rotation;
        if !r.iter().all(|v| v.is_finite()) || (r.transpose() * r - Matrix3::identity()).amax() > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
            return Err(ConfigError { field: "follower.base_rotation", reason: "must be a rotation matrix" });
        }
        check("follower.position_scale", self.position_scale, 0.0, true)?;
        check("follower.orientation_scale", self.orientation_scale, 0.0, false)?;
        check("follower.silence_timeout", self.silence_timeout, 0.0, true)?;
        self.passivity.validate()
    }
}

/// State of the follower after a step; stable numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum FollowerStatus {
    /// Tracking the mapped leader.
    Following = 0,
    /// The passivity controller holds the target back (energy budget exhausted).
    EnergyLimited = 1,
    /// No packet for `silence_timeout`: holding.
    LeaderSilent = 2,
    /// No packet received yet: holding the start pose.
    NoLeader = 3,
}

/// The follower end of the loop. Construction validates; per-cycle calls allocate nothing.
#[derive(Debug, Clone)]
pub struct FollowerSide {
    cfg: FollowerConfig,
    mapping: TeleopMapping,
    latest: Option<TargetPacket>,
    last_arrival: f64,
    remote_energy_in: f64,
    silent: bool,
    hold: (Vector3<f64>, UnitQuaternion<f64>),
    applied: Vector3<f64>,
    drift: Vector3<f64>,
    /// Orientation drift: the rotation (base axes) from the applied target orientation to the
    /// mapped one, `q_map = drift_q ⊗ q_applied`.
    applied_q: UnitQuaternion<f64>,
    drift_q: UnitQuaternion<f64>,
    seq: u64,
    /// Energy ledger of the environment port [J].
    pub ledger: PortLedger,
    /// Target packets refused (non-finite).
    pub rejected: u64,
}

impl FollowerSide {
    /// A follower holding the robot pose (`robot_p`, `robot_q`) until the first packet.
    pub fn new(cfg: FollowerConfig, robot_p: Vector3<f64>, robot_q: UnitQuaternion<f64>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(FollowerSide {
            mapping: TeleopMapping::new(cfg.base_rotation, cfg.position_scale, cfg.orientation_scale, robot_p, robot_q),
            cfg,
            latest: None,
            last_arrival: f64::NEG_INFINITY,
            remote_energy_in: 0.0,
            silent: true,
            hold: (robot_p, robot_q),
            applied: robot_p,
            drift: Vector3::zeros(),
            applied_q: robot_q,
            drift_q: UnitQuaternion::identity(),
            seq: 0,
            ledger: PortLedger::default(),
            rejected: 0,
        })
    }

    pub fn config(&self) -> &FollowerConfig {
        &self.cfg
    }

    /// A target packet arrived at follower time `now`. Packets older than the newest seen
    /// (reordered by jitter) only contribute their energy.
    pub fn receive(&mut self, pkt: &TargetPacket, now: f64) {
        let finite = pkt.position.iter().all(|v| v.is_finite()) && pkt.orientation.coords.iter().all(|v| v.is_finite()) && pkt.energy_in.is_finite();
        if !finite {
            self.rejected += 1;
            return;
        }
        self.remote_energy_in = self.remote_energy_in.max(pkt.energy_in);
        if self.latest.map_or(true, |l| pkt.seq > l.seq) {
            self.latest = Some(*pkt);
            self.last_arrival = now;
        }
    }

    /// Energy the follower may still push into the environment [J].
    pub fn available_energy(&self) -> f64 {
        let own = self.cfg.passivity.follower_share;
        own * self.ledger.energy_in + self.remote_energy_in + self.cfg.passivity.initial_energy - self.ledger.energy_out
    }

    /// Offset between the mapped leader target and the applied one, left by the passivity controller [m].
    pub fn drift(&self) -> Vector3<f64> {
        self.drift
    }

    /// Rotation (base axes) from the applied target orientation to the mapped one, left by
    /// the passivity controller, as a rotation vector [rad].
    pub fn orientation_drift(&self) -> Vector3<f64> {
        self.drift_q.scaled_axis()
    }

    /// One follower cycle at follower time `now` (period `dt`) with the robot's tool pose
    /// and twist (base) and the measured `f_ext` (environment on robot, base). Writes the
    /// target fields of `input` (pose, zero twist and acceleration, `target_time`).
    #[allow(clippy::too_many_arguments)]
    pub fn step(&mut self, now: f64, dt: f64, robot_p: &Vector3<f64>, robot_q: &UnitQuaternion<f64>, robot_twist: &Vector6<f64>, f_ext: &Vector6<f64>, input: &mut ControlInput) -> FollowerStatus {
        // environment port: power into the teleoperator f_ext·ẋ_r + m_ext·ω_r
        let p_env = f_ext.dot(robot_twist);
        self.ledger.add(p_env, dt);
        input.target_velocity = Vector6::zeros();
        input.target_acceleration = Vector6::zeros();
        let silent_now = match self.latest {
            None => true,
            Some(_) => now - self.last_arrival > self.cfg.silence_timeout,
        };
        if silent_now {
            if !self.silent {
                // hold where the robot is; resume will re-index from here
                self.hold = (*robot_p, *robot_q);
                self.mapping.disengage_at(*robot_p, *robot_q);
                self.applied = *robot_p;
                self.drift = Vector3::zeros();
                self.applied_q = *robot_q;
                self.drift_q = UnitQuaternion::identity();
            }
            self.silent = true;
            input.target_position = self.hold.0;
            input.target_orientation = self.hold.1;
            input.target_time = now;
            return if self.latest.is_none() { FollowerStatus::NoLeader } else { FollowerStatus::LeaderSilent };
        }
        let pkt = self.latest.unwrap_or_else(|| unreachable!());
        if self.silent {
            // first packet after a gap (or ever): the mapping was disengaged at the held pose,
            // so this engaged update re-indexes from the current leader pose
            self.silent = false;
        }
        let (p_map, q_map) = self.mapping.update(&pkt.position, &pkt.orientation, pkt.clutch);
        let mut status = FollowerStatus::Following;
        if self.cfg.passivity.enabled && self.available_energy() < 0.0 {
            // do not advance; relax towards the robot (dissipates the controller spring)
            let a = (dt / self.cfg.passivity.relax_time).min(1.0);
            self.applied += (robot_p - self.applied) * a;
            self.drift = p_map - self.applied;
            self.applied_q = self.applied_q.try_slerp(robot_q, a, 1e-12).unwrap_or(*robot_q);
            self.drift_q = q_map * self.applied_q.inverse();
            status = FollowerStatus::EnergyLimited;
        } else {
            // return a drift left by the passivity controller at a bounded speed
            let n = self.drift.norm();
            let step = self.cfg.passivity.drift_return_speed * dt;
            self.drift = if n > step { self.drift * (1.0 - step / n) } else { Vector3::zeros() };
            self.applied = p_map - self.drift;
            let angle = self.drift_q.angle();
            let step = self.cfg.passivity.drift_return_rate * dt;
            self.drift_q = if angle > step { UnitQuaternion::from_scaled_axis(self.drift_q.scaled_axis() * (1.0 - step / angle)) } else { UnitQuaternion::identity() };
            self.applied_q = self.drift_q.inverse() * q_map;
        }
        input.target_position = self.applied;
        input.target_orientation = self.applied_q;
        input.target_time = self.last_arrival;
        status
    }

    /// The packet to send back this cycle: `f_ext` (environment on robot, base) and the
    /// environment port's cumulative input energy.
    pub fn feedback_packet(&mut self, now: f64, f_ext: &Vector6<f64>) -> FeedbackPacket {
        self.seq += 1;
        FeedbackPacket { seq: self.seq, send_time: now, wrench: *f_ext, energy_in: (1.0 - self.cfg.passivity.follower_share) * self.ledger.energy_in }
    }
}
