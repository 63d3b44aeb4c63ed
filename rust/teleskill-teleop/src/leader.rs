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
    /// Orientation scale s_o of the mapping (only used for the rotational power scaling
    /// α_r = s_o/k_t) [-].
    pub orientation_scale: f64,
    /// Torque scale k_t: device torque = k_t · environment torque [-]. 0 = a device that
    /// renders no torque (Touch / Touch X: the gimbal is passive); > 0 = a 6-axis device.
    pub torque_scale: f64,
    /// Largest torque the device renders [N·m] (used when `torque_scale` > 0).
    pub max_torque: f64,
    /// Local rotational damping on the gimbal [N·m·s/rad].
    pub device_angular_damping: f64,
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
            orientation_scale: 1.0,
            torque_scale: 0.0,
            max_torque: 0.0,
            device_angular_damping: 0.0,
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
        check("leader.torque_scale", self.torque_scale, 0.0, false)?;
        check("leader.device_angular_damping", self.device_angular_damping, 0.0, false)?;
        if self.torque_scale > 0.0 {
            check("leader.orientation_scale", self.orientation_scale, 0.0, true)?;
            check("leader.max_torque", self.max_torque, 0.0, true)?;
        }
        self.passivity.validate()
    }

    /// Power scaling α = s_p / k_f between leader and follower ports.
    pub fn alpha(&self) -> f64 {
        self.position_scale / self.force_scale
    }

    /// Rotational power scaling α_r = s_o / k_t (0 when the device renders no torque).
    pub fn alpha_rotation(&self) -> f64 {
        if self.torque_scale > 0.0 {
            self.orientation_scale / self.torque_scale
        } else {
            0.0
        }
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
    /// Torque to render [N·m, device axes] (zero for a device without torque output) and the
    /// torque feedback before the passivity controller and the clamp.
    pub torque: Vector3<f64>,
    pub torque_requested: Vector3<f64>,
}

/// The leader end of the loop. Construction validates; [`Self::step`] and [`Self::receive`]
/// allocate nothing.
#[derive(Debug, Clone)]
pub struct LeaderSide {
    cfg: LeaderConfig,
    alpha: f64,
    seq: u64,
    /// Energy ledger of the leader port, follower units (α-scaled) [J]: both pairs together
    /// (force–velocity and torque–angular velocity).
    pub ledger: PortLedger,
    /// The rotational pair's share of it (its own σ, `leader_rotation_share`) [J].
    pub ledger_rotation: PortLedger,
    feedback: Option<FeedbackPacket>,
    feedback_arrival: f64,
    remote_energy_in: f64,
    /// Feedback packets refused (non-finite).
    pub rejected: u64,
}

impl LeaderSide {
    pub fn new(cfg: LeaderConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(LeaderSide { alpha: cfg.alpha(), cfg, seq: 0, ledger: PortLedger::default(), ledger_rotation: PortLedger::default(), feedback: None, feedback_arrival: f64::NEG_INFINITY, remote_energy_in: 0.0, rejected: 0 })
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
        self.own_credit() + self.remote_energy_in + self.cfg.passivity.initial_energy - self.ledger.energy_out
    }

    /// σ_L·E_in,Lt + σ_Lr·E_in,Lr: the leader's own input kept as its own credit [J].
    fn own_credit(&self) -> f64 {
        let p = &self.cfg.passivity;
        let rot = self.ledger_rotation.energy_in;
        p.leader_share * (self.ledger.energy_in - rot) + p.leader_rotation_share * rot
    }

    /// One leader cycle at leader time `now` (period `dt`): stylus pose in the leader base,
    /// stylus velocity `velocity` [m/s, leader base] and the clutch. Returns the device
    /// force (and diagnostics) and the packet to send to the follower. For a device that
    /// renders torque too, use [`Self::step6`].
    pub fn step(&mut self, now: f64, dt: f64, position: &Vector3<f64>, orientation: &UnitQuaternion<f64>, velocity: &Vector3<f64>, clutch: bool, out: &mut LeaderOutput) -> TargetPacket {
        self.step6(now, dt, position, orientation, velocity, &Vector3::zeros(), clutch, out)
    }

    /// [`Self::step`] for a 6-axis device: also the gimbal's angular velocity `angular_velocity`
    /// [rad/s, leader base]; with `torque_scale` > 0 the environment torque is fed back
    /// (restoring, +k_t·m_ext) and the rotational port, α_r·(−τ·ω), is part of the leader
    /// port's energy, which the passivity controller bounds as a whole: the removed part is
    /// along the weighted 6-vector (√α·v, √α_r·ω), so the controller is one variable damper on
    /// the 6-DoF port (Ryu et al. 2004, applied to the force–velocity and torque–angular
    /// velocity pairs together).
    #[allow(clippy::too_many_arguments)]
    pub fn step6(&mut self, now: f64, dt: f64, position: &Vector3<f64>, orientation: &UnitQuaternion<f64>, velocity: &Vector3<f64>, angular_velocity: &Vector3<f64>, clutch: bool, out: &mut LeaderOutput) -> TargetPacket {
        let v = if velocity.iter().all(|x| x.is_finite()) { *velocity } else { Vector3::zeros() };
        let w = if angular_velocity.iter().all(|x| x.is_finite()) { *angular_velocity } else { Vector3::zeros() };
        let fresh = now - self.feedback_arrival <= self.cfg.feedback_timeout;
        let rotational = self.cfg.torque_scale > 0.0;
        let (mut u_fb, mut t_fb) = match (self.feedback, clutch && fresh) {
            // restoring: +k_f·f_ext (+k_t·m_ext), rotated into the device axes
            (Some(f), true) => {
                let r = &self.cfg.base_rotation;
                let force = r.tr_mul(&Vector3::new(f.wrench[0], f.wrench[1], f.wrench[2])) * self.cfg.force_scale;
                let torque = if rotational { r.tr_mul(&Vector3::new(f.wrench[3], f.wrench[4], f.wrench[5])) * self.cfg.torque_scale } else { Vector3::zeros() };
                (force, torque)
            }
            _ => (Vector3::zeros(), Vector3::zeros()),
        };
        out.force_requested = u_fb;
        out.torque_requested = t_fb;
        out.passivity_active = false;
        if self.cfg.passivity.enabled {
            if rotational {
                let (sa, sr) = (self.alpha.sqrt(), self.cfg.alpha_rotation().sqrt());
                let u6 = nalgebra::Vector6::new(u_fb.x * sa, u_fb.y * sa, u_fb.z * sa, t_fb.x * sr, t_fb.y * sr, t_fb.z * sr);
                let v6 = nalgebra::Vector6::new(v.x * sa, v.y * sa, v.z * sa, w.x * sr, w.y * sr, w.z * sr);
                let limited = limit_output_force(&u6, &v6, self.available_energy(), dt);
                out.passivity_active = limited != u6;
                u_fb = Vector3::new(limited[0], limited[1], limited[2]) / sa;
                t_fb = Vector3::new(limited[3], limited[4], limited[5]) / sr;
            } else {
                let available = self.available_energy() / self.alpha;
                let limited = limit_output_force(&u_fb, &v, available, dt);
                out.passivity_active = limited != u_fb;
                u_fb = limited;
            }
        }
        let mut u = u_fb - v * self.cfg.device_damping;
        let n = u.norm();
        out.clamped = n > self.cfg.max_force;
        let scale = if out.clamped { self.cfg.max_force / n } else { 1.0 };
        u *= scale;
        out.force = u;
        let p_in = -self.alpha * (u_fb * scale).dot(&v);
        let mut p_rot = 0.0;
        out.torque = Vector3::zeros();
        if rotational {
            let mut t = t_fb - w * self.cfg.device_angular_damping;
            let nt = t.norm();
            let clamp_t = nt > self.cfg.max_torque;
            let scale_t = if clamp_t { self.cfg.max_torque / nt } else { 1.0 };
            out.clamped |= clamp_t;
            t *= scale_t;
            out.torque = t;
            p_rot = -self.cfg.alpha_rotation() * (t_fb * scale_t).dot(&w);
        }
        // the operator's energy into the teleoperator: the feedback part that was applied; the
        // whole port, and its rotational pair for the pair's own share
        self.ledger.add(p_in, dt);
        self.ledger.add(p_rot, dt);
        self.ledger_rotation.add(p_rot, dt);
        self.seq += 1;
        TargetPacket {
            seq: self.seq,
            send_time: now,
            position: *position,
            orientation: *orientation,
            clutch,
            // the rest of each pair's input: every joule is credited once, here or there
            energy_in: self.ledger.energy_in - self.own_credit(),
        }
    }
}
