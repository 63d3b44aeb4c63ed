//! `tsk_teleop_mapping`: leader → robot mapping with scaling and clutch (control crate `teleop`).

use crate::boundary::{guard, Handle};
use crate::tsk_status;
use teleskill_control::teleop::TeleopMapping;
use super::inputs::*;

/// Leader-base → robot-base mapping with position and orientation scaling and a clutch
/// (thesis §3.3.3): while engaged the target is T₀ + s_p·R·(p_L − p_L0) and
/// (R·q_L·q_L0⁻¹·Rᵀ)^(s_o)·q_T0; disengaging freezes it; engaging again re-indexes, so
/// re-gripping never moves the robot. Not thread-safe; updates allocate nothing. Ownership:
/// `tsk_teleop_mapping_new`, released by `tsk_teleop_mapping_free`.
pub struct tsk_teleop_mapping {
    inner: TeleopMapping,
}

impl_handle!(tsk_teleop_mapping);

impl tsk_teleop_mapping {
    pub(crate) fn inner(&self) -> &TeleopMapping {
        &self.inner
    }
}

/// A disengaged mapping holding the robot pose (`robot_position`, `robot_orientation`):
/// `base_rotation` is the leader base in the robot base (9 doubles, column-major), scales are
/// finite (s_p > 0; s_o in [0, 1] is the usual range, any finite value is accepted).
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_mapping_new(
    base_rotation: *const f64,
    position_scale: f64,
    orientation_scale: f64,
    robot_position: *const f64,
    robot_orientation: *const f64,
    out: *mut *mut tsk_teleop_mapping,
) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let r = rotation_in(try_array!(base_rotation))?;
        // SAFETY: forwarded ABI contract (3 and 4 doubles).
        let (p, q) = unsafe { (position_in(robot_position)?, quaternion_in(robot_orientation)?) };
        ensure!(position_scale.is_finite() && orientation_scale.is_finite(), TSK_ERR_NON_FINITE);
        ensure!(position_scale > 0.0, TSK_ERR_INVALID_PARAMETER);
        out.write(tsk_teleop_mapping { inner: TeleopMapping::new(r, position_scale, orientation_scale, p, q) }.into_raw());
        Ok(())
    })
}

/// Releases a mapping. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_mapping_free(mapping: *mut tsk_teleop_mapping) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_teleop_mapping_new).
    unsafe { tsk_teleop_mapping::free(mapping) }
}

/// One leader sample (pose in the leader base) with the clutch state (non-zero = engaged);
/// writes the robot target.
/// A non-finite sample is refused (TSK_ERR_NON_FINITE): the mapping state and outputs are unchanged.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_mapping_update(
    mapping: *mut tsk_teleop_mapping,
    leader_position: *const f64,
    leader_orientation: *const f64,
    clutch_engaged: crate::tsk_bool,
    target_position: *mut f64,
    target_orientation: *mut f64,
) -> tsk_status {
    guard(|| {
        require!(mapping, target_position, target_orientation);
        // SAFETY: forwarded ABI contract (3 and 4 doubles), copied before the outputs are written.
        let (p, q) = unsafe { (position_in(leader_position)?, quaternion_in(leader_orientation)?) };
        let (tp, tq) = try_mut!(mapping).inner.update(&p, &q, clutch_engaged != 0);
        pose_out(&tp, &tq, try_out!(target_position as *mut [f64; 3]), try_out!(target_orientation as *mut [f64; 4]));
        Ok(())
    })
}

/// Whether the clutch was engaged at the last update.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_mapping_engaged(mapping: *const tsk_teleop_mapping, engaged: *mut bool) -> tsk_status {
    guard(|| {
        require!(mapping, engaged);
        try_out!(engaged).write(try_ref!(mapping).inner.engaged());
        Ok(())
    })
}
