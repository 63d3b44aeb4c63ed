//! The bilateral force laws of thesis eqs 3.18–3.19 (control crate `teleop`).

use crate::boundary::guard;
use crate::tsk_status;
use teleskill_control::teleop::{follower_force, leader_feedback};
use super::inputs::*;

/// Follower command f_r = K_r·(s·x_m − x_r) − D_r·ẋ_r (thesis eq 3.18), per axis: `k_r`, `d_r`
/// diagonal gains, `scale` the workspace scale s, `x_m` leader and `x_r` follower coordinates,
/// `xdot_r` follower velocity (6 doubles each). `f_r` receives 6 doubles.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_follower_force(
    k_r: *const f64,
    d_r: *const f64,
    scale: f64,
    x_m: *const f64,
    x_r: *const f64,
    xdot_r: *const f64,
    f_r: *mut f64,
) -> tsk_status {
    guard(|| {
        ensure!(scale.is_finite(), TSK_ERR_NON_FINITE);
        // SAFETY: forwarded ABI contract (6 doubles each).
        let (k, d, xm, xr, vr) = unsafe { (vector6_in(k_r)?, vector6_in(d_r)?, vector6_in(x_m)?, vector6_in(x_r)?, vector6_in(xdot_r)?) };
        try_out!(f_r as *mut [f64; 6]).write(follower_force(&k, &d, scale, &xm, &xr, &vr).into());
        Ok(())
    })
}

/// Leader force feedback u_m = K_m·f_ext − D_m·ẋ_m (thesis eq 3.19, whose f_e is the force the
/// follower exerts on the environment, f_e = −f_ext): `k_m` scales `f_e`, here the wrench the
/// environment applies to the follower (what a wrist F/T sensor reads), expressed in the
/// device axes; `d_m` damps the leader velocity `xdot_m` (6 doubles each). With k_m ≥ 0 the
/// feedback is restoring: pressing down on a table pushes the stylus up. `u_m` receives 6 doubles.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_leader_feedback(k_m: *const f64, d_m: *const f64, f_e: *const f64, xdot_m: *const f64, u_m: *mut f64) -> tsk_status {
    guard(|| {
        // SAFETY: forwarded ABI contract (6 doubles each).
        let (k, d, f, v) = unsafe { (vector6_in(k_m)?, vector6_in(d_m)?, vector6_in(f_e)?, vector6_in(xdot_m)?) };
        try_out!(u_m as *mut [f64; 6]).write(leader_feedback(&k, &d, &f, &v).into());
        Ok(())
    })
}
