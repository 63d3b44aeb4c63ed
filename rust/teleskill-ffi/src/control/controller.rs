//! `tsk_controller` (Cartesian impedance / hybrid force-position with null-space posture and
//! the safety layer) and `tsk_simulator` (1 kHz forward dynamics with plane contact), 7-DoF.

use crate::model::tsk_model;
use crate::boundary::{guard, AbiResult, Handle};
use crate::errors::config_fail;
use crate::model::apply_payload;
use crate::tsk_status;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, Mode, TaskController, Vector6, Vector7};

/// `tsk_control_input.mode`: Cartesian impedance on all six axes.
pub const TSK_MODE_IMPEDANCE: i32 = 0;
/// `tsk_control_input.mode`: hybrid force/position (impedance on the selected axes, PI force
/// law on the others; thesis §5.3.2).
pub const TSK_MODE_HYBRID: i32 = 1;

/// `tsk_control_output.status`: normal operation (possibly saturated, rate-limited or
/// repelled from a joint limit: see `safety_flags`).
pub const TSK_CTRL_WORKING: i32 = 0;
/// `tsk_control_output.status`: the ramp-down after a stop has finished; damping-only torque.
pub const TSK_CTRL_STOPPED: i32 = 1;
/// `tsk_control_output.status`: the target is stale (watchdog); holding the pose latched then.
pub const TSK_CTRL_HOLDING: i32 = 2;
/// `tsk_control_output.status`: contact limit exceeded; ramping down to damping only
/// (latched until tsk_controller_reset).
pub const TSK_CTRL_COMPLIANT_STOP: i32 = 3;
/// `tsk_control_output.status`: non-finite state or target; the damping-only hold torque was sent.
pub const TSK_CTRL_NON_FINITE: i32 = 4;
/// `tsk_control_output.status`: a stop was requested; ramping the law down to damping only.
pub const TSK_CTRL_RAMPING_DOWN: i32 = 5;

/// One control cycle's input (all arrays fixed size; base frame; SI units). Zero-initialise it
/// (`memset`, `= {0}`) and fill what you use; a unit quaternion needs `target_orientation[0] = 1`.
#[repr(C)]
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct tsk_control_input {
    /// Robot clock [s].
    pub time: f64,
    /// Joint positions [rad].
    pub q: [f64; 7],
    /// Joint velocities [rad/s].
    pub dq: [f64; 7],
    /// Wrench the environment applies to the tip, base axes, at the tip origin [N, N·m]
    /// (libfranka's `O_F_ext_hat_K`).
    pub wrench_ext: [f64; 6],
    /// Target tip position [m].
    pub target_position: [f64; 3],
    /// Target tip orientation quaternion w, x, y, z (either sign; normalised here).
    pub target_orientation: [f64; 4],
    /// Target twist, linear then angular [m/s, rad/s] (feed-forward).
    pub target_velocity: [f64; 6],
    /// Target acceleration, linear then angular [m/s², rad/s²] (feed-forward).
    pub target_acceleration: [f64; 6],
    /// Robot-clock time of the last target update [s] (stale-input watchdog).
    pub target_time: f64,
    /// Wrench the robot should apply to the environment in hybrid mode [N, N·m].
    pub desired_wrench: [f64; 6],
    /// Null-space posture target [rad], used when `use_posture` is non-zero.
    pub posture: [f64; 7],
    /// Non-zero: pull the null space towards `posture`; zero: joint centring only.
    pub use_posture: crate::tsk_bool,
    /// TSK_MODE_IMPEDANCE or TSK_MODE_HYBRID (a change starts the blend of eq 5.20); any other
    /// value makes tsk_controller_step fail with TSK_ERR_INVALID_PARAMETER.
    pub mode: i32,
    /// Non-zero: request a soft ramp-down (latched until tsk_controller_reset).
    pub stop: crate::tsk_bool,
}

/// One control cycle's output (written only by a successful tsk_controller_step).
#[repr(C)]
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct tsk_control_output {
    /// Torque to send [N·m]: the command that left the safety layer.
    pub tau: [f64; 7],
    /// What the law asked for before the safety layer [N·m].
    pub tau_requested: [f64; 7],
    /// Tip position [m].
    pub position: [f64; 3],
    /// Tip orientation quaternion w, x, y, z.
    pub orientation: [f64; 4],
    /// Pose error: p − p_d [m] then the orientation error (vector part of the error quaternion).
    pub pose_error: [f64; 6],
    /// Wrench the robot applies to the environment (−wrench_ext) [N, N·m].
    pub applied_wrench: [f64; 6],
    /// Blend progress β ∈ [0, 1] of eq 5.20 (1 = no blend in progress).
    pub blend: f64,
    /// Ramp-down level s ∈ [0, 1] (1 = full law).
    pub ramp: f64,
    /// Null-space part Nᵀ·τ₀ of the law [N·m].
    pub tau_nullspace: [f64; 7],
    /// Tip twist J·q̇ [m/s, rad/s, base].
    pub velocity: [f64; 6],
    /// Current (filtered) stiffness per axis of the gain frame [N/m ×3, N·m/rad ×3].
    pub stiffness: [f64; 6],
    /// Safety stages that acted this step (TSK_SAFETY_* bits).
    pub safety_flags: u32,
    /// One of TSK_CTRL_WORKING … TSK_CTRL_RAMPING_DOWN.
    pub status: i32,
}

/// A 7-DoF task controller with its own dynamics workspace, its own copy of the model (payload
/// changes: tsk_controller_set_load) and safety layer. Not thread-safe;
/// `tsk_controller_step` allocates nothing. Ownership: `tsk_controller_new` or
/// `tsk_controller_new_panda`, then `tsk_controller_free`.
pub struct tsk_controller {
    pub(crate) ctrl: TaskController,
    input: ControlInput,
    pub(super) output: ControlOutput,
    /// Set while a step runs: still set afterwards only if the step panicked, and then every
    /// further step is refused (TSK_ERR_PANIC) until tsk_controller_reset.
    faulted: bool,
}

/// A controller for a 7-DoF `model` with the control crate's Panda defaults
/// (what `tsk_controller_config_default` returns: impedance gains, critical damping, null-space
/// damping, Panda torque and torque-rate limits). Errors: TSK_ERR_SIZE_MISMATCH for a model that
/// is not 7-DoF. `tsk_controller_new` takes a full configuration.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_new_panda(model: *const tsk_model, out: *mut *mut tsk_controller) -> tsk_status {
    guard(|| {
        require!(model, out);
        let m = &try_ref!(model).inner;
        ensure!(m.nq() == 7, TSK_ERR_SIZE_MISMATCH);
        try_out!(out).write(new_controller(m, ControllerConfig::panda(m))?);
        Ok(())
    })
}

impl_handle!(tsk_controller);

/// Builds the handle (shared by the Panda-default and the configured constructors).
pub(crate) fn new_controller(m: &teleskill_core::RobotModel, cfg: ControllerConfig) -> AbiResult<*mut tsk_controller> {
    let ctrl = TaskController::new(m, cfg).map_err(config_fail)?;
    let input = ControlInput::at_rest(&[0.0; 7], Vector3::zeros(), UnitQuaternion::identity());
    Ok(tsk_controller { ctrl, input, output: ControlOutput::default(), faulted: false }.into_raw())
}

/// Releases a controller. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_free(controller: *mut tsk_controller) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_controller_new*).
    unsafe { tsk_controller::free(controller) }
}

/// Sets the per-axis stiffness target (6 doubles, [N/m ×3, N·m/rad ×3]); the controller
/// filters the change so the torque never steps. Unchanged on error.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_set_stiffness(controller: *mut tsk_controller, stiffness: *const f64, len: usize) -> tsk_status {
    guard(|| {
        let c = try_mut!(controller);
        c.ctrl.set_stiffness(try_finite!(stiffness, len)).map_err(config_fail)
    })
}

/// Sets the load payload (a grasped object: mass [kg], centre of mass in the tip frame, 3
/// doubles [m], inertia about the centre of mass, 9 doubles column-major [kg·m²]; libfranka's
/// `m_load`, `F_x_Cload`, `I_load`) of the controller's own model copy — the controller copies
/// its model at creation, so later payload changes on the `tsk_model` do not reach it. Mass 0
/// with zero inertia clears it. Call between cycles; unchanged on error.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_set_load(controller: *mut tsk_controller, mass: f64, com: *const f64, inertia: *const f64) -> tsk_status {
    guard(|| {
        let c = try_mut!(controller);
        // SAFETY: forwarded ABI contract (3 and 9 doubles).
        unsafe { apply_payload(mass, com, inertia, |p| c.ctrl.set_load(p)) }
    })
}

/// Clears latched stops, integrators, filters and a fault left by a step that returned
/// TSK_ERR_PANIC.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_reset(controller: *mut tsk_controller) -> tsk_status {
    guard(|| {
        let c = try_mut!(controller);
        c.ctrl.reset();
        c.faulted = false;
        Ok(())
    })
}

/// One control step. Returns TSK_OK whenever `out` was written (the controller's own state —
/// e.g. a NaN input answered with a damping-only hold — is in `out->status`); `out` always
/// holds finite torques within the torque and rate limits. Fails without writing `out` for an
/// unknown `mode` (TSK_ERR_INVALID_PARAMETER) and after a step that panicked (TSK_ERR_PANIC,
/// until tsk_controller_reset). Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_step(controller: *mut tsk_controller, input: *const tsk_control_input, out: *mut tsk_control_output) -> tsk_status {
    guard(|| {
        require!(controller, input, out);
        let c = try_mut!(controller);
        ensure!(!c.faulted, TSK_ERR_PANIC);
        let i = try_ref!(input);
        let mode = match i.mode {
            TSK_MODE_IMPEDANCE => Mode::Impedance,
            TSK_MODE_HYBRID => Mode::Hybrid,
            _ => return Err(tsk_status::TSK_ERR_INVALID_PARAMETER),
        };
        let o = &i.target_orientation;
        let inp = &mut c.input;
        inp.time = i.time;
        inp.q = Vector7::from(i.q);
        inp.dq = Vector7::from(i.dq);
        inp.wrench_ext = Vector6::from(i.wrench_ext);
        inp.target_position = Vector3::from(i.target_position);
        inp.target_orientation = UnitQuaternion::new_unchecked(Quaternion::new(o[0], o[1], o[2], o[3]).normalize());
        inp.target_velocity = Vector6::from(i.target_velocity);
        inp.target_acceleration = Vector6::from(i.target_acceleration);
        inp.target_time = i.target_time;
        inp.desired_wrench = Vector6::from(i.desired_wrench);
        inp.posture = if i.use_posture != 0 { Some(Vector7::from(i.posture)) } else { None };
        inp.mode = mode;
        inp.stop = i.stop != 0;
        c.faulted = true;
        let status = c.ctrl.step(&c.input, &mut c.output);
        c.faulted = false;
        let r = &c.output;
        let q = r.orientation.quaternion();
        try_out!(out).write(tsk_control_output {
            tau: r.tau.into(),
            tau_requested: r.tau_requested.into(),
            tau_nullspace: r.tau_nullspace.into(),
            velocity: r.velocity.into(),
            stiffness: r.stiffness.into(),
            position: r.position.into(),
            orientation: [q.w, q.i, q.j, q.k],
            pose_error: r.pose_error.into(),
            applied_wrench: r.applied_wrench.into(),
            blend: r.blend,
            ramp: r.ramp,
            safety_flags: r.safety_flags,
            status: status as i32,
        });
        Ok(())
    })
}
