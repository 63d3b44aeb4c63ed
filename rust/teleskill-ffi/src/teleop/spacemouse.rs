//! `tsk_spacemouse`: SpaceMouse twist integration (control crate `teleop`).

use crate::boundary::{fail_with, guard, Handle};
use crate::tsk_status;
use nalgebra::{UnitQuaternion, Vector3};
use teleskill_control::teleop::SpaceMouseIntegrator;
use teleskill_control::Vector6;
use super::inputs::*;

impl_handle!(tsk_spacemouse);

/// SpaceMouse settings: dead-band on each normalised axis, scales from normalised readings to
/// m/s and rad/s, and the device frame in the robot base (3×3 column-major).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_spacemouse_config {
    /// Dead-band on each normalised axis reading [-].
    pub dead_band: f64,
    /// Speed at full deflection [m/s].
    pub linear_scale: f64,
    /// Angular speed at full deflection [rad/s].
    pub angular_scale: f64,
    /// Rotation of the device frame in the robot base, 3×3 column-major.
    pub device_rotation: [f64; 9],
}

/// Defaults: dead-band 0.05, 0.1 m/s and 0.5 rad/s at full deflection, device axes = robot axes.
#[no_mangle]
pub unsafe extern "C" fn tsk_spacemouse_config_default(out: *mut tsk_spacemouse_config) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let d = SpaceMouseIntegrator::new(Vector3::zeros(), UnitQuaternion::identity());
        let mut rot = [0.0; 9];
        rot.copy_from_slice(d.device_rotation.as_slice());
        out.write(tsk_spacemouse_config { dead_band: d.dead_band, linear_scale: d.linear_scale, angular_scale: d.angular_scale, device_rotation: rot });
        Ok(())
    })
}

/// SpaceMouse twist → target pose integration (thesis eq 7.32) with a continuous dead-band
/// x ↦ sign(x)·max(|x| − b, 0). Not thread-safe; updates allocate nothing. Ownership:
/// `tsk_spacemouse_new`, released by `tsk_spacemouse_free`.
pub struct tsk_spacemouse {
    inner: SpaceMouseIntegrator,
}

/// An integrator starting at the target pose (`position`, `orientation`). Negative or non-finite
/// scales or dead-band give TSK_ERR_CONFIG.
#[no_mangle]
pub unsafe extern "C" fn tsk_spacemouse_new(config: *const tsk_spacemouse_config, position: *const f64, orientation: *const f64, out: *mut *mut tsk_spacemouse) -> tsk_status {
    guard(|| {
        require!(config, out);
        let c = try_ref!(config);
        if [c.dead_band, c.linear_scale, c.angular_scale].iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return fail_with(tsk_status::TSK_ERR_CONFIG, "spacemouse config: dead_band and scales must be finite and ≥ 0");
        }
        let r = rotation_in(c.device_rotation)?;
        // SAFETY: forwarded ABI contract (3 and 4 doubles).
        let (p, q) = unsafe { (position_in(position)?, quaternion_in(orientation)?) };
        let mut s = SpaceMouseIntegrator::new(p, q);
        s.dead_band = c.dead_band;
        s.linear_scale = c.linear_scale;
        s.angular_scale = c.angular_scale;
        s.device_rotation = r;
        try_out!(out).write(tsk_spacemouse { inner: s }.into_raw());
        Ok(())
    })
}

/// Releases an integrator. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_spacemouse_free(mouse: *mut tsk_spacemouse) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_spacemouse_new).
    unsafe { tsk_spacemouse::free(mouse) }
}

/// Integrates one reading `twist` (6 normalised axes, linear then angular; a non-finite axis
/// reads as 0, like a dropped event) over `dt` [s] (finite, ≥ 0) and writes the target pose.
#[no_mangle]
pub unsafe extern "C" fn tsk_spacemouse_update(mouse: *mut tsk_spacemouse, twist: *const f64, dt: f64, position: *mut f64, orientation: *mut f64) -> tsk_status {
    guard(|| {
        require!(mouse, position, orientation);
        ensure!(dt.is_finite(), TSK_ERR_NON_FINITE);
        ensure!(dt >= 0.0, TSK_ERR_INVALID_PARAMETER);
        let t = Vector6::from(try_array!(twist; 6));
        let (p, q) = try_mut!(mouse).inner.update(&t, dt);
        pose_out(&p, &q, try_out!(position as *mut [f64; 3]), try_out!(orientation as *mut [f64; 4]));
        Ok(())
    })
}
