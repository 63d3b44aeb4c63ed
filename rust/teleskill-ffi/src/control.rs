//! `tsk_controller` (Cartesian impedance / hybrid force-position with null-space posture and
//! the safety layer) and `tsk_simulator` (1 kHz forward dynamics with plane contact), 7-DoF.

use crate::model::tsk_model;
use crate::boundary::{fail_with, guard, AbiResult, Handle};
use crate::errors::{config_fail, core_status};
use crate::model::apply_payload;
use crate::tsk_status;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, Mode, PlaneContact, SimConfig, Simulator, TaskController, Vector6, Vector7};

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
    output: ControlOutput,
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

impl_handle!(tsk_controller, tsk_simulator);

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

/// Settings of the built-in simulator (the control crate's `SimConfig` and `PlaneContact`).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_simulator_config {
    /// Integration step [s] (semi-implicit Euler).
    pub dt: f64,
    /// Non-zero: add g(q) to the commanded torque, as the Franka firmware does.
    pub robot_adds_gravity: crate::tsk_bool,
    /// Viscous friction on every joint [N·m·s/rad].
    pub joint_damping: f64,
    /// Non-zero: the tool point touches the plane described by the next fields.
    pub has_plane: crate::tsk_bool,
    /// A point on the plane [m, base].
    pub plane_point: [f64; 3],
    /// Outward normal of the plane (towards the free side; normalised here).
    pub plane_normal: [f64; 3],
    /// Normal contact stiffness [N/m].
    pub plane_stiffness: f64,
    /// Normal contact damping [N·s/m].
    pub plane_damping: f64,
    /// Coulomb friction coefficient μ [-].
    pub plane_friction: f64,
    /// Slip speed at which the regularised friction reaches μ·f_n [m/s].
    pub plane_slip_speed: f64,
    /// Contact point in the tip frame [m].
    pub tool_offset: [f64; 3],
}

/// Defaults: 1 ms step, the robot adds gravity, 0.05 N·m·s/rad joint friction, no plane (the
/// plane fields hold a horizontal plane at z = 0: 20 kN/m, 300 N·s/m, μ = 0.3, 1 cm/s).
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_config_default(out: *mut tsk_simulator_config) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let d = SimConfig::default();
        let p = PlaneContact::horizontal(0.0);
        out.write(tsk_simulator_config {
            dt: d.dt,
            robot_adds_gravity: d.robot_adds_gravity as crate::tsk_bool,
            joint_damping: d.joint_damping,
            has_plane: 0,
            plane_point: p.point.into(),
            plane_normal: p.normal.into(),
            plane_stiffness: p.stiffness,
            plane_damping: p.damping,
            plane_friction: p.friction,
            plane_slip_speed: p.slip_speed,
            tool_offset: p.tool_offset.into(),
        });
        Ok(())
    })
}

fn sim_config_from_c(c: &tsk_simulator_config) -> Result<SimConfig, tsk_status> {
    let bad = |what: &str| fail_with(tsk_status::TSK_ERR_CONFIG, format!("simulator config: {what}"));
    if !(c.dt.is_finite() && c.dt > 0.0) {
        return bad("dt must be finite and > 0");
    }
    if !(c.joint_damping.is_finite() && c.joint_damping >= 0.0) {
        return bad("joint_damping must be finite and ≥ 0");
    }
    let plane = if c.has_plane != 0 {
        let n = Vector3::from(c.plane_normal);
        let scalars = [c.plane_stiffness, c.plane_damping, c.plane_friction];
        if !c.plane_point.iter().chain(&c.plane_normal).chain(&c.tool_offset).all(|v| v.is_finite()) {
            return bad("plane point, normal and tool offset must be finite");
        }
        if n.norm() < 1e-9 {
            return bad("plane_normal must not be zero");
        }
        if scalars.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad("plane stiffness, damping and friction must be finite and ≥ 0");
        }
        if !(c.plane_slip_speed.is_finite() && c.plane_slip_speed > 0.0) {
            return bad("plane_slip_speed must be finite and > 0");
        }
        Some(PlaneContact {
            point: Vector3::from(c.plane_point),
            normal: n.normalize(),
            stiffness: c.plane_stiffness,
            damping: c.plane_damping,
            friction: c.plane_friction,
            slip_speed: c.plane_slip_speed,
            tool_offset: Vector3::from(c.tool_offset),
        })
    } else {
        None
    };
    Ok(SimConfig { dt: c.dt, robot_adds_gravity: c.robot_adds_gravity != 0, joint_damping: c.joint_damping, plane })
}

/// Builds a simulator for a 7-DoF model starting at rest at `q0` (7 doubles, `n` = 7).
unsafe fn new_simulator(model: *const tsk_model, cfg: AbiResult<SimConfig>, q0: *const f64, n: usize, out: *mut *mut tsk_simulator) -> AbiResult {
    require!(model, out);
    let m = &try_ref!(model).inner;
    ensure!(m.nq() == 7 && n == 7, TSK_ERR_SIZE_MISMATCH);
    let q0: [f64; 7] = try_finite!(q0, n);
    let sim = Simulator::new(m, cfg?, &q0).map_err(core_status)?;
    try_out!(out).write(tsk_simulator { sim }.into_raw());
    Ok(())
}

/// The built-in simulator of a 7-DoF `model`: 1 kHz semi-implicit Euler on
/// M(q)q̈ = τ − Cq̇ − g + Jᵀw, gravity added by the "robot" like the Franka firmware, optional
/// horizontal plane at height `plane_z` [m] (pass NaN for none). Starts at rest at `q0` (7 doubles).
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_new(model: *const tsk_model, q0: *const f64, n: usize, plane_z: f64, out: *mut *mut tsk_simulator) -> tsk_status {
    guard(|| {
        ensure!(!plane_z.is_infinite(), TSK_ERR_NON_FINITE);
        let cfg = SimConfig { plane: if plane_z.is_nan() { None } else { Some(PlaneContact::horizontal(plane_z)) }, ..SimConfig::default() };
        // SAFETY: forwarded ABI contract.
        unsafe { new_simulator(model, Ok(cfg), q0, n, out) }
    })
}

/// The simulator with every setting of `config` (see `tsk_simulator_config_default`). An
/// invalid setting gives TSK_ERR_CONFIG with the reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_new_with_config(
    model: *const tsk_model,
    config: *const tsk_simulator_config,
    q0: *const f64,
    n: usize,
    out: *mut *mut tsk_simulator,
) -> tsk_status {
    guard(|| {
        let cfg = sim_config_from_c(try_ref!(config));
        // SAFETY: forwarded ABI contract.
        unsafe { new_simulator(model, cfg, q0, n, out) }
    })
}

/// Sets the load payload of the simulated arm (same layout as tsk_controller_set_load): the
/// simulator copies its model at creation. Unchanged on error.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_set_load(sim: *mut tsk_simulator, mass: f64, com: *const f64, inertia: *const f64) -> tsk_status {
    guard(|| {
        let s = try_mut!(sim);
        // SAFETY: forwarded ABI contract (3 and 9 doubles).
        unsafe { apply_payload(mass, com, inertia, |p| s.sim.set_load(p)) }
    })
}

/// Sets the wrench the outside world applies at the tip origin, base axes (6 doubles [N, N·m]);
/// held until changed. Non-finite values are refused (TSK_ERR_NON_FINITE, wrench unchanged).
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_set_external_wrench(sim: *mut tsk_simulator, wrench: *const f64, len: usize) -> tsk_status {
    guard(|| {
        let s = try_mut!(sim);
        s.sim.external_wrench = Vector6::from(try_finite!(wrench, len; 6));
        Ok(())
    })
}

/// The tip pose of the current state as a 4×4 homogeneous transform, column-major (libfranka's
/// `O_T_EE` layout), 16 doubles.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_tip_pose(sim: *const tsk_simulator, o_t_tip: *mut f64, len: usize) -> tsk_status {
    guard(|| {
        let s = try_ref!(sim);
        ensure!(len == 16, TSK_ERR_SIZE_MISMATCH);
        let out = try_slice_mut!(o_t_tip, 16);
        let (r, p) = s.sim.tip();
        for c in 0..3 {
            for row in 0..3 {
                out[4 * c + row] = r[(row, c)];
            }
            out[4 * c + 3] = 0.0;
        }
        out[12..15].copy_from_slice(p.as_slice());
        out[15] = 1.0;
        Ok(())
    })
}

/// A simulated 7-DoF arm with its own copy of the model (tsk_simulator_set_load). Not thread-safe. Ownership: `tsk_simulator_new`, `tsk_simulator_free`.
pub struct tsk_simulator {
    sim: Simulator,
}

/// Releases a simulator. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_free(sim: *mut tsk_simulator) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_simulator_new*).
    unsafe { tsk_simulator::free(sim) }
}

/// Advances one step with torque `tau` (7 doubles [N·m]); NaN entries count as 0 like a drive rejecting them.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_step(sim: *mut tsk_simulator, tau: *const f64, n: usize) -> tsk_status {
    guard(|| {
        let s = try_mut!(sim);
        let t: [f64; 7] = try_array!(tau, n);
        s.sim.step(&Vector7::from(t)).map_err(core_status)
    })
}

/// Reads the state: q, dq (7 doubles each), the time [s] and the measured tip wrench (6 doubles,
/// what the environment applies to the tip; contact plus external). Any output pointer may be NULL.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_state(sim: *const tsk_simulator, q: *mut f64, dq: *mut f64, time: *mut f64, wrench: *mut f64) -> tsk_status {
    guard(|| {
        let s = &try_ref!(sim).sim;
        if let Some(q) = opt_out!(q as *mut [f64; 7]) {
            q.write(s.q.into());
        }
        if let Some(dq) = opt_out!(dq as *mut [f64; 7]) {
            dq.write(s.dq.into());
        }
        if let Some(t) = opt_out!(time) {
            t.write(s.time);
        }
        if let Some(w) = opt_out!(wrench as *mut [f64; 6]) {
            w.write(s.measured_wrench().into());
        }
        Ok(())
    })
}

/// Cumulative safety triggers and loop health since the controller was created — the "why"
/// behind `tsk_control_output.status`, for logging and publishing.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct tsk_controller_counters {
    /// Steps with a non-finite state, target or torque (each safety counter counts steps).
    pub non_finite: u64,
    /// Steps with joint-limit repulsion or limit damping.
    pub joint_limit: u64,
    /// Steps with a joint torque clipped to its limit.
    pub saturated: u64,
    /// Steps with a torque change clipped to the rate limit.
    pub rate_limited: u64,
    /// Steps holding because the target was stale.
    pub stale_target: u64,
    /// Steps over the contact-force or -torque limit.
    pub contact_force: u64,
    /// Steps whose target was clamped into the workspace box.
    pub workspace: u64,
    /// Steps ramping down after a stop request.
    pub ramp_down: u64,
    /// Steps whose task-space inversion was regularised (near-singular pose).
    pub singular: u64,
    /// Steps run.
    pub steps: u64,
    /// Steps whose interval exceeded the late factor × period.
    pub late_cycles: u64,
    /// Control periods missed between steps.
    pub missed_cycles: u64,
    /// Steps whose clock did not advance.
    pub non_monotonic: u64,
    /// Compute time of the last step [ns].
    pub last_compute_ns: u64,
    /// Largest compute time of a step so far [ns].
    pub max_compute_ns: u64,
    /// Steps in which the joint velocity bound acted.
    pub joint_velocity: u64,
    /// Steps in which the Cartesian speed brake acted.
    pub cartesian_speed: u64,
    /// Steps whose feed-forward twist/acceleration was clamped.
    pub feedforward: u64,
    /// Steps whose pose error was clamped.
    pub pose_error: u64,
}

/// Reads the cumulative counters (since the controller was made) as of the last step.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_counters_get(controller: *const tsk_controller, out: *mut tsk_controller_counters) -> tsk_status {
    guard(|| {
        require!(controller, out);
        let o = &try_ref!(controller).output;
        let (s, h) = (&o.safety_counters, &o.health);
        try_out!(out).write(tsk_controller_counters {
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
            joint_velocity: s.joint_velocity,
            cartesian_speed: s.cartesian_speed,
            feedforward: s.feedforward,
            pose_error: s.pose_error,
        });
        Ok(())
    })
}
