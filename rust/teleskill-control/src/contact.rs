//! Guarded approach and contact transitions of the hybrid force/position law.
//!
//! Entering force control out of contact must not fling the tool at the surface: the hybrid
//! law's force axes command the desired force in free space, and with nothing to push against
//! the arm accelerates until the force damping balances it (10 N against 60 N·s/m is 0.17 m/s,
//! faster still with friction compensation or model error). Instead, a [`ContactSupervisor`]
//! runs a small state machine on the force axes:
//!
//! ```text
//!  Free ──enter hybrid, force below threshold──► Approaching ──force ≥ threshold──► InContact
//!   ▲          (reference moves along the desired       │                        (force ramps from the
//!   │           force at ≤ approach_speed)              │ travel > max            measured value to
//!   │                                                   ▼                         the target)
//!   └──────── leave hybrid / reset ◄──────────── NoSurface (hold)      InContact ──force < release
//!                                                                         for loss_time──► Lost:
//!                                                             re-approach (Approaching) or hold (Holding)
//! ```
//!
//! Contact is detected on the low-passed force along the desired force direction against a
//! threshold `max(detect_force, detect_sigma·σ)`, σ the standard deviation of that force from
//! the F/T pipeline's covariance ([`ContactSupervisor::set_wrench_covariance`], e.g.
//! `WrenchOutput::cov_base`). During the approach the force axes are position-controlled by the
//! impedance law on a reference that moves at the approach speed and never leads the tip by
//! more than `max_lead` (a blocked tool pushes with at most K·max_lead), so the impact is what
//! the approach speed's momentum produces, not what a free-space force law builds up.
//!
//! The contact-force limit of the safety layer stays the last resort: it latches a compliant
//! stop, ramps the law down to the damping-only hold (which releases the press) and the cause
//! with the value that tripped it is reported ([`StopCause`], [`ContactReport`]).

use crate::{check_nonneg, check_pos, ConfigError, Vector6};
use nalgebra::{Matrix3, Vector3};

/// What to do when the contact is lost during a press.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum LossAction {
    /// Approach again along the desired force direction (e.g. a surface that gave way a little).
    Reapproach = 0,
    /// Hold the pose where contact was lost (force axes position-controlled).
    Hold = 1,
}

/// Settings of the guarded approach and the contact transitions (not part of
/// [`crate::ControllerConfig`]: set with [`crate::TaskController::set_contact_config`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactConfig {
    /// Approach when hybrid mode is entered out of contact (false: the force law acts at once,
    /// the behaviour before guarded approach existed).
    pub guarded_approach: bool,
    /// Speed of the approach reference along the desired force direction [m/s].
    pub approach_speed: f64,
    /// Acceleration of the approach reference [m/s²].
    pub approach_acceleration: f64,
    /// Travel after which an approach that found nothing stops and holds [m].
    pub max_approach_distance: f64,
    /// Largest distance the approach reference may lead the tip along the force direction [m]:
    /// a blocked tool is pushed with at most stiffness × this.
    pub max_lead: f64,
    /// Contact threshold floor on the filtered force along the desired direction [N].
    pub detect_force: f64,
    /// Contact threshold in standard deviations of the measured force (F/T covariance) [-].
    pub detect_sigma: f64,
    /// Time constant of the first-order filter on the measured force [s].
    pub filter_time: f64,
    /// Time over which the commanded force ramps from the measured to the desired value after
    /// contact (smooth-step) [s].
    pub force_ramp_time: f64,
    /// The contact counts as lost when the filtered force stays below `release_fraction` ×
    /// threshold for `loss_time` [-], [s].
    pub release_fraction: f64,
    pub loss_time: f64,
    /// What a lost contact leads to.
    pub on_loss: LossAction,
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig {
            guarded_approach: true,
            approach_speed: 0.02,
            approach_acceleration: 0.5,
            max_approach_distance: 0.15,
            max_lead: 0.005,
            detect_force: 1.5,
            detect_sigma: 5.0,
            filter_time: 0.002,
            force_ramp_time: 0.3,
            release_fraction: 0.5,
            loss_time: 0.03,
            on_loss: LossAction::Reapproach,
        }
    }
}

impl ContactConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_pos("contact.approach_speed", self.approach_speed)?;
        check_pos("contact.approach_acceleration", self.approach_acceleration)?;
        check_pos("contact.max_approach_distance", self.max_approach_distance)?;
        check_pos("contact.max_lead", self.max_lead)?;
        check_pos("contact.detect_force", self.detect_force)?;
        check_nonneg("contact.detect_sigma", &[self.detect_sigma])?;
        check_pos("contact.filter_time", self.filter_time)?;
        check_pos("contact.force_ramp_time", self.force_ramp_time)?;
        check_pos("contact.loss_time", self.loss_time)?;
        if !(self.release_fraction > 0.0 && self.release_fraction < 1.0) {
            return Err(ConfigError { field: "contact.release_fraction".into(), reason: "must be in (0, 1)" });
        }
        Ok(())
    }
}

/// State of the contact supervisor; stable numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(i32)]
pub enum ContactState {
    /// Not in hybrid mode (or no force axis): nothing supervised.
    #[default]
    Free = 0,
    /// Moving along the desired force direction towards the surface.
    Approaching = 1,
    /// In contact: the force law acts (ramping to the target first).
    InContact = 2,
    /// Contact was lost and [`LossAction::Hold`] holds the pose.
    Holding = 3,
    /// The approach travelled `max_approach_distance` without contact; holding.
    NoSurface = 4,
}

/// Why the controller stopped (latest cause; stable numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(i32)]
pub enum StopCause {
    #[default]
    None = 0,
    /// A stop was requested (`ControlInput::stop`).
    Requested = 1,
    /// |f_ext| exceeded `SafetyConfig::max_contact_force` (value in `stop_value` [N]).
    ContactForce = 2,
    /// |m_ext| exceeded `SafetyConfig::max_contact_torque` (value in `stop_value` [N·m]).
    ContactTorque = 3,
    /// The external wrench was not finite.
    NonFiniteWrench = 4,
}

/// What the contact supervisor reports every step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactReport {
    pub state: ContactState,
    /// Filtered force the robot applies along the desired force direction [N].
    pub force: f64,
    /// Current contact threshold [N].
    pub threshold: f64,
    /// Largest filtered force since the last contact was made [N] (the impact peak).
    pub peak_force: f64,
    /// Progress of the force ramp after contact, 0 … 1.
    pub ramp: f64,
    /// Distance the approach reference has travelled [m].
    pub approach_distance: f64,
    /// Number of contacts made and lost since construction.
    pub contacts: u64,
    pub losses: u64,
    /// Cause of a latched stop, and the value that tripped it ([N] or [N·m]).
    pub stop_cause: StopCause,
    pub stop_value: f64,
}

/// Time over which the approach reference's acceleration ramps between 0 and
/// `approach_acceleration` [s] (the jerk of its S-curve speed profile is a / this).
pub const APPROACH_ACCEL_RAMP: f64 = 0.05;

/// How the laws see the force axes this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceAxes {
    /// True: the hybrid law's force branch acts on the force axes; false: they are position-
    /// controlled on the (approach / hold) reference written into the reference.
    pub force_law: bool,
    /// Scale of the desired wrench on the force axes (the ramp after contact), 0 … 1, and the
    /// measured force the ramp starts from (gain-frame components).
    pub ramp: f64,
    pub ramp_start: Vector6,
}

/// The supervisor's state (allocation-free; one per controller).
#[derive(Debug, Clone)]
pub struct ContactSupervisor {
    cfg: ContactConfig,
    cov: Matrix3<f64>,
    state: ContactState,
    filtered: Vector3<f64>,
    filter_primed: bool,
    /// Approach reference along the force direction: position [m, base] and speed [m/s].
    ref_position: Vector3<f64>,
    ref_speed: f64,
    /// Acceleration of the approach reference [m/s²] (ramped, see [`APPROACH_ACCEL_RAMP`]).
    ref_accel: f64,
    travelled: f64,
    hold_position: Vector3<f64>,
    ramp_time: f64,
    ramp_start: Vector6,
    below_time: f64,
    pub(crate) report: ContactReport,
}

/// Smooth-step 3s² − 2s³ on [0, 1].
#[inline]
fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

impl ContactSupervisor {
    pub fn new(cfg: ContactConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(ContactSupervisor {
            cfg,
            cov: Matrix3::zeros(),
            state: ContactState::Free,
            filtered: Vector3::zeros(),
            filter_primed: false,
            ref_position: Vector3::zeros(),
            ref_speed: 0.0,
            ref_accel: 0.0,
            travelled: 0.0,
            hold_position: Vector3::zeros(),
            ramp_time: 0.0,
            ramp_start: Vector6::zeros(),
            below_time: 0.0,
            report: ContactReport::default(),
        })
    }

    pub fn config(&self) -> &ContactConfig {
        &self.cfg
    }

    /// Replaces the settings (validated); the state is kept.
    pub fn set_config(&mut self, cfg: ContactConfig) -> Result<(), ConfigError> {
        cfg.validate()?;
        self.cfg = cfg;
        Ok(())
    }

    /// Covariance of the force part of the measured wrench, base axes [N²] (the upper-left 3×3
    /// of the F/T pipeline's `cov_base`). Non-finite or negative-diagonal input is ignored.
    pub fn set_wrench_covariance(&mut self, cov: &Matrix3<f64>) {
        if cov.iter().all(|v| v.is_finite()) && (0..3).all(|i| cov[(i, i)] >= 0.0) {
            self.cov = *cov;
        }
    }

    pub fn state(&self) -> ContactState {
        self.state
    }

    /// Back to [`ContactState::Free`] (mode left, or controller reset). Keeps the counters.
    pub fn leave(&mut self) {
        self.state = ContactState::Free;
        self.report.state = ContactState::Free;
    }

    /// Threshold along the unit direction `u` [N].
    fn threshold(&self, u: &Vector3<f64>) -> f64 {
        let var = (u.transpose() * self.cov * u)[(0, 0)].max(0.0);
        self.cfg.detect_force.max(self.cfg.detect_sigma * var.sqrt())
    }

    /// Filters the applied force (robot on environment, base axes) every step.
    pub fn filter(&mut self, applied_force: &Vector3<f64>, dt: f64) {
        if !self.filter_primed {
            self.filtered = *applied_force;
            self.filter_primed = true;
        } else {
            let a = 1.0 - (-dt / self.cfg.filter_time).exp();
            self.filtered += (applied_force - self.filtered) * a;
        }
    }

    /// One step in hybrid mode. `force_dir` is the desired force on the linear force axes (base
    /// axes) — its direction is the approach direction; `entered` is true on the step hybrid
    /// mode was (re-)entered; `p` the tip position, `p_d` the position target [m, base];
    /// `rf` the gain frame and `force_axis` which gain-frame axes are force-controlled.
    /// Writes the approach / hold reference into `p_d`, `v_d`, `a_d` along the force axes and
    /// returns how the laws treat the force axes.
    #[allow(clippy::too_many_arguments)]
    pub fn step_hybrid(
        &mut self,
        entered: bool,
        force_dir: &Vector3<f64>,
        desired_task: &Vector6,
        applied_task: &Vector6,
        force_axis: &[bool; 6],
        rf: &Matrix3<f64>,
        p: &Vector3<f64>,
        dt: f64,
        p_d: &mut Vector3<f64>,
        v_d: &mut Vector6,
        a_d: &mut Vector6,
    ) -> ForceAxes {
        let n = force_dir.norm();
        let linear_force_axes = force_axis[0] || force_axis[1] || force_axis[2];
        let u = if n > 1e-9 { force_dir / n } else { Vector3::zeros() };
        let along = self.filtered.dot(&u);
        let threshold = if n > 1e-9 { self.threshold(&u) } else { self.cfg.detect_force };
        self.report.force = along;
        self.report.threshold = threshold;
        if entered || self.state == ContactState::Free {
            self.below_time = 0.0;
            if !self.cfg.guarded_approach || !linear_force_axes || n <= 1e-9 || along >= threshold {
                self.make_contact(applied_task);
            } else {
                self.start_approach(p, p_d, &u);
            }
        }
        // projector onto the force axes (base axes): P = R_f·S_f·R_fᵀ
        let mut sel = Matrix3::zeros();
        for i in 0..3 {
            if force_axis[i] {
                sel[(i, i)] = 1.0;
            }
        }
        let proj = rf * sel * rf.transpose();
        let out = match self.state {
            ContactState::Approaching => {
                if along >= threshold {
                    self.make_contact(applied_task);
                    self.contact_axes(desired_task, dt)
                } else {
                    // the reference accelerates to the approach speed and never leads the tip by
                    // more than max_lead along u
                    // S-curve speed profile: the acceleration itself ramps (jerk a_max / T_j) up and
                    // back to 0 as the speed reaches approach_speed, so the reference's Λ·a_d
                    // feed-forward never steps (a step of 0.5 m/s² is ≈1 N·m on a Panda)
                    let a_max = self.cfg.approach_acceleration;
                    let jerk = a_max / APPROACH_ACCEL_RAMP;
                    let v_left = self.cfg.approach_speed - self.ref_speed;
                    let want = if v_left > self.ref_accel * self.ref_accel / (2.0 * jerk) { a_max } else { 0.0 };
                    self.ref_accel += (want - self.ref_accel).clamp(-jerk * dt, jerk * dt);
                    self.ref_speed = (self.ref_speed + self.ref_accel * dt).min(self.cfg.approach_speed);
                    let step = self.ref_speed * dt;
                    self.ref_position += u * step;
                    self.travelled += step;
                    let lead = (self.ref_position - p).dot(&u);
                    if lead > self.cfg.max_lead {
                        self.ref_position -= u * (lead - self.cfg.max_lead);
                    }
                    if self.travelled > self.cfg.max_approach_distance {
                        self.state = ContactState::NoSurface;
                        self.hold_position = self.ref_position;
                    }
                    let v = u * self.ref_speed;
                    let a = u * self.ref_accel;
                    self.write_reference(&proj, p_d, v_d, a_d, Some((&v, &a)));
                    ForceAxes { force_law: false, ramp: 0.0, ramp_start: Vector6::zeros() }
                }
            }
            ContactState::InContact => {
                if along < self.cfg.release_fraction * threshold {
                    self.below_time += dt;
                } else {
                    self.below_time = 0.0;
                }
                if self.below_time >= self.cfg.loss_time {
                    self.report.losses += 1;
                    self.below_time = 0.0;
                    match self.cfg.on_loss {
                        LossAction::Reapproach if n > 1e-9 && linear_force_axes => {
                            self.start_approach(p, p, &u);
                        }
                        _ => {
                            self.state = ContactState::Holding;
                            self.hold_position = *p;
                        }
                    }
                    self.write_reference(&proj, p_d, v_d, a_d, None);
                    ForceAxes { force_law: false, ramp: 0.0, ramp_start: Vector6::zeros() }
                } else {
                    self.contact_axes(desired_task, dt)
                }
            }
            ContactState::Holding | ContactState::NoSurface => {
                self.write_reference(&proj, p_d, v_d, a_d, None);
                ForceAxes { force_law: false, ramp: 0.0, ramp_start: Vector6::zeros() }
            }
            ContactState::Free => self.contact_axes(desired_task, dt),
        };
        if self.state == ContactState::InContact {
            self.report.peak_force = self.report.peak_force.max(along);
        }
        self.report.state = self.state;
        self.report.approach_distance = self.travelled;
        self.report.ramp = if self.state == ContactState::InContact { out.ramp } else { 0.0 };
        out
    }

    fn start_approach(&mut self, p: &Vector3<f64>, p_d: &Vector3<f64>, u: &Vector3<f64>) {
        self.state = ContactState::Approaching;
        // start at the target's position along u when it is within max_lead of the tip (the
        // impedance is already holding there: no torque step), else at the tip
        let off = (p_d - p).dot(u).clamp(-self.cfg.max_lead, self.cfg.max_lead);
        self.ref_position = p + u * off;
        self.ref_speed = 0.0;
        self.ref_accel = 0.0;
        self.travelled = 0.0;
    }

    fn make_contact(&mut self, applied_task: &Vector6) {
        self.state = ContactState::InContact;
        self.ramp_time = 0.0;
        self.ramp_start = *applied_task;
        self.report.contacts += 1;
        self.report.peak_force = 0.0;
    }

    fn contact_axes(&mut self, _desired_task: &Vector6, dt: f64) -> ForceAxes {
        self.ramp_time += dt;
        let ramp = smoothstep(self.ramp_time / self.cfg.force_ramp_time);
        ForceAxes { force_law: true, ramp, ramp_start: self.ramp_start }
    }

    /// Replaces the force-axis components (projector `proj`, base axes) of the target by the
    /// approach reference (moving, `Some((v, a))`) or the hold position (at rest).
    fn write_reference(&self, proj: &Matrix3<f64>, p_d: &mut Vector3<f64>, v_d: &mut Vector6, a_d: &mut Vector6, moving: Option<(&Vector3<f64>, &Vector3<f64>)>) {
        let target = if self.state == ContactState::Approaching { self.ref_position } else { self.hold_position };
        let keep = Matrix3::identity() - proj;
        *p_d = keep * *p_d + proj * target;
        let v_lin = Vector3::new(v_d[0], v_d[1], v_d[2]);
        let a_lin = Vector3::new(a_d[0], a_d[1], a_d[2]);
        let (v_new, a_new) = match moving {
            Some((v, a)) => (keep * v_lin + proj * v, keep * a_lin + proj * a),
            None => (keep * v_lin, keep * a_lin),
        };
        for i in 0..3 {
            v_d[i] = v_new[i];
            a_d[i] = a_new[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sup() -> ContactSupervisor {
        ContactSupervisor::new(ContactConfig::default()).unwrap()
    }

    #[test]
    fn threshold_follows_the_covariance_along_the_direction() {
        let mut s = sup();
        let u = Vector3::new(0.0, 0.0, -1.0);
        assert_eq!(s.threshold(&u), 1.5);
        // σ_z = 0.5 N → 5σ = 2.5 N; σ_x large does not matter along z
        s.set_wrench_covariance(&Matrix3::from_diagonal(&Vector3::new(100.0, 0.0, 0.25)));
        assert!((s.threshold(&u) - 2.5).abs() < 1e-12);
        s.set_wrench_covariance(&Matrix3::from_diagonal(&Vector3::new(f64::NAN, 0.0, 0.0)));
        assert!((s.threshold(&u) - 2.5).abs() < 1e-12);
    }

    #[test]
    fn approach_reference_moves_at_the_speed_and_detects_contact() {
        let mut s = sup();
        let dir = Vector3::new(0.0, 0.0, -10.0);
        let desired = Vector6::new(0.0, 0.0, -10.0, 0.0, 0.0, 0.0);
        let axes = [false, false, true, false, false, false];
        let rf = Matrix3::identity();
        let mut p = Vector3::new(0.3, 0.0, 0.5);
        let dt = 1e-3;
        let mut z_prev = p.z;
        for k in 0..1000 {
            let mut p_d = Vector3::new(0.3, 0.0, 0.5);
            let (mut v, mut a) = (Vector6::zeros(), Vector6::zeros());
            s.filter(&Vector3::zeros(), dt);
            let f = s.step_hybrid(k == 0, &dir, &desired, &Vector6::zeros(), &axes, &rf, &p, dt, &mut p_d, &mut v, &mut a);
            assert!(!f.force_law);
            assert_eq!(s.state(), ContactState::Approaching);
            // the tip follows the reference exactly in this test
            assert!(p_d.z <= z_prev + 1e-15 && v[2] >= -0.02 - 1e-12 && p_d.x == 0.3);
            z_prev = p_d.z;
            p = p_d;
        }
        // 1 s of an S-curve to 0.02 m/s at jerk j = 0.5 / APPROACH_ACCEL_RAMP = 10 m/s³: the
        // speed is reached before the acceleration limit (v < a²/j), in T = 2·√(v/j) with a
        // symmetric acceleration pulse, so the distance falls short of v·1 s by v·T/2
        let (v_a, j) = (0.02, 0.5 / APPROACH_ACCEL_RAMP);
        let short = v_a * (v_a / j).sqrt();
        assert!((0.5 - p.z - (v_a - short)).abs() < 1e-4, "{} vs {}", 0.5 - p.z, v_a - short);
        // contact: 5 N applied along −z
        for _ in 0..20 {
            s.filter(&Vector3::new(0.0, 0.0, -5.0), dt);
        }
        let (mut v, mut a) = (Vector6::zeros(), Vector6::zeros());
        let mut p_d = p;
        let f = s.step_hybrid(false, &dir, &desired, &Vector6::new(0.0, 0.0, -5.0, 0.0, 0.0, 0.0), &axes, &rf, &p, dt, &mut p_d, &mut v, &mut a);
        assert!(f.force_law && f.ramp > 0.0 && f.ramp < 0.01);
        assert_eq!(s.state(), ContactState::InContact);
        assert_eq!(s.report.contacts, 1);
        // losing it: the filtered force falls to 0 for the loss time → re-approach
        let mut lost_after = None;
        for k in 0..100 {
            s.filter(&Vector3::zeros(), dt);
            s.step_hybrid(false, &dir, &desired, &Vector6::zeros(), &axes, &rf, &p, dt, &mut p_d, &mut v, &mut a);
            if s.state() == ContactState::Approaching {
                lost_after = Some(k);
                break;
            }
        }
        let k = lost_after.expect("loss not detected");
        assert!((25..=45).contains(&k), "{k}");
        assert_eq!(s.report.losses, 1);
    }

    #[test]
    fn hold_on_loss_and_no_surface() {
        let cfg = ContactConfig { on_loss: LossAction::Hold, max_approach_distance: 0.01, ..ContactConfig::default() };
        let mut s = ContactSupervisor::new(cfg).unwrap();
        let dir = Vector3::new(0.0, 0.0, -10.0);
        let desired = Vector6::new(0.0, 0.0, -10.0, 0.0, 0.0, 0.0);
        let axes = [false, false, true, false, false, false];
        let rf = Matrix3::identity();
        let mut p = Vector3::new(0.3, 0.0, 0.5);
        let dt = 1e-3;
        for k in 0..2000 {
            let mut p_d = p;
            let (mut v, mut a) = (Vector6::zeros(), Vector6::zeros());
            s.filter(&Vector3::zeros(), dt);
            s.step_hybrid(k == 0, &dir, &desired, &Vector6::zeros(), &axes, &rf, &p, dt, &mut p_d, &mut v, &mut a);
            p = p_d;
        }
        assert_eq!(s.state(), ContactState::NoSurface);
        assert!((0.5 - p.z - 0.01).abs() < 1e-4, "{}", p.z);
        let bad = ContactConfig { release_fraction: 1.0, ..ContactConfig::default() };
        assert_eq!(ContactSupervisor::new(bad).unwrap_err().field, "contact.release_fraction");
    }
}
