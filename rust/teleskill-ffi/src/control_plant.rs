//! `tsk_plant`: the realistic simulated arm (the control crate's `RealisticPlant`): a perturbed
//! copy of the model (link masses, centres of mass), joint friction, quantised encoders,
//! filtered-difference velocity, a noisy F/T sensor through the wrench pipeline, actuation
//! delay — seeded and reproducible. 7-DoF.

use crate::boundary::{fail_with, guard, Handle};
use crate::{tsk_bool, tsk_model, tsk_simulator_config, tsk_status};
use nalgebra::Vector3;
use teleskill_control::friction::JointFriction;
use teleskill_control::{PlaneContact, PlantConfig, RealisticPlant, SimConfig, Vector6, Vector7};

/// Settings of the realistic plant (`tsk_plant_config_realistic` gives the issue-14 values:
/// masses ±10 %, CoMs ±5 mm, Coulomb 0.3–0.8 N·m + viscous 0.1 N·m·s/rad, 2e-5 rad encoders,
/// 200 Hz velocity filter, 0.3 N / 0.02 N·m F/T noise, 1 cycle delay).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_plant_config {
    /// Seed of the perturbation, friction draw and noise.
    pub seed: u64,
    /// Relative link-mass error bound (0.1 = ±10 %), < 0.9.
    pub mass_error: f64,
    /// Centre-of-mass displacement bound [m].
    pub com_error: f64,
    /// Coulomb friction range [N·m], drawn uniformly per joint.
    pub coulomb_min: f64,
    pub coulomb_max: f64,
    /// Breakaway / Coulomb ratio (≥ 1; 1 = no Stribeck hump).
    pub static_ratio: f64,
    /// Viscous friction [N·m·s/rad].
    pub viscous: f64,
    /// Friction regularisation velocity of tanh(v/v_eps) [rad/s] (> 0).
    pub smoothing_velocity: f64,
    /// Reflected rotor inertia per joint [kg·m²].
    pub armature: [f64; 7],
    /// Non-zero: the robot adds the nominal model's gravity to the command (Franka-like).
    pub firmware_gravity: tsk_bool,
    /// Actuation delay [cycles] (0–8).
    pub delay_cycles: u32,
    /// Encoder resolution [rad] (0: exact).
    pub encoder_resolution: f64,
    /// Velocity low-pass cutoff [Hz] (infinity: raw differences).
    pub velocity_cutoff_hz: f64,
    /// F/T noise standard deviations [N], [N·m].
    pub ft_force_noise: f64,
    pub ft_torque_noise: f64,
    /// F/T bias bounds per axis [N], [N·m] (removed by the start-up tare).
    pub ft_force_bias: f64,
    pub ft_torque_bias: f64,
    /// F/T Kalman filter bandwidth [Hz].
    pub ft_filter_hz: f64,
}

fn plant_to_c(p: &PlantConfig) -> tsk_plant_config {
    tsk_plant_config {
        seed: p.seed,
        mass_error: p.mass_error,
        com_error: p.com_error,
        coulomb_min: p.coulomb_min,
        coulomb_max: p.coulomb_max,
        static_ratio: p.static_ratio,
        viscous: p.viscous,
        smoothing_velocity: p.smoothing_velocity,
        armature: p.armature,
        firmware_gravity: p.firmware_gravity as tsk_bool,
        delay_cycles: p.delay_cycles as u32,
        encoder_resolution: p.encoder_resolution,
        velocity_cutoff_hz: p.velocity_cutoff_hz,
        ft_force_noise: p.ft_force_noise,
        ft_torque_noise: p.ft_torque_noise,
        ft_force_bias: p.ft_force_bias,
        ft_torque_bias: p.ft_torque_bias,
        ft_filter_hz: p.ft_filter_hz,
    }
}

fn plant_from_c(c: &tsk_plant_config) -> PlantConfig {
    PlantConfig {
        seed: c.seed,
        mass_error: c.mass_error,
        com_error: c.com_error,
        coulomb_min: c.coulomb_min,
        coulomb_max: c.coulomb_max,
        static_ratio: c.static_ratio,
        viscous: c.viscous,
        smoothing_velocity: c.smoothing_velocity,
        armature: c.armature,
        firmware_gravity: c.firmware_gravity != 0,
        delay_cycles: c.delay_cycles as usize,
        encoder_resolution: c.encoder_resolution,
        velocity_cutoff_hz: c.velocity_cutoff_hz,
        ft_force_noise: c.ft_force_noise,
        ft_torque_noise: c.ft_torque_noise,
        ft_force_bias: c.ft_force_bias,
        ft_torque_bias: c.ft_torque_bias,
        ft_filter_hz: c.ft_filter_hz,
    }
}

/// The ideal plant's settings: no mismatch, friction, noise or delay; firmware gravity on.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_config_ideal(out: *mut tsk_plant_config) -> tsk_status {
    guard(|| {
        try_out!(out).write(plant_to_c(&PlantConfig::ideal()));
        Ok(())
    })
}

/// The realistic plant's settings (issue 14, see tsk_plant_config), drawn from `seed`.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_config_realistic(seed: u64, out: *mut tsk_plant_config) -> tsk_status {
    guard(|| {
        try_out!(out).write(plant_to_c(&PlantConfig::realistic(seed)));
        Ok(())
    })
}

/// The step, plane and extra viscous damping of a `tsk_simulator_config` (its
/// robot_adds_gravity is ignored: the plant's firmware_gravity decides).
fn sim_from_c(c: &tsk_simulator_config) -> Result<SimConfig, String> {
    if !(c.dt.is_finite() && c.dt > 0.0 && c.dt <= 0.1) {
        return Err("dt must be finite, > 0 and ≤ 0.1 s".into());
    }
    if !(c.joint_damping.is_finite() && c.joint_damping >= 0.0) {
        return Err("joint_damping must be finite and ≥ 0".into());
    }
    let plane = if c.has_plane != 0 {
        let n = Vector3::from(c.plane_normal);
        if !c.plane_point.iter().chain(&c.plane_normal).chain(&c.tool_offset).all(|v| v.is_finite()) || n.norm() < 1e-9 {
            return Err("plane point, normal and tool offset must be finite, the normal non-zero".into());
        }
        if ![c.plane_stiffness, c.plane_damping, c.plane_friction].iter().all(|v| v.is_finite() && *v >= 0.0)
            || !(c.plane_slip_speed.is_finite() && c.plane_slip_speed > 0.0)
        {
            return Err("plane stiffness, damping, friction must be finite and ≥ 0, slip speed > 0".into());
        }
        Some(PlaneContact {
            point: Vector3::from(c.plane_point),
            normal: n.normalize(),
            stiffness: c.plane_stiffness,
            damping: c.plane_damping,
            friction: c.plane_friction,
            slip_speed: c.plane_slip_speed,
            tool_offset: Vector3::from(c.tool_offset),
        })
    } else {
        None
    };
    Ok(SimConfig { dt: c.dt, robot_adds_gravity: false, joint_damping: c.joint_damping, plane })
}

/// A realistic simulated 7-DoF arm around a model. Not thread-safe. Ownership: `tsk_plant_new`,
/// `tsk_plant_free`.
pub struct tsk_plant {
    plant: RealisticPlant,
}

impl_handle!(tsk_plant);

/// A plant around `model` (the controller's model; the plant perturbs its own copy), at rest at
/// `q0` (7 doubles). `sim` gives the step, contact plane and extra viscous damping (NULL: 1 ms,
/// no plane, no extra damping); `config` the realism (NULL: tsk_plant_config_realistic(1)).
/// Invalid settings: TSK_ERR_CONFIG, reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_new(
    model: *const tsk_model,
    sim: *const tsk_simulator_config,
    config: *const tsk_plant_config,
    q0: *const f64,
    n: usize,
    out: *mut *mut tsk_plant,
) -> tsk_status {
    guard(|| {
        require!(model, out);
        let m = &try_ref!(model).inner;
        ensure!(m.nq() == 7, TSK_ERR_SIZE_MISMATCH);
        let q0: [f64; 7] = try_finite!(q0, n);
        let sim_cfg = if sim.is_null() { Ok(SimConfig { joint_damping: 0.0, robot_adds_gravity: false, ..SimConfig::default() }) } else { sim_from_c(try_ref!(sim)) };
        let sim_cfg = sim_cfg.or_else(|why| fail_with(tsk_status::TSK_ERR_CONFIG, format!("simulator config: {why}")))?;
        let pc = if config.is_null() { PlantConfig::realistic(1) } else { plant_from_c(try_ref!(config)) };
        let plant = RealisticPlant::new(m, sim_cfg, pc, &q0).or_else(|why| fail_with(tsk_status::TSK_ERR_CONFIG, why))?;
        try_out!(out).write(tsk_plant { plant }.into_raw());
        Ok(())
    })
}

/// Releases a plant. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_free(plant: *mut tsk_plant) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_plant_new).
    unsafe { tsk_plant::free(plant) }
}

/// Advances one cycle with the controller's command `tau` (7 doubles [N·m], without gravity when
/// firmware_gravity); NaN entries act as 0. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_step(plant: *mut tsk_plant, tau: *const f64, n: usize) -> tsk_status {
    guard(|| {
        require!(plant);
        let t: [f64; 7] = try_array!(tau, n);
        try_mut!(plant).plant.step(&Vector7::from(t)).map_err(|e| tsk_status::from(&e))
    })
}

/// What a controller may read: measured q (quantised), dq (filtered differences) — 7 doubles
/// each —, the F/T pipeline's filtered contact wrench (6 doubles, base axes, environment on
/// robot, about the tip) and the time [s]. Any output pointer may be NULL.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_measured(plant: *const tsk_plant, q: *mut f64, dq: *mut f64, wrench: *mut f64, time: *mut f64) -> tsk_status {
    guard(|| {
        let p = &try_ref!(plant).plant;
        write_to!(q, p.measured_q().as_slice());
        write_to!(dq, p.measured_dq().as_slice());
        write_to!(wrench, p.measured_wrench().as_slice());
        if let Some(t) = opt_out!(time) {
            t.write(p.time());
        }
        Ok(())
    })
}

/// The truth: q, dq (7 doubles each), the exact contact + external tip wrench (6 doubles, base
/// axes) and the torque that acted on the joints in the last step (7 doubles: delayed command
/// plus firmware gravity). Any output pointer may be NULL.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_true_state(plant: *const tsk_plant, q: *mut f64, dq: *mut f64, wrench: *mut f64, applied_torque: *mut f64) -> tsk_status {
    guard(|| {
        let p = &try_ref!(plant).plant;
        let w: Vector6 = p.truth().measured_wrench();
        write_to!(q, p.truth().q.as_slice());
        write_to!(dq, p.truth().dq.as_slice());
        write_to!(wrench, w.as_slice());
        write_to!(applied_torque, p.applied_torque().as_slice());
        Ok(())
    })
}

/// The true tip pose, 4×4 column-major (16 doubles, libfranka's O_T_EE layout).
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_tip_pose(plant: *const tsk_plant, o_t_tip: *mut f64, len: usize) -> tsk_status {
    guard(|| {
        require!(plant);
        ensure!(len == 16, TSK_ERR_SIZE_MISMATCH);
        let (r, p) = try_ref!(plant).plant.truth().tip();
        let mut t = [0.0; 16];
        for c in 0..3 {
            for row in 0..3 {
                t[4 * c + row] = r[(row, c)];
            }
        }
        t[12..15].copy_from_slice(p.as_slice());
        t[15] = 1.0;
        try_out!(o_t_tip as *mut [f64; 16]).write(t);
        Ok(())
    })
}

/// The plant's true joint friction: Coulomb level and viscous coefficient per joint (7 doubles
/// each [N·m], [N·m·s/rad]) and the last step's friction torque (7 doubles [N·m]). Any output
/// pointer may be NULL.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_friction(plant: *const tsk_plant, coulomb: *mut f64, viscous: *mut f64, friction_torque: *mut f64) -> tsk_status {
    guard(|| {
        let p = &try_ref!(plant).plant;
        let f: &[JointFriction; 7] = p.friction();
        let c: [f64; 7] = std::array::from_fn(|i| f[i].coulomb);
        let v: [f64; 7] = std::array::from_fn(|i| f[i].viscous);
        write_to!(coulomb, &c);
        write_to!(viscous, &v);
        write_to!(friction_torque, p.truth().friction_torque().as_slice());
        Ok(())
    })
}

/// Sets the wrench the outside world applies at the tip origin, base axes (6 doubles [N, N·m]);
/// held until changed. Non-finite values: TSK_ERR_NON_FINITE, unchanged.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_set_external_wrench(plant: *mut tsk_plant, wrench: *const f64, len: usize) -> tsk_status {
    guard(|| {
        require!(plant);
        let w: [f64; 6] = try_finite!(wrench, len);
        try_mut!(plant).plant.truth_mut().external_wrench = Vector6::from(w);
        Ok(())
    })
}

/// Reads back the plant's settings.
#[no_mangle]
pub unsafe extern "C" fn tsk_plant_config_get(plant: *const tsk_plant, out: *mut tsk_plant_config) -> tsk_status {
    guard(|| {
        require!(plant, out);
        try_out!(out).write(plant_to_c(try_ref!(plant).plant.config()));
        Ok(())
    })
}
