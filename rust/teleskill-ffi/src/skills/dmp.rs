//! `tsk_dmp`: the rollout of a skill's Cartesian DMP (skills crate `cartesian`).

use crate::boundary::{guard, AbiResult, Handle};
use crate::errors::{fail, skill_error};
use crate::tsk_status;
use super::skill::{pose_from, tsk_skill, vec3_or_zero};

impl_handle!(tsk_dmp);
use nalgebra::{Quaternion, Vector3, Vector6};
use teleskill_skills::cartesian::{CartesianDmp, CartesianInput, CartesianModel, CartesianOutput, DmpConfig, Status};

/// Rollout state of a skill's composite Cartesian DMP (one canonical system for position and
/// orientation). Thread safety: not thread-safe (one thread steps it; several rollouts of one
/// skill may run on several threads); every tsk_dmp_step* call allocates nothing. Ownership: made
/// by tsk_dmp_new or tsk_dmp_new_with_config, released by tsk_dmp_free. It does not own the
/// skill: pass the skill handle it was made from to every call that takes one (another handle,
/// even a copy of the same skill, gives TSK_ERR_WRONG_MODEL); that skill must outlive its use.
pub struct tsk_dmp {
    pub(crate) dmp: CartesianDmp,
    output: CartesianOutput,
    /// The tsk_skill::id of the skill it was made from.
    pub(crate) skill_id: u64,
}

/// `*status` of tsk_dmp_step and tsk_dmp_step_input: running (canonical time s < 1).
pub const TSK_DMP_RUNNING: i32 = 0;
/// `*status` of tsk_dmp_step and tsk_dmp_step_input: past the demonstrated duration (s ≥ 1);
/// stepping further keeps converging to the goal.
pub const TSK_DMP_FINISHED: i32 = 1;
/// `*status` of tsk_dmp_step and tsk_dmp_step_input: a non-finite input or state; nothing
/// advanced and the outputs were not written.
pub const TSK_DMP_NON_FINITE: i32 = -1;

pub(crate) fn dmp_status(s: Status) -> i32 {
    match s {
        Status::Working => TSK_DMP_RUNNING,
        Status::Finished => TSK_DMP_FINISHED,
        Status::NonFinite => TSK_DMP_NON_FINITE,
    }
}

/// A rollout and the skill passed with it, checked to belong together (allocation-free: a
/// mismatch is reported by its status alone).
unsafe fn dmp_with_skill<'a>(dmp: *mut tsk_dmp, skill: *const tsk_skill) -> AbiResult<(&'a mut tsk_dmp, &'a CartesianModel)> {
    require!(dmp, skill);
    let (h, s) = (try_mut!(dmp), try_ref!(skill));
    ensure!(h.skill_id == s.id, TSK_ERR_WRONG_MODEL);
    Ok((h, &s.inner.model))
}

/// Rollout settings (validated by tsk_dmp_new_with_config); start from tsk_dmp_config_default.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_dmp_config {
    /// Control period [s] (> 0; default 1e-3).
    pub dt: f64,
    /// Nominal duration τ [s] for a motion the size of the demonstration; 0 = the demo's; a
    /// negative value is TSK_ERR_SKILL_CONFIG (as in the CLI).
    pub duration: f64,
    /// Phase-stopping gain α_e [1/m²] (≥ 0; 0 = off): `τ ẋ = −α_x x/(1 + α_e ε²)` (eq. 4.8 with
    /// Ijspeert et al. 2013's coupling), ε = tsk_dmp_input.tracking_error.
    pub phase_stop_gain: f64,
    /// Temporal coupling gain γ [1/s] of `τ̇ = −γ(τ − τ_a) + τ̇_a` (eqs. 4.20–4.22; ≥ 0; 0 keeps τ fixed).
    pub temporal_coupling_gain: f64,
}

/// Writes the default rollout settings (1 kHz, the demo's duration, no phase stopping, no
/// temporal coupling: what tsk_dmp_new uses) into `*out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_config_default(out: *mut tsk_dmp_config) -> tsk_status {
    guard(|| {
        let d = DmpConfig::default();
        try_out!(out).write(tsk_dmp_config { dt: d.dt, duration: 0.0, phase_stop_gain: d.phase_stop_gain, temporal_coupling_gain: d.temporal_coupling_gain });
        Ok(())
    })
}

/// Converts and validates a rollout configuration.
pub(crate) unsafe fn dmp_config_from(c: *const tsk_dmp_config) -> Result<DmpConfig, tsk_status> {
    let c = *try_ref!(c);
    if ![c.dt, c.duration, c.phase_stop_gain, c.temporal_coupling_gain].iter().all(|v| v.is_finite()) {
        return Err(fail(tsk_status::TSK_ERR_NON_FINITE, "dmp config: non-finite value"));
    }
    let cfg = DmpConfig {
        dt: c.dt,
        duration: rollout_duration(c.duration)?,
        phase_stop_gain: c.phase_stop_gain,
        temporal_coupling_gain: c.temporal_coupling_gain,
    };
    cfg.validate().map_err(skill_error)?;
    Ok(cfg)
}

/// 0 = the demonstration's duration, a negative one is an error (the same rule as `--duration`).
fn rollout_duration(duration: f64) -> Result<Option<f64>, tsk_status> {
    if duration == 0.0 {
        Ok(None)
    } else if duration > 0.0 {
        Ok(Some(duration))
    } else {
        Err(fail(tsk_status::TSK_ERR_SKILL_CONFIG, format!("invalid config `duration`: must be > 0 (0 = the demo's), got {duration}")))
    }
}

unsafe fn new_dmp(skill: *const tsk_skill, cfg: &DmpConfig, start: *const f64, goal: *const f64, out: *mut *mut tsk_dmp) -> AbiResult {
    require!(skill, out);
    let (s, g): ([f64; 7], [f64; 7]) = (try_array!(start), try_array!(goal));
    let skill = try_ref!(skill);
    let model = &skill.inner.model;
    let mut dmp = CartesianDmp::new(model, cfg).map_err(skill_error)?;
    dmp.reset(model, &pose_from(&s), &Vector3::zeros(), &Vector3::zeros(), &pose_from(&g)).map_err(skill_error)?;
    let output = dmp.output();
    try_out!(out).write(tsk_dmp { dmp, output, skill_id: skill.id }.into_raw());
    Ok(())
}

/// A rollout at control period `dt` [s] (≤ the duration) and duration `duration` [s] (0: the
/// demonstration's; negative: TSK_ERR_SKILL_CONFIG),
/// starting at `start` and aimed at `goal` (7 doubles each: x, y, z, qw, qx, qy, qz; unit quaternions).
/// The rollout is bound to this `skill` handle (see tsk_dmp).
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_new(skill: *const tsk_skill, dt: f64, duration: f64, start: *const f64, goal: *const f64, out: *mut *mut tsk_dmp) -> tsk_status {
    guard(|| {
        ensure!(duration.is_finite(), TSK_ERR_NON_FINITE);
        let cfg = DmpConfig { dt, duration: rollout_duration(duration)?, ..DmpConfig::default() };
        // SAFETY: forwarded ABI contract.
        unsafe { new_dmp(skill, &cfg, start, goal, out) }
    })
}

/// A rollout with every setting of `config` (phase stopping, temporal coupling), starting at rest
/// at `start` and aimed at `goal` (7 doubles each: x, y, z, qw, qx, qy, qz; unit quaternions,
/// |‖q‖ − 1| ≤ 1e-6). An invalid setting gives TSK_ERR_SKILL_CONFIG naming the field.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_new_with_config(skill: *const tsk_skill, config: *const tsk_dmp_config, start: *const f64, goal: *const f64, out: *mut *mut tsk_dmp) -> tsk_status {
    guard(|| {
        // SAFETY: forwarded ABI contract.
        let cfg = unsafe { dmp_config_from(config) }?;
        // SAFETY: forwarded ABI contract.
        unsafe { new_dmp(skill, &cfg, start, goal, out) }
    })
}

/// Releases a rollout. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_free(dmp: *mut tsk_dmp) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_dmp_new*).
    unsafe { tsk_dmp::free(dmp) }
}

/// Restarts the rollout (phase 1, canonical time 0) at `start` aimed at `goal` (7 doubles each,
/// unit quaternions) with initial `velocity` [m/s] and `angular_velocity` [rad/s] (3 doubles each,
/// base frame; NULL = at rest) — a non-zero start velocity continues a previous primitive
/// (eqs. 5.12–5.13). The spatial scaling is recomputed for the new start/goal. On failure the
/// state is unchanged. `skill` must be the handle the rollout was made from (otherwise
/// TSK_ERR_WRONG_MODEL). Allocation-free on success (a rejected start or goal records its reason
/// for tsk_last_error_message, which allocates).
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_reset(
    dmp: *mut tsk_dmp,
    skill: *const tsk_skill,
    start: *const f64,
    velocity: *const f64,
    angular_velocity: *const f64,
    goal: *const f64,
) -> tsk_status {
    guard(|| {
        require!(dmp, skill);
        let (s, g) = (pose_from(&try_array!(start; 7)), pose_from(&try_array!(goal; 7)));
        // SAFETY: forwarded ABI contract (NULL or 3 doubles each).
        let (v, w) = unsafe { (vec3_or_zero(velocity)?, vec3_or_zero(angular_velocity)?) };
        // SAFETY: forwarded ABI contract (live handles).
        let (h, model) = unsafe { dmp_with_skill(dmp, skill) }?;
        h.dmp.reset(model, &s, &v, &w, &g).map_err(skill_error)?;
        h.output = h.dmp.output();
        Ok(())
    })
}

/// One step towards `goal` (7 doubles; may move every step, `goal_velocity` 3 doubles [m/s] or
/// NULL). `pose` (7 doubles) and `twist` (6 doubles: linear then angular, base frame) receive the
/// reference; they may share memory with `goal` / `goal_velocity` (e.g. `pose` == `goal` to feed
/// the reference back as the next goal): every input is read before an output is written.
/// `*status` TSK_DMP_RUNNING, TSK_DMP_FINISHED (past the demonstrated duration) or
/// TSK_DMP_NON_FINITE (non-finite input: state unchanged, `pose` and `twist` not written).
/// `skill` must be the handle the rollout was made from (otherwise TSK_ERR_WRONG_MODEL, nothing
/// written). Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_step(
    dmp: *mut tsk_dmp,
    skill: *const tsk_skill,
    goal: *const f64,
    goal_velocity: *const f64,
    pose: *mut f64,
    twist: *mut f64,
    status: *mut i32,
) -> tsk_status {
    guard(|| {
        require!(dmp, skill, goal, pose, twist, status);
        // Inputs are copied into locals first; the outputs are written at the end through raw
        // pointers (no Rust reference to caller memory is alive then), so they may alias inputs.
        let goal_pose = pose_from(&try_array!(goal; 7));
        // SAFETY: forwarded ABI contract (NULL or 3 doubles).
        let gv = unsafe { vec3_or_zero(goal_velocity) }?;
        // SAFETY: forwarded ABI contract (live handles).
        let (h, model) = unsafe { dmp_with_skill(dmp, skill) }?;
        let input = CartesianInput {
            goal_position: goal_pose.position,
            goal_velocity: gv,
            goal_orientation: goal_pose.orientation,
            tracking_error: 0.0,
            coupling: Vector6::zeros(),
        };
        let s = h.dmp.step(model, &input, &mut h.output);
        let o = output_from(&h.output);
        try_out!(status).write(dmp_status(s));
        if s != Status::NonFinite {
            try_out!(pose as *mut [f64; 7]).write(o.pose);
            try_out!(twist as *mut [f64; 6]).write(o.twist);
        }
        Ok(())
    })
}

/// Everything that may change every control cycle (the DMP's CartesianInput).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_dmp_input {
    /// Goal pose x, y, z [m], qw, qx, qy, qz (base frame). It may move every step; a new goal
    /// orientation is normalised and re-anchors the orientation error at the current pose (a
    /// quaternion of norm < 0.5 counts as non-finite input).
    pub goal: [f64; 7],
    /// Goal velocity ġ [m/s] (feed-forward of a moving goal; zero for a fixed goal).
    pub goal_velocity: [f64; 3],
    /// Tracking error ε [m] of the robot w.r.t. the last reference: slows the phase when the
    /// rollout was made with a phase-stopping gain α_e > 0.
    pub tracking_error: f64,
    /// Additive coupling on the forcing term (position x, y, z | orientation x, y, z), e.g. the
    /// human correction H(·) of eq. 5.10 (tsk_correction_eval); zero in autonomous mode (eq. 5.11).
    pub coupling: [f64; 6],
}

/// The reference a step produces.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct tsk_dmp_output {
    /// Reference pose x, y, z [m], qw, qx, qy, qz (unit), base frame.
    pub pose: [f64; 7],
    /// Reference twist: linear [m/s] then angular [rad/s], base frame.
    pub twist: [f64; 6],
    /// Reference linear acceleration [m/s²].
    pub acceleration: [f64; 3],
    /// Phase x ∈ (0, 1] (eq. 4.8).
    pub phase: f64,
    /// Normalised canonical time s = t/τ (1 at the demonstrated end).
    pub canonical_time: f64,
    /// Current temporal scale τ [s].
    pub tau: f64,
}

pub(crate) fn output_from(o: &CartesianOutput) -> tsk_dmp_output {
    let (p, v, a, q, w) = (o.position, o.velocity, o.acceleration, o.orientation, o.angular_velocity);
    tsk_dmp_output {
        pose: [p.x, p.y, p.z, q.w, q.i, q.j, q.k],
        twist: [v.x, v.y, v.z, w.x, w.y, w.z],
        acceleration: [a.x, a.y, a.z],
        phase: o.phase,
        canonical_time: o.canonical_time,
        tau: o.tau,
    }
}

/// One step with the full input (moving goal and its velocity, tracking error for phase stopping,
/// 6-D coupling term): position `τ²ë = −α_z(β_z e + τė) + S_p f(x) + H_p` on `e = g − p`
/// (eqs. 4.11–4.12, 5.10), orientation on `e_o = 2 log(q_g * q̄)` (eqs. 4.13–4.16), then temporal
/// coupling (eq. 4.20). `*output` receives the reference; `*status` TSK_DMP_RUNNING,
/// TSK_DMP_FINISHED (past the demonstrated duration) or TSK_DMP_NON_FINITE (non-finite input or
/// state: nothing advanced, `*output` not written). `skill` must be the handle the rollout was
/// made from (otherwise TSK_ERR_WRONG_MODEL, nothing written). `*input` is read before anything
/// is written. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_step_input(dmp: *mut tsk_dmp, skill: *const tsk_skill, input: *const tsk_dmp_input, output: *mut tsk_dmp_output, status: *mut i32) -> tsk_status {
    // SAFETY: forwarded ABI contract; a NULL angular velocity means a goal orientation at rest.
    unsafe { tsk_dmp_step_full_pose(dmp, skill, input, std::ptr::null(), output, status) }
}

/// tsk_dmp_step_input with a moving orientation goal: `goal_angular_velocity` (3 doubles
/// [rad/s], base frame, or NULL for zero) is the rate ω_g of `input->goal`'s quaternion, the
/// full-pose counterpart of `input->goal_velocity`. The transport's rotation r = 2 log(q_g q̄₀)
/// then moves with ṙ = J_l⁻¹(r) ω_g and the attractor's angular velocity is fed forward (the
/// moving-goal quaternion DMP of Ude et al. 2014 written on the logarithmic error as in Koutras &
/// Doulgeri 2020), so past the demonstrated end the reference turns with the goal at ω_g
/// without lag, as the position follows a goal moving at ġ. A component that is non-finite or
/// larger than 1e6 rad/s counts as non-finite input (TSK_DMP_NON_FINITE, nothing advanced).
/// Everything else as tsk_dmp_step_input. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_step_full_pose(
    dmp: *mut tsk_dmp,
    skill: *const tsk_skill,
    input: *const tsk_dmp_input,
    goal_angular_velocity: *const f64,
    output: *mut tsk_dmp_output,
    status: *mut i32,
) -> tsk_status {
    guard(|| {
        require!(dmp, skill, input, output, status);
        let i = *try_ref!(input); // copied before any output is written
        // SAFETY: forwarded ABI contract (NULL or 3 doubles).
        let w_g = unsafe { vec3_or_zero(goal_angular_velocity) }?;
        let g = &i.goal;
        let input = CartesianInput {
            goal_position: Vector3::new(g[0], g[1], g[2]),
            goal_velocity: Vector3::from(i.goal_velocity),
            goal_orientation: Quaternion::new(g[3], g[4], g[5], g[6]),
            tracking_error: i.tracking_error,
            coupling: Vector6::from(i.coupling),
        };
        // SAFETY: forwarded ABI contract (live handles).
        let (h, model) = unsafe { dmp_with_skill(dmp, skill) }?;
        let s = h.dmp.step_with_goal_rate(model, &input, &w_g, &mut h.output);
        let o = output_from(&h.output);
        try_out!(status).write(dmp_status(s));
        if s != Status::NonFinite {
            try_out!(output).write(o);
        }
        Ok(())
    })
}

/// Changes the nominal duration to `duration` [s] (> 0) online: the motion speeds up or slows
/// down from this step on, keeping phase, pose and velocity (τ and the temporal-coupling
/// attractor of eq. 4.21 scale by the ratio). Right after a reset it equals a rollout made with
/// that duration. A non-positive value gives TSK_ERR_SKILL_CONFIG, NaN TSK_ERR_NON_FINITE.
/// Allocation-free on success.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_set_duration(dmp: *mut tsk_dmp, duration: f64) -> tsk_status {
    guard(|| {
        require!(dmp);
        ensure!(duration.is_finite(), TSK_ERR_NON_FINITE);
        let h = try_mut!(dmp);
        h.dmp.set_duration(duration).map_err(skill_error)?;
        h.output.tau = h.dmp.tau();
        Ok(())
    })
}

/// The current reference without stepping: the last step's output (after a reset: the start
/// pose at rest, phase 1, canonical time 0, τ).
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_get_output(dmp: *const tsk_dmp, output: *mut tsk_dmp_output) -> tsk_status {
    guard(|| {
        require!(dmp, output);
        try_out!(output).write(output_from(&try_ref!(dmp).output));
        Ok(())
    })
}
