//! `tsk_operator_gate`: the controller side of the operator console's commands
//! (`teleskill_robot::operator`) for a C / C++ robot loop. The loop decodes
//! `teleskill.operator_command_t` with its own LCM stack (lcm-gen's C/C++ types, installed with
//! the CMake package), hands seq, kind and value to tsk_operator_gate_apply between cycles,
//! calls tsk_operator_gate_ramp every cycle (allocation-free), applies the acting stiffness
//! (tsk_robot_set_stiffness) and publishes `operator_status_t` from tsk_operator_gate_state.

use crate::boundary::{fail_with, guard, Handle};
use crate::tsk_status;
use teleskill_lcm::OperatorCommand;
use teleskill_robot::operator::{OperatorAction, OperatorBounds, OperatorGate, OperatorMode};

/// `operator_command_t.kind` values (the same numbers as the LCM type's KIND_* constants,
/// checked in mirrors.rs).
pub const TSK_OPERATOR_STIFFNESS: i32 = 1;
pub const TSK_OPERATOR_FORCE_SCALE: i32 = 2;
pub const TSK_OPERATOR_MODE: i32 = 3;
pub const TSK_OPERATOR_RECORD: i32 = 4;
pub const TSK_OPERATOR_STOP: i32 = 5;

/// Operating modes (`operator_command_t.MODE_*`, thesis §7.4.2).
pub const TSK_OPERATOR_MODE_TELEOPERATION: i32 = 0;
pub const TSK_OPERATOR_MODE_AUTONOMOUS: i32 = 1;
pub const TSK_OPERATOR_MODE_COLLABORATION: i32 = 2;

/// What an accepted command asks of the driver (tsk_operator_gate_apply's `action`).
pub const TSK_OPERATOR_ACTION_SET_POINT: i32 = 0;
pub const TSK_OPERATOR_ACTION_MODE: i32 = 1;
pub const TSK_OPERATOR_ACTION_RECORD_START: i32 = 2;
pub const TSK_OPERATOR_ACTION_RECORD_STOP: i32 = 3;
pub const TSK_OPERATOR_ACTION_STOP: i32 = 4;

/// What an operator may set and how fast the set-points move.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_operator_bounds {
    /// Translational stiffness a command may set: low, high [N/m].
    pub stiffness: [f64; 2],
    /// Force-feedback scale a command may set: low, high [-].
    pub force_scale: [f64; 2],
    /// Fastest change of the acting stiffness [N/m per s].
    pub stiffness_rate: f64,
    /// Fastest change of the acting force-feedback scale [1/s].
    pub force_scale_rate: f64,
    /// Shortest time between two accepted set-point commands [s].
    pub min_interval: f64,
}

/// The gate's set-points and its last answer.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_operator_state {
    /// Acting (ramped) translational stiffness, xyz [N/m].
    pub stiffness: [f64; 3],
    /// Its set-point, xyz [N/m].
    pub stiffness_target: [f64; 3],
    /// Acting (ramped) force-feedback scale [-].
    pub force_scale: f64,
    /// TSK_OPERATOR_MODE_*.
    pub mode: i32,
    /// 1 while recording.
    pub recording: i32,
    /// 1 after a compliant stop (latched).
    pub stopped: i32,
    /// seq of the last command, -1 before any.
    pub last_seq: i64,
    /// 1 when the last command was accepted.
    pub last_accepted: i32,
}

mirror_fields!(OperatorBounds <=> tsk_operator_bounds { stiffness, force_scale, stiffness_rate, force_scale_rate, min_interval });

/// Fills `out` with the defaults: 100–3000 N/m, scale 0–1, 3000 N/m per s, 2 per s, 50 ms.
#[no_mangle]
pub unsafe extern "C" fn tsk_operator_bounds_default(out: *mut tsk_operator_bounds) -> tsk_status {
    guard(|| {
        try_out!(out).write(tsk_operator_bounds::from(&OperatorBounds::default()));
        Ok(())
    })
}

/// Validates operator commands against its bounds and ramps the set-points they change.
/// Ownership: tsk_operator_gate_new, then tsk_operator_gate_free. Not thread-safe.
pub struct tsk_operator_gate {
    inner: OperatorGate,
}

impl_handle!(tsk_operator_gate);

/// A gate acting on `stiffness` (3 values, N/m) and `force_scale` now, in `mode`
/// (TSK_OPERATOR_MODE_*). `bounds` NULL = tsk_operator_bounds_default. Errors:
/// TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_PARAMETER (bounds not finite / not ordered, a
/// negative or non-finite start, an unknown mode).
#[no_mangle]
pub unsafe extern "C" fn tsk_operator_gate_new(bounds: *const tsk_operator_bounds, stiffness: *const f64, force_scale: f64, mode: i32, out: *mut *mut tsk_operator_gate) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let b = if bounds.is_null() { OperatorBounds::default() } else { OperatorBounds::from(try_ref!(bounds)) };
        let k: [f64; 3] = try_array!(stiffness);
        let Some(m) = OperatorMode::from_value(mode as f64) else {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("mode {mode}: use TSK_OPERATOR_MODE_TELEOPERATION, _AUTONOMOUS or _COLLABORATION"));
        };
        let inner = OperatorGate::new(b, k, force_scale, m).or_else(|e| fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, e))?;
        out.write(tsk_operator_gate { inner }.into_raw());
        Ok(())
    })
}

/// Releases a gate; NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_operator_gate_free(gate: *mut tsk_operator_gate) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_operator_gate_new).
    unsafe { tsk_operator_gate::free(gate) }
}

/// Checks one command (`seq`, `kind` TSK_OPERATOR_*, `value` as in operator_command_t)
/// received at `now` [s, any monotonic clock] and takes it when valid: TSK_OK and `*action`
/// (TSK_OPERATOR_ACTION_*; may be NULL) say what the driver does besides the ramped
/// set-points (switch its task, start / stop a recording, tsk_robot_request_stop). A refused
/// command changes nothing but the last answer: TSK_ERR_OPERATOR_REFUSED, the reason in
/// tsk_last_error_message (out of bounds, not finite, unknown kind or mode, not newer than the
/// last accepted seq, too soon after the last accepted one, after a compliant stop). A stop is
/// accepted whatever its seq and time. Call it between
/// cycles: a refusal's reason allocates.
#[no_mangle]
pub unsafe extern "C" fn tsk_operator_gate_apply(gate: *mut tsk_operator_gate, seq: i64, kind: i32, value: f64, now: f64, action: *mut i32) -> tsk_status {
    guard(|| {
        let g = try_mut!(gate);
        let kind = i8::try_from(kind).unwrap_or(i8::MIN);
        let cmd = OperatorCommand { seq, kind, value, ..Default::default() };
        let a = g.inner.apply(&cmd, now).or_else(|reason| fail_with(tsk_status::TSK_ERR_OPERATOR_REFUSED, reason))?;
        let code = match a {
            OperatorAction::SetPoint => TSK_OPERATOR_ACTION_SET_POINT,
            OperatorAction::Mode(_) => TSK_OPERATOR_ACTION_MODE,
            OperatorAction::Record(true) => TSK_OPERATOR_ACTION_RECORD_START,
            OperatorAction::Record(false) => TSK_OPERATOR_ACTION_RECORD_STOP,
            OperatorAction::Stop => TSK_OPERATOR_ACTION_STOP,
        };
        if let Some(o) = opt_out!(action) {
            o.write(code);
        }
        Ok(())
    })
}

/// Moves the acting set-points towards their targets by one `dt` [s] of the bounded rates.
/// Allocation-free (the 1 kHz path); a non-finite or non-positive `dt` moves nothing.
#[no_mangle]
pub unsafe extern "C" fn tsk_operator_gate_ramp(gate: *mut tsk_operator_gate, dt: f64) -> tsk_status {
    guard(|| {
        try_mut!(gate).inner.ramp(dt);
        Ok(())
    })
}

/// Writes the set-points and the last answer to `*out`. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_operator_gate_state(gate: *const tsk_operator_gate, out: *mut tsk_operator_state) -> tsk_status {
    guard(|| {
        let g = &try_ref!(gate).inner;
        let (last_seq, accepted, _) = g.last();
        try_out!(out).write(tsk_operator_state {
            stiffness: g.stiffness(),
            stiffness_target: g.stiffness_target(),
            force_scale: g.force_scale(),
            mode: g.mode() as i32,
            recording: g.recording() as i32,
            stopped: g.stopped() as i32,
            last_seq,
            last_accepted: accepted as i32,
        });
        Ok(())
    })
}
