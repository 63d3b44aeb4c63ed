//! `tsk_teleop_rig`: the simulated bilateral rig (teleop crate `rig`).

use crate::boundary::{fail_with, guard, Handle};
use crate::{tsk_bool, tsk_status};
use super::inputs::vector3_in;
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};
use teleskill_teleop::PassivityConfig;

impl_handle!(tsk_teleop_rig);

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
