//! `tsk_robot`: the robot loop core (mode state machine, start-up, one command path) for a
//! driver that copies libfranka-shaped states in and torques out, and the built-in FR3 model.
//! Field names keep libfranka's spelling (`tau_J_d`, `O_T_EE`) so a driver copies them by name.
#![allow(non_snake_case)]

use crate::control::{config_from_c, tsk_controller_config};
use crate::model::tsk_model;
use crate::skills::tsk_skill;
use crate::boundary::{fail_with, guard, Handle};
use crate::errors::loop_error;
use crate::{tsk_bool, tsk_status};
use teleskill_control::ControllerConfig;
use teleskill_robot::{ControlledFrame, GravityConvention, LoopConfig, LoopOutput, RobotLoop, RobotState};

/// `tsk_robot_options.gravity`: the robot adds g(q) itself (Franka); the torque sent excludes it.
pub const TSK_GRAVITY_ROBOT_ADDS: i32 = 0;
/// `tsk_robot_options.gravity`: the command must contain g(q) (a bare torque-controlled plant).
pub const TSK_GRAVITY_IN_COMMAND: i32 = 1;

/// `tsk_robot_output.phase`: not started; the step sends zero torque.
pub const TSK_ROBOT_IDLE: i32 = 0;
/// `tsk_robot_output.phase`: running the selected mode.
pub const TSK_ROBOT_RUNNING: i32 = 1;
/// `tsk_robot_output.phase`: compliant stop (ramping to the damping-only hold; latched until
/// tsk_robot_recover).
pub const TSK_ROBOT_COMPLIANT_STOP: i32 = 2;
/// `tsk_robot_output.phase`: error (reported by the driver or a controller fault); latched
/// until tsk_robot_recover.
pub const TSK_ROBOT_ERROR: i32 = 3;
/// `tsk_robot_output.phase`: recovered, holding the pose taken at recovery.
pub const TSK_ROBOT_RECOVERED: i32 = 4;

/// `tsk_robot_output.mode`: hold the pose latched at mode entry.
pub const TSK_ROBOT_MODE_HOLD: i32 = 0;
/// `tsk_robot_output.mode`: impedance to a target through the jerk-limited bridge.
pub const TSK_ROBOT_MODE_IMPEDANCE: i32 = 1;
/// `tsk_robot_output.mode`: hybrid force/position.
pub const TSK_ROBOT_MODE_HYBRID: i32 = 2;
/// `tsk_robot_output.mode`: playback of the loaded skill.
pub const TSK_ROBOT_MODE_SKILL: i32 = 3;
/// `tsk_robot_output.mode`: teleoperation follower.
pub const TSK_ROBOT_MODE_FOLLOW: i32 = 4;

/// One robot state sample, libfranka's `franka::RobotState` fields and layouts (copy them, no
/// conversion): `time` [s] (libfranka's Duration in ms / 1000), `q` [rad], `dq` [rad/s],
/// `tau_J` measured [N·m], `tau_J_d` last commanded [N·m] (the start-up seeds the rate limiter
/// from it), `O_T_EE` 4×4 column-major, `O_F_ext_hat_K` [N, N·m, base].
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_robot_state {
    pub time: f64,
    pub q: [f64; 7],
    pub dq: [f64; 7],
    pub tau_J: [f64; 7],
    pub tau_J_d: [f64; 7],
    pub O_T_EE: [f64; 16],
    pub O_F_ext_hat_K: [f64; 6],
}

/// Options of the loop core (fill with tsk_robot_options_default).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_robot_options {
    /// TSK_GRAVITY_ROBOT_ADDS or TSK_GRAVITY_IN_COMMAND.
    pub gravity: i32,
    /// Non-zero: control the frame `F_T_EE` (libfranka's flange → end-effector transform,
    /// 4×4 column-major) instead of the model's flange.
    pub use_F_T_EE: tsk_bool,
    pub F_T_EE: [f64; 16],
    /// A robot-clock gap longer than this is a stale state → compliant stop [s] (default 0.1).
    pub max_state_gap: f64,
    /// This many consecutive states whose time did not advance → compliant stop (default 20).
    pub max_repeated_states: u32,
    /// Non-zero: the null-space posture target is the posture at start / recovery.
    pub hold_posture: tsk_bool,
}

/// What one tsk_robot_step produced.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_robot_output {
    /// Torque to send [N·m] (without g(q) under TSK_GRAVITY_ROBOT_ADDS).
    pub tau: [f64; 7],
    /// TSK_ROBOT_IDLE … TSK_ROBOT_RECOVERED.
    pub phase: i32,
    /// TSK_ROBOT_MODE_*.
    pub mode: i32,
    /// 0 none, 1 requested, 2 non-finite state, 3 stale state, 4 contact limit, 5 controller
    /// fault, 6 robot error (reported by the driver).
    pub stop_reason: i32,
    /// The controller's TSK_CTRL_* status of this cycle, or -1 when it did not run (idle, or a
    /// repeated state that re-sent the last command).
    pub controller_status: i32,
    /// Measured controlled-frame position [m] and orientation w, x, y, z.
    pub position: [f64; 3],
    pub orientation: [f64; 4],
    /// The reference followed [m] and its orientation w, x, y, z.
    pub reference_position: [f64; 3],
    pub reference_orientation: [f64; 4],
    /// |p − p_ref| [m].
    pub tracking_error: f64,
    /// Skill progress s (1 at the demonstrated end), 0 outside skill playback.
    pub skill_time: f64,
    /// Ramp-down level (1 = full law, 0 = damping-only hold).
    pub ramp: f64,
    /// Safety-layer flags of this cycle (TSK_SAFETY_* bits of the controller).
    pub safety_flags: u32,
    /// Wall time of the step [ns].
    pub compute_ns: u64,
}

/// The loop core handle. Not thread-safe: one thread steps it and sends the commands.
/// Ownership: made by tsk_robot_new, released by tsk_robot_free; it copies the model.
pub struct tsk_robot {
    inner: RobotLoop,
    state: RobotState,
    out: LoopOutput,
}

fn state_from_c(s: &tsk_robot_state) -> RobotState {
    RobotState { time: s.time, q: s.q, dq: s.dq, tau_j: s.tau_J, tau_j_d: s.tau_J_d, o_t_ee: s.O_T_EE, o_f_ext_hat_k: s.O_F_ext_hat_K }
}

/// The built-in Franka Research 3 (franka_description FR3 inertials and joint limits, flange
/// `fr3_link8`, Franka Hand as end-effector payload, fingers closed). `*out` receives a new handle.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_new_fr3(out: *mut *mut tsk_model) -> tsk_status {
    guard(|| {
        try_out!(out).write(crate::model::new_model(teleskill_core::fr3::fr3()));
        Ok(())
    })
}

fn options_default() -> tsk_robot_options {
    let mut f = [0.0; 16];
    for i in 0..4 {
        f[5 * i] = 1.0;
    }
    tsk_robot_options { gravity: TSK_GRAVITY_ROBOT_ADDS, use_F_T_EE: 0, F_T_EE: f, max_state_gap: 0.1, max_repeated_states: 20, hold_posture: 1 }
}

/// Fills `out` with the defaults: the robot adds gravity, the flange is controlled, a 0.1 s
/// state gap or 20 repeated states are stale, the posture is held.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_options_default(out: *mut tsk_robot_options) -> tsk_status {
    guard(|| {
        try_out!(out).write(options_default());
        Ok(())
    })
}

impl_handle!(tsk_robot);

/// A loop core for the 7-DoF `model` (e.g. tsk_model_new_fr3 for an FR3, whose joint limits
/// then feed the safety layer and the null space). `config` NULL = the controller defaults for
/// `model` (tsk_controller_config_default); its gravity_compensation is replaced by
/// `options.gravity`. `options` NULL = tsk_robot_options_default. Construction builds and warms
/// everything; the step and the mode calls never allocate. Errors: TSK_ERR_CONFIG,
/// TSK_ERR_NOT_A_TRANSFORM (F_T_EE), TSK_ERR_SIZE_MISMATCH (not 7-DoF), TSK_ERR_INVALID_PARAMETER.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_new(
    model: *const tsk_model,
    config: *const tsk_controller_config,
    options: *const tsk_robot_options,
    out: *mut *mut tsk_robot,
) -> tsk_status {
    guard(|| {
        require!(model, out);
        let m = &try_ref!(model).inner;
        ensure!(m.nq() == 7, TSK_ERR_SIZE_MISMATCH);
        let controller = if config.is_null() { ControllerConfig::panda(m) } else { config_from_c(try_ref!(config))? };
        let opts = if options.is_null() { options_default() } else { *try_ref!(options) };
        let gravity = match opts.gravity {
            TSK_GRAVITY_ROBOT_ADDS => GravityConvention::RobotAddsGravity,
            TSK_GRAVITY_IN_COMMAND => GravityConvention::CommandIncludesGravity,
            g => return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("options.gravity: unknown value {g}")),
        };
        let cfg = LoopConfig {
            controller,
            gravity,
            frame: if opts.use_F_T_EE != 0 { ControlledFrame::FlangeToEe(opts.F_T_EE) } else { ControlledFrame::Flange },
            max_state_gap: opts.max_state_gap,
            max_repeated_states: opts.max_repeated_states,
            hold_posture: opts.hold_posture != 0,
            ..LoopConfig::franka(m)
        };
        let inner = RobotLoop::new(m, cfg).map_err(loop_error)?;
        let state = RobotState::at_rest(0.0, [0.0; 7]);
        try_out!(out).write(tsk_robot { inner, state, out: LoopOutput::default() }.into_raw());
        Ok(())
    })
}

/// Releases a loop core; NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_free(robot: *mut tsk_robot) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_robot_new).
    unsafe { tsk_robot::free(robot) }
}

/// Starts from `state` (idle only; else TSK_ERR_ROBOT_PHASE): seeds the torque-rate limiter
/// from `state.tau_J_d`, holds the current pose. Non-finite time/q/dq/tau_J_d:
/// TSK_ERR_INVALID_PARAMETER, nothing changed.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_start(robot: *mut tsk_robot, state: *const tsk_robot_state) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        r.inner.start(&state_from_c(try_ref!(state))).map_err(loop_error)
    })
}

/// After a compliant stop or an error: re-seeds from `state` as tsk_robot_start does, clears
/// the controller's latches and holds the current pose (phase TSK_ROBOT_RECOVERED).
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_recover(robot: *mut tsk_robot, state: *const tsk_robot_state) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        r.inner.recover(&state_from_c(try_ref!(state))).map_err(loop_error)
    })
}

/// Back to idle (the driver's control loop ended); the loaded skill is kept.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_shutdown(robot: *mut tsk_robot) -> tsk_status {
    guard(|| {
        try_mut!(robot).inner.shutdown();
        Ok(())
    })
}

/// One control cycle: `out->tau` is the torque to send. Allocation-free; the torque is always
/// finite, saturated and rate-limited (a non-finite or stale state gives a compliant stop, not
/// an error). `out` may not alias `state`.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_step(robot: *mut tsk_robot, state: *const tsk_robot_state, out: *mut tsk_robot_output) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        let s = try_ref!(state);
        let out = try_out!(out);
        r.state = state_from_c(s);
        let phase = r.inner.step(&r.state, &mut r.out);
        let o = &r.out;
        let q = o.control.orientation.quaternion();
        let qr = o.reference_orientation.quaternion();
        out.write(tsk_robot_output {
            tau: o.tau,
            phase: phase as i32,
            mode: o.mode as i32,
            stop_reason: o.stop_reason as i32,
            controller_status: o.controller_status.map_or(-1, |s| s as i32),
            position: o.control.position.into(),
            orientation: [q.w, q.i, q.j, q.k],
            reference_position: o.reference_position.into(),
            reference_orientation: [qr.w, qr.i, qr.j, qr.k],
            tracking_error: o.tracking_error,
            skill_time: o.skill_time,
            ramp: o.control.ramp,
            safety_flags: o.control.safety_flags,
            compute_ns: o.compute_ns,
        });
        Ok(())
    })
}

/// Changes the controller's stiffness online (`k`: 6 values, N/m ×3 then N·m/rad ×3, finite
/// and >= 0): the controller filters it (gain_filter_time), so the torque never steps; call it
/// every cycle with tsk_operator_gate_state's ramped stiffness for console commands.
/// Allocation-free. Errors: TSK_ERR_NULL_POINTER, TSK_ERR_NON_FINITE, TSK_ERR_INVALID_PARAMETER
/// (negative), nothing changed.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_set_stiffness(robot: *mut tsk_robot, k: *const f64) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        let k: [f64; 6] = try_finite!(k);
        r.inner.set_stiffness(k).map_err(loop_error)
    })
}

/// Hold the current measured pose (running or recovered; else TSK_ERR_ROBOT_PHASE).
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_set_hold(robot: *mut tsk_robot) -> tsk_status {
    guard(|| try_mut!(robot).inner.set_hold().map_err(loop_error))
}

/// Impedance to `position` (3 doubles, m, base) / `orientation` (4 doubles w x y z) through the
/// jerk-limited bridge. TSK_ERR_INVALID_PARAMETER for non-finite values or a non-unit quaternion.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_set_impedance_target(robot: *mut tsk_robot, position: *const f64, orientation: *const f64) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        r.inner.set_impedance_target(&try_array!(position), &try_array!(orientation)).map_err(loop_error)
    })
}

/// Hybrid force/position: the pose target (3 + 4 doubles) and the wrench the robot should
/// apply on the force axes (6 doubles, N and N·m, base).
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_set_hybrid(
    robot: *mut tsk_robot,
    position: *const f64,
    orientation: *const f64,
    desired_wrench: *const f64,
) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        r.inner.set_hybrid(&try_array!(position), &try_array!(orientation), &try_array!(desired_wrench)).map_err(loop_error)
    })
}

/// A teleoperation follower target (3 + 4 doubles) stamped `time` on the robot clock [s].
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_set_follow_target(robot: *mut tsk_robot, position: *const f64, orientation: *const f64, time: f64) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        r.inner.set_follow_target(&try_array!(position), &try_array!(orientation), time).map_err(loop_error)
    })
}

/// Loads a learned skill for playback (copies it; allocates: call before starting or between
/// cycles outside the real-time callback).
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_load_skill(robot: *mut tsk_robot, skill: *const tsk_skill) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        let s = try_ref!(skill);
        r.inner.load_skill(s.inner.model.clone()).map_err(loop_error)
    })
}

/// Plays the loaded skill from the current pose to the goal `goal_position` / `goal_orientation`
/// (3 + 4 doubles), or to the demonstrated goal when both are NULL. TSK_ERR_ROBOT_NO_SKILL
/// without a loaded skill. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_set_skill(robot: *mut tsk_robot, goal_position: *const f64, goal_orientation: *const f64) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        let goal: Option<([f64; 3], [f64; 4])> = match (goal_position.is_null(), goal_orientation.is_null()) {
            (true, true) => None,
            (false, false) => Some((try_array!(goal_position), try_array!(goal_orientation))),
            _ => return Err(tsk_status::TSK_ERR_NULL_POINTER),
        };
        r.inner.set_skill(goal.as_ref().map(|(p, o)| (p, o))).map_err(loop_error)
    })
}

/// Requests a compliant stop (the law ramps down to the damping-only hold).
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_request_stop(robot: *mut tsk_robot) -> tsk_status {
    guard(|| {
        try_mut!(robot).inner.request_stop();
        Ok(())
    })
}

/// The driver saw a robot error (e.g. a libfranka ControlException): phase TSK_ROBOT_ERROR.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_report_error(robot: *mut tsk_robot) -> tsk_status {
    guard(|| {
        try_mut!(robot).inner.report_error();
        Ok(())
    })
}

/// Pose of the controlled frame at `q` (7 doubles) as a 4×4 column-major matrix into `o_t_ee`
/// (16 doubles). Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_controlled_pose(robot: *mut tsk_robot, q: *const f64, o_t_ee: *mut f64) -> tsk_status {
    guard(|| {
        let r = try_mut!(robot);
        let q = try_array!(q);
        let out = try_out!(o_t_ee as *mut [f64; 16]);
        let (p, o) = r.inner.controlled_pose(&q).map_err(loop_error)?;
        let pose = teleskill_core::spatial::Pose::new(o.to_rotation_matrix().into_inner(), p);
        out.write(teleskill_robot::pose_to_column_major(&pose));
        Ok(())
    })
}

/// |p_model − p(O_T_EE)| at the last start / recovery [m] into `*out` (≈0 when the controlled
/// frame is the robot's end-effector frame; NaN when O_T_EE was not a transform).
#[no_mangle]
pub unsafe extern "C" fn tsk_robot_start_frame_mismatch(robot: *const tsk_robot, out: *mut f64) -> tsk_status {
    guard(|| {
        let r = try_ref!(robot);
        try_out!(out).write(r.inner.start_frame_mismatch());
        Ok(())
    })
}
