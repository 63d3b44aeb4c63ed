//! The 3-axis feedback law, twist and wrench mapping, and 4×4 pose ↔ position + quaternion
//! (control crate `teleop`).

use super::inputs::{position_in, quaternion_in, vector3_in, vector6_in};
use super::mapping::tsk_teleop_mapping;
use crate::boundary::{fail_with, guard};
use crate::tsk_status;
use nalgebra::Vector6;
use teleskill_control::teleop::{leader_feedback, pose_from_wxyz, pose_to_wxyz};

/// Leader force feedback for a 3-axis device (Touch / Touch X): u_m = K_m·f_ext − D_m·ẋ_m
/// (thesis eq 3.19 with f_e = −f_ext; restoring), 3 doubles each: `k_m`, `d_m` diagonal gains,
/// `f_ext` the force of the environment on the follower in device axes, `xdot_m` the stylus
/// velocity. `u_m` receives 3 doubles.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_leader_feedback3(k_m: *const f64, d_m: *const f64, f_ext: *const f64, xdot_m: *const f64, u_m: *mut f64) -> tsk_status {
    guard(|| {
        // SAFETY: forwarded ABI contract (3 doubles each).
        let (k, d, f, v) = unsafe { (vector3_in(k_m)?, vector3_in(d_m)?, vector3_in(f_ext)?, vector3_in(xdot_m)?) };
        try_out!(u_m as *mut [f64; 3]).write(leader_feedback(&k, &d, &f, &v).into());
        Ok(())
    })
}

/// Leader twist (6 doubles, leader base, linear then angular) → robot target twist (robot
/// base): (s_p·R·v, s_o·R·ω); zero while the clutch is released.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_mapping_twist(mapping: *const tsk_teleop_mapping, leader_twist: *const f64, robot_twist: *mut f64) -> tsk_status {
    guard(|| {
        let m = try_ref!(mapping);
        // SAFETY: forwarded ABI contract (6 doubles).
        let t = unsafe { vector6_in(leader_twist) }?;
        let out = try_out!(robot_twist as *mut [f64; 6]);
        out.write(m.inner().twist_to_robot(&t).into());
        Ok(())
    })
}

/// A robot-base wrench (6 doubles, e.g. the environment on the follower) → the same wrench in
/// the leader base axes (Rᵀ·f, Rᵀ·m), for the feedback law.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_mapping_wrench_to_device(mapping: *const tsk_teleop_mapping, wrench_robot: *const f64, wrench_device: *mut f64) -> tsk_status {
    guard(|| {
        let m = try_ref!(mapping);
        // SAFETY: forwarded ABI contract (6 doubles).
        let w: Vector6<f64> = unsafe { vector6_in(wrench_robot) }?;
        let out = try_out!(wrench_device as *mut [f64; 6]);
        out.write(m.inner().wrench_to_device(&w).into());
        Ok(())
    })
}

/// Position (3 doubles) and unit quaternion (4 doubles, w x y z, w ≥ 0) of a 4×4 homogeneous
/// pose given as 16 doubles column-major (libfranka `O_T_EE`, OpenHaptics
/// `HD_CURRENT_TRANSFORM`). TSK_ERR_NOT_A_TRANSFORM unless the last row is 0 0 0 1 and the
/// rotation block is orthonormal with determinant +1 (to 1e-6).
#[no_mangle]
pub unsafe extern "C" fn tsk_pose_to_wxyz(transform: *const f64, position: *mut f64, orientation: *mut f64) -> tsk_status {
    guard(|| {
        let t: [f64; 16] = try_finite!(transform);
        require!(position, orientation);
        let Some((p, q)) = pose_to_wxyz(&t) else {
            return fail_with(tsk_status::TSK_ERR_NOT_A_TRANSFORM, "pose: not a rigid transform (last row 0 0 0 1, rotation orthonormal with det +1)");
        };
        try_out!(position as *mut [f64; 3]).write(p.into());
        try_out!(orientation as *mut [f64; 4]).write(q);
        Ok(())
    })
}

/// The 4×4 homogeneous pose (16 doubles, column-major) of `position` (3) and `orientation`
/// (4, w x y z, non-zero; normalised here).
#[no_mangle]
pub unsafe extern "C" fn tsk_pose_from_wxyz(position: *const f64, orientation: *const f64, transform: *mut f64) -> tsk_status {
    guard(|| {
        // SAFETY: forwarded ABI contract (3 and 4 doubles).
        let (p, q) = unsafe { (position_in(position)?, quaternion_in(orientation)?) };
        try_out!(transform as *mut [f64; 16]).write(pose_from_wxyz(&p, &q));
        Ok(())
    })
}
