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
    /// the libfranka examples' D = 2√K).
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
    /// Nominal inertia per axis for [`DampingMode::Ratio`] [kg ×3, kg·m² ×3].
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
            nominal_inertia: [3.0, 3.0, 3.0, 0.05, 0.05, 0.05],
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
}

/// Internal per-law accumulator state.
#[derive(Debug, Clone, Copy)]
struct Integrators {
    pose: Vector6,
    force: Vector6,
}

/// The controller: owns its dynamics workspace, gain state, integrators and safety layer.
/// Construction allocates; [`Self::step`] does not.
pub struct TaskController {
    model: RobotModel,
    data: DynamicsData7,
    cfg: ControllerConfig,
    safety: SafetyLayer,
    clock: LoopClock,
    stiffness: Vector6,
    stiffness_target: Vector6,
    damping_ratio: Vector6,
    damping_ratio_target: Vector6,
    integ: Integrators,
    freeze_integrators: bool,
    mode: Mode,
    prev_mode: Mode,
    blend: f64,
    hold_pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    stopping: bool,
    compliant_stop: bool,
    ramp: f64,
    last_gravity: Vector7,
}

/// Scratch of one law evaluation.
struct LawTerms {
    rf: Matrix3<f64>,
    e_task: Vector6,
    edot_task: Vector6,
    velocity: Vector6,
    applied_task: Vector6,
    desired_task: Vector6,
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

impl TaskController {
    /// Validates `cfg` and sizes the workspace for `model` (must have 7 coordinates).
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
            stiffness: k,
            stiffness_target: k,
            damping_ratio: z,
            damping_ratio_target: z,
            integ: Integrators { pose: Vector6::zeros(), force: Vector6::zeros() },
            freeze_integrators: false,
            mode: Mode::Impedance,
            prev_mode: Mode::Impedance,
            blend: 1.0,
            hold_pose: None,
            stopping: false,
            compliant_stop: false,
            ramp: 1.0,
            last_gravity: Vector7::zeros(),
            cfg,
        })
    }

    /// The validated config.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The dynamics workspace of the last step (J, M, Λ, Nᵀ … at the last state).
    pub fn dynamics(&self) -> &DynamicsData7 {
        &self.data
    }

    /// The safety layer (e.g. to tell it the command the robot is applying at start-up).
    pub fn safety_mut(&mut self) -> &mut SafetyLayer {
        &mut self.safety
    }

    /// The active mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The controller's own copy of the model (taken at construction).
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Sets the load payload of the controller's model copy (libfranka's `m_load`,
    /// `F_x_Cload`, `I_load`: a grasped object), effective from the next step. Call between
    /// cycles; allocation-free. The model is unchanged on error.
    pub fn set_load(&mut self, load: teleskill::model::Payload) -> Result<(), teleskill::Error> {
        self.model.set_load(load)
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

    /// Clears latches (stop, compliant stop, hold), integrators and the blend.
    pub fn reset(&mut self) {
        self.stopping = false;
        self.compliant_stop = false;
        self.ramp = 1.0;
        self.hold_pose = None;
        self.integ = Integrators { pose: Vector6::zeros(), force: Vector6::zeros() };
        self.blend = 1.0;
        self.prev_mode = self.mode;
    }

    fn gain_frame(&self) -> Matrix3<f64> {
        match self.cfg.impedance.frame {
            GainFrame::Base => Matrix3::identity(),
            GainFrame::EndEffector => self.data.o_t_tip.r,
            GainFrame::Task(r) => r,
        }
    }

    /// Diagonal damping per axis of the gain frame (Ratio form, plus extra damping).
    #[inline]
    fn ratio_damping(&self, i: usize) -> f64 {
        2.0 * self.damping_ratio[i] * (self.stiffness[i] * self.cfg.impedance.nominal_inertia[i]).sqrt()
            + self.cfg.impedance.extra_damping[i]
    }

    /// Task force of the impedance law, base axes (eqs 3.15, 7.29–7.30):
    /// F = R_f·(−K·e − D·ė − I·i) [+ −D_Λ·ė for the Λ-aware damping] [+ Λ·ẍ_d].
    fn impedance_force(&mut self, t: &LawTerms, integrate: bool, dt: f64, target_acc: &Vector6) -> Vector6 {
        let ic = &self.cfg.impedance;
        let mut lambda_d = None;
        if matches!(ic.damping, DampingMode::LambdaAware) {
            let mut kb = Matrix6::zeros();
            let kp = t.rf * Matrix3::from_diagonal(&self.stiffness.fixed_rows::<3>(0).into_owned()) * t.rf.transpose();
            let ko = t.rf * Matrix3::from_diagonal(&self.stiffness.fixed_rows::<3>(3).into_owned()) * t.rf.transpose();
            kb.fixed_view_mut::<3, 3>(0, 0).copy_from(&kp);
            kb.fixed_view_mut::<3, 3>(3, 3).copy_from(&ko);
            lambda_d = lambda_aware_damping(&self.data.task_inertia, &kb, self.damping_ratio[0]);
        }
        let lambda_aware = lambda_d.is_some();
        let mut f_task = Vector6::zeros();
        for i in 0..6 {
            let k = self.stiffness[i];
            let gain_i = ic.integral_gain[i];
            if integrate && gain_i > 0.0 && k > 0.0 {
                let lim = ic.integral_limit[i] / gain_i;
                self.integ.pose[i] = (self.integ.pose[i] + t.e_task[i] * dt).clamp(-lim, lim);
            }
            let d = if lambda_aware { ic.extra_damping[i] } else { self.ratio_damping(i) };
            f_task[i] = -k * t.e_task[i] - d * t.edot_task[i] - gain_i * self.integ.pose[i];
        }
        let mut f = rotate6(&t.rf, &f_task);
        if let Some(d) = lambda_d {
            f -= d * rotate6(&t.rf, &t.edot_task);
        }
        if ic.inertia_feedforward {
            f += clamp_wrench(self.data.task_inertia * target_acc, &ic.max_model_force);
        }
        f
    }

    /// Task force of the hybrid law, base axes (eqs 5.15–5.19):
    /// F = R_f·(M_p·F_imp + M_f·(f_d + K_fp·Δf + K_fi·∫Δf − D_f·ẋ)), Δf = f_d − f_applied.
    fn hybrid_force(&mut self, t: &LawTerms, integrate: bool, dt: f64, target_acc: &Vector6) -> Vector6 {
        let ic = &self.cfg.impedance;
        let hc = &self.cfg.hybrid;
        let mut f_task = Vector6::zeros();
        for i in 0..6 {
            if hc.position_axes[i] {
                let k = self.stiffness[i];
                let gain_i = ic.integral_gain[i];
                if integrate && gain_i > 0.0 && k > 0.0 {
                    let lim = ic.integral_limit[i] / gain_i;
                    self.integ.pose[i] = (self.integ.pose[i] + t.e_task[i] * dt).clamp(-lim, lim);
                }
                f_task[i] = -k * t.e_task[i] - self.ratio_damping(i) * t.edot_task[i] - gain_i * self.integ.pose[i];
            } else {
                let df = t.desired_task[i] - t.applied_task[i];
                let ki = hc.force_i[i];
                if integrate && ki > 0.0 {
                    let lim = hc.force_integral_limit[i] / ki;
                    self.integ.force[i] = (self.integ.force[i] + df * dt).clamp(-lim, lim);
                }
                f_task[i] = t.desired_task[i] + hc.force_p[i] * df + ki * self.integ.force[i]
                    - hc.force_damping[i] * t.velocity[i];
            }
        }
        let mut f = rotate6(&t.rf, &f_task);
        if ic.inertia_feedforward {
            // feed-forward only along position axes
            let a_task = rotate6_t(&t.rf, target_acc);
            let mut a_sel = Vector6::zeros();
            for i in 0..6 {
                if hc.position_axes[i] {
                    a_sel[i] = a_task[i];
                }
            }
            f += clamp_wrench(self.data.task_inertia * rotate6(&t.rf, &a_sel), &ic.max_model_force);
        }
        f
    }

    fn law_torque(&mut self, mode: Mode, t: &LawTerms, integrate: bool, dt: f64, target_acc: &Vector6, out: &mut Vector7) {
        let mut f = match mode {
            Mode::Impedance => self.impedance_force(t, integrate, dt, target_acc),
            Mode::Hybrid => self.hybrid_force(t, integrate, dt, target_acc),
        };
        if self.cfg.jdot_compensation {
            f -= clamp_wrench(self.data.task_inertia * self.data.jdot_qdot, &self.cfg.impedance.max_model_force);
        }
        out.gemv_tr(1.0, &self.data.jacobian.matrix, &f, 0.0);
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

    /// One control cycle. Never panics, allocates nothing; the output torque is finite,
    /// within the torque limits and within the rate limit of the last sent command.
    pub fn step(&mut self, input: &ControlInput, out: &mut ControlOutput) -> Status {
        let started = std::time::Instant::now();
        let dt_clock = self.clock.tick(input.time);
        let period = self.clock.period();
        // a late cycle advances ramps and integrators by its real length, capped at 10 periods
        let dt = dt_clock.min(10.0 * period);
        let mut fl = 0u32;
        let mut hold = Vector7::zeros();
        let gravity_on = self.cfg.gravity_compensation;

        let dynamics_ok = pipeline(&self.model, &mut self.data, input.q.as_slice(), input.dq.as_slice()).is_ok();
        if !dynamics_ok {
            fl |= flags::NON_FINITE;
            let g = if gravity_on { Some(&self.last_gravity) } else { None };
            self.safety.hold_torque(&input.dq, g, &mut hold);
            let nan = Vector7::repeat(f64::NAN);
            fl |= self.safety.apply(&input.q, &input.dq, &nan, &hold, &mut out.tau);
            out.tau_requested = nan;
            return self.finish(fl, Status::NonFinite, started, out);
        }
        let mass = Matrix7::from_column_slice(self.data.mass_matrix.as_slice());
        let g_now = Vector7::from_column_slice(self.data.gravity_torque.as_slice());
        let mut bias = Vector7::from_column_slice(self.data.coriolis_torque.as_slice());
        if gravity_on {
            bias += g_now;
        }
        self.safety.set_joint_model(&mass, &bias);
        self.last_gravity = g_now;
        if self.data.conditioning.damped {
            fl |= flags::SINGULAR;
        }

        // --- state in task space
        let r = self.data.o_t_tip.r;
        let p = self.data.o_t_tip.p;
        let quat = quaternion_from_matrix(&r);
        let velocity: Vector6 = self.data.jacobian.matrix * input.dq;

        // --- supervision: watchdog, contact limit, workspace, ramp-down
        let target_finite = input.target_position.iter().all(|v| v.is_finite())
            && input.target_orientation.coords.iter().all(|v| v.is_finite())
            && input.target_velocity.iter().all(|v| v.is_finite())
            && input.target_acceleration.iter().all(|v| v.is_finite())
            && input.desired_wrench.iter().all(|v| v.is_finite());
        if !target_finite {
            fl |= flags::NON_FINITE;
        }
        let mut p_d = input.target_position;
        let mut q_d = input.target_orientation;
        let mut v_d = input.target_velocity;
        let mut a_d = input.target_acceleration;
        if !target_finite || self.safety.target_stale(input.time, input.target_time) {
            fl |= flags::STALE_TARGET;
            let (hp, hq) = *self.hold_pose.get_or_insert((p, quat));
            p_d = hp;
            q_d = hq;
            v_d = Vector6::zeros();
            a_d = Vector6::zeros();
        } else {
            self.hold_pose = None;
        }
        let wrench_finite = input.wrench_ext.iter().all(|v| v.is_finite());
        let wrench_ext = if wrench_finite { input.wrench_ext } else { Vector6::zeros() };
        if !wrench_finite {
            fl |= flags::NON_FINITE;
        }
        if self.safety.contact_exceeded(&input.wrench_ext) && wrench_finite {
            self.compliant_stop = true;
        }
        if self.compliant_stop {
            fl |= flags::CONTACT_FORCE;
        }
        let p_requested = p_d;
        if self.safety.clamp_to_workspace(&mut p_d) {
            fl |= flags::WORKSPACE;
            // a clamped target does not move along the clamped axes: neither does its feed-forward
            for i in 0..3 {
                if p_d[i] != p_requested[i] && (v_d[i] != 0.0 || a_d[i] != 0.0) {
                    v_d[i] = 0.0;
                    a_d[i] = 0.0;
                    fl |= flags::FEEDFORWARD;
                }
            }
        }
        fl |= self.clamp_feedforward(&mut v_d, &mut a_d);
        if input.stop {
            self.stopping = true;
        }
        if self.stopping || self.compliant_stop {
            fl |= flags::RAMP_DOWN;
            self.ramp = (self.ramp - dt / self.cfg.safety.ramp_down_time).max(0.0);
        }

        // --- filtered gains
        let alpha = 1.0 - (-period / self.cfg.impedance.gain_filter_time).exp();
        self.stiffness += (self.stiffness_target - self.stiffness) * alpha;
        self.damping_ratio += (self.damping_ratio_target - self.damping_ratio) * alpha;

        // --- mode switch → blend (eq 5.20)
        if input.mode != self.mode {
            if self.blend < 1.0 && input.mode == self.prev_mode {
                self.blend = 1.0 - self.blend;
            } else {
                self.blend = 0.0;
                if input.mode == Mode::Hybrid {
                    self.integ.force = Vector6::zeros();
                }
            }
            self.prev_mode = self.mode;
            self.mode = input.mode;
        }

        // --- errors in the gain frame
        let rf = self.gain_frame();
        let e_p_raw = p - p_d;
        let e_o_raw = orientation_error(&quat, &q_d);
        if e_p_raw.norm() > self.cfg.impedance.max_position_error || e_o_raw.norm() > self.cfg.impedance.max_orientation_error {
            fl |= flags::POSE_ERROR;
        }
        let e_p = clamp_norm(e_p_raw, self.cfg.impedance.max_position_error);
        let e_o = clamp_norm(e_o_raw, self.cfg.impedance.max_orientation_error);
        out.pose_error = Vector6::new(p.x - p_d.x, p.y - p_d.y, p.z - p_d.z, e_o.x, e_o.y, e_o.z);
        let e = Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z);
        let applied = -wrench_ext;
        let desired_wrench = if target_finite { input.desired_wrench } else { Vector6::zeros() };
        let terms = LawTerms {
            rf,
            e_task: rotate6_t(&rf, &e),
            edot_task: rotate6_t(&rf, &(velocity - v_d)),
            velocity: rotate6_t(&rf, &velocity),
            applied_task: rotate6_t(&rf, &applied),
            desired_task: rotate6_t(&rf, &desired_wrench),
        };
        // conditional integration (anti-windup): not while the last command was clipped, not
        // during a ramp-down, and not during a mode blend (the law is only partly applied)
        let integrate = !self.freeze_integrators && self.ramp >= 1.0 && self.blend >= 1.0;

        // --- law(s)
        let mut tau_task = Vector7::zeros();
        let mode = self.mode;
        self.law_torque(mode, &terms, integrate, dt, &a_d, &mut tau_task);
        if self.blend < 1.0 {
            self.blend = (self.blend + dt / self.cfg.blend_time).min(1.0);
            let mut tau_prev = Vector7::zeros();
            let prev = self.prev_mode;
            self.law_torque(prev, &terms, integrate, dt, &a_d, &mut tau_prev);
            tau_task = tau_prev * (1.0 - self.blend) + tau_task * self.blend;
        }

        // --- null space (eqs 7.8–7.13)
        if self.cartesian_brake(&velocity, &mut tau_task) {
            fl |= flags::CARTESIAN_SPEED;
        }

        let mut tau0 = Vector7::zeros();
        task_torque_to(&self.cfg.nullspace, &mass, &input.q, &input.dq, input.posture.as_ref(), &mut tau0);
        let nt = Matrix7::from_column_slice(self.data.nullspace_t.as_slice());
        project_to(&nt, &tau0, &mut out.tau_nullspace);

        let mut tau = tau_task + out.tau_nullspace;
        if self.cfg.coriolis_compensation {
            tau += Vector7::from_column_slice(self.data.coriolis_torque.as_slice());
        }
        let g = if gravity_on { Some(&g_now) } else { None };
        if gravity_on {
            tau += g_now;
        }

        // --- ramp-down towards the damping-only hold torque
        self.safety.hold_torque(&input.dq, g, &mut hold);
        if self.ramp < 1.0 {
            tau = tau * self.ramp + hold * (1.0 - self.ramp);
        }
        out.tau_requested = tau;
        fl |= self.safety.apply(&input.q, &input.dq, &tau, &hold, &mut out.tau);
        self.freeze_integrators = fl & (flags::SATURATED | flags::RATE_LIMITED) != 0;

        out.position = p;
        out.orientation = quat;
        out.velocity = velocity;
        out.applied_wrench = applied;
        out.stiffness = self.stiffness;
        out.blend = self.blend;
        out.ramp = self.ramp;
        let status = if self.compliant_stop {
            if self.ramp <= 0.0 { Status::Stopped } else { Status::CompliantStop }
        } else if self.stopping {
            if self.ramp <= 0.0 { Status::Stopped } else { Status::RampingDown }
        } else if fl & flags::STALE_TARGET != 0 {
            Status::Holding
        } else {
            Status::Working
        };
        self.finish(fl, status, started, out)
    }

    fn finish(&mut self, fl: u32, status: Status, started: std::time::Instant, out: &mut ControlOutput) -> Status {
        self.safety.counters.count(fl);
        out.safety_flags = fl;
        out.safety_counters = self.safety.counters;
        self.clock.record_compute(started.elapsed().as_nanos() as u64);
        out.health = self.clock.health;
        status
    }
}
