//! `tsk_controller` (Cartesian impedance / hybrid force-position with null-space posture and
//! the safety layer) and `tsk_simulator` (1 kHz forward dynamics with plane contact), 7-DoF.

use crate::model::tsk_model;
use crate::{f64_slice, guard, set_last_error, tsk_status};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, Mode, PlaneContact, SimConfig, Simulator, TaskController, Vector6, Vector7};

/// One control cycle's input (all arrays fixed size; base frame; SI units).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_control_input {
    /// Robot clock [s].
    pub time: f64,
    /// Joint positions [rad] and velocities [rad/s].
    pub q: [f64; 7],
    pub dq: [f64; 7],
    /// Wrench the environment applies to the tip, base axes, at the tip origin [N, N·m].
    pub wrench_ext: [f64; 6],
    /// Target tip position [m] and orientation quaternion (w, x, y, z; either sign, normalised here).
    pub target_position: [f64; 3],
    pub target_orientation: [f64; 4],
    /// Target twist [m/s, rad/s] and acceleration (feed-forward).
    pub target_velocity: [f64; 6],
    pub target_acceleration: [f64; 6],
    /// Robot-clock time of the last target update [s] (stale-input watchdog).
    pub target_time: f64,
    /// Wrench the robot should apply in hybrid mode [N, N·m].
    pub desired_wrench: [f64; 6],
    /// Null-space posture target [rad], used when `use_posture` is true (else joint centring).
    pub posture: [f64; 7],
    pub use_posture: bool,
    /// 0 = impedance, 1 = hybrid force/position (a change starts the blend of eq 5.20).
    pub mode: i32,
    /// Request a soft ramp-down (latched until tsk_controller_reset).
    pub stop: bool,
}

/// One control cycle's output.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_control_output {
    /// Torque to send [N·m]: the command that left the safety layer.
    pub tau: [f64; 7],
    /// What the law asked for before the safety layer [N·m].
    pub tau_requested: [f64; 7],
    /// Tip position [m] and orientation (w, x, y, z).
    pub position: [f64; 3],
    pub orientation: [f64; 4],
    /// Pose error (p − p_d, orientation error) [m, -].
    pub pose_error: [f64; 6],
    /// Wrench the robot applies to the environment [N, N·m].
    pub applied_wrench: [f64; 6],
    /// Blend progress β ∈ [0, 1] and ramp-down level s ∈ [0, 1].
    pub blend: f64,
    pub ramp: f64,
    /// Safety stages that acted this step (bit flags of the control crate's `safety::flags`).
    pub safety_flags: u32,
    /// Controller status: 0 working, 1 stopped, 2 holding (stale target), 3 compliant stop,
    /// 4 non-finite input (damping-only hold), 5 ramping down.
    pub status: i32,
}

/// A 7-DoF task controller with its own dynamics workspace and safety layer. Not thread-safe;
/// `tsk_controller_step` allocates nothing. Ownership: `tsk_controller_new_panda`, `tsk_controller_free`.
pub struct tsk_controller {
    ctrl: TaskController,
    input: ControlInput,
    output: ControlOutput,
}

/// A controller for a 7-DoF `model` with the control crate's Panda defaults
/// (`ControllerConfig::panda`: impedance gains, critical damping, joint centring, Panda torque
/// and torque-rate limits). Errors: TSK_ERR_SIZE_MISMATCH for a model that is not 7-DoF.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_new_panda(model: *const tsk_model, out: *mut *mut tsk_controller) -> tsk_status {
    guard(|| {
        if model.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let m = unsafe { &(*model).inner };
        if m.nq() != 7 {
            return tsk_status::TSK_ERR_SIZE_MISMATCH;
        }
        let cfg = ControllerConfig::panda(m);
        match TaskController::new(m, cfg) {
            Ok(ctrl) => {
                let input = ControlInput::at_rest(&[0.0; 7], Vector3::zeros(), UnitQuaternion::identity());
                unsafe { *out = Box::into_raw(Box::new(tsk_controller { ctrl, input, output: ControlOutput::default() })) };
                tsk_status::TSK_OK
            }
            Err(e) => {
                set_last_error(e.to_string());
                tsk_status::TSK_ERR_CONFIG
            }
        }
    })
}

/// Releases a controller. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_free(controller: *mut tsk_controller) {
    unsafe { crate::free_handle(controller) }
}

/// Sets the per-axis stiffness target (6 doubles, [N/m ×3, N·m/rad ×3]); the controller
/// filters the change so the torque never steps. Unchanged on error.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_set_stiffness(controller: *mut tsk_controller, stiffness: *const f64, len: usize) -> tsk_status {
    guard(|| {
        if controller.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if len != 6 {
            return tsk_status::TSK_ERR_SIZE_MISMATCH;
        }
        let k = match unsafe { f64_slice(stiffness, 6) } {
            Ok(k) => k,
            Err(e) => return e,
        };
        let mut arr = [0.0; 6];
        arr.copy_from_slice(k);
        match unsafe { &mut (*controller).ctrl }.set_stiffness(arr) {
            Ok(()) => tsk_status::TSK_OK,
            Err(e) => {
                set_last_error(e.to_string());
                tsk_status::TSK_ERR_CONFIG
            }
        }
    })
}

/// Clears latched stops, integrators and filters.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_reset(controller: *mut tsk_controller) -> tsk_status {
    guard(|| {
        if controller.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        unsafe { (*controller).ctrl.reset() };
        tsk_status::TSK_OK
    })
}

/// One control step. Returns TSK_OK whenever `out` was written (the controller's own state —
/// e.g. a NaN input answered with a damping-only hold — is in `out->status`); `out` always
/// holds finite torques within the torque and rate limits. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_step(controller: *mut tsk_controller, input: *const tsk_control_input, out: *mut tsk_control_output) -> tsk_status {
    guard(|| {
        if controller.is_null() || input.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let c = unsafe { &mut *controller };
        let i = unsafe { &*input };
        let o = &i.target_orientation;
        let inp = &mut c.input;
        inp.time = i.time;
        inp.q = Vector7::from_column_slice(&i.q);
        inp.dq = Vector7::from_column_slice(&i.dq);
        inp.wrench_ext = Vector6::from_column_slice(&i.wrench_ext);
        inp.target_position = Vector3::from_column_slice(&i.target_position);
        inp.target_orientation = UnitQuaternion::new_unchecked(Quaternion::new(o[0], o[1], o[2], o[3]).normalize());
        inp.target_velocity = Vector6::from_column_slice(&i.target_velocity);
        inp.target_acceleration = Vector6::from_column_slice(&i.target_acceleration);
        inp.target_time = i.target_time;
        inp.desired_wrench = Vector6::from_column_slice(&i.desired_wrench);
        inp.posture = if i.use_posture { Some(Vector7::from_column_slice(&i.posture)) } else { None };
        inp.mode = if i.mode == 1 { Mode::Hybrid } else { Mode::Impedance };
        inp.stop = i.stop;
        let status = c.ctrl.step(&c.input, &mut c.output);
        let r = &c.output;
        let q = r.orientation.quaternion();
        let mut res = tsk_control_output {
            tau: [0.0; 7],
            tau_requested: [0.0; 7],
            position: [r.position.x, r.position.y, r.position.z],
            orientation: [q.w, q.i, q.j, q.k],
            pose_error: [0.0; 6],
            applied_wrench: [0.0; 6],
            blend: r.blend,
            ramp: r.ramp,
            safety_flags: r.safety_flags,
            status: status as i32,
        };
        res.tau.copy_from_slice(r.tau.as_slice());
        res.tau_requested.copy_from_slice(r.tau_requested.as_slice());
        res.pose_error.copy_from_slice(r.pose_error.as_slice());
        res.applied_wrench.copy_from_slice(r.applied_wrench.as_slice());
        unsafe { *out = res };
        tsk_status::TSK_OK
    })
}

/// The built-in simulator of a 7-DoF `model`: 1 kHz semi-implicit Euler on M(q)q̈ = τ − Cq̇ − g
/// + Jᵀw, gravity added by the "robot" like the Franka firmware, optional horizontal plane at
/// height `plane_z` [m] (pass NaN for none). Starts at rest at `q0` (7 doubles).
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_new(model: *const tsk_model, q0: *const f64, n: usize, plane_z: f64, out: *mut *mut tsk_simulator) -> tsk_status {
    guard(|| {
        if model.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let m = unsafe { &(*model).inner };
        if m.nq() != 7 || n != 7 {
            return tsk_status::TSK_ERR_SIZE_MISMATCH;
        }
        let q0 = match unsafe { f64_slice(q0, n) } {
            Ok(q) => q,
            Err(e) => return e,
        };
        if q0.iter().any(|v| !v.is_finite()) || plane_z.is_infinite() {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        let cfg = SimConfig { plane: if plane_z.is_nan() { None } else { Some(PlaneContact::horizontal(plane_z)) }, ..SimConfig::default() };
        match Simulator::new(m, cfg, q0) {
            Ok(sim) => {
                unsafe { *out = Box::into_raw(Box::new(tsk_simulator { sim })) };
                tsk_status::TSK_OK
            }
            Err(e) => tsk_status::from(&e),
        }
    })
}

/// A simulated 7-DoF arm. Not thread-safe. Ownership: `tsk_simulator_new`, `tsk_simulator_free`.
pub struct tsk_simulator {
    sim: Simulator,
}

/// Releases a simulator. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_free(sim: *mut tsk_simulator) {
    unsafe { crate::free_handle(sim) }
}

/// Advances one step with torque `tau` (7 doubles [N·m]); NaN entries count as 0 like a drive rejecting them.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_step(sim: *mut tsk_simulator, tau: *const f64, n: usize) -> tsk_status {
    guard(|| {
        if sim.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if n != 7 {
            return tsk_status::TSK_ERR_SIZE_MISMATCH;
        }
        let t = match unsafe { f64_slice(tau, 7) } {
            Ok(t) => t,
            Err(e) => return e,
        };
        match unsafe { &mut (*sim).sim }.step(&Vector7::from_column_slice(t)) {
            Ok(()) => tsk_status::TSK_OK,
            Err(e) => tsk_status::from(&e),
        }
    })
}

/// Reads the state: q, dq (7 doubles each), the time [s] and the measured tip wrench (6 doubles,
/// what the environment applies to the tip; contact plus external). Any output pointer may be NULL.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_state(sim: *const tsk_simulator, q: *mut f64, dq: *mut f64, time: *mut f64, wrench: *mut f64) -> tsk_status {
    guard(|| {
        if sim.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let s = unsafe { &(*sim).sim };
        unsafe {
            if !q.is_null() {
                std::ptr::copy_nonoverlapping(s.q.as_ptr(), q, 7);
            }
            if !dq.is_null() {
                std::ptr::copy_nonoverlapping(s.dq.as_ptr(), dq, 7);
            }
            if !time.is_null() {
                *time = s.time;
            }
            if !wrench.is_null() {
                let w = s.measured_wrench();
                std::ptr::copy_nonoverlapping(w.as_ptr(), wrench, 6);
            }
        }
        tsk_status::TSK_OK
    })
}

/// Cumulative safety triggers and loop health since the controller was created — the "why"
/// behind `tsk_control_output.status`, for logging and publishing.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_controller_counters {
    /// Safety-stage triggers, each counted once per step it acted in.
    pub non_finite: u64,
    pub joint_limit: u64,
    pub saturated: u64,
    pub rate_limited: u64,
    pub stale_target: u64,
    pub contact_force: u64,
    pub workspace: u64,
    pub ramp_down: u64,
    pub singular: u64,
    /// Steps run; late cycles (interval above the late factor × period); missed periods;
    /// steps whose clock did not advance.
    pub steps: u64,
    pub late_cycles: u64,
    pub missed_cycles: u64,
    pub non_monotonic: u64,
    /// Compute time of the last step and the largest seen [ns].
    pub last_compute_ns: u64,
    pub max_compute_ns: u64,
}

/// Reads the counters of the last step.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_counters_get(controller: *const tsk_controller, out: *mut tsk_controller_counters) -> tsk_status {
    guard(|| {
        if controller.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let o = unsafe { &(*controller).output };
        let (s, h) = (&o.safety_counters, &o.health);
        unsafe {
            *out = tsk_controller_counters {
                non_finite: s.non_finite,
                joint_limit: s.joint_limit,
                saturated: s.saturated,
                rate_limited: s.rate_limited,
                stale_target: s.stale_target,
                contact_force: s.contact_force,
                workspace: s.workspace,
                ramp_down: s.ramp_down,
                singular: s.singular,
                steps: h.steps,
                late_cycles: h.late_cycles,
                missed_cycles: h.missed_cycles,
                non_monotonic: h.non_monotonic,
                last_compute_ns: h.last_compute_ns,
                max_compute_ns: h.max_compute_ns,
            }
        };
        tsk_status::TSK_OK
    })
}
