//! Targets for the controller over the C ABI: the jerk-limited target bridge (low-rate targets →
//! 1 kHz reference), the bilateral teleoperation laws of thesis eqs 3.18–3.19, the leader →
//! robot mapping with scaling and clutch (§3.3.3) and SpaceMouse twist integration (eq 7.32).
//! Poses cross as position (3 doubles, x y z [m]) and unit quaternion (4 doubles, w x y z);
//! rotations as 3×3 column-major; 6-vectors linear then angular.

use crate::boundary::{fail_with, finite, guard, AbiResult, Handle, Out};
use crate::errors::config_fail;
use crate::tsk_status;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use teleskill_control::teleop::{follower_force, leader_feedback, SpaceMouseIntegrator, TeleopMapping};
use teleskill_control::Vector6;

/// A finite position (3 doubles).
pub(crate) unsafe fn position_in(p: *const f64) -> AbiResult<Vector3<f64>> {
    Ok(Vector3::from(try_finite!(p; 3)))
}

/// A finite, non-zero quaternion w, x, y, z (4 doubles), normalised.
pub(crate) unsafe fn quaternion_in(q: *const f64) -> AbiResult<UnitQuaternion<f64>> {
    let s: [f64; 4] = try_finite!(q);
    let quat = Quaternion::new(s[0], s[1], s[2], s[3]);
    ensure!(quat.norm() >= 1e-9, TSK_ERR_INVALID_PARAMETER);
    Ok(UnitQuaternion::from_quaternion(quat))
}

/// A finite 6-vector.
pub(crate) unsafe fn vector6_in(v: *const f64) -> AbiResult<Vector6> {
    Ok(Vector6::from(try_finite!(v; 6)))
}

/// A proper rotation (9 doubles, column-major, orthonormal with det +1 to 1e-6).
fn rotation_in(r: [f64; 9]) -> AbiResult<Matrix3<f64>> {
    let m = Matrix3::from_column_slice(&finite(r)?);
    if (m.transpose() * m - Matrix3::identity()).amax() > 1e-6 || (m.determinant() - 1.0).abs() > 1e-6 {
        return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, "rotation matrix is not orthonormal with determinant +1");
    }
    Ok(m)
}

/// Writes a pose to the caller's position (3 doubles) and orientation (4 doubles w x y z).
fn pose_out(p: &Vector3<f64>, q: &UnitQuaternion<f64>, position: Out<[f64; 3]>, orientation: Out<[f64; 4]>) {
    position.write((*p).into());
    orientation.write([q.w, q.i, q.j, q.k]);
}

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

/// Leader-base → robot-base mapping with position and orientation scaling and a clutch
/// (thesis §3.3.3): while engaged the target is T₀ + s_p·R·(p_L − p_L0) and
/// (R·q_L·q_L0⁻¹·Rᵀ)^(s_o)·q_T0; disengaging freezes it; engaging again re-indexes, so
/// re-gripping never moves the robot. Not thread-safe; updates allocate nothing. Ownership:
/// `tsk_teleop_mapping_new`, released by `tsk_teleop_mapping_free`.
pub struct tsk_teleop_mapping {
    inner: TeleopMapping,
}

impl_handle!(tsk_bridge, tsk_teleop_mapping, tsk_spacemouse);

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
