//! Targets for the controller over the C ABI: the jerk-limited target bridge (low-rate targets →
//! 1 kHz reference), the bilateral teleoperation laws of thesis eqs 3.18–3.19, the leader →
//! robot mapping with scaling and clutch (§3.3.3) and SpaceMouse twist integration (eq 7.32).
//! Poses cross as position (3 doubles, x y z [m]) and unit quaternion (4 doubles, w x y z);
//! rotations as 3×3 column-major; 6-vectors linear then angular.

use crate::{f64_slice, f64_slice_mut, finite_array, guard, set_last_error, tsk_status};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use teleskill_control::teleop::{follower_force, leader_feedback, SpaceMouseIntegrator, TeleopMapping};
use teleskill_control::Vector6;

/// Reads a position (3 doubles, finite).
pub(crate) unsafe fn position_in(p: *const f64) -> Result<Vector3<f64>, tsk_status> {
    Ok(Vector3::from(unsafe { finite_array::<3>(p, 3) }?))
}

/// Reads a quaternion (4 doubles w, x, y, z, finite, non-zero; normalised here).
pub(crate) unsafe fn quaternion_in(q: *const f64) -> Result<UnitQuaternion<f64>, tsk_status> {
    let s = unsafe { finite_array::<4>(q, 4) }?;
    let quat = Quaternion::new(s[0], s[1], s[2], s[3]);
    if quat.norm() < 1e-9 {
        return Err(tsk_status::TSK_ERR_INVALID_PARAMETER);
    }
    Ok(UnitQuaternion::from_quaternion(quat))
}

pub(crate) unsafe fn vector6_in(v: *const f64) -> Result<Vector6, tsk_status> {
    Ok(Vector6::from(unsafe { finite_array::<6>(v, 6) }?))
}

/// Reads a rotation (9 doubles, column-major, orthonormal with determinant +1 to 1e-6).
unsafe fn rotation_in(r: *const f64) -> Result<Matrix3<f64>, tsk_status> {
    let m = Matrix3::from_column_slice(&unsafe { finite_array::<9>(r, 9) }?);
    if (m.transpose() * m - Matrix3::identity()).amax() > 1e-6 || (m.determinant() - 1.0).abs() > 1e-6 {
        set_last_error("rotation matrix is not orthonormal with determinant +1".into());
        return Err(tsk_status::TSK_ERR_INVALID_PARAMETER);
    }
    Ok(m)
}

/// Writes a pose to two caller buffers one after the other (they may overlap the inputs,
/// which were read before; no two mutable slices are alive at once).
unsafe fn pose_out(p: &Vector3<f64>, q: &UnitQuaternion<f64>, position: *mut f64, orientation: *mut f64) -> Result<(), tsk_status> {
    if position.is_null() || orientation.is_null() {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    let wxyz = [q.w, q.i, q.j, q.k];
    // SAFETY: the caller guarantees 3 and 4 writable doubles; the sources are locals.
    unsafe {
        std::ptr::copy_nonoverlapping(p.as_ptr(), position, 3);
        std::ptr::copy_nonoverlapping(wxyz.as_ptr(), orientation, 4);
    }
    Ok(())
}

macro_rules! tri {
    ($e:expr) => {
        match $e {
            Ok(v) => v,
            Err(s) => return s,
        }
    };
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

/// The defaults: 0.5 m/s, 2 m/s², 40 m/s³ and 1 rad/s, 4 rad/s², 80 rad/s³.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_config_default(out: *mut tsk_bridge_config) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let d = BridgeConfig::default();
        unsafe {
            *out = tsk_bridge_config {
                gain: d.gain,
                velocity_gain: d.velocity_gain,
                max_velocity: d.max_velocity,
                max_acceleration: d.max_acceleration,
                max_jerk: d.max_jerk,
                input_timeout: d.input_timeout,
            }
        };
        tsk_status::TSK_OK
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
        if config.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let p = tri!(unsafe { position_in(position) });
        let q = tri!(unsafe { quaternion_in(orientation) });
        let c = unsafe { &*config };
        let cfg = BridgeConfig {
            gain: c.gain,
            velocity_gain: c.velocity_gain,
            max_velocity: c.max_velocity,
            max_acceleration: c.max_acceleration,
            max_jerk: c.max_jerk,
            input_timeout: c.input_timeout,
        };
        match TargetBridge::new(cfg, p, q) {
            Ok(b) => {
                unsafe { *out = crate::into_handle(tsk_bridge { inner: b }) };
                tsk_status::TSK_OK
            }
            Err(e) => {
                set_last_error(e.to_string());
                tsk_status::TSK_ERR_CONFIG
            }
        }
    })
}

/// Releases a bridge. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_free(bridge: *mut tsk_bridge) {
    unsafe { crate::free_handle(bridge) }
}

/// A new target pose. A non-finite one is refused with TSK_ERR_NON_FINITE (and counted, see
/// tsk_bridge_rejected): the bridge keeps heading for the previous target.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_set_target(bridge: *mut tsk_bridge, position: *const f64, orientation: *const f64) -> tsk_status {
    guard(|| {
        if bridge.is_null() || position.is_null() || orientation.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let b = unsafe { &mut (*bridge).inner };
        let (p, q) = match unsafe { (position_in(position), quaternion_in(orientation)) } {
            (Ok(p), Ok(q)) => (p, q),
            (Err(e), _) | (_, Err(e)) => {
                b.rejected += 1;
                return e;
            }
        };
        b.set_target(p, q);
        tsk_status::TSK_OK
    })
}

/// Advances the reference by `dt` [s] (> 0, finite) and writes it to `out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_step(bridge: *mut tsk_bridge, dt: f64, out: *mut tsk_reference) -> tsk_status {
    guard(|| {
        if bridge.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if !dt.is_finite() {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        if dt <= 0.0 {
            return tsk_status::TSK_ERR_INVALID_PARAMETER;
        }
        let r = unsafe { &mut (*bridge).inner }.step(dt);
        let q = r.orientation.quaternion();
        let mut o = tsk_reference {
            position: r.position.into(),
            orientation: [q.w, q.i, q.j, q.k],
            ..Default::default()
        };
        o.velocity.copy_from_slice(r.velocity.as_slice());
        o.acceleration.copy_from_slice(r.acceleration.as_slice());
        unsafe { *out = o };
        tsk_status::TSK_OK
    })
}

/// Number of targets refused as non-finite since the bridge was made.
#[no_mangle]
pub unsafe extern "C" fn tsk_bridge_rejected(bridge: *const tsk_bridge, count: *mut u64) -> tsk_status {
    guard(|| {
        if bridge.is_null() || count.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        unsafe { *count = (*bridge).inner.rejected };
        tsk_status::TSK_OK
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
        if !scale.is_finite() {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        let (k, d) = (tri!(unsafe { vector6_in(k_r) }), tri!(unsafe { vector6_in(d_r) }));
        let (xm, xr, vr) = (tri!(unsafe { vector6_in(x_m) }), tri!(unsafe { vector6_in(x_r) }), tri!(unsafe { vector6_in(xdot_r) }));
        let out = tri!(unsafe { f64_slice_mut(f_r, 6) });
        out.copy_from_slice(follower_force(&k, &d, scale, &xm, &xr, &vr).as_slice());
        tsk_status::TSK_OK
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
        let (k, d) = (tri!(unsafe { vector6_in(k_m) }), tri!(unsafe { vector6_in(d_m) }));
        let (f, v) = (tri!(unsafe { vector6_in(f_e) }), tri!(unsafe { vector6_in(xdot_m) }));
        let out = tri!(unsafe { f64_slice_mut(u_m, 6) });
        out.copy_from_slice(leader_feedback(&k, &d, &f, &v).as_slice());
        tsk_status::TSK_OK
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
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let r = tri!(unsafe { rotation_in(base_rotation) });
        let p = tri!(unsafe { position_in(robot_position) });
        let q = tri!(unsafe { quaternion_in(robot_orientation) });
        if !(position_scale.is_finite() && orientation_scale.is_finite()) {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        if position_scale <= 0.0 {
            return tsk_status::TSK_ERR_INVALID_PARAMETER;
        }
        let m = TeleopMapping::new(r, position_scale, orientation_scale, p, q);
        unsafe { *out = crate::into_handle(tsk_teleop_mapping { inner: m }) };
        tsk_status::TSK_OK
    })
}

/// Releases a mapping. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_mapping_free(mapping: *mut tsk_teleop_mapping) {
    unsafe { crate::free_handle(mapping) }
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
        if mapping.is_null() || target_position.is_null() || target_orientation.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let p = tri!(unsafe { position_in(leader_position) });
        let q = tri!(unsafe { quaternion_in(leader_orientation) });
        let (tp, tq) = unsafe { &mut (*mapping).inner }.update(&p, &q, clutch_engaged != 0);
        tri!(unsafe { pose_out(&tp, &tq, target_position, target_orientation) });
        tsk_status::TSK_OK
    })
}

/// Whether the clutch was engaged at the last update.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_mapping_engaged(mapping: *const tsk_teleop_mapping, engaged: *mut bool) -> tsk_status {
    guard(|| {
        if mapping.is_null() || engaged.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        unsafe { *engaged = (*mapping).inner.engaged() };
        tsk_status::TSK_OK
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
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let d = SpaceMouseIntegrator::new(Vector3::zeros(), UnitQuaternion::identity());
        let mut rot = [0.0; 9];
        rot.copy_from_slice(d.device_rotation.as_slice());
        unsafe { *out = tsk_spacemouse_config { dead_band: d.dead_band, linear_scale: d.linear_scale, angular_scale: d.angular_scale, device_rotation: rot } };
        tsk_status::TSK_OK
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
        if config.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let c = unsafe { &*config };
        if [c.dead_band, c.linear_scale, c.angular_scale].iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            set_last_error("spacemouse config: dead_band and scales must be finite and ≥ 0".into());
            return tsk_status::TSK_ERR_CONFIG;
        }
        let r = tri!(unsafe { rotation_in(c.device_rotation.as_ptr()) });
        let p = tri!(unsafe { position_in(position) });
        let q = tri!(unsafe { quaternion_in(orientation) });
        let mut s = SpaceMouseIntegrator::new(p, q);
        s.dead_band = c.dead_band;
        s.linear_scale = c.linear_scale;
        s.angular_scale = c.angular_scale;
        s.device_rotation = r;
        unsafe { *out = crate::into_handle(tsk_spacemouse { inner: s }) };
        tsk_status::TSK_OK
    })
}

/// Releases an integrator. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_spacemouse_free(mouse: *mut tsk_spacemouse) {
    unsafe { crate::free_handle(mouse) }
}

/// Integrates one reading `twist` (6 normalised axes, linear then angular; a non-finite axis
/// reads as 0, like a dropped event) over `dt` [s] (finite, ≥ 0) and writes the target pose.
#[no_mangle]
pub unsafe extern "C" fn tsk_spacemouse_update(mouse: *mut tsk_spacemouse, twist: *const f64, dt: f64, position: *mut f64, orientation: *mut f64) -> tsk_status {
    guard(|| {
        if mouse.is_null() || position.is_null() || orientation.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if !dt.is_finite() {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        if dt < 0.0 {
            return tsk_status::TSK_ERR_INVALID_PARAMETER;
        }
        let t = tri!(unsafe { f64_slice(twist, 6) });
        let (p, q) = unsafe { &mut (*mouse).inner }.update(&Vector6::from_column_slice(t), dt);
        tri!(unsafe { pose_out(&p, &q, position, orientation) });
        tsk_status::TSK_OK
    })
}
