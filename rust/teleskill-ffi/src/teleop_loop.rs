//! Teleoperation over the C ABI, second part: the 3-axis feedback law, twist and wrench
//! mapping, 4×4 pose ↔ position + quaternion, and the simulated bilateral rig (leader →
//! mapping → impedance follower on the built-in Panda pressing a wall, with the time-domain
//! passivity layer of `teleskill-teleop`, over simulated delayed, jittered, lossy links).

use crate::teleop::{position_in, quaternion_in, vector6_in};
use crate::boundary::{fail_with, guard, AbiResult, Handle};
use crate::{tsk_bool, tsk_status};
use nalgebra::{Vector3, Vector6};
use teleskill_control::teleop::{leader_feedback, pose_from_wxyz, pose_to_wxyz};
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};
use teleskill_teleop::PassivityConfig;

impl_handle!(tsk_teleop_rig);

/// A finite 3-vector (3 doubles).
unsafe fn vector3_in(p: *const f64) -> AbiResult<Vector3<f64>> {
    Ok(Vector3::from(try_finite!(p; 3)))
}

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
pub unsafe extern "C" fn tsk_teleop_mapping_twist(mapping: *const crate::teleop::tsk_teleop_mapping, leader_twist: *const f64, robot_twist: *mut f64) -> tsk_status {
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
pub unsafe extern "C" fn tsk_teleop_mapping_wrench_to_device(mapping: *const crate::teleop::tsk_teleop_mapping, wrench_robot: *const f64, wrench_device: *mut f64) -> tsk_status {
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
        try_out!(position as *mut [f64; 3]).write(p);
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

/// Settings of the simulated bilateral rig (see `tsk_teleop_rig_config_default`).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_teleop_rig_config {
    /// Stylus mass [kg] and device force limit [N].
    pub stylus_mass: f64,
    pub max_force: f64,
    /// Operator hand stiffness [N/m] and damping [N·s/m] to the scripted hand position.
    pub hand_stiffness: f64,
    pub hand_damping: f64,
    /// Force scale k_f and position scale s_p [-].
    pub force_scale: f64,
    pub position_scale: f64,
    /// Wall: depth below the start pose [m], stiffness [N/m], damping [N·s/m].
    pub wall_depth: f64,
    pub wall_stiffness: f64,
    pub wall_damping: f64,
    /// Round-trip delay [s], jitter fraction [-], loss probability [-], random seed.
    pub round_trip: f64,
    pub jitter: f64,
    pub loss: f64,
    pub seed: u64,
    /// Passivity layer on (non-zero) or off, and its initial energy E₀ [J].
    pub passivity: tsk_bool,
    pub initial_energy: f64,
}

/// One tick of the rig.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_teleop_sample {
    pub time: f64,
    /// Stylus position [m] and velocity [m/s] (leader base), device force [N].
    pub stylus: [f64; 3],
    pub stylus_velocity: [f64; 3],
    pub device_force: [f64; 3],
    /// Follower tool position [m, base], orientation (w x y z), twist, f_ext (environment on robot).
    pub follower_position: [f64; 3],
    pub follower_orientation: [f64; 4],
    pub follower_twist: [f64; 6],
    pub wrench: [f64; 6],
    /// Net energy through both ports [J] (≥ −2·E₀ with the passivity layer).
    pub energy: f64,
    /// Follower state (0 following, 1 energy-limited, 2 leader silent, 3 no leader yet) and the
    /// controller status (`tsk_control_status` numbers).
    pub follower_status: i32,
    pub controller_status: i32,
}

/// The defaults: stylus 0.08 kg / 3.3 N, hand 300 N/m and 7 N·s/m, force scale 0.2, position
/// scale 1, a 20 kN/m, 300 N·s/m wall 2 cm below, ideal link, passivity on with E₀ = 0.05 J.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_rig_config_default(out: *mut tsk_teleop_rig_config) -> tsk_status {
    guard(|| {
        let d = RigConfig::default();
        try_out!(out).write(tsk_teleop_rig_config {
            stylus_mass: d.stylus_mass,
            max_force: d.max_force,
            hand_stiffness: d.hand_stiffness,
            hand_damping: d.hand_damping,
            force_scale: d.force_scale,
            position_scale: d.position_scale,
            wall_depth: d.wall_depth,
            wall_stiffness: d.wall_stiffness,
            wall_damping: d.wall_damping,
            round_trip: d.round_trip,
            jitter: d.jitter,
            loss: d.loss,
            seed: d.seed,
            passivity: d.passivity.enabled as tsk_bool,
            initial_energy: d.passivity.initial_energy,
        });
        Ok(())
    })
}

/// The simulated bilateral rig of thesis Fig. 3.9: stylus + scripted hand, leader and
/// follower ends over simulated links, the default impedance controller on the built-in Panda
/// simulator with a wall. Not thread-safe; `tsk_teleop_rig_step` allocates nothing.
/// Ownership: `tsk_teleop_rig_new`, released by `tsk_teleop_rig_free`.
pub struct tsk_teleop_rig {
    inner: Box<BilateralRig>,
}

/// Builds a rig. TSK_ERR_CONFIG for a non-finite or out-of-range setting (masses, stiffnesses,
/// scales > 0; damping, depth, delay ≥ 0; jitter in [0, 1); loss in [0, 1]; delay ≤ 10 s).
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_rig_new(config: *const tsk_teleop_rig_config, out: *mut *mut tsk_teleop_rig) -> tsk_status {
    guard(|| {
        require!(config, out);
        let c = *try_ref!(config);
        let pos = [c.stylus_mass, c.max_force, c.hand_stiffness, c.force_scale, c.position_scale, c.wall_stiffness];
        let nonneg = [c.hand_damping, c.wall_depth, c.wall_damping, c.round_trip, c.initial_energy];
        let ok = pos.iter().all(|v| v.is_finite() && *v > 0.0)
            && nonneg.iter().all(|v| v.is_finite() && *v >= 0.0)
            && c.round_trip <= 10.0
            && (0.0..1.0).contains(&c.jitter)
            && (0.0..=1.0).contains(&c.loss);
        if !ok {
            return fail_with(tsk_status::TSK_ERR_CONFIG, "teleop rig config: a value is non-finite or out of range");
        }
        let cfg = RigConfig {
            stylus_mass: c.stylus_mass,
            max_force: c.max_force,
            hand_stiffness: c.hand_stiffness,
            hand_damping: c.hand_damping,
            force_scale: c.force_scale,
            position_scale: c.position_scale,
            wall_depth: c.wall_depth,
            wall_stiffness: c.wall_stiffness,
            wall_damping: c.wall_damping,
            round_trip: c.round_trip,
            jitter: c.jitter,
            loss: c.loss,
            seed: c.seed,
            passivity: PassivityConfig { enabled: c.passivity != 0, initial_energy: c.initial_energy, ..PassivityConfig::default() },
        };
        let r = BilateralRig::new(cfg).or_else(|e| fail_with(tsk_status::TSK_ERR_CONFIG, e))?;
        try_out!(out).write(tsk_teleop_rig { inner: Box::new(r) }.into_raw());
        Ok(())
    })
}

/// Releases a rig. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_rig_free(rig: *mut tsk_teleop_rig) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_teleop_rig_new).
    unsafe { tsk_teleop_rig::free(rig) }
}

/// One 1 kHz tick with the operator's hand at `hand` moving at `hand_velocity` (3 doubles
/// each, leader base [m, m/s]) and the clutch (non-zero = engaged); writes `sample`.
/// A non-finite hand is refused (TSK_ERR_NON_FINITE) and the rig does not advance.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_rig_step(rig: *mut tsk_teleop_rig, hand: *const f64, hand_velocity: *const f64, clutch: tsk_bool, sample: *mut tsk_teleop_sample) -> tsk_status {
    guard(|| {
        require!(rig, sample);
        // SAFETY: forwarded ABI contract (3 doubles each).
        let (h, hv) = unsafe { (vector3_in(hand)?, vector3_in(hand_velocity)?) };
        let mut s = RigSample::default();
        try_mut!(rig).inner.step(&h, &hv, clutch != 0, &mut s);
        let q = s.follower_orientation;
        try_out!(sample).write(tsk_teleop_sample {
            time: s.time,
            stylus: s.stylus.into(),
            stylus_velocity: s.stylus_velocity.into(),
            device_force: s.device_force.into(),
            follower_position: s.follower.into(),
            follower_orientation: [q.w, q.i, q.j, q.k],
            follower_twist: s.follower_twist.into(),
            wrench: s.wrench.into(),
            energy: s.energy,
            follower_status: s.follower_status.map_or(-1, |f| f as i32),
            controller_status: s.controller_status.map_or(-1, |c| c as i32),
        });
        Ok(())
    })
}
