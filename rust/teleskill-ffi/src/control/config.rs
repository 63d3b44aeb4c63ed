//! The whole controller configuration over the C ABI: plain `repr(C)` mirrors of the control
//! crate's `ControllerConfig` (impedance, hybrid, null-space and safety parts), filled with the
//! Panda defaults by [`tsk_controller_config_default`], edited by the caller, validated once by
//! [`tsk_controller_new`]. The mirrors are separate types so the ABI layout does not follow the
//! crate's internals; conversions are total in one direction (Rust → C) and checked in the other.

use super::controller::{new_controller, tsk_controller};
use crate::model::tsk_model;
use crate::boundary::{fail_with, guard};
use crate::errors::config_fail;
use crate::tsk_status;
use nalgebra::Matrix3;
use teleskill_control::controller::{DampingMode, GainFrame, HybridConfig, ImpedanceConfig};
use teleskill_control::nullspace::NullspaceConfig;
use teleskill_control::{ControllerConfig, SafetyConfig, Vector7};

/// Bits of `tsk_control_output.safety_flags`: which safety stages acted in a step.
pub const TSK_SAFETY_NON_FINITE: u32 = 1 << 0;
pub const TSK_SAFETY_JOINT_LIMIT: u32 = 1 << 1;
pub const TSK_SAFETY_SATURATED: u32 = 1 << 2;
pub const TSK_SAFETY_RATE_LIMITED: u32 = 1 << 3;
pub const TSK_SAFETY_STALE_TARGET: u32 = 1 << 4;
pub const TSK_SAFETY_CONTACT_FORCE: u32 = 1 << 5;
pub const TSK_SAFETY_WORKSPACE: u32 = 1 << 6;
pub const TSK_SAFETY_RAMP_DOWN: u32 = 1 << 7;
pub const TSK_SAFETY_SINGULAR: u32 = 1 << 8;
/// A joint was above its velocity-bound start; its torque was bounded (joint velocity limit).
pub const TSK_SAFETY_JOINT_VELOCITY: u32 = 1 << 9;
/// The tip was faster than `max_cartesian_speed`; a task-space brake was added.
pub const TSK_SAFETY_CARTESIAN_SPEED: u32 = 1 << 10;
/// The target's feed-forward twist/acceleration was clamped (speed/acceleration limits, or
/// zeroed along workspace axes where the target was clamped).
pub const TSK_SAFETY_FEEDFORWARD: u32 = 1 << 11;
/// The pose error was clamped to max_position_error / max_orientation_error.
pub const TSK_SAFETY_POSE_ERROR: u32 = 1 << 12;

/// `tsk_impedance_config.damping_mode`: dᵢ = 2ζᵢ√(kᵢmᵢ) with nominal inertias.
pub const TSK_DAMPING_RATIO: i32 = 0;
/// `tsk_impedance_config.damping_mode`: D = 2ζ·Λ^½(Λ^-½KΛ^-½)^½Λ^½ from the task inertia
/// (impedance law only; ζ = damping_ratio[0]; costs two 6×6 eigen-decompositions per step).
pub const TSK_DAMPING_LAMBDA_AWARE: i32 = 1;
/// `tsk_impedance_config.gain_frame`: gains and selection along the base axes.
pub const TSK_FRAME_BASE: i32 = 0;
/// `tsk_impedance_config.gain_frame`: along the current end-effector axes.
pub const TSK_FRAME_END_EFFECTOR: i32 = 1;
/// `tsk_impedance_config.gain_frame`: along a fixed task frame (`task_rotation`).
pub const TSK_FRAME_TASK: i32 = 2;

/// Cartesian impedance gains (thesis eqs 3.14–3.15, 7.25–7.31). 6-vectors are linear then
/// angular, along the axes of `gain_frame`.
#[repr(C)]
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct tsk_impedance_config {
    /// Stiffness [N/m ×3, N·m/rad ×3]; a zero axis is free guidance.
    pub stiffness: [f64; 6],
    /// Damping ratio ζ per axis [-].
    pub damping_ratio: [f64; 6],
    /// Nominal inertia per axis for TSK_DAMPING_RATIO [kg ×3, kg·m² ×3].
    pub nominal_inertia: [f64; 6],
    /// Extra damping per axis [N·s/m ×3, N·m·s/rad ×3].
    pub extra_damping: [f64; 6],
    /// TSK_DAMPING_RATIO or TSK_DAMPING_LAMBDA_AWARE.
    pub damping_mode: i32,
    /// TSK_FRAME_BASE, TSK_FRAME_END_EFFECTOR or TSK_FRAME_TASK.
    pub gain_frame: i32,
    /// Rotation of the task frame in the base frame, 3×3 column-major (TSK_FRAME_TASK only;
    /// must be orthonormal to 1e-6).
    pub task_rotation: [f64; 9],
    /// Integral gains (eqs 7.29–7.30) [N/(m·s) ×3, N·m/(rad·s) ×3]; 0 = none.
    pub integral_gain: [f64; 6],
    /// Anti-windup bound of each integral force/torque [N ×3, N·m ×3].
    pub integral_limit: [f64; 6],
    /// Clamp of |p − p_d| [m] (a far target never asks for more than K·this).
    pub max_position_error: f64,
    /// Clamp of the orientation error |e_o| (sine of half the angle) [-].
    pub max_orientation_error: f64,
    /// Time constant of the first-order filter on online gain changes [s].
    pub gain_filter_time: f64,
    /// Non-zero: add Λ·ẍ_d (target acceleration feed-forward).
    pub inertia_feedforward: crate::tsk_bool,
    /// Bound on the norms of the model-based task forces Λ·ẍ_d and −Λ·J̇q̇: linear [N], angular [N·m].
    pub max_model_force: [f64; 2],
}

/// Hybrid force/position gains (thesis §5.3.2, eqs 5.15–5.19), along the impedance gain frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct tsk_hybrid_config {
    /// Selection of eq 5.19: non-zero = position-controlled axis, zero = force-controlled axis.
    pub position_axes: [crate::tsk_bool; 6],
    /// Proportional force gain K_fp per axis of eq 5.16 [-].
    pub force_p: [f64; 6],
    /// Integral force gain K_fi per axis [1/s].
    pub force_i: [f64; 6],
    /// Anti-windup bound of |K_fi·∫Δf| [N ×3, N·m ×3].
    pub force_integral_limit: [f64; 6],
    /// Damping of the motion along force axes [N·s/m ×3, N·m·s/rad ×3].
    pub force_damping: [f64; 6],
}

/// Null-space posture task (thesis eqs 7.8–7.13), projected with Nᵀ.
#[repr(C)]
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct tsk_nullspace_config {
    /// Joint-centring gain K_o of eq 7.12 [N·m], or [1/s²] when `centring_mass_weighted`.
    pub centring_gain: f64,
    /// Non-zero: eq 7.12's M-weighted form τ_n = M·K_o·∂Q/∂q.
    pub centring_mass_weighted: crate::tsk_bool,
    /// Posture stiffness towards `tsk_control_input.posture` [N·m/rad].
    pub posture_stiffness: f64,
    /// Joint damping of the null-space motion [N·m·s/rad].
    pub damping: f64,
    /// Lower joint limits used by the centring cost Q(q) of eq 7.13 [rad].
    pub joint_lower: [f64; 7],
    /// Upper joint limits used by Q(q) [rad].
    pub joint_upper: [f64; 7],
}

/// Safety layer limits. Saturation and the rate limit are always the last operations on a torque.
#[repr(C)]
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct tsk_safety_config {
    /// Joint-torque limits [N·m].
    pub tau_max: [f64; 7],
    /// Largest change of any joint torque between two sent commands [N·m].
    pub tau_rate_max: f64,
    /// Lower joint position limits [rad].
    pub joint_lower: [f64; 7],
    /// Upper joint position limits [rad].
    pub joint_upper: [f64; 7],
    /// Distance from a limit at which repulsion starts [rad].
    pub joint_margin: f64,
    /// Repulsion stiffness inside the margin [N·m/rad].
    pub joint_repulsion_stiffness: f64,
    /// Extra stiffness past the limit itself [N·m/rad].
    pub joint_beyond_limit_stiffness: f64,
    /// Damping of velocity towards a limit, at the limit [N·m·s/rad] (0 at the margin).
    pub joint_limit_damping: f64,
    /// Watchdog: a target older than this is stale [s].
    pub stale_after: f64,
    /// Contact-force limit on |f_ext| [N] (compliant stop beyond it).
    pub max_contact_force: f64,
    /// Contact-torque limit on |m_ext| [N·m].
    pub max_contact_torque: f64,
    /// Lower corner of the workspace box for the target position, base frame [m].
    pub workspace_min: [f64; 3],
    /// Upper corner of the workspace box [m].
    pub workspace_max: [f64; 3],
    /// Duration of the soft ramp-down after a stop [s].
    pub ramp_down_time: f64,
    /// Joint damping of the damping-only hold torque [N·m·s/rad].
    pub hold_damping: [f64; 7],
    /// Joint velocity limits [rad/s] (Panda: 2.175 ×4, 2.61 ×3).
    pub joint_velocity_max: [f64; 7],
    /// Fraction of joint_velocity_max above which the joint velocity bound acts, in (0, 1].
    pub joint_velocity_brake_start: f64,
    /// Horizon of the joint velocity bound and time constant of the Cartesian brake [s].
    pub velocity_brake_time: f64,
    /// Tip speed limits, linear [m/s] and angular [rad/s]: feed-forward clamp and brake.
    pub max_cartesian_speed: [f64; 2],
    /// Bounds of the feed-forward acceleration norms [m/s², rad/s²].
    pub max_cartesian_acceleration: [f64; 2],
}

/// Everything a controller needs. Get the defaults with `tsk_controller_config_default`,
/// change fields, then `tsk_controller_new` validates it once (the loop never re-checks).
/// Layout policy: fields are only ever added in a new minor version (0.x: a new SONAME).
#[repr(C)]
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct tsk_controller_config {
    /// Cartesian impedance gains.
    pub impedance: tsk_impedance_config,
    /// Hybrid force/position gains and selection.
    pub hybrid: tsk_hybrid_config,
    /// Null-space posture task.
    pub nullspace: tsk_nullspace_config,
    /// Safety layer limits.
    pub safety: tsk_safety_config,
    /// Nominal control period [s].
    pub period: f64,
    /// Mode-switch blend window T of eq 5.20 [s].
    pub blend_time: f64,
    /// Non-zero: add C(q,q̇)q̇.
    pub coriolis_compensation: crate::tsk_bool,
    /// Non-zero: add g(q) (off for a Panda, whose firmware adds it).
    pub gravity_compensation: crate::tsk_bool,
    /// Non-zero: add Jᵀ·(−Λ·J̇q̇) (eq 7.21's f_c).
    pub jdot_compensation: crate::tsk_bool,
}

mirror_fields!(HybridConfig <=> tsk_hybrid_config { position_axes: bools, force_p, force_i, force_integral_limit, force_damping });
mirror_fields!(NullspaceConfig <=> tsk_nullspace_config {
    centring_gain,
    centring_mass_weighted: bool,
    posture_stiffness,
    damping,
    joint_lower,
    joint_upper,
});
mirror_fields!(#[same_layout] SafetyConfig <=> tsk_safety_config {
    tau_max,
    tau_rate_max,
    joint_lower,
    joint_upper,
    joint_margin,
    joint_repulsion_stiffness,
    joint_beyond_limit_stiffness,
    joint_limit_damping,
    stale_after,
    max_contact_force,
    max_contact_torque,
    workspace_min,
    workspace_max,
    ramp_down_time,
    hold_damping,
    joint_velocity_max,
    joint_velocity_brake_start,
    velocity_brake_time,
    max_cartesian_speed,
    max_cartesian_acceleration,
});

/// Rust → C (public for the CLI, which reads and writes the same JSON schema).
pub fn config_to_c(c: &ControllerConfig) -> tsk_controller_config {
    let i = &c.impedance;
    let (gain_frame, rot) = match i.frame {
        GainFrame::Base => (TSK_FRAME_BASE, Matrix3::identity()),
        GainFrame::EndEffector => (TSK_FRAME_END_EFFECTOR, Matrix3::identity()),
        GainFrame::Task(r) => (TSK_FRAME_TASK, r),
    };
    let mut task_rotation = [0.0; 9];
    task_rotation.copy_from_slice(rot.as_slice());
    tsk_controller_config {
        impedance: tsk_impedance_config {
            stiffness: i.stiffness,
            damping_ratio: i.damping_ratio,
            nominal_inertia: i.nominal_inertia,
            extra_damping: i.extra_damping,
            damping_mode: match i.damping {
                DampingMode::Ratio => TSK_DAMPING_RATIO,
                DampingMode::LambdaAware => TSK_DAMPING_LAMBDA_AWARE,
            },
            gain_frame,
            task_rotation,
            integral_gain: i.integral_gain,
            integral_limit: i.integral_limit,
            max_position_error: i.max_position_error,
            max_orientation_error: i.max_orientation_error,
            gain_filter_time: i.gain_filter_time,
            inertia_feedforward: i.inertia_feedforward as crate::tsk_bool,
            max_model_force: i.max_model_force,
        },
        hybrid: (&c.hybrid).into(),
        nullspace: (&c.nullspace).into(),
        safety: (&c.safety).into(),
        period: c.period,
        blend_time: c.blend_time,
        coriolis_compensation: c.coriolis_compensation as crate::tsk_bool,
        gravity_compensation: c.gravity_compensation as crate::tsk_bool,
        jdot_compensation: c.jdot_compensation as crate::tsk_bool,
    }
}

/// C → Rust; only the enums are checked here (TSK_ERR_INVALID_PARAMETER), the values are
/// validated by `TaskController::new`. Public for the CLI (one config schema for every interface).
pub fn config_from_c(c: &tsk_controller_config) -> Result<ControllerConfig, tsk_status> {
    let i = &c.impedance;
    let damping = match i.damping_mode {
        TSK_DAMPING_RATIO => DampingMode::Ratio,
        TSK_DAMPING_LAMBDA_AWARE => DampingMode::LambdaAware,
        _ => return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("impedance.damping_mode: unknown value {}", i.damping_mode)),
    };
    let frame = match i.gain_frame {
        TSK_FRAME_BASE => GainFrame::Base,
        TSK_FRAME_END_EFFECTOR => GainFrame::EndEffector,
        TSK_FRAME_TASK => GainFrame::Task(Matrix3::from_column_slice(&i.task_rotation)),
        _ => return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("impedance.gain_frame: unknown value {}", i.gain_frame)),
    };
    Ok(ControllerConfig {
        impedance: ImpedanceConfig {
            stiffness: i.stiffness,
            damping_ratio: i.damping_ratio,
            nominal_inertia: i.nominal_inertia,
            extra_damping: i.extra_damping,
            damping,
            frame,
            integral_gain: i.integral_gain,
            integral_limit: i.integral_limit,
            max_position_error: i.max_position_error,
            max_orientation_error: i.max_orientation_error,
            gain_filter_time: i.gain_filter_time,
            inertia_feedforward: i.inertia_feedforward != 0,
            max_model_force: i.max_model_force,
        },
        hybrid: (&c.hybrid).into(),
        nullspace: (&c.nullspace).into(),
        safety: (&c.safety).into(),
        period: c.period,
        blend_time: c.blend_time,
        coriolis_compensation: c.coriolis_compensation != 0,
        gravity_compensation: c.gravity_compensation != 0,
        jdot_compensation: c.jdot_compensation != 0,
    })
}

/// Fills `out` with the defaults for a 7-DoF `model`: the control crate's Panda gains
/// (2000 N/m, 150 N·m/rad, critical damping from nominal inertias, base-frame axes, z force-
/// controlled in hybrid mode), null-space damping only, the model's joint limits, libfranka's
/// torque limits and 0.9 N·m per command. TSK_ERR_SIZE_MISMATCH for a model that is not 7-DoF.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_config_default(model: *const tsk_model, out: *mut tsk_controller_config) -> tsk_status {
    guard(|| {
        require!(model, out);
        let m = &try_ref!(model).inner;
        ensure!(m.nq() == 7, TSK_ERR_SIZE_MISMATCH);
        try_out!(out).write(config_to_c(&ControllerConfig::panda(m)));
        Ok(())
    })
}

/// A controller for a 7-DoF `model` with `config`. A field out of range gives TSK_ERR_CONFIG
/// with the field's dotted name in tsk_last_error_message (e.g. "invalid config
/// safety.tau_rate_max: must be finite and > 0"); an unknown enum value gives
/// TSK_ERR_INVALID_PARAMETER. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_new(model: *const tsk_model, config: *const tsk_controller_config, out: *mut *mut tsk_controller) -> tsk_status {
    guard(|| {
        require!(model, config, out);
        let m = &try_ref!(model).inner;
        ensure!(m.nq() == 7, TSK_ERR_SIZE_MISMATCH);
        let cfg = config_from_c(try_ref!(config))?;
        try_out!(out).write(new_controller(m, cfg)?);
        Ok(())
    })
}

/// Copies the validated configuration the controller runs with into `out` (the gains set with
/// tsk_controller_set_stiffness are targets of a filter and are reported by
/// tsk_control_output.stiffness, not here).
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_config_get(controller: *const tsk_controller, out: *mut tsk_controller_config) -> tsk_status {
    guard(|| {
        require!(controller, out);
        try_out!(out).write(config_to_c(try_ref!(controller).ctrl.config()));
        Ok(())
    })
}

/// Sets the damping-ratio target per axis (6 doubles ≥ 0), filtered like the stiffness.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_set_damping_ratio(controller: *mut tsk_controller, ratio: *const f64, len: usize) -> tsk_status {
    guard(|| {
        let c = try_mut!(controller);
        c.ctrl.set_damping_ratio(try_finite!(ratio, len)).map_err(config_fail)
    })
}

/// Tells the safety layer which torque the robot applies now (7 doubles [N·m], e.g. libfranka's
/// `tau_J_d` when a control loop starts), so the first command's rate limit is measured from it.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_set_last_sent(controller: *mut tsk_controller, tau: *const f64, len: usize) -> tsk_status {
    guard(|| {
        let c = try_mut!(controller);
        let t: [f64; 7] = try_finite!(tau, len);
        c.ctrl.safety_mut().set_last_sent(&Vector7::from(t));
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_round_trips_through_the_c_mirror() {
        let model = teleskill_core::panda::panda();
        let mut cfg = ControllerConfig::panda(&model);
        cfg.impedance.frame = GainFrame::Task(*nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.3).matrix());
        cfg.impedance.damping = DampingMode::LambdaAware;
        cfg.hybrid.position_axes = [false, true, false, true, true, false];
        cfg.nullspace.centring_gain = 3.5;
        cfg.safety.tau_rate_max = 0.5;
        assert_eq!(config_from_c(&config_to_c(&cfg)).unwrap(), cfg);
        let mut c = config_to_c(&cfg);
        c.impedance.gain_frame = 7;
        assert_eq!(config_from_c(&c).unwrap_err(), tsk_status::TSK_ERR_INVALID_PARAMETER);
    }
}
