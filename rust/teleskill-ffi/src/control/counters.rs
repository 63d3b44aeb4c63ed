//! `tsk_controller_counters`: the controller's cumulative safety and loop-health counters.

use crate::boundary::guard;
use crate::tsk_status;
use super::controller::tsk_controller;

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
