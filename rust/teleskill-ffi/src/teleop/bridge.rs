//! `tsk_bridge`: the jerk-limited target bridge (control crate `bridge`).

use crate::boundary::{guard, Handle};
use crate::errors::config_fail;
use crate::tsk_status;
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use super::inputs::*;

impl_handle!(tsk_bridge);

/// Limits of the target bridge; index 0 is translation, 1 rotation.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_bridge_config {
    /// Position-loop gain k [1/s].
    pub gain: [f64; 2],
    /// Velocity-loop gain k_v [1/s].
    pub velocity_gain: [f64; 2],
    /// Speed limits [m/s, rad/s].
    pub max_velocity: [f64; 2],
    /// Acceleration limits [m/s², rad/s²].
    pub max_acceleration: [f64; 2],
    /// Jerk limits [m/s³, rad/s³].
    pub max_jerk: [f64; 2],
    /// Input watchdog [s]: with no target for this long the reference brakes to rest (> 0;
    /// INFINITY, the default, disables it; 0.5 s suits a streaming 10 Hz source).
    pub input_timeout: f64,
}

/// One 1 kHz reference sample of the bridge: the controller's target pose, twist and acceleration.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_reference {
    /// Reference position [m, base].
    pub position: [f64; 3],
    /// w, x, y, z.
    pub orientation: [f64; 4],
    /// [m/s, rad/s] and [m/s², rad/s²], base frame.
    pub velocity: [f64; 6],
    /// Reference acceleration, linear then angular [m/s², rad/s²].
    pub acceleration: [f64; 6],
}

mirror_fields!(BridgeConfig <=> tsk_bridge_config { gain, velocity_gain, max_velocity, max_acceleration, max_jerk, input_timeout });

/// The defaults: 0.5 m/s, 2 m/s², 40 m/s³ and 1 rad/s, 4 rad/s², 80 rad/s³.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_config_default(out: *mut tsk_bridge_config) -> tsk_status {
    guard(|| {
        try_out!(out).write((&BridgeConfig::default()).into());
        Ok(())
    })
}

/// Jerk-limited bridge from targets arriving at any rate (5–30 Hz teleoperation, a policy,
/// 10 cm steps) to a continuous 1 kHz reference with bounded velocity, acceleration and jerk.
/// Not thread-safe; `tsk_bridge_set_target` and `tsk_bridge_step` allocate nothing.
/// Ownership: `tsk_bridge_new`, released by `tsk_bridge_free`.
pub struct tsk_bridge {
    inner: TargetBridge,
}

/// A bridge at rest at the pose (`position`, `orientation`), normally the robot's current pose.
/// A limit ≤ 0 or non-finite gives TSK_ERR_CONFIG.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_new(config: *const tsk_bridge_config, position: *const f64, orientation: *const f64, out: *mut *mut tsk_bridge) -> tsk_status {
    guard(|| {
        require!(config, out);
        // SAFETY: forwarded ABI contract (3 and 4 doubles).
        let (p, q) = unsafe { (position_in(position)?, quaternion_in(orientation)?) };
        let cfg = BridgeConfig::from(try_ref!(config));
        let b = TargetBridge::new(cfg, p, q).map_err(config_fail)?;
        try_out!(out).write(tsk_bridge { inner: b }.into_raw());
        Ok(())
    })
}

/// Releases a bridge. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_free(bridge: *mut tsk_bridge) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_bridge_new).
    unsafe { tsk_bridge::free(bridge) }
}

/// A new target pose. A non-finite one is refused with TSK_ERR_NON_FINITE (and counted, see
/// tsk_bridge_rejected): the bridge keeps heading for the previous target.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_set_target(bridge: *mut tsk_bridge, position: *const f64, orientation: *const f64) -> tsk_status {
    guard(|| {
        require!(bridge, position, orientation);
        let b = &mut try_mut!(bridge).inner;
        // SAFETY: forwarded ABI contract (3 and 4 doubles).
        let pq = unsafe { position_in(position).and_then(|p| Ok((p, quaternion_in(orientation)?))) };
        let (p, q) = pq.inspect_err(|_| b.rejected += 1)?;
        b.set_target(p, q);
        Ok(())
    })
}

/// Advances the reference by `dt` [s] (> 0, finite) and writes it to `out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_step(bridge: *mut tsk_bridge, dt: f64, out: *mut tsk_reference) -> tsk_status {
    guard(|| {
        require!(bridge, out);
        ensure!(dt.is_finite(), TSK_ERR_NON_FINITE);
        ensure!(dt > 0.0, TSK_ERR_INVALID_PARAMETER);
        let r = try_mut!(bridge).inner.step(dt);
        let q = r.orientation.quaternion();
        try_out!(out).write(tsk_reference {
            position: r.position.into(),
            orientation: [q.w, q.i, q.j, q.k],
            velocity: r.velocity.into(),
            acceleration: r.acceleration.into(),
        });
        Ok(())
    })
}

/// Number of targets refused as non-finite since the bridge was made.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_rejected(bridge: *const tsk_bridge, count: *mut u64) -> tsk_status {
    guard(|| {
        require!(bridge, count);
        try_out!(count).write(try_ref!(bridge).inner.rejected);
        Ok(())
    })
}
