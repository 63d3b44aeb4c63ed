//! The task-space controller: Cartesian impedance, hybrid force/position, their blend, and the
//! null-space posture task, in the Config / Input / Output / Status shape.
//!
//! Torque of one law (thesis eq 7.31, with the robot adding gravity itself by default):
//!
//! τ = Jᵀ·F + Nᵀ·τ₀ + [C(q,q̇)q̇] + [g(q)],
//!
//! with F from the impedance law (eqs 3.15, 7.25, 7.29–7.30) or the hybrid law (eqs 5.17–5.19),
//! τ₀ the null-space posture torque (eqs 7.12–7.13). A mode change blends the two laws' torques
//! linearly over `blend_time` (eq 5.20). Every torque then leaves through
//! [`crate::SafetyLayer::apply`].

use crate::contact::{ContactConfig, ContactReport, ContactSupervisor, ForceAxes, StopCause};
use crate::health::{LoopClock, LoopHealth, DEFAULT_LATE_FACTOR};
use crate::nullspace::{project_to, task_torque_to, NullspaceConfig};
use crate::orientation::{orientation_error, quaternion_from_matrix};
use crate::safety::{flags, SafetyConfig, SafetyCounters, SafetyLayer};
use crate::{check_nonneg, check_pos, ConfigError, Matrix7, Vector6, Vector7, DOF};
use nalgebra::{Matrix3, Matrix6, SymmetricEigen, UnitQuaternion, Vector3};
use teleskill::dynamics::{pipeline, DynamicsData7};
use teleskill::RobotModel;

/// Bound on the Cartesian speed brake's task force, linear [N] and angular [N·m] (near a
/// singularity Λ grows without bound; the joint velocity brake still acts there).
pub const CARTESIAN_BRAKE_MAX: [f64; 2] = [150.0, 15.0];

/// Which control law is (being switched) active.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Mode {
    /// Cartesian impedance on all six axes.
    Impedance = 0,
    /// Hybrid force/position: impedance on the selected axes, PI force law on the others.
    Hybrid = 1,
}

/// Result of one [`TaskController::step`]; stable numbers. Details are in
/// [`ControlOutput::safety_flags`] and the counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Status {
    /// Normal operation (possibly with saturation, rate limiting or joint-limit repulsion).
    Working = 0,
    /// The ramp-down after a stop (or compliant stop) has finished; damping-only torque.
    Stopped = 1,
    /// Stale target: holding the pose latched when the watchdog fired.
    Holding = 2,
    /// Contact limit exceeded: ramping down to damping only (latched until `reset`).
    CompliantStop = 3,
    /// Non-finite state or dynamics failure: damping-only hold torque sent.
    NonFinite = 4,
    /// A stop was requested; ramping the law down to damping only.
    RampingDown = 5,
}

/// Frame whose axes the per-axis stiffness, damping, integral gains and the hybrid selection
/// refer to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GainFrame {
    /// Base frame axes.
    Base,
    /// Current end-effector (tip) frame axes.
    EndEffector,
    /// A fixed task frame: its rotation in the base frame.
    Task(Matrix3<f64>),
}

/// How damping is derived from stiffness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DampingMode {
    /// Per axis dᵢ = 2ζᵢ·√(kᵢ·mᵢ) with the nominal inertias `nominal_inertia` (mᵢ = 1 gives
    /// the libfranka examples' D = 2√K); an axis whose nominal inertia is 0 (the default) takes
    /// its inertia from the arm: joint-space-consistent damping D = S·Λ_f·S with
    /// sᵢ = √(2ζᵢ)·(kᵢ/λᵢᵢ)^¼, Λ_f the task inertia in gain-frame axes (Dᵢᵢ = 2ζᵢ√(kᵢλᵢᵢ); a
    /// congruence of Λ, so positive semi-definite and proportional to the inertia the arm has
    /// along every direction). Used by the impedance law and on the hybrid law's position axes.
    Ratio,
    /// Λ-aware: D = 2ζ·Λ^½·(Λ^-½·K·Λ^-½)^½·Λ^½ (the matrix form of 2ζ√(Λ·K), positive definite;
    /// ζ = `damping_ratio[0]`). Uses two 6×6 symmetric eigen-decompositions per step; applied
    /// to the impedance law only (the hybrid law always uses the `Ratio` form).
    LambdaAware,
}

/// Impedance gains and options.
#[derive(Debug, Clone, PartialEq)]
pub struct ImpedanceConfig {
    /// Stiffness per axis of `frame` [N/m ×3, N·m/rad ×3]. A zero axis is free guidance.
    pub stiffness: [f64; 6],
    /// Damping ratio per axis ζ [-].
    pub damping_ratio: [f64; 6],
    /// Nominal inertia per axis for [`DampingMode::Ratio`] [kg ×3, kg·m² ×3]; 0 (default) = the
    /// arm's task-space inertia Λ (joint-space-consistent damping). A fixed nominal rotational
    /// inertia of 0.05 kg·m² against the wrist's ≈ 0.007 kg·m² made the wrist unstable with one
    /// cycle of actuation delay.
    pub nominal_inertia: [f64; 6],
    /// Extra damping per axis [N·s/m ×3, N·m·s/rad ×3] (e.g. some on guidance axes).
    pub extra_damping: [f64; 6],
    pub damping: DampingMode,
    pub frame: GainFrame,
    /// Integral gains per axis (eqs 7.29–7.30) [N/(m·s) ×3, N·m/(rad·s) ×3]; 0 = none.
    pub integral_gain: [f64; 6],
    /// Anti-windup bound of each integral force/torque |I·i| [N ×3, N·m ×3].
    pub integral_limit: [f64; 6],
    /// Position error clamp |p − p_d| [m] (a far target never asks for more than K·this).
    pub max_position_error: f64,
    /// Orientation error clamp |e_o| [-] (sin of half angle).
    pub max_orientation_error: f64,
    /// Time constant of the first-order filter on online gain changes [s].
    pub gain_filter_time: f64,
    /// Add Λ·ẍ_d (target acceleration feed-forward).
    pub inertia_feedforward: bool,
    /// Bound on the norms of the model-based task forces Λ·ẍ_d and −Λ·J̇q̇, linear [N] and
    /// angular [N·m]: near a singularity Λ grows without bound and these would whip the arm.
    pub max_model_force: [f64; 2],
}

impl Default for ImpedanceConfig {
    fn default() -> Self {
        ImpedanceConfig {
            stiffness: [2000.0, 2000.0, 2000.0, 150.0, 150.0, 150.0],
            damping_ratio: [1.0; 6],
            nominal_inertia: [3.0, 3.0, 3.0, 0.0, 0.0, 0.0],
            extra_damping: [0.0; 6],
            damping: DampingMode::Ratio,
            frame: GainFrame::Base,
            integral_gain: [0.0; 6],
            integral_limit: [10.0, 10.0, 10.0, 2.0, 2.0, 2.0],
            max_position_error: 0.05,
            max_orientation_error: 0.3,
            gain_filter_time: 0.05,
            inertia_feedforward: true,
            max_model_force: [30.0, 5.0],
        }
    }
}

impl ImpedanceConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_nonneg("impedance.stiffness", &self.stiffness)?;
        check_nonneg("impedance.damping_ratio", &self.damping_ratio)?;
        check_nonneg("impedance.nominal_inertia", &self.nominal_inertia)?;
        check_nonneg("impedance.extra_damping", &self.extra_damping)?;
        check_nonneg("impedance.integral_gain", &self.integral_gain)?;
        check_nonneg("impedance.integral_limit", &self.integral_limit)?;
        check_pos("impedance.max_position_error", self.max_position_error)?;
        check_pos("impedance.max_orientation_error", self.max_orientation_error)?;
        check_pos("impedance.gain_filter_time", self.gain_filter_time)?;
        check_nonneg("impedance.max_model_force", &self.max_model_force)?;
        if let GainFrame::Task(r) = &self.frame {
            if !r.iter().all(|v| v.is_finite()) || (r.transpose() * r - Matrix3::identity()).amax() > 1e-6 {
                return Err(ConfigError { field: "impedance.frame".into(), reason: "task frame must be a rotation matrix" });
            }
        }
        Ok(())
    }
}

/// Hybrid force/position gains (thesis §5.3.2). Axes refer to the impedance `frame`.
#[derive(Debug, Clone, PartialEq)]
pub struct HybridConfig {
    /// Selection sᵢ of M_p = diag(s) (eq 5.19): true = position (impedance), false = force.
    pub position_axes: [bool; 6],
    /// Proportional force gain K_fp per axis (eq 5.16) [-].
    pub force_p: [f64; 6],
    /// Integral force gain K_fi per axis [1/s].
    pub force_i: [f64; 6],
    /// Anti-windup bound of |K_fi·∫Δf| [N ×3, N·m ×3].
    pub force_integral_limit: [f64; 6],
    /// Damping of the motion along force axes [N·s/m ×3, N·m·s/rad ×3].
    pub force_damping: [f64; 6],
}

impl Default for HybridConfig {
    fn default() -> Self {
        HybridConfig {
            position_axes: [true, true, false, true, true, true],
            force_p: [0.3; 6],
            force_i: [8.0; 6],
            force_integral_limit: [20.0, 20.0, 20.0, 3.0, 3.0, 3.0],
            force_damping: [60.0, 60.0, 60.0, 3.0, 3.0, 3.0],
        }
    }
}

impl HybridConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_nonneg("hybrid.force_p", &self.force_p)?;
        check_nonneg("hybrid.force_i", &self.force_i)?;
        check_nonneg("hybrid.force_integral_limit", &self.force_integral_limit)?;
        check_nonneg("hybrid.force_damping", &self.force_damping)
    }
}

/// Everything the controller needs, validated once by [`TaskController::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    pub impedance: ImpedanceConfig,
    pub hybrid: HybridConfig,
    pub nullspace: NullspaceConfig,
    pub safety: SafetyConfig,
    /// Nominal control period [s].
    pub period: f64,
    /// Mode-switch blend window T of eq 5.20 [s].
    pub blend_time: f64,
    /// Add C(q,q̇)q̇.
    pub coriolis_compensation: bool,
    /// Add g(q) (for a robot that does not compensate gravity itself; the Panda does).
    pub gravity_compensation: bool,
    /// Add Jᵀ·(−Λ·J̇q̇) (thesis eq 7.21's f_c, which eq 7.26 drops): cancels the task
    /// acceleration that joint motion — e.g. null-space motion — produces through J̇.
    pub jdot_compensation: bool,
}

impl ControllerConfig {
    /// Defaults for the built-in Panda `model`.
    pub fn panda(model: &RobotModel) -> Self {
        ControllerConfig {
            impedance: ImpedanceConfig::default(),
            hybrid: HybridConfig::default(),
            nullspace: NullspaceConfig::new(model),
            safety: SafetyConfig::panda(model),
            period: 1e-3,
            blend_time: 0.5,
            coriolis_compensation: true,
            gravity_compensation: false,
            jdot_compensation: true,
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.impedance.validate()?;
        self.hybrid.validate()?;
        self.nullspace.validate()?;
        self.safety.validate()?;
        check_pos("period", self.period)?;
        check_pos("blend_time", self.blend_time)
    }
}

/// What changes every cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// Robot clock [s].
    pub time: f64,
    /// Joint positions [rad] and velocities [rad/s].
    pub q: Vector7,
    pub dq: Vector7,
    /// External wrench the environment applies to the tip, base axes, at the tip origin [N, N·m].
    pub wrench_ext: Vector6,
    /// Target tip position [m, base] and orientation (either sign).
    pub target_position: Vector3<f64>,
    pub target_orientation: UnitQuaternion<f64>,
    /// Target twist [m/s, rad/s, base] and acceleration [m/s², rad/s²].
    pub target_velocity: Vector6,
    pub target_acceleration: Vector6,
    /// Robot-clock time the target was last updated [s] (watchdog).
    pub target_time: f64,
    /// Wrench the robot should apply to the environment, base axes [N, N·m] (hybrid mode).
    pub desired_wrench: Vector6,
    /// Null-space posture target [rad]; `None` = centring only.
    pub posture: Option<Vector7>,
    /// Requested mode; a change starts a blend.
    pub mode: Mode,
    /// Request a soft ramp-down (latched until [`TaskController::reset`]).
    pub stop: bool,
}

impl ControlInput {
    /// An input at rest at `q` with the target at `pose` (position, orientation).
    pub fn at_rest(q: &[f64; DOF], position: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Self {
        ControlInput {
            time: 0.0,
            q: Vector7::from_column_slice(q),
            dq: Vector7::zeros(),
            wrench_ext: Vector6::zeros(),
            target_position: position,
            target_orientation: orientation,
            target_velocity: Vector6::zeros(),
            target_acceleration: Vector6::zeros(),
            target_time: 0.0,
            desired_wrench: Vector6::zeros(),
            posture: None,
            mode: Mode::Impedance,
            stop: false,
        }
    }
}

/// Torques and diagnostics of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// The command that left the safety layer [N·m] (send this).
    pub tau: Vector7,
    /// The command the law(s) asked for before the safety layer [N·m].
    pub tau_requested: Vector7,
    /// Null-space part Nᵀ·τ₀ of the active law [N·m].
    pub tau_nullspace: Vector7,
    /// Tip position [m, base] and orientation.
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
    /// Tip twist J·q̇ [m/s, rad/s, base].
    pub velocity: Vector6,
    /// Pose error (p − p_d, e_o) [m, -, base] (before clamping).
    pub pose_error: Vector6,
    /// Wrench the robot applies to the environment, −wrench_ext [N, N·m, base].
    pub applied_wrench: Vector6,
    /// Current (filtered) stiffness per axis of the gain frame.
    pub stiffness: Vector6,
    /// Blend progress β ∈ [0, 1] of eq 5.20 (1 = no blend in progress).
    pub blend: f64,
    /// Ramp-down level s ∈ [0, 1] (1 = full law).
    pub ramp: f64,
    /// [`crate::safety::flags`] that acted this step.
    pub safety_flags: u32,
    /// Cumulative trigger counters.
    pub safety_counters: SafetyCounters,
    /// Loop timing counters.
    pub health: LoopHealth,
    /// Guarded approach / contact state, and the cause of a latched stop.
    pub contact: ContactReport,
}

/// Integral states, one set per law (eqs 7.29–7.30 for the impedance law; the hybrid law has
/// its own pose integral on its position axes and the force integral on its force axes). Only
/// the active law integrates; on a mode change the entered law takes the other law's pose
/// integral on the axes both position-control (bumpless transfer), never shares it.
#[derive(Debug, Clone, Copy)]
struct Integrators {
    impedance: Vector6,
    hybrid_pose: Vector6,
    hybrid_force: Vector6,
}

impl Integrators {
    fn zero() -> Self {
        Integrators { impedance: Vector6::zeros(), hybrid_pose: Vector6::zeros(), hybrid_force: Vector6::zeros() }
    }
}

/// The controller: owns its dynamics workspace, gain state, integrators and safety layer.
/// Construction allocates; [`Self::step`] does not.
pub struct TaskController {
    model: RobotModel,
    data: DynamicsData7,
    cfg: ControllerConfig,
    safety: SafetyLayer,
    contact: ContactSupervisor,
    clock: LoopClock,
    stiffness: Vector6,
    stiffness_target: Vector6,
    damping_ratio: Vector6,
    damping_ratio_target: Vector6,
    integ: Integrators,
    freeze_integrators: bool,
    mode: Mode,
    prev_mode: Mode,
    /// The mode was (re-)entered this step (contact supervision starts over).
    mode_entered: bool,
    blend: f64,
    hold_pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// Pose latched at the first step without a target (target at the base origin).
    start_pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    stopping: bool,
    compliant_stop: bool,
    stop_cause: StopCause,
    stop_value: f64,
    ramp: f64,
    last_gravity: Vector7,
    /// Feed-forward twist the laws used last step (rate-limited, see [`Self::supervise`]).
    last_v_d: Vector6,
}

/// The tip in task space at this step.
struct TaskState {
    p: Vector3<f64>,
    quat: UnitQuaternion<f64>,
    /// Tip twist J·q̇ [m/s, rad/s, base].
    velocity: Vector6,
}

/// The (supervised) reference the laws follow this step.
struct Reference {
    p_d: Vector3<f64>,
    q_d: UnitQuaternion<f64>,
    v_d: Vector6,
    a_d: Vector6,
    wrench_ext: Vector6,
    desired_wrench: Vector6,
}

/// Scratch of one law evaluation (gain-frame quantities).
struct LawTerms {
    rf: Matrix3<f64>,
    e_task: Vector6,
    edot_task: Vector6,
    velocity: Vector6,
    applied_task: Vector6,
    /// Desired wrench on the force axes, after the contact ramp.
    desired_task: Vector6,
    /// Task-space inertia in the gain frame, Rᵀ·Λ·R (blockwise) [kg, kg·m²].
    lambda_task: Matrix6<f64>,
    /// How the hybrid law treats its force axes this step.
    force: ForceAxes,
}

#[inline]
fn rotate6(r: &Matrix3<f64>, v: &Vector6) -> Vector6 {
    let a = r * Vector3::new(v[0], v[1], v[2]);
    let b = r * Vector3::new(v[3], v[4], v[5]);
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

#[inline]
fn rotate6_t(r: &Matrix3<f64>, v: &Vector6) -> Vector6 {
    let a = r.tr_mul(&Vector3::new(v[0], v[1], v[2]));
    let b = r.tr_mul(&Vector3::new(v[3], v[4], v[5]));
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

#[inline]
fn clamp_norm(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max {
        v * (max / n)
    } else {
        v
    }
}

/// Clamps the linear and angular parts of a wrench to the norms `max` [N, N·m].
#[inline]
fn clamp_wrench(w: Vector6, max: &[f64; 2]) -> Vector6 {
    let f = clamp_norm(Vector3::new(w[0], w[1], w[2]), max[0]);
    let m = clamp_norm(Vector3::new(w[3], w[4], w[5]), max[1]);
    Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}

/// Symmetric square root and inverse square root of a symmetric positive semi-definite 6×6
/// matrix from one eigen-decomposition; eigenvalues are floored at `floor` (> 0 for the
/// inverse). `None` when the bounded iteration does not converge.
fn sym_sqrt_pair(m: &Matrix6<f64>, floor: f64) -> Option<(Matrix6<f64>, Matrix6<f64>)> {
    let eig = SymmetricEigen::try_new(*m, f64::EPSILON, 200)?;
    let root = eig.eigenvalues.map(|v| v.max(floor).sqrt());
    let inv = root.map(|v| if v > 0.0 { 1.0 / v } else { 0.0 });
    let u = &eig.eigenvectors;
    Some((u * Matrix6::from_diagonal(&root) * u.transpose(), u * Matrix6::from_diagonal(&inv) * u.transpose()))
}

/// Λ-aware damping matrix D = 2ζ·Λ^½·(Λ^-½·K·Λ^-½)^½·Λ^½ (the matrix generalisation of
/// d = 2ζ√(λ·k), D = 2ζ·Λ^½K^½ of the issue when Λ and K commute); it satisfies
/// D·Λ⁻¹·D = 4ζ²·K and is symmetric positive (semi-)definite. Eigenvalues of Λ are floored
/// at 1e-9. Allocation-free (fixed 6×6 eigen-decompositions).
/// Returns `None` (the caller then falls back to the diagonal `Ratio` damping) if an
/// eigen-decomposition does not converge or the input is not finite.
pub fn lambda_aware_damping(task_inertia: &Matrix6<f64>, stiffness_base: &Matrix6<f64>, zeta: f64) -> Option<Matrix6<f64>> {
    if !(task_inertia.iter().all(|v| v.is_finite()) && stiffness_base.iter().all(|v| v.is_finite())) {
        return None;
    }
    let (ls, lis) = sym_sqrt_pair(task_inertia, 1e-9)?;
    let (inner, _) = sym_sqrt_pair(&(lis * stiffness_base * lis), 0.0)?;
    Some(ls * inner * ls * (2.0 * zeta))
}


/// Inertia above which the joint-space-consistent damping stops growing with the task inertia,
/// per gain-frame axis [kg ×3, kg·m² ×3]: the Panda's task inertia at its usual poses is below
/// these; near a singularity it grows without bound and the damping of its direction would too.
pub const DAMPING_INERTIA_CAP: [f64; 6] = [3.0, 3.0, 3.0, 0.05, 0.05, 0.05];

/// Rᵀ·Λ·R blockwise (the task-space inertia in gain-frame axes).
fn rotate_inertia(r: &Matrix3<f64>, lambda: &Matrix6<f64>) -> Matrix6<f64> {
    let mut rb = Matrix6::zeros();
    rb.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
    rb.fixed_view_mut::<3, 3>(3, 3).copy_from(r);
    rb.transpose() * lambda * rb
}

/// Joint-space-consistent damping (gain frame, axes where `mask` is true): D = S·Λ_f·S +
/// diag(d_fixed), with sᵢ = √(2ζᵢ)·(kᵢ/λᵢᵢ)^¼ on the axes whose `nominal_inertia` is 0 (so
/// Dᵢᵢ = 2ζᵢ√(kᵢ·λᵢᵢ), λ the gain-frame task inertia Λ_f = Rᵀ·Λ·R), and the fixed
/// dᵢ = 2ζᵢ√(kᵢ·mᵢ) of [`DampingMode::Ratio`] on the axes with a nominal inertia mᵢ > 0;
/// `extra_damping` is added on the diagonal. S·Λ_f·S is a congruence of Λ_f, so D is symmetric
/// positive semi-definite, and along any direction it damps in proportion to the inertia the
/// arm has there: the wrist (Λ ≈ 0.007 kg·m² about the flange axis) is not given the damping of a
/// 0.05 kg·m² nominal inertia, which with one cycle of actuation delay made it unstable.
pub fn consistent_damping(lambda_f: &Matrix6<f64>, stiffness: &Vector6, ratio: &Vector6, ic: &ImpedanceConfig, mask: &[bool; 6]) -> Matrix6<f64> {
    let mut s = Vector6::zeros();
    let mut diag = Vector6::zeros();
    for i in 0..6 {
        if !mask[i] {
            continue;
        }
        let (k, z, m) = (stiffness[i], ratio[i], ic.nominal_inertia[i]);
        diag[i] = ic.extra_damping[i];
        if m > 0.0 {
            diag[i] += 2.0 * z * (k * m).sqrt();
        } else {
            let l = lambda_f[(i, i)].max(1e-9);
            // above the cap the damping stops growing with the inertia (near a singularity Λ
            // grows without bound): Dᵢᵢ = 2ζᵢ√(kᵢ·min(λᵢᵢ, capᵢ))
            let cap = (DAMPING_INERTIA_CAP[i] / l).min(1.0);
            s[i] = (2.0 * z).sqrt() * (k / l * cap).sqrt().sqrt();
        }
    }
    let mut d = Matrix6::from_diagonal(&diag);
    for c in 0..6 {
        if s[c] == 0.0 {
            continue;
        }
        for r in 0..6 {
            d[(r, c)] += s[r] * lambda_f[(r, c)] * s[c];
        }
    }
    d
}

impl TaskController {
    /// Validates `cfg` and sizes the workspace for `model` (must have 7 coordinates). The
    /// contact supervision starts with [`ContactConfig::default`] (guarded approach on).
    pub fn new(model: &RobotModel, cfg: ControllerConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let data = DynamicsData7::new(model).map_err(|_| ConfigError { field: "model".into(), reason: "must have 7 coordinates" })?;
        let mut safety = SafetyLayer::new(cfg.safety.clone())?;
        safety.set_period(cfg.period);
        let k = Vector6::from_column_slice(&cfg.impedance.stiffness);
        let z = Vector6::from_column_slice(&cfg.impedance.damping_ratio);
        Ok(TaskController {
            model: model.clone(),
            data,
            clock: LoopClock::new(cfg.period, DEFAULT_LATE_FACTOR),
            safety,
            contact: ContactSupervisor::new(ContactConfig::default())?,
            stiffness: k,
            stiffness_target: k,
            damping_ratio: z,
            damping_ratio_target: z,
            integ: Integrators::zero(),
            freeze_integrators: false,
            mode: Mode::Impedance,
            prev_mode: Mode::Impedance,
            mode_entered: false,
            blend: 1.0,
            hold_pose: None,
            start_pose: None,
            stopping: false,
            compliant_stop: false,
            stop_cause: StopCause::None,
            stop_value: 0.0,
            ramp: 1.0,
            last_gravity: Vector7::zeros(),
            last_v_d: Vector6::zeros(),
            cfg,
        })
    }

    /// The validated config.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The guarded-approach / contact settings.
    pub fn contact_config(&self) -> &ContactConfig {
        self.contact.config()
    }

    /// Replaces the guarded-approach / contact settings (validated here; unchanged on error).
    /// Call between cycles.
    pub fn set_contact_config(&mut self, cfg: ContactConfig) -> Result<(), ConfigError> {
        self.contact.set_config(cfg)
    }

    /// Covariance of the measured wrench, base axes (the F/T pipeline's `cov_base`, 6×6
    /// [N², N²·m, N²·m²]): its force block sets the contact threshold `detect_sigma`·σ.
    /// Allocation-free (may be called every cycle); non-finite input is ignored.
    pub fn set_wrench_covariance(&mut self, cov: &Matrix6<f64>) {
        self.contact.set_wrench_covariance(&cov.fixed_view::<3, 3>(0, 0).into_owned());
    }

    /// The contact state and stop cause of the last step (also in [`ControlOutput::contact`]).
    pub fn contact_report(&self) -> ContactReport {
        let mut r = self.contact.report;
        r.stop_cause = self.stop_cause;
        r.stop_value = self.stop_value;
        r
    }

    /// The dynamics workspace of the last step (J, M, Λ, Nᵀ … at the last state).
    pub fn dynamics(&self) -> &DynamicsData7 {
        &self.data
    }

    /// The gravity torque g(q) of the controller's model at the last step [N·m] (whether or
    /// not the controller adds it: see `ControllerConfig::gravity_compensation`).
    pub fn gravity_torque(&self) -> &Vector7 {
        &self.last_gravity
    }

    /// The safety layer (e.g. to tell it the command the robot is applying at start-up).
    pub fn safety_mut(&mut self) -> &mut SafetyLayer {
        &mut self.safety
    }

    /// The active mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The controller's own copy of the model (taken at construction; payload changes through
    /// [`Self::set_load`] / [`Self::set_end_effector`], read back with `model().load()` /
    /// `model().end_effector()`).
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Sets the load payload of the controller's model copy (libfranka's `m_load`,
    /// `F_x_Cload`, `I_load`: a grasped object), effective from the next step. Call between
    /// cycles; allocation-free. The model is unchanged on error.
    pub fn set_load(&mut self, load: teleskill::model::Payload) -> Result<(), teleskill::Error> {
        self.model.set_load(load)
    }

    /// Sets the end-effector payload (the mounted tool, libfranka's `m_ee`) of the controller's
    /// model copy, effective from the next step. The model is unchanged on error.
    pub fn set_end_effector(&mut self, ee: teleskill::model::Payload) -> Result<(), teleskill::Error> {
        self.model.set_end_effector(ee)
    }

    /// Changes the stiffness online (validated here, not in the loop). The change is applied
    /// through a first-order filter with `gain_filter_time`, so the torque never steps.
    pub fn set_stiffness(&mut self, stiffness: [f64; 6]) -> Result<(), ConfigError> {
        check_nonneg("stiffness", &stiffness)?;
        self.stiffness_target = Vector6::from_column_slice(&stiffness);
        Ok(())
    }

    /// Changes the damping ratios online (filtered like the stiffness).
    pub fn set_damping_ratio(&mut self, ratio: [f64; 6]) -> Result<(), ConfigError> {
        check_nonneg("damping_ratio", &ratio)?;
        self.damping_ratio_target = Vector6::from_column_slice(&ratio);
        Ok(())
    }

    /// Clears latches (stop, compliant stop, hold, the no-target start pose), integrators, the
    /// blend and the contact state (its counters are kept).
    pub fn reset(&mut self) {
        self.stopping = false;
        self.compliant_stop = false;
        self.stop_cause = StopCause::None;
        self.stop_value = 0.0;
        self.ramp = 1.0;
        self.hold_pose = None;
        self.start_pose = None;
        self.integ = Integrators::zero();
        self.blend = 1.0;
        self.prev_mode = self.mode;
        self.mode_entered = self.mode == Mode::Hybrid;
        self.contact.leave();
    }

    fn gain_frame(&self) -> Matrix3<f64> {
        match self.cfg.impedance.frame {
            GainFrame::Base => Matrix3::identity(),
            GainFrame::EndEffector => self.data.o_t_tip.r,
            GainFrame::Task(r) => r,
        }
    }

    // ----------------------------------------------------------------------------------------
    // The stages of one step, in order: clock → dynamics → supervise → gains → mode blend →
    // contact → errors → integrate (the one integrator update) → laws → null space → compose.

    /// Stage: the loop clock; the step length used by ramps and integrators (a late cycle
    /// counts its real length, capped at 10 periods).
    fn advance_clock(&mut self, time: f64) -> f64 {
        let dt_clock = self.clock.tick(time);
        dt_clock.min(10.0 * self.clock.period())
    }

    /// Stage: dynamics at the state, handed to the safety layer (M and the bias it predicts
    /// accelerations with); seeds the rate limiter once, in the controller's gravity convention.
    /// False when the dynamics failed (non-finite state).
    fn update_dynamics(&mut self, input: &ControlInput) -> bool {
        if pipeline(&self.model, &mut self.data, input.q.as_slice(), input.dq.as_slice()).is_err() {
            return false;
        }
        let mass = Matrix7::from_column_slice(self.data.mass_matrix.as_slice());
        let g_now = Vector7::from_column_slice(self.data.gravity_torque.as_slice());
        let mut bias = Vector7::from_column_slice(self.data.coriolis_torque.as_slice());
        if self.cfg.gravity_compensation {
            bias += g_now;
        }
        self.safety.set_joint_model(&mass, &bias);
        self.last_gravity = g_now;
        // the torque the robot applies before the first command, in this controller's
        // convention: g(q) when the command includes gravity (the arm is being held), 0 when the
        // robot adds it (tau_J_d of a Franka at rest) — unless the driver told the layer already
        if !self.safety.last_sent_known() {
            let seed = if self.cfg.gravity_compensation { g_now } else { Vector7::zeros() };
            self.safety.set_last_sent(&seed);
        }
        true
    }

    /// The damping-only hold torque after a dynamics failure (non-finite state).
    fn non_finite_hold(&mut self, input: &ControlInput, started: std::time::Instant, out: &mut ControlOutput) -> Status {
        let mut hold = Vector7::zeros();
        let g = if self.cfg.gravity_compensation { Some(&self.last_gravity) } else { None };
        self.safety.hold_torque(&input.dq, g, &mut hold);
        let nan = Vector7::repeat(f64::NAN);
        let fl = flags::NON_FINITE | self.safety.apply(&input.q, &input.dq, &nan, &hold, &mut out.tau);
        out.tau_requested = nan;
        self.finish(fl, Status::NonFinite, started, out)
    }

    fn task_state(&self, input: &ControlInput) -> TaskState {
        TaskState { p: self.data.o_t_tip.p, quat: quaternion_from_matrix(&self.data.o_t_tip.r), velocity: self.data.jacobian.matrix * input.dq }
    }

    /// Stage: supervision of the input — no target (hold the start pose), watchdog / non-finite
    /// target (hold), contact limit (compliant stop, with its cause), workspace clamp and
    /// feed-forward limits, stop request and ramp-down.
    fn supervise(&mut self, input: &ControlInput, st: &TaskState, dt: f64, fl: &mut u32) -> Reference {
        let mut r = Reference {
            p_d: input.target_position,
            q_d: input.target_orientation,
            v_d: input.target_velocity,
            a_d: input.target_acceleration,
            wrench_ext: input.wrench_ext,
            desired_wrench: input.desired_wrench,
        };
        // no target: a target at exactly the base origin — the zero-initialised default of the C
        // and Python inputs, a point inside the robot's base that no tip reaches — holds the pose
        // the controller started in (so a new user's first step never pulls the tip anywhere)
        let no_target = input.target_position == Vector3::zeros();
        if no_target {
            let (sp, sq) = *self.start_pose.get_or_insert((st.p, st.quat));
            r.p_d = sp;
            r.q_d = sq;
            r.v_d = Vector6::zeros();
            r.a_d = Vector6::zeros();
        }
        let target_finite = r.p_d.iter().all(|v| v.is_finite())
            && r.q_d.coords.iter().all(|v| v.is_finite())
            && r.v_d.iter().all(|v| v.is_finite())
            && r.a_d.iter().all(|v| v.is_finite())
            && input.desired_wrench.iter().all(|v| v.is_finite());
        if !target_finite {
            *fl |= flags::NON_FINITE;
            r.desired_wrench = Vector6::zeros();
        }
        if !target_finite || self.safety.target_stale(input.time, input.target_time) {
            *fl |= flags::STALE_TARGET;
            let (hp, hq) = *self.hold_pose.get_or_insert((st.p, st.quat));
            r.p_d = hp;
            r.q_d = hq;
            r.v_d = Vector6::zeros();
            r.a_d = Vector6::zeros();
        } else {
            self.hold_pose = None;
        }
        let wrench_finite = input.wrench_ext.iter().all(|v| v.is_finite());
        if !wrench_finite {
            *fl |= flags::NON_FINITE;
            r.wrench_ext = Vector6::zeros();
        }
        if !self.compliant_stop && self.safety.contact_exceeded(&input.wrench_ext) {
            // a non-finite wrench is reported (NON_FINITE) but does not latch a stop
            if wrench_finite {
                self.compliant_stop = true;
                let f = Vector3::new(input.wrench_ext[0], input.wrench_ext[1], input.wrench_ext[2]).norm();
                let m = Vector3::new(input.wrench_ext[3], input.wrench_ext[4], input.wrench_ext[5]).norm();
                let sc = self.safety.config();
                (self.stop_cause, self.stop_value) =
                    if f > sc.max_contact_force { (StopCause::ContactForce, f) } else { (StopCause::ContactTorque, m) };
            }
        }
        if self.compliant_stop {
            *fl |= flags::CONTACT_FORCE;
        }
        let p_requested = r.p_d;
        if self.safety.clamp_to_workspace(&mut r.p_d) {
            *fl |= flags::WORKSPACE;
            // a clamped target does not move along the clamped axes: neither does its feed-forward
            for i in 0..3 {
                if r.p_d[i] != p_requested[i] && (r.v_d[i] != 0.0 || r.a_d[i] != 0.0) {
                    r.v_d[i] = 0.0;
                    r.a_d[i] = 0.0;
                    *fl |= flags::FEEDFORWARD;
                }
            }
        }
        *fl |= self.clamp_feedforward(&mut r.v_d, &mut r.a_d);
        // the feed-forward twist changes no faster than max_cartesian_acceleration: a velocity
        // step (a 1 m/s reference switched on at once) would otherwise drive the damping term
        // with the whole step in one cycle and whip the joints through their coupling
        let sc = &self.cfg.safety;
        let dv_max = [sc.max_cartesian_acceleration[0] * dt, sc.max_cartesian_acceleration[1] * dt];
        let dv = r.v_d - self.last_v_d;
        let dv_limited = clamp_wrench(dv, &dv_max);
        if dv_limited != dv {
            r.v_d = self.last_v_d + dv_limited;
            *fl |= flags::FEEDFORWARD;
        }
        self.last_v_d = r.v_d;
        if input.stop && !self.stopping {
            self.stopping = true;
            if self.stop_cause == StopCause::None {
                self.stop_cause = StopCause::Requested;
            }
        }
        if self.stopping || self.compliant_stop {
            *fl |= flags::RAMP_DOWN;
            self.ramp = (self.ramp - dt / self.cfg.safety.ramp_down_time).max(0.0);
        }
        r
    }

    /// Stage: first-order filter of the online gain changes.
    fn update_gains(&mut self) {
        let alpha = 1.0 - (-self.clock.period() / self.cfg.impedance.gain_filter_time).exp();
        self.stiffness += (self.stiffness_target - self.stiffness) * alpha;
        self.damping_ratio += (self.damping_ratio_target - self.damping_ratio) * alpha;
    }

    /// Stage: a mode change starts (or reverses) the blend of eq 5.20 and hands the pose
    /// integral over to the entered law on the axes both position-control.
    fn update_mode_blend(&mut self, requested: Mode) {
        if requested == self.mode {
            return;
        }
        if self.blend < 1.0 && requested == self.prev_mode {
            self.blend = 1.0 - self.blend;
        } else {
            self.blend = 0.0;
        }
        let pos = &self.cfg.hybrid.position_axes;
        match requested {
            Mode::Hybrid => {
                self.integ.hybrid_force = Vector6::zeros();
                for i in 0..6 {
                    self.integ.hybrid_pose[i] = if pos[i] { self.integ.impedance[i] } else { 0.0 };
                }
                self.mode_entered = true;
            }
            Mode::Impedance => {
                for i in 0..6 {
                    if pos[i] {
                        self.integ.impedance[i] = self.integ.hybrid_pose[i];
                    }
                }
                self.contact.leave();
            }
        }
        self.prev_mode = self.mode;
        self.mode = requested;
    }

    /// Stage: contact supervision of the hybrid law's force axes (guarded approach, contact,
    /// force ramp, loss). May replace the force-axis components of the reference.
    fn supervise_contact(&mut self, st: &TaskState, r: &mut Reference, rf: &Matrix3<f64>, dt: f64) -> ForceAxes {
        let applied = -r.wrench_ext;
        self.contact.filter(&Vector3::new(applied[0], applied[1], applied[2]), dt);
        if self.mode != Mode::Hybrid || self.compliant_stop || self.stopping {
            self.contact.report.force = 0.0;
            return ForceAxes { force_law: true, ramp: 1.0, ramp_start: Vector6::zeros() };
        }
        let pos = &self.cfg.hybrid.position_axes;
        let force_axis = pos.map(|b| !b);
        let desired_task = rotate6_t(rf, &r.desired_wrench);
        let applied_task = rotate6_t(rf, &applied);
        // the desired force restricted to the linear force axes, base axes: the approach direction
        let mut f_sel = Vector3::zeros();
        for i in 0..3 {
            if force_axis[i] {
                f_sel[i] = desired_task[i];
            }
        }
        let force_dir = rf * f_sel;
        let entered = std::mem::replace(&mut self.mode_entered, false);
        self.contact.step_hybrid(entered, &force_dir, &desired_task, &applied_task, &force_axis, rf, &st.p, dt, &mut r.p_d, &mut r.v_d, &mut r.a_d)
    }

    /// Stage: pose errors (clamped), in the gain frame, and the terms both laws use.
    fn errors(&self, st: &TaskState, r: &Reference, rf: Matrix3<f64>, force: ForceAxes, fl: &mut u32, out: &mut ControlOutput) -> LawTerms {
        let ic = &self.cfg.impedance;
        let e_p_raw = st.p - r.p_d;
        let e_o_raw = orientation_error(&st.quat, &r.q_d);
        if e_p_raw.norm() > ic.max_position_error || e_o_raw.norm() > ic.max_orientation_error {
            *fl |= flags::POSE_ERROR;
        }
        let e_p = clamp_norm(e_p_raw, ic.max_position_error);
        let e_o = clamp_norm(e_o_raw, ic.max_orientation_error);
        out.pose_error = Vector6::new(e_p_raw.x, e_p_raw.y, e_p_raw.z, e_o.x, e_o.y, e_o.z);
        let e = Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z);
        let applied = -r.wrench_ext;
        let mut desired_task = rotate6_t(&rf, &r.desired_wrench);
        if force.ramp < 1.0 {
            let start = force.ramp_start;
            desired_task = start + (desired_task - start) * force.ramp;
        }
        let lambda_task = match self.cfg.impedance.frame {
            GainFrame::Base => self.data.task_inertia,
            _ => rotate_inertia(&rf, &self.data.task_inertia),
        };
        LawTerms {
            rf,
            e_task: rotate6_t(&rf, &e),
            edot_task: rotate6_t(&rf, &(st.velocity - r.v_d)),
            velocity: rotate6_t(&rf, &st.velocity),
            applied_task: rotate6_t(&rf, &applied),
            desired_task,
            lambda_task,
            force,
        }
    }

    /// Stage: the one integrator update, of the active law only. Conditional integration
    /// (anti-windup): not while the last command was clipped, not during a ramp-down, not
    /// during a mode blend (the law is only partly applied), and not on force axes that are
    /// position-controlled by the approach.
    fn integrate(&mut self, t: &LawTerms, dt: f64) {
        if self.freeze_integrators || self.ramp < 1.0 || self.blend < 1.0 {
            return;
        }
        let ic = &self.cfg.impedance;
        let hc = &self.cfg.hybrid;
        for i in 0..6 {
            let (k, gain_i) = (self.stiffness[i], ic.integral_gain[i]);
            let pose_axis = self.mode == Mode::Impedance || hc.position_axes[i];
            if pose_axis {
                if gain_i > 0.0 && k > 0.0 {
                    let lim = ic.integral_limit[i] / gain_i;
                    let acc = if self.mode == Mode::Impedance { &mut self.integ.impedance } else { &mut self.integ.hybrid_pose };
                    acc[i] = (acc[i] + t.e_task[i] * dt).clamp(-lim, lim);
                }
            } else if t.force.force_law && hc.force_i[i] > 0.0 {
                let lim = hc.force_integral_limit[i] / hc.force_i[i];
                let df = t.desired_task[i] - t.applied_task[i];
                self.integ.hybrid_force[i] = (self.integ.hybrid_force[i] + df * dt).clamp(-lim, lim);
            }
        }
    }

    /// Task force of the impedance law on the axes in `mask`, gain-frame axes (eqs 3.15,
    /// 7.29–7.30): F = −K·e − D·ė − I·i, D the consistent damping (or, in
    /// [`DampingMode::LambdaAware`], the Λ-aware matrix).
    fn pose_force(&self, t: &LawTerms, integral: &Vector6, mask: &[bool; 6], lambda_d: Option<&Matrix6<f64>>) -> Vector6 {
        let ic = &self.cfg.impedance;
        let mut f = Vector6::zeros();
        for i in 0..6 {
            if mask[i] {
                f[i] = -self.stiffness[i] * t.e_task[i] - ic.integral_gain[i] * integral[i];
            }
        }
        match lambda_d {
            Some(d) => {
                f -= d * t.edot_task;
                for i in 0..6 {
                    f[i] -= ic.extra_damping[i] * t.edot_task[i];
                }
            }
            None => {
                let d = consistent_damping(&t.lambda_task, &self.stiffness, &self.damping_ratio, ic, mask);
                f -= d * t.edot_task;
            }
        }
        f
    }

    /// Λ-aware damping matrix in gain-frame axes (only in [`DampingMode::LambdaAware`]).
    fn lambda_aware_task(&self, t: &LawTerms) -> Option<Matrix6<f64>> {
        if !matches!(self.cfg.impedance.damping, DampingMode::LambdaAware) {
            return None;
        }
        let k = Matrix6::from_diagonal(&self.stiffness);
        lambda_aware_damping(&t.lambda_task, &k, self.damping_ratio[0])
    }

    /// Task force of the impedance law, base axes, without feed-forward.
    fn impedance_force(&self, t: &LawTerms, lambda_d: Option<&Matrix6<f64>>) -> Vector6 {
        rotate6(&t.rf, &self.pose_force(t, &self.integ.impedance, &[true; 6], lambda_d))
    }

    /// Task force of the hybrid law, base axes, without feed-forward (eqs 5.15–5.19):
    /// F = R_f·(M_p·F_imp + M_f·(f_d + K_fp·Δf + K_fi·∫Δf − D_f·ẋ)), Δf = f_d − f_applied; while
    /// the contact supervisor position-controls the force axes (approach, hold) they join M_p.
    fn hybrid_force(&self, t: &LawTerms) -> Vector6 {
        let hc = &self.cfg.hybrid;
        let mask = if t.force.force_law { hc.position_axes } else { [true; 6] };
        let mut f = self.pose_force(t, &self.integ.hybrid_pose, &mask, None);
        for i in 0..6 {
            if !mask[i] {
                let df = t.desired_task[i] - t.applied_task[i];
                f[i] = t.desired_task[i] + hc.force_p[i] * df + hc.force_i[i] * self.integ.hybrid_force[i] - hc.force_damping[i] * t.velocity[i];
            }
        }
        rotate6(&t.rf, &f)
    }

    /// Task force of `mode`'s law with its feed-forward Λ·ẍ_d (hybrid: on the position-
    /// controlled axes only), base axes.
    fn law_force(&self, mode: Mode, t: &LawTerms, a_d: &Vector6, lambda_d: Option<&Matrix6<f64>>) -> Vector6 {
        let (mut f, a) = match mode {
            Mode::Impedance => (self.impedance_force(t, lambda_d), *a_d),
            Mode::Hybrid => {
                let mut a = *a_d;
                if t.force.force_law {
                    let mut a_task = rotate6_t(&t.rf, a_d);
                    for i in 0..6 {
                        if !self.cfg.hybrid.position_axes[i] {
                            a_task[i] = 0.0;
                        }
                    }
                    a = rotate6(&t.rf, &a_task);
                }
                (self.hybrid_force(t), a)
            }
        };
        let ic = &self.cfg.impedance;
        if ic.inertia_feedforward {
            f += clamp_wrench(self.data.task_inertia * a, &ic.max_model_force);
        }
        f
    }

    /// Stage: the law(s): the active law, blended with the previous one during a mode change
    /// (eq 5.20), plus −Λ·J̇q̇, mapped to joint torque Jᵀ·F.
    fn laws(&mut self, t: &LawTerms, a_d: &Vector6, dt: f64) -> Vector7 {
        let lambda_d = self.lambda_aware_task(t);
        let mut f = self.law_force(self.mode, t, a_d, lambda_d.as_ref());
        if self.blend < 1.0 {
            self.blend = (self.blend + dt / self.cfg.blend_time).min(1.0);
            f = self.law_force(self.prev_mode, t, a_d, lambda_d.as_ref()) * (1.0 - self.blend) + f * self.blend;
        }
        if self.cfg.jdot_compensation {
            f -= clamp_wrench(self.data.task_inertia * self.data.jdot_qdot, &self.cfg.impedance.max_model_force);
        }
        let mut tau = Vector7::zeros();
        tau.gemv_tr(1.0, &self.data.jacobian.matrix, &f, 0.0);
        tau
    }

    /// Clamps the feed-forward twist and acceleration to the safety layer's Cartesian limits
    /// (norms of the linear and angular parts); returns [`flags::FEEDFORWARD`] if it had to.
    fn clamp_feedforward(&self, v_d: &mut Vector6, a_d: &mut Vector6) -> u32 {
        let sc = &self.cfg.safety;
        let v = clamp_wrench(*v_d, &sc.max_cartesian_speed);
        let a = clamp_wrench(*a_d, &sc.max_cartesian_acceleration);
        let clamped = v != *v_d || a != *a_d;
        *v_d = v;
        *a_d = a;
        if clamped { flags::FEEDFORWARD } else { 0 }
    }

    /// Cartesian speed brake: when the tip's linear or angular speed exceeds
    /// `max_cartesian_speed`, adds Jᵀ·(−Λ·Δv/T), Δv the part of the twist above the limit and
    /// T = `velocity_brake_time`, bounded by [`CARTESIAN_BRAKE_MAX`]. True when it acted.
    fn cartesian_brake(&self, velocity: &Vector6, tau: &mut Vector7) -> bool {
        let sc = &self.cfg.safety;
        let excess = velocity - clamp_wrench(*velocity, &sc.max_cartesian_speed);
        if excess.iter().all(|v| *v == 0.0) {
            return false;
        }
        let f = clamp_wrench(self.data.task_inertia * excess * (-1.0 / sc.velocity_brake_time), &CARTESIAN_BRAKE_MAX);
        tau.gemv_tr(1.0, &self.data.jacobian.matrix, &f, 1.0);
        true
    }

    /// Stage: the null-space posture torque Nᵀ·τ₀ (eqs 7.8–7.13), written to `out`.
    fn nullspace(&self, input: &ControlInput, out: &mut ControlOutput) {
        let mass = Matrix7::from_column_slice(self.data.mass_matrix.as_slice());
        let mut tau0 = Vector7::zeros();
        task_torque_to(&self.cfg.nullspace, &mass, &input.q, &input.dq, input.posture.as_ref(), &mut tau0);
        let nt = Matrix7::from_column_slice(self.data.nullspace_t.as_slice());
        project_to(&nt, &tau0, &mut out.tau_nullspace);
    }

    /// Stage: compose τ = Jᵀ·F + Nᵀ·τ₀ [+ C·q̇] [+ g], ramp it towards the damping-only hold
    /// during a stop, and send it through the safety layer.
    fn compose(&mut self, input: &ControlInput, tau_task: &Vector7, out: &mut ControlOutput) -> u32 {
        let mut tau = tau_task + out.tau_nullspace;
        if self.cfg.coriolis_compensation {
            tau += Vector7::from_column_slice(self.data.coriolis_torque.as_slice());
        }
        let g = if self.cfg.gravity_compensation { Some(self.last_gravity) } else { None };
        if let Some(g) = &g {
            tau += g;
        }
        let mut hold = Vector7::zeros();
        self.safety.hold_torque(&input.dq, g.as_ref(), &mut hold);
        if self.ramp < 1.0 {
            tau = tau * self.ramp + hold * (1.0 - self.ramp);
        }
        out.tau_requested = tau;
        let fl = self.safety.apply(&input.q, &input.dq, &tau, &hold, &mut out.tau);
        self.freeze_integrators = fl & (flags::SATURATED | flags::RATE_LIMITED) != 0;
        fl
    }

    fn status(&self, fl: u32) -> Status {
        if self.compliant_stop {
            if self.ramp <= 0.0 { Status::Stopped } else { Status::CompliantStop }
        } else if self.stopping {
            if self.ramp <= 0.0 { Status::Stopped } else { Status::RampingDown }
        } else if fl & flags::STALE_TARGET != 0 {
            Status::Holding
        } else {
            Status::Working
        }
    }

    /// One control cycle. Never panics, allocates nothing; the output torque is finite,
    /// within the torque limits and within the rate limit of the last sent command.
    pub fn step(&mut self, input: &ControlInput, out: &mut ControlOutput) -> Status {
        let started = std::time::Instant::now();
        let dt = self.advance_clock(input.time);
        if !self.update_dynamics(input) {
            return self.non_finite_hold(input, started, out);
        }
        let mut fl = if self.data.conditioning.damped { flags::SINGULAR } else { 0 };
        let st = self.task_state(input);
        let mut reference = self.supervise(input, &st, dt, &mut fl);
        self.update_gains();
        self.update_mode_blend(input.mode);
        let rf = self.gain_frame();
        let force_axes = self.supervise_contact(&st, &mut reference, &rf, dt);
        let terms = self.errors(&st, &reference, rf, force_axes, &mut fl, out);
        self.integrate(&terms, dt);
        let mut tau_task = self.laws(&terms, &reference.a_d, dt);
        if self.cartesian_brake(&st.velocity, &mut tau_task) {
            fl |= flags::CARTESIAN_SPEED;
        }
        self.nullspace(input, out);
        fl |= self.compose(input, &tau_task, out);
        out.position = st.p;
        out.orientation = st.quat;
        out.velocity = st.velocity;
        out.applied_wrench = -reference.wrench_ext;
        out.stiffness = self.stiffness;
        out.blend = self.blend;
        out.ramp = self.ramp;
        let status = self.status(fl);
        self.finish(fl, status, started, out)
    }

    fn finish(&mut self, fl: u32, status: Status, started: std::time::Instant, out: &mut ControlOutput) -> Status {
        self.safety.counters.count(fl);
        out.safety_flags = fl;
        out.safety_counters = self.safety.counters;
        out.contact = self.contact_report();
        self.clock.record_compute(started.elapsed().as_nanos() as u64);
        out.health = self.clock.health;
        status
    }
}
