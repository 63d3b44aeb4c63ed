//! `tsk_simulator`: the control crate's 1 kHz forward-dynamics simulator (plane contact, payload)
//! over the C ABI.

use crate::model::tsk_model;
use crate::boundary::{fail_with, guard, AbiResult, Handle};
use crate::errors::core_status;
use crate::model::apply_payload;
use crate::tsk_status;
use nalgebra::Vector3;
use teleskill_control::{PlaneContact, SimConfig, Simulator, Vector6, Vector7};

impl_handle!(tsk_simulator);

/// Settings of the built-in simulator (the control crate's `SimConfig` and `PlaneContact`).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_simulator_config {
    /// Integration step [s] (semi-implicit Euler).
    pub dt: f64,
    /// Non-zero: add g(q) to the commanded torque, as the Franka firmware does.
    pub robot_adds_gravity: crate::tsk_bool,
    /// Viscous friction on every joint [N·m·s/rad].
    pub joint_damping: f64,
    /// Non-zero: the tool point touches the plane described by the next fields.
    pub has_plane: crate::tsk_bool,
    /// A point on the plane [m, base].
    pub plane_point: [f64; 3],
    /// Outward normal of the plane (towards the free side; normalised here).
    pub plane_normal: [f64; 3],
    /// Normal contact stiffness [N/m].
    pub plane_stiffness: f64,
    /// Normal contact damping [N·s/m].
    pub plane_damping: f64,
    /// Coulomb friction coefficient μ [-].
    pub plane_friction: f64,
    /// Slip speed at which the regularised friction reaches μ·f_n [m/s].
    pub plane_slip_speed: f64,
    /// Contact point in the tip frame [m].
    pub tool_offset: [f64; 3],
}

/// Defaults: 1 ms step, the robot adds gravity, 0.05 N·m·s/rad joint friction, no plane (the
/// plane fields hold a horizontal plane at z = 0: 20 kN/m, 300 N·s/m, μ = 0.3, 1 cm/s).
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_config_default(out: *mut tsk_simulator_config) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let d = SimConfig::default();
        let p = PlaneContact::horizontal(0.0);
        out.write(tsk_simulator_config {
            dt: d.dt,
            robot_adds_gravity: d.robot_adds_gravity as crate::tsk_bool,
            joint_damping: d.joint_damping,
            has_plane: 0,
            plane_point: p.point.into(),
            plane_normal: p.normal.into(),
            plane_stiffness: p.stiffness,
            plane_damping: p.damping,
            plane_friction: p.friction,
            plane_slip_speed: p.slip_speed,
            tool_offset: p.tool_offset.into(),
        });
        Ok(())
    })
}

fn sim_config_from_c(c: &tsk_simulator_config) -> Result<SimConfig, tsk_status> {
    let bad = |what: &str| fail_with(tsk_status::TSK_ERR_CONFIG, format!("simulator config: {what}"));
    if !(c.dt.is_finite() && c.dt > 0.0) {
        return bad("dt must be finite and > 0");
    }
    if !(c.joint_damping.is_finite() && c.joint_damping >= 0.0) {
        return bad("joint_damping must be finite and ≥ 0");
    }
    let plane = if c.has_plane != 0 {
        let n = Vector3::from(c.plane_normal);
        let scalars = [c.plane_stiffness, c.plane_damping, c.plane_friction];
        if !c.plane_point.iter().chain(&c.plane_normal).chain(&c.tool_offset).all(|v| v.is_finite()) {
            return bad("plane point, normal and tool offset must be finite");
        }
        if n.norm() < 1e-9 {
            return bad("plane_normal must not be zero");
        }
        if scalars.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return bad("plane stiffness, damping and friction must be finite and ≥ 0");
        }
        if !(c.plane_slip_speed.is_finite() && c.plane_slip_speed > 0.0) {
            return bad("plane_slip_speed must be finite and > 0");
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
    Ok(SimConfig { dt: c.dt, robot_adds_gravity: c.robot_adds_gravity != 0, joint_damping: c.joint_damping, plane })
}

/// Builds a simulator for a 7-DoF model starting at rest at `q0` (7 doubles, `n` = 7).
unsafe fn new_simulator(model: *const tsk_model, cfg: AbiResult<SimConfig>, q0: *const f64, n: usize, out: *mut *mut tsk_simulator) -> AbiResult {
    require!(model, out);
    let m = &try_ref!(model).inner;
    ensure!(m.nq() == 7 && n == 7, TSK_ERR_SIZE_MISMATCH);
    let q0: [f64; 7] = try_finite!(q0, n);
    let sim = Simulator::new(m, cfg?, &q0).map_err(core_status)?;
    try_out!(out).write(tsk_simulator { sim }.into_raw());
    Ok(())
}

/// The built-in simulator of a 7-DoF `model`: 1 kHz semi-implicit Euler on
/// M(q)q̈ = τ − Cq̇ − g + Jᵀw, gravity added by the "robot" like the Franka firmware, optional
/// horizontal plane at height `plane_z` [m] (pass NaN for none). Starts at rest at `q0` (7 doubles).
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_new(model: *const tsk_model, q0: *const f64, n: usize, plane_z: f64, out: *mut *mut tsk_simulator) -> tsk_status {
    guard(|| {
        ensure!(!plane_z.is_infinite(), TSK_ERR_NON_FINITE);
        let cfg = SimConfig { plane: if plane_z.is_nan() { None } else { Some(PlaneContact::horizontal(plane_z)) }, ..SimConfig::default() };
        // SAFETY: forwarded ABI contract.
        unsafe { new_simulator(model, Ok(cfg), q0, n, out) }
    })
}

/// The simulator with every setting of `config` (see `tsk_simulator_config_default`). An
/// invalid setting gives TSK_ERR_CONFIG with the reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_new_with_config(
    model: *const tsk_model,
    config: *const tsk_simulator_config,
    q0: *const f64,
    n: usize,
    out: *mut *mut tsk_simulator,
) -> tsk_status {
    guard(|| {
        let cfg = sim_config_from_c(try_ref!(config));
        // SAFETY: forwarded ABI contract.
        unsafe { new_simulator(model, cfg, q0, n, out) }
    })
}

/// Sets the load payload of the simulated arm (same layout as tsk_controller_set_load): the
/// simulator copies its model at creation. Unchanged on error.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_set_load(sim: *mut tsk_simulator, mass: f64, com: *const f64, inertia: *const f64) -> tsk_status {
    guard(|| {
        let s = try_mut!(sim);
        // SAFETY: forwarded ABI contract (3 and 9 doubles).
        unsafe { apply_payload(mass, com, inertia, |p| s.sim.set_load(p)) }
    })
}

/// Sets the wrench the outside world applies at the tip origin, base axes (6 doubles [N, N·m]);
/// held until changed. Non-finite values are refused (TSK_ERR_NON_FINITE, wrench unchanged).
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_set_external_wrench(sim: *mut tsk_simulator, wrench: *const f64, len: usize) -> tsk_status {
    guard(|| {
        let s = try_mut!(sim);
        s.sim.external_wrench = Vector6::from(try_finite!(wrench, len; 6));
        Ok(())
    })
}

/// The tip pose of the current state as a 4×4 homogeneous transform, column-major (libfranka's
/// `O_T_EE` layout), 16 doubles.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_tip_pose(sim: *const tsk_simulator, o_t_tip: *mut f64, len: usize) -> tsk_status {
    guard(|| {
        let s = try_ref!(sim);
        ensure!(len == 16, TSK_ERR_SIZE_MISMATCH);
        let out = try_slice_mut!(o_t_tip, 16);
        let (r, p) = s.sim.tip();
        for c in 0..3 {
            for row in 0..3 {
                out[4 * c + row] = r[(row, c)];
            }
            out[4 * c + 3] = 0.0;
        }
        out[12..15].copy_from_slice(p.as_slice());
        out[15] = 1.0;
        Ok(())
    })
}

/// A simulated 7-DoF arm with its own copy of the model (tsk_simulator_set_load). Not thread-safe. Ownership: `tsk_simulator_new`, `tsk_simulator_free`.
pub struct tsk_simulator {
    sim: Simulator,
}

/// Releases a simulator. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_free(sim: *mut tsk_simulator) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_simulator_new*).
    unsafe { tsk_simulator::free(sim) }
}

/// Advances one step with torque `tau` (7 doubles [N·m]); NaN entries count as 0 like a drive rejecting them.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_step(sim: *mut tsk_simulator, tau: *const f64, n: usize) -> tsk_status {
    guard(|| {
        let s = try_mut!(sim);
        let t: [f64; 7] = try_array!(tau, n);
        s.sim.step(&Vector7::from(t)).map_err(core_status)
    })
}

/// Reads the state: q, dq (7 doubles each), the time [s] and the measured tip wrench (6 doubles,
/// what the environment applies to the tip; contact plus external). Any output pointer may be NULL.
#[no_mangle]
pub unsafe extern "C" fn tsk_simulator_state(sim: *const tsk_simulator, q: *mut f64, dq: *mut f64, time: *mut f64, wrench: *mut f64) -> tsk_status {
    guard(|| {
        let s = &try_ref!(sim).sim;
        if let Some(q) = opt_out!(q as *mut [f64; 7]) {
            q.write(s.q.into());
        }
        if let Some(dq) = opt_out!(dq as *mut [f64; 7]) {
            dq.write(s.dq.into());
        }
        if let Some(t) = opt_out!(time) {
            t.write(s.time);
        }
        if let Some(w) = opt_out!(wrench as *mut [f64; 6]) {
            w.write(s.measured_wrench().into());
        }
        Ok(())
    })
}
