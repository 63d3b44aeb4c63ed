//! The safety layer: every torque a controller sends leaves through [`SafetyLayer::apply`].
//!
//! One control step runs the stages in this order:
//!
//! 1. **supervision** (before the control law, because they change what the law is asked to
//!    do): stale-input watchdog → hold the current pose ([`SafetyLayer::target_stale`]);
//!    contact-force limit → compliant stop ([`SafetyLayer::contact_exceeded`]); workspace
//!    box → the target is clamped into it ([`SafetyLayer::clamp_to_workspace`]); soft
//!    ramp-down on stop (the controller scales its law towards the damping-only hold torque);
//! 2. **[`SafetyLayer::apply`]** on the torque the law produced: finite check (NaN/inf →
//!    damping-only hold torque) → joint-limit repulsion and velocity damping near limits →
//!    joint velocity bound → joint-torque saturation → torque-rate limit against the last
//!    *sent* command.
//!
//! Limits on what a user can *ask* act before the law (in the controller): the target's
//! feed-forward twist and acceleration are clamped to `max_cartesian_speed` /
//! `max_cartesian_acceleration` and zeroed along workspace axes where the target position was
//! clamped (a clamped target does not move, so neither may its feed-forward: without this a
//! 5 m reach drives the tip at the requested speed out of the box until joint speeds diverge);
//! a measured tip twist above `max_cartesian_speed` is braked in task space. Every limit that
//! acted sets its bit in [`flags`] (names: [`flags::NAMES`]).
//!
//! The issue lists watchdog, force limit, workspace and ramp-down after the rate limit; they
//! run first here because each of them *replaces* the command, and a replacement made after
//! saturation and rate limiting could break those bounds. Saturation and rate limiting are
//! therefore always the last two operations on every torque, so the output bounds hold
//! whatever happened upstream.
//!
//! The rate limit is a bound per *sent command* (default 0.9 N·m), not a rate scaled by the
//! elapsed time: when cycles are late or dropped the robot keeps applying the last command it
//! received, and the next one still differs from that by at most 0.9 N·m — below Franka's
//! 1000 N·m/s (1 N·m per 1 ms tick) even if the gap was shorter than nominal.

use crate::{check_nonneg, check_pos, ConfigError, Vector6, Vector7, DOF};
use nalgebra::Vector3;

/// Bits of [`crate::ControlOutput::safety_flags`]: which stages acted in the last step.
pub mod flags {
    /// State, target or torque was not finite; the damping-only hold torque was sent.
    pub const NON_FINITE: u32 = 1 << 0;
    /// Joint-limit repulsion or limit damping was added on some joint.
    pub const JOINT_LIMIT: u32 = 1 << 1;
    /// Some joint torque was clipped to its limit.
    pub const SATURATED: u32 = 1 << 2;
    /// Some joint torque change was clipped to the rate limit.
    pub const RATE_LIMITED: u32 = 1 << 3;
    /// The target was older than the watchdog time; holding the current pose.
    pub const STALE_TARGET: u32 = 1 << 4;
    /// The contact wrench exceeded its limit; compliant stop (latched until reset).
    pub const CONTACT_FORCE: u32 = 1 << 5;
    /// The target lay outside the workspace box and was clamped into it.
    pub const WORKSPACE: u32 = 1 << 6;
    /// A stop was requested; the law is being ramped down (or has been).
    pub const RAMP_DOWN: u32 = 1 << 7;
    /// The task-space inversion was regularised (near-singular pose).
    pub const SINGULAR: u32 = 1 << 8;
    /// Some joint moved faster than its braking threshold; a velocity brake was added
    /// ([`super::SafetyConfig::joint_velocity_max`]).
    pub const JOINT_VELOCITY: u32 = 1 << 9;
    /// The tip moved faster than the Cartesian speed limit; a task-space brake was added
    /// ([`super::SafetyConfig::max_cartesian_speed`]).
    pub const CARTESIAN_SPEED: u32 = 1 << 10;
    /// The target's feed-forward twist or acceleration was clamped (to the Cartesian speed and
    /// acceleration limits, or zeroed along workspace axes where the target was clamped).
    pub const FEEDFORWARD: u32 = 1 << 11;
    /// The pose error was clamped to `max_position_error` / `max_orientation_error` (the target
    /// is far from the tip; the law asks for no more than K·clamp).
    pub const POSE_ERROR: u32 = 1 << 12;

    /// Every flag with its stable name, in bit order (for logs, JSON and status messages).
    pub const NAMES: [(u32, &str); 13] = [
        (NON_FINITE, "non_finite"),
        (JOINT_LIMIT, "joint_limit"),
        (SATURATED, "saturated"),
        (RATE_LIMITED, "rate_limited"),
        (STALE_TARGET, "stale_target"),
        (CONTACT_FORCE, "contact_force"),
        (WORKSPACE, "workspace"),
        (RAMP_DOWN, "ramp_down"),
        (SINGULAR, "singular"),
        (JOINT_VELOCITY, "joint_velocity"),
        (CARTESIAN_SPEED, "cartesian_speed"),
        (FEEDFORWARD, "feedforward"),
        (POSE_ERROR, "pose_error"),
    ];

    /// Names of the flags set in `f`, in bit order (allocation-free iterator).
    pub fn names(f: u32) -> impl Iterator<Item = &'static str> {
        NAMES.iter().filter(move |(b, _)| f & b != 0).map(|(_, n)| *n)
    }
}

/// Diagonal of the Panda's mass matrix at `Q_READY` (with the hand), rounded [kg·m²]: the
/// velocity bound's (diagonal) inertia until [`SafetyLayer::set_joint_model`] is called.
pub const PANDA_NOMINAL_JOINT_INERTIA: [f64; DOF] = [0.53, 1.55, 0.98, 0.96, 0.043, 0.054, 0.0067];

/// Fraction of `joint_velocity_max` the joint velocity bound steers to (headroom for coupling).
pub const VELOCITY_BOUND_AIM: f64 = 0.85;

/// Joint velocity limits of the Franka Panda (datasheet / libfranka `kMaxJointVelocity`) [rad/s].
pub const PANDA_JOINT_VELOCITY_MAX: [f64; DOF] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];

/// Limits and gains of the safety layer. Build with [`SafetyConfig::panda`] and adjust.
/// C layout: the C ABI's `tsk_safety_config` has these fields in this order (asserted there).
#[derive(Debug, Clone, PartialEq)]
#[repr(C)]
pub struct SafetyConfig {
    /// Joint-torque limits [N·m] (Panda: 87 ×4, 12 ×3).
    pub tau_max: [f64; DOF],
    /// Largest change of any joint torque between two sent commands [N·m].
    pub tau_rate_max: f64,
    /// Joint position limits [rad].
    pub joint_lower: [f64; DOF],
    pub joint_upper: [f64; DOF],
    /// Distance from a limit at which repulsion starts [rad].
    pub joint_margin: f64,
    /// Repulsion stiffness inside the margin [N·m/rad].
    pub joint_repulsion_stiffness: f64,
    /// Additional stiffness past the limit itself [N·m/rad] (a joint that was pushed or
    /// started beyond its limit is driven back hard; still subject to saturation).
    pub joint_beyond_limit_stiffness: f64,
    /// Damping of velocity *towards* a limit inside the margin, at the limit [N·m·s/rad];
    /// scaled linearly from 0 at the margin. Motion away from the limit is never damped.
    pub joint_limit_damping: f64,
    /// Watchdog: a target older than this is stale [s].
    pub stale_after: f64,
    /// Contact-force limit on |f_ext| [N].
    pub max_contact_force: f64,
    /// Contact-torque limit on |m_ext| [N·m].
    pub max_contact_torque: f64,
    /// Workspace box for the end-effector target, base frame [m].
    pub workspace_min: [f64; 3],
    pub workspace_max: [f64; 3],
    /// Duration of the soft ramp-down after a stop request [s].
    pub ramp_down_time: f64,
    /// Joint damping of the hold torque (damping only) [N·m·s/rad].
    pub hold_damping: [f64; DOF],
    /// Joint velocity limits [rad/s] (Panda: [`PANDA_JOINT_VELOCITY_MAX`]).
    pub joint_velocity_max: [f64; DOF],
    /// Fraction of `joint_velocity_max` above which the joint velocity bound acts, in (0, 1].
    /// It must start early: the torque-rate limit lets a torque fall by only `tau_rate_max` per
    /// command.
    pub joint_velocity_brake_start: f64,
    /// Horizon T of the joint velocity bound and time constant of the Cartesian speed brake [s]:
    /// above the start fraction, joint i's torque is bounded to Mᵢᵢ·(±v_max − q̇ᵢ)/T (plus the
    /// bias), Mᵢᵢ its current inertia — as fast on the base as on the wrist, and discrete-time
    /// stable for T ≥ 2 periods.
    pub velocity_brake_time: f64,
    /// Cartesian limits on the tip [m/s, rad/s]: the target's feed-forward twist is clamped to
    /// them, and a measured tip twist above them is braked (Λ·excess/T). Franka's own limits
    /// are 1.7 m/s and 2.5 rad/s.
    pub max_cartesian_speed: [f64; 2],
    /// Bound on the norms of the target's feed-forward acceleration [m/s², rad/s²].
    pub max_cartesian_acceleration: [f64; 2],
}

impl SafetyConfig {
    /// Defaults for the Franka Panda: libfranka's torque limits, 0.9 N·m per tick, limits of
    /// the built-in model (pass `teleskill::panda::panda()`), 0.1 s watchdog, 60 N / 15 N·m
    /// contact limit, a 1.8 m box around the base, 0.5 s ramp-down.
    pub fn panda(model: &teleskill::RobotModel) -> Self {
        let mut lower = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973];
        let mut upper = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
        for (i, (lo, hi)) in model.position_limits().enumerate().take(DOF) {
            if lo.is_finite() && hi.is_finite() {
                lower[i] = lo;
                upper[i] = hi;
            }
        }
        SafetyConfig {
            tau_max: teleskill::panda::TAU_MAX,
            tau_rate_max: 0.9,
            joint_lower: lower,
            joint_upper: upper,
            joint_margin: 0.1,
            joint_repulsion_stiffness: 30.0,
            joint_beyond_limit_stiffness: 300.0,
            joint_limit_damping: 5.0,
            stale_after: 0.1,
            max_contact_force: 60.0,
            max_contact_torque: 15.0,
            workspace_min: [-0.9, -0.9, -0.1],
            workspace_max: [0.9, 0.9, 1.2],
            ramp_down_time: 0.5,
            hold_damping: [10.0, 10.0, 10.0, 10.0, 3.0, 3.0, 1.0],
            joint_velocity_max: PANDA_JOINT_VELOCITY_MAX,
            joint_velocity_brake_start: 0.3,
            velocity_brake_time: 0.01,
            max_cartesian_speed: [1.0, 2.0],
            max_cartesian_acceleration: [10.0, 20.0],
        }
    }

    /// Checks every field once; the layer never re-checks in the loop.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_nonneg("safety.tau_max", &self.tau_max)?;
        check_pos("safety.tau_rate_max", self.tau_rate_max)?;
        for i in 0..DOF {
            if !(self.joint_lower[i].is_finite() && self.joint_upper[i].is_finite() && self.joint_lower[i] < self.joint_upper[i]) {
                return Err(ConfigError { field: format!("safety.joint_lower/upper[{i}]"), reason: "need finite lower < upper" });
            }
        }
        check_nonneg("safety.joint_margin", &[self.joint_margin, self.joint_repulsion_stiffness, self.joint_beyond_limit_stiffness, self.joint_limit_damping])?;
        check_pos("safety.stale_after", self.stale_after)?;
        check_pos("safety.max_contact_force", self.max_contact_force)?;
        check_pos("safety.max_contact_torque", self.max_contact_torque)?;
        for i in 0..3 {
            if !(self.workspace_min[i].is_finite() && self.workspace_max[i].is_finite() && self.workspace_min[i] < self.workspace_max[i]) {
                return Err(ConfigError { field: format!("safety.workspace[{i}]"), reason: "need finite min < max" });
            }
        }
        check_pos("safety.ramp_down_time", self.ramp_down_time)?;
        check_nonneg("safety.hold_damping", &self.hold_damping)?;
        for (i, v) in self.joint_velocity_max.iter().enumerate() {
            check_pos(&format!("safety.joint_velocity_max[{i}]"), *v)?;
        }
        if !(self.joint_velocity_brake_start > 0.0 && self.joint_velocity_brake_start <= 1.0) {
            return Err(ConfigError { field: "safety.joint_velocity_brake_start".into(), reason: "must be in (0, 1]" });
        }
        check_pos("safety.velocity_brake_time", self.velocity_brake_time)?;
        for k in 0..2 {
            check_pos(&format!("safety.max_cartesian_speed[{k}]"), self.max_cartesian_speed[k])?;
            check_pos(&format!("safety.max_cartesian_acceleration[{k}]"), self.max_cartesian_acceleration[k])?;
        }
        Ok(())
    }
}

/// How many steps each stage acted in, since construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SafetyCounters {
    pub non_finite: u64,
    pub joint_limit: u64,
    pub saturated: u64,
    pub rate_limited: u64,
    pub stale_target: u64,
    pub contact_force: u64,
    pub workspace: u64,
    pub ramp_down: u64,
    pub singular: u64,
    pub joint_velocity: u64,
    pub cartesian_speed: u64,
    pub feedforward: u64,
    pub pose_error: u64,
}

impl SafetyCounters {
    /// Adds one to the counter of every bit set in `f` (see [`flags`]).
    pub fn count(&mut self, f: u32) {
        let pairs: [(u32, &mut u64); 13] = [
            (flags::NON_FINITE, &mut self.non_finite),
            (flags::JOINT_LIMIT, &mut self.joint_limit),
            (flags::SATURATED, &mut self.saturated),
            (flags::RATE_LIMITED, &mut self.rate_limited),
            (flags::STALE_TARGET, &mut self.stale_target),
            (flags::CONTACT_FORCE, &mut self.contact_force),
            (flags::WORKSPACE, &mut self.workspace),
            (flags::RAMP_DOWN, &mut self.ramp_down),
            (flags::SINGULAR, &mut self.singular),
            (flags::JOINT_VELOCITY, &mut self.joint_velocity),
            (flags::CARTESIAN_SPEED, &mut self.cartesian_speed),
            (flags::FEEDFORWARD, &mut self.feedforward),
            (flags::POSE_ERROR, &mut self.pose_error),
        ];
        for (bit, c) in pairs {
            if f & bit != 0 {
                *c += 1;
            }
        }
    }
}

/// The safety layer's state: its config and the last command actually sent.
#[derive(Debug, Clone)]
pub struct SafetyLayer {
    cfg: SafetyConfig,
    last_sent: Vector7,
    mass: crate::Matrix7,
    bias: Vector7,
    last_dq: Vector7,
    period: f64,
    /// [`Self::set_last_sent`] was called (or the controller seeded the layer).
    last_sent_known: bool,
    /// Trigger counts.
    pub counters: SafetyCounters,
}

impl SafetyLayer {
    /// Validates `cfg` once. The last sent command starts at zero (a robot that adds gravity
    /// itself, as the Panda does); use [`Self::set_last_sent`] otherwise.
    pub fn new(cfg: SafetyConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(SafetyLayer { cfg, last_sent: Vector7::zeros(), mass: crate::Matrix7::from_diagonal(&Vector7::from(PANDA_NOMINAL_JOINT_INERTIA)), bias: Vector7::zeros(), last_dq: Vector7::zeros(), period: 1e-3, last_sent_known: false, counters: SafetyCounters::default() })
    }

    /// The config.
    pub fn config(&self) -> &SafetyConfig {
        &self.cfg
    }

    /// The last command this layer let out [N·m].
    pub fn last_sent(&self) -> &Vector7 {
        &self.last_sent
    }

    /// The joint-space inertia M(q) [kg·m²] the joint velocity bound predicts accelerations with,
    /// and the bias torque b [N·m] a command must contain before it accelerates the arm
    /// (C(q,q̇)q̇, plus g(q) when the controller adds gravity itself rather than the robot). The
    /// controller sets both from its dynamics every step; a non-finite `mass` is ignored, as are
    /// non-finite bias entries.
    pub fn set_joint_model(&mut self, mass: &crate::Matrix7, bias: &Vector7) {
        if mass.iter().all(|v| v.is_finite()) {
            self.mass = *mass;
        }
        for i in 0..DOF {
            if bias[i].is_finite() {
                self.bias[i] = bias[i];
            }
        }
    }

    /// True once the command the robot applies is known: [`Self::set_last_sent`] was called
    /// (by the driver, or by the controller, which seeds the layer on its first step from the
    /// torque that holds the arm in its gravity convention), or a command was sent.
    pub fn last_sent_known(&self) -> bool {
        self.last_sent_known
    }

    /// Tells the layer which command the robot is actually applying (e.g. after start-up, or
    /// when the transport reports that the last command was lost); the next rate limit is
    /// taken against it. Non-finite entries are replaced by 0.
    pub fn set_last_sent(&mut self, tau: &Vector7) {
        self.last_sent_known = true;
        for i in 0..DOF {
            self.last_sent[i] = if tau[i].is_finite() { tau[i] } else { 0.0 };
        }
    }

    /// The one output function. Runs, in order: finite check (→ `hold`, and → zero if `hold`
    /// is not finite either), joint-limit repulsion and limit damping (needs finite `q`,
    /// `dq`), the joint velocity bound (above `joint_velocity_brake_start`·`joint_velocity_max`),
    /// saturation to ±`tau_max`, and the rate limit against the last sent command.
    /// Writes the command into `out`, remembers it as sent, returns the [`flags`] that acted.
    /// Never panics; `out` is always finite, within ±`tau_max` and within `tau_rate_max` of
    /// the previous output.
    pub fn apply(&mut self, q: &Vector7, dq: &Vector7, candidate: &Vector7, hold: &Vector7, out: &mut Vector7) -> u32 {
        let mut f = 0u32;
        // 1. finite check
        let state_finite = q.iter().chain(dq.iter()).all(|v| v.is_finite());
        if state_finite {
            self.last_dq = *dq;
        }
        if candidate.iter().all(|v| v.is_finite()) {
            *out = *candidate;
        } else {
            f |= flags::NON_FINITE;
            if hold.iter().all(|v| v.is_finite()) {
                *out = *hold;
            } else {
                out.fill(0.0);
            }
        }
        // 2. joint-limit repulsion (soft spring + damping towards the limit; motion away free)
        if state_finite && self.cfg.joint_margin > 0.0 {
            let m = self.cfg.joint_margin;
            for i in 0..DOF {
                let to_lower = q[i] - self.cfg.joint_lower[i];
                let to_upper = self.cfg.joint_upper[i] - q[i];
                let (d, dir) = if to_lower < to_upper { (to_lower, 1.0) } else { (to_upper, -1.0) };
                if d < m {
                    let depth = m - d;
                    let mut t = dir * self.cfg.joint_repulsion_stiffness * depth;
                    if d < 0.0 {
                        t -= dir * self.cfg.joint_beyond_limit_stiffness * d;
                    }
                    if dir * dq[i] < 0.0 {
                        t -= self.cfg.joint_limit_damping * (depth / m).min(1.0) * dq[i];
                    }
                    out[i] += t;
                    f |= flags::JOINT_LIMIT;
                }
            }
        }
        // 3. joint velocity limit as a torque bound (discrete-time velocity bound, cf. Del Prete,
        //    "Joint position and velocity bounds in discrete-time acceleration/torque control of
        //    robot manipulators", IEEE RA-L 3(1), 2018, here per joint with the diagonal inertia):
        //    above `brake_start`·v_max the torque of joint i is bounded so that the joint would
        //    reach ±aim·v_max no sooner than in T: Mᵢᵢ(−aim·v_max − q̇ᵢ)/T ≤ τᵢ − bᵢ ≤
        //    Mᵢᵢ(aim·v_max − q̇ᵢ)/T; beyond the aim it brakes. Above the start, the torque pushing
        //    towards the aim is also bounded by √(2·r·Mᵢᵢ·room/period), room = aim − |q̇ᵢ|: the
        //    rate limit r lets a torque u fall only by r per command, during which the joint
        //    gains u²·period/(2·r·Mᵢᵢ) of speed; this keeps that gain within the room. (A full-M correction Δτ = M·Δq̈ was
        //    tried: its torques on the other joints saturate the wrist and destabilise the arm.)
        if state_finite && self.velocity_bound(out) {
            f |= flags::JOINT_VELOCITY;
        }
        let _ = dq;
        // 4. saturation
        for i in 0..DOF {
            let lim = self.cfg.tau_max[i];
            if out[i] > lim {
                out[i] = lim;
                f |= flags::SATURATED;
            } else if out[i] < -lim {
                out[i] = -lim;
                f |= flags::SATURATED;
            }
        }
        // 5. rate limit against the last sent command
        let r = self.cfg.tau_rate_max;
        for i in 0..DOF {
            let delta = out[i] - self.last_sent[i];
            if delta > r {
                out[i] = self.last_sent[i] + r;
                f |= flags::RATE_LIMITED;
            } else if delta < -r {
                out[i] = self.last_sent[i] - r;
                f |= flags::RATE_LIMITED;
            }
        }
        self.last_sent = *out;
        self.last_sent_known = true;
        f
    }

    /// Joint velocity bound (stage 3 of [`Self::apply`]); true when it changed `tau`.
    fn velocity_bound(&mut self, tau: &mut Vector7) -> bool {
        let start = self.cfg.joint_velocity_brake_start;
        let dq = self.last_dq;
        let t = self.cfg.velocity_brake_time;
        let r = self.cfg.tau_rate_max;
        let mut acted = false;
        // coupled part: the arm's inertia couples joints, so a joint can be driven past its limit
        // by the others' torques. With the predicted acceleration q̈ = M⁻¹(τ − b), the net torque
        // is scaled by the largest s ∈ [0, 1] that keeps every joint above the start fraction
        // within its acceleration bound (aim − |q̇ᵢ|)/T (scaling never raises a torque, so it
        // cannot saturate anything); the per-joint bound below then brakes.
        if (0..DOF).any(|i| dq[i].abs() > start * self.cfg.joint_velocity_max[i]) {
            if let Some(chol) = nalgebra::Cholesky::new(self.mass) {
                let net = *tau - self.bias;
                let acc = chol.solve(&net);
                let mut scale: f64 = 1.0;
                for i in 0..DOF {
                    if dq[i].abs() <= start * self.cfg.joint_velocity_max[i] {
                        continue;
                    }
                    let aim = VELOCITY_BOUND_AIM * self.cfg.joint_velocity_max[i];
                    let a_toward = acc[i] * dq[i].signum();
                    let a_max = (aim - dq[i].abs()) / t;
                    if a_toward > a_max.max(0.0) {
                        scale = scale.min(a_max.max(0.0) / a_toward);
                    }
                }
                if scale < 1.0 {
                    *tau = self.bias + net * scale;
                    acted = true;
                }
            }
        }
        for i in 0..DOF {
            let aim = VELOCITY_BOUND_AIM * self.cfg.joint_velocity_max[i];
            let m = self.mass[(i, i)];
            let above = dq[i].abs() > start * self.cfg.joint_velocity_max[i];
            // torque (net of bias) that may still push joint i towards +aim / −aim
            let push = |room: f64| -> f64 {
                if !above {
                    return f64::INFINITY; // slow: no bound (a joint held in contact keeps its torque)
                }
                if room <= 0.0 {
                    return m * room / t; // past the aim: brake
                }
                // a torque u falls to zero in u/r commands, adding u²·dt/(2·r·M) of speed
                let ramp = (2.0 * r * m * room / self.period).sqrt();
                ramp.min(m * room / t)
            };
            let hi = self.bias[i] + push(aim - dq[i]);
            let lo = self.bias[i] - push(aim + dq[i]);
            if tau[i] > hi {
                tau[i] = hi;
                acted = true;
            } else if tau[i] < lo {
                tau[i] = lo;
                acted = true;
            }
        }
        acted
    }

    /// The control period [s] the joint velocity bound assumes between commands (the
    /// controller sets its `period`; default 1 ms). Non-finite or ≤ 0 is ignored.
    pub fn set_period(&mut self, period: f64) {
        if period.is_finite() && period > 0.0 {
            self.period = period;
        }
    }

    /// Watchdog: true when the target stamped `target_time` is older than `stale_after` at
    /// robot time `now` (or either time is not finite).
    #[inline]
    pub fn target_stale(&self, now: f64, target_time: f64) -> bool {
        !(now.is_finite() && target_time.is_finite()) || now - target_time > self.cfg.stale_after
    }

    /// Contact-force limit: true when |f_ext| or |m_ext| of the external wrench (environment
    /// on robot, any frame) exceeds its limit, or the wrench is not finite.
    #[inline]
    pub fn contact_exceeded(&self, wrench_ext: &Vector6) -> bool {
        let f = Vector3::new(wrench_ext[0], wrench_ext[1], wrench_ext[2]).norm();
        let m = Vector3::new(wrench_ext[3], wrench_ext[4], wrench_ext[5]).norm();
        !(f <= self.cfg.max_contact_force && m <= self.cfg.max_contact_torque)
    }

    /// Workspace box: clamps `p` [m, base] into the box; true when it had to.
    #[inline]
    pub fn clamp_to_workspace(&self, p: &mut Vector3<f64>) -> bool {
        let mut clamped = false;
        for i in 0..3 {
            let c = p[i].clamp(self.cfg.workspace_min[i], self.cfg.workspace_max[i]);
            if c != p[i] {
                p[i] = c;
                clamped = true;
            }
        }
        clamped
    }

    /// The damping-only hold torque −D_hold·q̇ (+ `gravity` for a robot that does not add it),
    /// written into `out`. Non-finite velocities count as zero.
    pub fn hold_torque(&self, dq: &Vector7, gravity: Option<&Vector7>, out: &mut Vector7) {
        for i in 0..DOF {
            let v = if dq[i].is_finite() { dq[i] } else { 0.0 };
            out[i] = -self.cfg.hold_damping[i] * v;
        }
        if let Some(g) = gravity {
            if g.iter().all(|v| v.is_finite()) {
                *out += g;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer() -> SafetyLayer {
        SafetyLayer::new(SafetyConfig::panda(&teleskill::panda::panda())).unwrap()
    }

    #[test]
    fn saturates_then_rate_limits() {
        let mut s = layer();
        let q = Vector7::from_column_slice(&teleskill::panda::Q_READY);
        let dq = Vector7::zeros();
        let want = Vector7::from_column_slice(&[200.0, -200.0, 1.0, 0.0, 50.0, -50.0, 0.5]);
        let mut out = Vector7::zeros();
        let mut steps = 0;
        loop {
            let prev = *s.last_sent();
            let f = s.apply(&q, &dq, &want, &Vector7::zeros(), &mut out);
            assert!((out - prev).amax() <= 0.9 + 1e-12);
            steps += 1;
            if f & flags::RATE_LIMITED == 0 {
                assert!(f & flags::SATURATED != 0);
                break;
            }
            assert!(steps < 200);
        }
        assert_eq!(out, Vector7::from_column_slice(&[87.0, -87.0, 1.0, 0.0, 12.0, -12.0, 0.5]));
        assert_eq!(steps, 97); // ceil(87/0.9) = 97
    }

    #[test]
    fn non_finite_goes_to_hold_and_zero() {
        let mut s = layer();
        let q = Vector7::from_column_slice(&teleskill::panda::Q_READY);
        let mut bad = Vector7::repeat(0.5);
        bad[3] = f64::NAN;
        let hold = Vector7::repeat(0.2);
        let mut out = Vector7::zeros();
        let f = s.apply(&q, &Vector7::zeros(), &bad, &hold, &mut out);
        assert!(f & flags::NON_FINITE != 0);
        assert_eq!(out, hold);
        let f = s.apply(&q, &Vector7::zeros(), &bad, &bad, &mut out);
        assert!(f & flags::NON_FINITE != 0);
        assert!(out.iter().all(|v| v.is_finite()));
        assert!((out - hold).amax() <= 0.9 + 1e-12 && out.amax() < 0.2);
    }

    #[test]
    fn joint_limit_repels_without_freezing() {
        let mut s = layer();
        let mut q = Vector7::from_column_slice(&teleskill::panda::Q_READY);
        q[3] = -0.0698 - 0.05; // 0.05 inside the 0.1 margin of the upper limit
        // moving away from the limit: spring only (-30·0.05 = -1.5), no damping
        let mut dq = Vector7::zeros();
        dq[3] = -1.0;
        let mut out = Vector7::zeros();
        let f = s.apply(&q, &dq, &Vector7::zeros(), &Vector7::zeros(), &mut out);
        assert!(f & flags::JOINT_LIMIT != 0);
        s.set_last_sent(&Vector7::zeros());
        let f = s.apply(&q, &dq, &Vector7::zeros(), &Vector7::zeros(), &mut out);
        assert!(f & flags::RATE_LIMITED != 0); // 1.5 > 0.9
        let mut s = layer();
        s.set_last_sent(&Vector7::from_column_slice(&[0.0, 0.0, 0.0, -1.5, 0.0, 0.0, 0.0]));
        s.apply(&q, &dq, &Vector7::zeros(), &Vector7::zeros(), &mut out);
        assert!((out[3] + 1.5).abs() < 1e-12, "{}", out[3]);
        // moving towards the limit: damping adds −5·0.5·1 = −2.5
        dq[3] = 1.0;
        s.set_last_sent(&Vector7::from_column_slice(&[0.0, 0.0, 0.0, -4.0, 0.0, 0.0, 0.0]));
        s.apply(&q, &dq, &Vector7::zeros(), &Vector7::zeros(), &mut out);
        assert!((out[3] + 4.0).abs() < 1e-9, "{}", out[3]);
    }

    #[test]
    fn rejects_bad_config() {
        let mut c = SafetyConfig::panda(&teleskill::panda::panda());
        c.tau_rate_max = 0.0;
        assert!(SafetyLayer::new(c.clone()).is_err());
        c.tau_rate_max = 0.9;
        c.tau_max[2] = f64::NAN;
        assert_eq!(SafetyLayer::new(c).unwrap_err().field, "safety.tau_max[2]");
    }
}
