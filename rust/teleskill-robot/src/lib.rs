//! The robot loop core: everything a 1 kHz robot driver decides, independent of any robot
//! library, so that a driver (libfranka's torque callback, pylibfranka's `readOnce`/`writeOnce`,
//! a simulator) only copies a state in and the torques out.
//!
//! One cycle: [`RobotState`] (libfranka field conventions) → state supervision (non-finite or
//! stale state → compliant stop) → the reference of the selected [`ModeKind`] (hold, impedance
//! to a target through the jerk-limited bridge, hybrid force, skill playback of a teleskill
//! DMP, teleoperation follower) → the one [`TaskController`] and its safety layer → 7 torques.
//!
//! The core owns the mode state machine ([`Phase`]):
//!
//! ```text
//!  Idle ──start(state)──► Running ──request_stop / NaN or stale state / contact limit──► CompliantStop
//!                            │  ▲                                                            │
//!        report_error /      │  └──────── set a mode (hold, impedance, …) ◄── Recovered ◄────┤ recover(state)
//!        controller fault    ▼                                                  ▲            │
//!                          Error ───────────────────recover(state)──────────────┘◄───────────┘
//! ```
//!
//! Start-up (and recovery) follows the lessons of running against libfranka: the torque-rate
//! limiter is seeded from the robot's last *commanded* torque (`tau_J_d`), never from the
//! measured `tau_J` (which on a Franka carries ≈30 N·m of gravity on joint 2, so seeding from
//! it makes the first command jump); the target is the current pose at rest; and gravity
//! follows the robot's convention ([`GravityConvention`]): a Franka adds g(q) itself, so the
//! torque sent excludes it.
//!
//! Everything is built at construction, and construction runs the whole step path once on a
//! scratch controller (first-call costs — page faults in code, the clock — are paid then, not
//! on the first real cycle). [`RobotLoop::step`] and every mode command allocate nothing;
//! only [`RobotLoop::load_skill`] allocates (call it before starting, or between cycles
//! outside the real-time callback).

// `!(x > 0.0)` is written on purpose: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod frame;
pub mod lcm_out;
pub mod operator;
pub mod state;

pub use frame::{model_with_controlled_frame, ControlledFrame, FrameError};
pub use state::{pose_from_column_major, pose_to_column_major, RobotState, TransformError, DOF};

use nalgebra::{UnitQuaternion, Vector3};
use teleskill::dynamics::{forward_kinematics, DynamicsData7};
use teleskill::RobotModel;
use teleskill_control::bridge::{BridgeConfig, Reference, TargetBridge};
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, Mode, Status, TaskController, Vector6, Vector7};
use teleskill_skills::{CartesianDmp, CartesianInput, CartesianModel, CartesianOutput, DmpConfig};

/// Who adds the gravity torque g(q).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum GravityConvention {
    /// The robot adds g(q) to every command itself (Franka): the torque sent excludes it, and
    /// `tau_J_d` excludes it too.
    RobotAddsGravity = 0,
    /// The command must contain g(q) (a bare torque-controlled plant, e.g. a MuJoCo motor model).
    CommandIncludesGravity = 1,
}

/// The loop core's configuration, validated once by [`RobotLoop::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig {
    /// The controller and safety layer (its `gravity_compensation` is overridden by `gravity`).
    pub controller: ControllerConfig,
    /// The jerk-limited bridge that turns impedance and follower targets into a 1 kHz reference.
    pub bridge: BridgeConfig,
    /// Who adds g(q).
    pub gravity: GravityConvention,
    /// The controlled frame.
    pub frame: ControlledFrame,
    /// A robot-clock gap between two states longer than this is a stale state → compliant
    /// stop [s]. Shorter gaps (a late cycle, a 30 ms stall) are survived.
    pub max_state_gap: f64,
    /// This many consecutive states whose time did not advance are a stale state → compliant
    /// stop. A repeated state re-sends the last command unchanged.
    pub max_repeated_states: u32,
    /// Pull the null space towards the posture latched at start / recovery (used when the
    /// controller's `nullspace.posture_stiffness` > 0).
    pub hold_posture: bool,
}

impl LoopConfig {
    /// Defaults for a Franka arm with the built-in `model` (Panda or FR3): the controller
    /// defaults for that model (its joint limits feed the safety layer and the null space),
    /// the robot adds gravity, the flange is controlled.
    pub fn franka(model: &RobotModel) -> Self {
        LoopConfig {
            controller: ControllerConfig::panda(model),
            bridge: BridgeConfig::default(),
            gravity: GravityConvention::RobotAddsGravity,
            frame: ControlledFrame::Flange,
            max_state_gap: 0.1,
            max_repeated_states: 20,
            hold_posture: true,
        }
    }
}

/// Phase of the mode state machine; stable numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Phase {
    /// Not started: [`RobotLoop::step`] sends zero torque and changes nothing.
    Idle = 0,
    /// Running the selected mode.
    Running = 1,
    /// Ramping the law down to the damping-only hold (latched until [`RobotLoop::recover`]).
    CompliantStop = 2,
    /// A fault (reported by the driver, or the controller could not compute): damping-only
    /// ramp-down; latched until [`RobotLoop::recover`].
    Error = 3,
    /// Recovered: holding the pose taken at recovery; a mode command makes it `Running`.
    Recovered = 4,
}

/// Which reference the controller follows; stable numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum ModeKind {
    /// Hold the pose latched when the mode was entered.
    Hold = 0,
    /// Impedance to a target pose, reached through the jerk-limited bridge.
    Impedance = 1,
    /// Hybrid force/position: target pose on the position axes, a desired wrench on the others.
    Hybrid = 2,
    /// Playback of the loaded DMP skill, started at the current pose.
    Skill = 3,
    /// Teleoperation follower: leader targets (any rate) through the bridge; a leader that
    /// stops sending makes the controller's watchdog hold the pose.
    Follow = 4,
}

/// Why the loop stopped (the latest reason; stable numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum StopReason {
    None = 0,
    /// [`RobotLoop::request_stop`].
    Requested = 1,
    /// A state field used for control (time, q, dq, tau_J_d) was NaN or infinite.
    NonFiniteState = 2,
    /// The robot clock stopped advancing or jumped by more than `max_state_gap`.
    StaleState = 3,
    /// The contact-force limit of the safety layer.
    ContactLimit = 4,
    /// The controller could not compute (dynamics failure).
    ControllerFault = 5,
    /// The driver reported a robot error ([`RobotLoop::report_error`], e.g. a libfranka
    /// `ControlException`).
    RobotError = 6,
}

/// A mode command or start-up that was refused (nothing changed).
#[derive(Debug, Clone, PartialEq)]
pub enum LoopError {
    /// Invalid configuration (field and reason).
    Config(String),
    /// The controlled frame could not be set up.
    Frame(FrameError),
    /// The model is not a 7-DoF chain.
    Model(String),
    /// The call is not allowed in this phase (e.g. start when not idle, a mode while stopped).
    WrongPhase(Phase),
    /// A state or target was not finite / not a unit quaternion.
    InvalidInput(&'static str),
    /// Skill playback without a loaded skill.
    NoSkill,
    /// The skill refused the start / goal.
    Skill(String),
}

impl std::fmt::Display for LoopError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoopError::Config(s) => write!(f, "invalid config: {s}"),
            LoopError::Frame(e) => write!(f, "controlled frame: {e}"),
            LoopError::Model(s) => write!(f, "model: {s}"),
            LoopError::WrongPhase(p) => write!(f, "not allowed in phase {p:?}"),
            LoopError::InvalidInput(s) => write!(f, "invalid input: {s}"),
            LoopError::NoSkill => write!(f, "no skill loaded"),
            LoopError::Skill(s) => write!(f, "skill: {s}"),
        }
    }
}

impl std::error::Error for LoopError {}

/// What one cycle produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopOutput {
    /// Torque to send [N·m] (without g(q) under [`GravityConvention::RobotAddsGravity`]).
    pub tau: [f64; DOF],
    pub phase: Phase,
    pub mode: ModeKind,
    pub stop_reason: StopReason,
    /// The controller's status of this cycle (`None` when the controller did not run: idle, or
    /// a repeated state re-sending the last command).
    pub controller_status: Option<Status>,
    /// The controller's full output of this cycle (diagnostics: pose, errors, flags, health).
    pub control: ControlOutput,
    /// The reference the controller followed [m, base] and its orientation.
    pub reference_position: Vector3<f64>,
    pub reference_orientation: UnitQuaternion<f64>,
    /// |p − p_ref| of the controlled frame [m].
    pub tracking_error: f64,
    /// Skill progress: normalised canonical time s (1 at the demonstrated end); 0 otherwise.
    pub skill_time: f64,
    /// Wall time of this step [ns].
    pub compute_ns: u64,
}

impl Default for LoopOutput {
    fn default() -> Self {
        LoopOutput {
            tau: [0.0; DOF],
            phase: Phase::Idle,
            mode: ModeKind::Hold,
            stop_reason: StopReason::None,
            controller_status: None,
            control: ControlOutput::default(),
            reference_position: Vector3::zeros(),
            reference_orientation: UnitQuaternion::identity(),
            tracking_error: 0.0,
            skill_time: 0.0,
            compute_ns: 0,
        }
    }
}

struct SkillSlot {
    model: CartesianModel,
    dmp: CartesianDmp,
    out: CartesianOutput,
    /// Goal of the current playback.
    goal: teleskill_skills::Pose,
}

/// The loop core. Not thread-safe: one driver thread calls [`Self::step`] and the commands
/// (a second thread needs a lock or a queue in front of it).
pub struct RobotLoop {
    cfg: LoopConfig,
    model: RobotModel,
    controller: TaskController,
    fk: DynamicsData7,
    bridge: TargetBridge,
    skill: Option<SkillSlot>,
    input: ControlInput,
    ctrl_out: ControlOutput,
    phase: Phase,
    mode: ModeKind,
    stop_reason: StopReason,
    reference: Reference,
    target_time: f64,
    desired_wrench: Vector6,
    posture: Vector7,
    last_good: Option<RobotState>,
    repeated: u32,
    last_tau: [f64; DOF],
    last_position: Vector3<f64>,
    last_orientation: UnitQuaternion<f64>,
    pending_stop: Option<StopReason>,
    /// The next state may carry the time of the seeding state (a libfranka callback sees the
    /// start state first): it is a fresh sample, not a repeat.
    fresh_after_seed: bool,
    /// Frame mismatch at the last start / recovery: |p_model − p(O_T_EE)| [m].
    start_frame_mismatch: f64,
    /// Per-cycle LCM messages, when configured ([`lcm_out`]).
    lcm_out: Option<lcm_out::LcmOutput>,
}

fn at_rest(position: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Reference {
    Reference { position, orientation, velocity: Vector6::zeros(), acceleration: Vector6::zeros() }
}

fn unit_or_err(q: &[f64; 4]) -> Result<UnitQuaternion<f64>, LoopError> {
    let quat = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = quat.norm();
    if !(q.iter().all(|v| v.is_finite()) && n > 0.5 && n < 1.5) {
        return Err(LoopError::InvalidInput("orientation must be a finite (near-)unit quaternion w, x, y, z"));
    }
    Ok(UnitQuaternion::new_normalize(quat))
}

fn finite3(p: &[f64; 3]) -> Result<Vector3<f64>, LoopError> {
    if p.iter().all(|v| v.is_finite()) {
        Ok(Vector3::new(p[0], p[1], p[2]))
    } else {
        Err(LoopError::InvalidInput("position must be finite"))
    }
}

impl RobotLoop {
    /// Validates `cfg`, builds the controlled-frame model from `model` (7-DoF), the controller,
    /// the bridge and the forward-kinematics workspace, and warms the step path up once on a
    /// scratch controller. Starts [`Phase::Idle`].
    pub fn new(model: &RobotModel, mut cfg: LoopConfig) -> Result<Self, LoopError> {
        if model.nq() != DOF {
            return Err(LoopError::Model(format!("the loop core needs 7 coordinates, the model has {}", model.nq())));
        }
        if !(cfg.max_state_gap.is_finite() && cfg.max_state_gap > 0.0) {
            return Err(LoopError::Config("max_state_gap: must be finite and > 0".into()));
        }
        if cfg.max_repeated_states == 0 {
            return Err(LoopError::Config("max_repeated_states: must be ≥ 1".into()));
        }
        cfg.bridge.validate().map_err(|e| LoopError::Config(e.to_string()))?;
        cfg.controller.gravity_compensation = cfg.gravity == GravityConvention::CommandIncludesGravity;
        let controlled = model_with_controlled_frame(model, &cfg.frame).map_err(LoopError::Frame)?;
        let controller = TaskController::new(&controlled, cfg.controller.clone()).map_err(|e| LoopError::Config(e.to_string()))?;
        let fk = DynamicsData7::new(&controlled).map_err(|e| LoopError::Model(e.to_string()))?;
        let bridge = TargetBridge::new(cfg.bridge.clone(), Vector3::zeros(), UnitQuaternion::identity())
            .map_err(|e| LoopError::Config(e.to_string()))?;
        warm_up(&controlled, &cfg.controller);
        let q0 = [0.0; DOF];
        let input = ControlInput::at_rest(&q0, Vector3::zeros(), UnitQuaternion::identity());
        Ok(RobotLoop {
            model: controlled,
            controller,
            fk,
            bridge,
            skill: None,
            input,
            ctrl_out: ControlOutput::default(),
            phase: Phase::Idle,
            mode: ModeKind::Hold,
            stop_reason: StopReason::None,
            reference: at_rest(Vector3::zeros(), UnitQuaternion::identity()),
            target_time: 0.0,
            desired_wrench: Vector6::zeros(),
            posture: Vector7::zeros(),
            last_good: None,
            repeated: 0,
            last_tau: [0.0; DOF],
            last_position: Vector3::zeros(),
            last_orientation: UnitQuaternion::identity(),
            pending_stop: None,
            fresh_after_seed: false,
            start_frame_mismatch: 0.0,
            lcm_out: None,
            cfg,
        })
    }

    /// The validated configuration.
    pub fn config(&self) -> &LoopConfig {
        &self.cfg
    }

    /// The model the controller runs with (its tip is the controlled frame).
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The controller (read-only: gains, dynamics of the last step).
    pub fn controller(&self) -> &TaskController {
        &self.controller
    }

    /// Changes the controller's stiffness online ([`TaskController::set_stiffness`]: validated,
    /// then filtered, so the torque never steps). Allocation-free.
    pub fn set_stiffness(&mut self, stiffness: [f64; 6]) -> Result<(), LoopError> {
        self.controller.set_stiffness(stiffness).map_err(|_| LoopError::InvalidInput("stiffness must be finite and >= 0"))
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn mode(&self) -> ModeKind {
        self.mode
    }

    pub fn stop_reason(&self) -> StopReason {
        self.stop_reason
    }

    /// Distance between the controlled frame's position from the model's forward kinematics
    /// and the `O_T_EE` of the state given to the last [`Self::start`] / [`Self::recover`] [m]
    /// (≈0 when the controlled frame matches the robot's end-effector frame; NaN when
    /// `O_T_EE` was not a transform).
    pub fn start_frame_mismatch(&self) -> f64 {
        self.start_frame_mismatch
    }

    /// Pose of the controlled frame at `q` from the model (position [m], orientation).
    /// Allocation-free.
    pub fn controlled_pose(&mut self, q: &[f64; DOF]) -> Result<(Vector3<f64>, UnitQuaternion<f64>), LoopError> {
        let pose = *forward_kinematics(&self.model, &mut self.fk, q).map_err(|_| LoopError::InvalidInput("q must be finite"))?;
        Ok((pose.p, quaternion_from_matrix(&pose.r)))
    }

    /// Loads a learned skill for [`ModeKind::Skill`] (allocates: call before starting, or between
    /// cycles outside the real-time callback). The DMP steps at the controller period.
    pub fn load_skill(&mut self, model: CartesianModel) -> Result<(), LoopError> {
        let dmp_cfg = DmpConfig { dt: self.cfg.controller.period, ..DmpConfig::default() };
        let dmp = CartesianDmp::new(&model, &dmp_cfg).map_err(|e| LoopError::Skill(e.to_string()))?;
        if self.mode == ModeKind::Skill && matches!(self.phase, Phase::Running) {
            return Err(LoopError::WrongPhase(self.phase));
        }
        let goal = model.demo_goal;
        self.skill = Some(SkillSlot { model, dmp, out: CartesianOutput::default(), goal });
        Ok(())
    }

    /// Starts from `state` ([`Phase::Idle`] only): the rate limiter is seeded from `tau_J_d`,
    /// the reference is the current pose at rest, the mode is [`ModeKind::Hold`].
    pub fn start(&mut self, state: &RobotState) -> Result<(), LoopError> {
        if self.phase != Phase::Idle {
            return Err(LoopError::WrongPhase(self.phase));
        }
        self.seed(state)?;
        self.phase = Phase::Running;
        Ok(())
    }

    /// After a compliant stop or an error: re-seeds from `state` as [`Self::start`] does,
    /// clears the controller's latches and holds the current pose ([`Phase::Recovered`]).
    pub fn recover(&mut self, state: &RobotState) -> Result<(), LoopError> {
        if !matches!(self.phase, Phase::CompliantStop | Phase::Error | Phase::Recovered) {
            return Err(LoopError::WrongPhase(self.phase));
        }
        self.seed(state)?;
        self.phase = Phase::Recovered;
        Ok(())
    }

    /// Back to [`Phase::Idle`] (the driver's control loop ended). Keeps the loaded skill.
    pub fn shutdown(&mut self) {
        self.phase = Phase::Idle;
        self.mode = ModeKind::Hold;
        self.pending_stop = None;
        self.last_good = None;
    }

    fn seed(&mut self, state: &RobotState) -> Result<(), LoopError> {
        if !state.is_finite() {
            return Err(LoopError::InvalidInput("state time, q, dq and tau_J_d must be finite"));
        }
        let (p, o) = self.controlled_pose(&state.q)?;
        self.start_frame_mismatch = match pose_from_column_major(&state.o_t_ee) {
            Ok(m) => (m.p - p).norm(),
            Err(_) => f64::NAN,
        };
        self.controller.reset();
        // the command the robot is applying now: tau_J_d (never tau_J, which contains gravity)
        self.controller.safety_mut().set_last_sent(&Vector7::from_column_slice(&state.tau_j_d));
        self.last_tau = state.tau_j_d;
        self.reference = at_rest(p, o);
        self.bridge = TargetBridge::new(self.cfg.bridge.clone(), p, o).map_err(|e| LoopError::Config(e.to_string()))?;
        self.target_time = state.time;
        self.desired_wrench = Vector6::zeros();
        self.posture = Vector7::from_column_slice(&state.q);
        self.mode = ModeKind::Hold;
        self.stop_reason = StopReason::None;
        self.pending_stop = None;
        self.last_good = Some(*state);
        self.fresh_after_seed = true;
        self.repeated = 0;
        self.last_position = p;
        self.last_orientation = o;
        Ok(())
    }

    fn accept_mode(&self) -> Result<(), LoopError> {
        match self.phase {
            Phase::Running | Phase::Recovered => Ok(()),
            p => Err(LoopError::WrongPhase(p)),
        }
    }

    /// The current reference, re-anchored at rest (used when a mode that owns the reference
    /// takes over, so the reference never steps).
    fn bridge_from_reference(&mut self) {
        let r = self.reference;
        self.bridge = match TargetBridge::new(self.cfg.bridge.clone(), r.position, r.orientation) {
            Ok(b) => b,
            Err(_) => return, // validated at construction
        };
    }

    /// Hold the current measured pose of the controlled frame.
    pub fn set_hold(&mut self) -> Result<(), LoopError> {
        self.accept_mode()?;
        self.reference = at_rest(self.last_position, self.last_orientation);
        self.mode = ModeKind::Hold;
        self.phase = Phase::Running;
        Ok(())
    }

    /// Impedance to `position` [m, base] / `orientation` (w, x, y, z), reached through the
    /// jerk-limited bridge from the current reference.
    pub fn set_impedance_target(&mut self, position: &[f64; 3], orientation: &[f64; 4]) -> Result<(), LoopError> {
        self.accept_mode()?;
        let p = finite3(position)?;
        let o = unit_or_err(orientation)?;
        if !matches!(self.mode, ModeKind::Impedance | ModeKind::Hybrid | ModeKind::Follow) {
            self.bridge_from_reference();
        }
        self.bridge.set_target(p, o);
        self.mode = ModeKind::Impedance;
        self.phase = Phase::Running;
        Ok(())
    }

    /// Hybrid force/position: the pose target as [`Self::set_impedance_target`], and the wrench
    /// the robot should apply on the controller's force axes [N, N·m, base].
    pub fn set_hybrid(&mut self, position: &[f64; 3], orientation: &[f64; 4], desired_wrench: &[f64; 6]) -> Result<(), LoopError> {
        self.accept_mode()?;
        let p = finite3(position)?;
        let o = unit_or_err(orientation)?;
        if !desired_wrench.iter().all(|v| v.is_finite()) {
            return Err(LoopError::InvalidInput("desired wrench must be finite"));
        }
        if !matches!(self.mode, ModeKind::Impedance | ModeKind::Hybrid | ModeKind::Follow) {
            self.bridge_from_reference();
        }
        self.bridge.set_target(p, o);
        self.desired_wrench = Vector6::from_column_slice(desired_wrench);
        self.mode = ModeKind::Hybrid;
        self.phase = Phase::Running;
        Ok(())
    }

    /// Plays the loaded skill from the current measured pose to `goal` (position, w x y z), or
    /// to the demonstrated goal when `None` (a position-only skill then keeps the current
    /// orientation). Allocation-free.
    pub fn set_skill(&mut self, goal: Option<(&[f64; 3], &[f64; 4])>) -> Result<(), LoopError> {
        self.accept_mode()?;
        let goal = match goal {
            Some((p, o)) => {
                let o = unit_or_err(o)?;
                Some(teleskill_skills::Pose { position: finite3(p)?, orientation: *o.quaternion() })
            }
            None => None,
        };
        let slot = self.skill.as_mut().ok_or(LoopError::NoSkill)?;
        // start at the measured pose (where the robot is), at rest
        let start = teleskill_skills::Pose { position: self.last_position, orientation: *self.last_orientation.quaternion() };
        let goal = goal.unwrap_or(if slot.model.has_orientation {
            slot.model.demo_goal
        } else {
            // a position-only skill keeps the orientation the robot has
            teleskill_skills::Pose { position: slot.model.demo_goal.position, orientation: start.orientation }
        });
        slot.dmp
            .reset(&slot.model, &start, &Vector3::zeros(), &Vector3::zeros(), &goal)
            .map_err(|e| LoopError::Skill(e.to_string()))?;
        slot.goal = goal;
        self.reference = at_rest(self.last_position, self.last_orientation);
        self.mode = ModeKind::Skill;
        self.phase = Phase::Running;
        Ok(())
    }

    /// A teleoperation follower target (leader pose mapped to the robot base, any rate),
    /// stamped `time` on the robot clock [s]: when no new target arrives within the safety
    /// layer's `stale_after`, the controller's watchdog holds the pose.
    pub fn set_follow_target(&mut self, position: &[f64; 3], orientation: &[f64; 4], time: f64) -> Result<(), LoopError> {
        self.accept_mode()?;
        let p = finite3(position)?;
        let o = unit_or_err(orientation)?;
        if !time.is_finite() {
            return Err(LoopError::InvalidInput("target time must be finite"));
        }
        if !matches!(self.mode, ModeKind::Impedance | ModeKind::Hybrid | ModeKind::Follow) {
            self.bridge_from_reference();
        }
        self.bridge.set_target(p, o);
        self.target_time = time;
        self.mode = ModeKind::Follow;
        self.phase = Phase::Running;
        Ok(())
    }

    /// Asks for a compliant stop: from the next step the law ramps down to the damping-only
    /// hold over the safety layer's `ramp_down_time`.
    pub fn request_stop(&mut self) {
        if matches!(self.phase, Phase::Running | Phase::Recovered) {
            self.pending_stop = Some(StopReason::Requested);
        }
    }

    /// The driver saw a robot error (e.g. libfranka's `ControlException`): [`Phase::Error`].
    pub fn report_error(&mut self) {
        if self.phase != Phase::Idle {
            self.phase = Phase::Error;
            self.stop_reason = StopReason::RobotError;
        }
    }

    fn enter_stop(&mut self, reason: StopReason) {
        if matches!(self.phase, Phase::Running | Phase::Recovered) {
            self.phase = Phase::CompliantStop;
            self.stop_reason = reason;
        }
    }

    /// Advances the reference of the current mode by one period. Allocation-free.
    fn advance_reference(&mut self, now: f64) -> f64 {
        let dt = self.cfg.controller.period;
        let mut target_time = now;
        let mut skill_time = 0.0;
        match self.mode {
            ModeKind::Hold => {}
            ModeKind::Impedance | ModeKind::Hybrid => self.reference = self.bridge.step(dt),
            ModeKind::Follow => {
                self.reference = self.bridge.step(dt);
                target_time = self.target_time;
            }
            ModeKind::Skill => {
                if let Some(slot) = self.skill.as_mut() {
                    let input = CartesianInput {
                        goal_position: slot.goal.position,
                        goal_velocity: Vector3::zeros(),
                        goal_orientation: slot.goal.orientation,
                        tracking_error: 0.0,
                        coupling: Vector6::zeros(),
                    };
                    let status = slot.dmp.step(&slot.model, &input, &mut slot.out);
                    if status != teleskill_skills::Status::NonFinite {
                        let o = &slot.out;
                        self.reference = Reference {
                            position: o.position,
                            orientation: UnitQuaternion::new_normalize(o.orientation),
                            velocity: Vector6::new(o.velocity.x, o.velocity.y, o.velocity.z, o.angular_velocity.x, o.angular_velocity.y, o.angular_velocity.z),
                            acceleration: Vector6::new(o.acceleration.x, o.acceleration.y, o.acceleration.z, 0.0, 0.0, 0.0),
                        };
                    }
                    skill_time = slot.out.canonical_time;
                }
            }
        }
        self.input.target_time = target_time;
        skill_time
    }

    /// One control cycle on `state`; writes the torques to send (and diagnostics) into `out`
    /// and returns the phase. Never panics, allocates nothing; the torque is finite, within
    /// the torque limits and within the rate limit of the last command (seeded from
    /// `tau_J_d` at start-up). In [`Phase::Idle`] it writes zero torque and changes nothing.
    /// With an LCM output configured ([`Self::set_lcm_output`]) the cycle's messages are queued
    /// after the step (allocation-free; not part of `out.compute_ns`).
    pub fn step(&mut self, state: &RobotState, out: &mut LoopOutput) -> Phase {
        let phase = self.step_core(state, out);
        self.publish_cycle(state, out);
        phase
    }

    fn step_core(&mut self, state: &RobotState, out: &mut LoopOutput) -> Phase {
        let started = std::time::Instant::now();
        if self.phase == Phase::Idle {
            out.tau = [0.0; DOF];
            out.phase = Phase::Idle;
            out.mode = self.mode;
            out.stop_reason = self.stop_reason;
            out.controller_status = None;
            out.compute_ns = started.elapsed().as_nanos() as u64;
            return Phase::Idle;
        }
        // --- state supervision
        let mut use_state = *state;
        if let Some(reason) = self.pending_stop.take() {
            self.enter_stop(reason);
        }
        let last = self.last_good.unwrap_or(*state);
        let fresh = std::mem::replace(&mut self.fresh_after_seed, false) && state.time == last.time;
        if !state.is_finite() {
            self.enter_stop(StopReason::NonFiniteState);
            // control on the last finite joint positions, at rest: the ramp-down needs a state
            use_state.q = last.q;
            use_state.dq = [0.0; DOF];
            use_state.time = last.time + self.cfg.controller.period * (self.repeated as f64 + 1.0);
            self.repeated = self.repeated.saturating_add(1);
        } else if state.time <= last.time && self.last_good.is_some() && !fresh {
            self.repeated = self.repeated.saturating_add(1);
            if self.repeated >= self.cfg.max_repeated_states {
                self.enter_stop(StopReason::StaleState);
            } else {
                // the same sample again: re-send the last command unchanged
                out.tau = self.last_tau;
                out.phase = self.phase;
                out.mode = self.mode;
                out.stop_reason = self.stop_reason;
                out.controller_status = None;
                out.compute_ns = started.elapsed().as_nanos() as u64;
                return self.phase;
            }
            use_state.time = last.time + self.cfg.controller.period * self.repeated as f64;
        } else {
            if state.time - last.time > self.cfg.max_state_gap {
                self.enter_stop(StopReason::StaleState);
            }
            self.repeated = 0;
            self.last_good = Some(*state);
        }

        // --- reference of the mode (frozen once stopping)
        let stopping = matches!(self.phase, Phase::CompliantStop | Phase::Error);
        let skill_time = if stopping {
            self.input.target_time = use_state.time;
            self.reference.velocity = Vector6::zeros();
            self.reference.acceleration = Vector6::zeros();
            0.0
        } else {
            self.advance_reference(use_state.time)
        };

        // --- the one controller and safety layer
        let inp = &mut self.input;
        inp.time = use_state.time;
        inp.q = Vector7::from_column_slice(&use_state.q);
        inp.dq = Vector7::from_column_slice(&use_state.dq);
        inp.wrench_ext = Vector6::from_column_slice(&state.o_f_ext_hat_k);
        inp.target_position = self.reference.position;
        inp.target_orientation = self.reference.orientation;
        inp.target_velocity = self.reference.velocity;
        inp.target_acceleration = self.reference.acceleration;
        inp.desired_wrench = if self.mode == ModeKind::Hybrid { self.desired_wrench } else { Vector6::zeros() };
        inp.posture = if self.cfg.hold_posture { Some(self.posture) } else { None };
        inp.mode = if self.mode == ModeKind::Hybrid { Mode::Hybrid } else { Mode::Impedance };
        inp.stop = stopping;
        let status = self.controller.step(&self.input, &mut self.ctrl_out);
        match status {
            Status::CompliantStop => self.enter_stop(StopReason::ContactLimit),
            Status::NonFinite if state.is_finite() => {
                if self.phase != Phase::Idle {
                    self.phase = Phase::Error;
                    self.stop_reason = StopReason::ControllerFault;
                }
            }
            _ => {}
        }
        let c = &self.ctrl_out;
        for i in 0..DOF {
            out.tau[i] = c.tau[i];
        }
        self.last_tau = out.tau;
        if status != Status::NonFinite {
            self.last_position = c.position;
            self.last_orientation = c.orientation;
        }
        out.phase = self.phase;
        out.mode = self.mode;
        out.stop_reason = self.stop_reason;
        out.controller_status = Some(status);
        out.control = *c;
        out.reference_position = self.reference.position;
        out.reference_orientation = self.reference.orientation;
        out.tracking_error = (c.position - self.reference.position).norm();
        out.skill_time = skill_time;
        out.compute_ns = started.elapsed().as_nanos() as u64;
        self.phase
    }
}

/// Runs the whole step path of a scratch controller a few times (code paths, the clock), so
/// the first real cycle costs what every other cycle costs.
fn warm_up(model: &RobotModel, cfg: &ControllerConfig) {
    let Ok(mut c) = TaskController::new(model, cfg.clone()) else { return };
    let q: [f64; DOF] = std::array::from_fn(|i| {
        let (lo, hi) = (cfg.safety.joint_lower[i], cfg.safety.joint_upper[i]);
        0.5 * (lo + hi)
    });
    let mut input = ControlInput::at_rest(&q, Vector3::zeros(), UnitQuaternion::identity());
    let mut out = ControlOutput::default();
    for k in 0..3 {
        input.time = k as f64 * cfg.period;
        input.target_time = input.time;
        let _ = c.step(&input, &mut out);
        input.target_position = out.position;
        input.target_orientation = out.orientation;
    }
    let mut bridge = match TargetBridge::new(BridgeConfig::default(), out.position, out.orientation) {
        Ok(b) => b,
        Err(_) => return,
    };
    bridge.set_target(out.position + Vector3::new(0.01, 0.0, 0.0), out.orientation);
    let _ = bridge.step(cfg.period);
}
