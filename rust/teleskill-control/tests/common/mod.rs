//! Shared closed-loop rig: controller + built-in simulator, with per-tick invariant checks.
#![allow(dead_code)]

use nalgebra::{UnitQuaternion, Vector3};
use teleskill::panda::{panda, Q_READY, TAU_MAX};
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::{Mode, PlaneContact, ControlInput, ControlOutput, ControllerConfig, SimConfig, Simulator, Status, TaskController, Vector6, Vector7};

pub struct Rig {
    pub ctrl: TaskController,
    pub sim: Simulator,
    pub input: ControlInput,
    pub out: ControlOutput,
    pub last_tau: Vector7,
    pub max_rate: f64,
    pub statuses: Vec<Status>,
}

pub fn default_config() -> ControllerConfig {
    ControllerConfig::panda(&panda())
}

impl Rig {
    pub fn new(cfg: ControllerConfig, sim_cfg: SimConfig, q0: &[f64; 7]) -> Rig {
        let model = panda();
        let sim = Simulator::new(&model, sim_cfg, q0).unwrap();
        let ctrl = TaskController::new(&model, cfg).unwrap();
        let (r, p) = sim.tip();
        let input = ControlInput::at_rest(q0, *p, quaternion_from_matrix(r));
        Rig { ctrl, sim, input, out: ControlOutput::default(), last_tau: Vector7::zeros(), max_rate: 0.0, statuses: Vec::new() }
    }

    pub fn ready(cfg: ControllerConfig) -> Rig {
        Rig::new(cfg, SimConfig::default(), &Q_READY)
    }

    pub fn tip(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let (r, p) = self.sim.tip();
        (*p, quaternion_from_matrix(r))
    }

    /// Reads the sim into the input (time, q, dq, wrench), steps the controller, checks the
    /// output invariants, and (unless `send` is false) advances the sim with the command.
    pub fn control(&mut self) -> Status {
        self.input.time = self.sim.time;
        self.input.q = self.sim.q;
        self.input.dq = self.sim.dq;
        self.input.wrench_ext = self.sim.measured_wrench();
        self.step_checked()
    }

    /// Steps the controller on `self.input` as it is and checks the invariants.
    pub fn step_checked(&mut self) -> Status {
        let st = self.ctrl.step(&self.input, &mut self.out);
        check_output(&self.out.tau, &self.last_tau);
        self.max_rate = self.max_rate.max((self.out.tau - self.last_tau).amax());
        self.last_tau = self.out.tau;
        self.statuses.push(st);
        st
    }

    pub fn tick(&mut self) -> Status {
        let st = self.control();
        self.sim.step(&self.out.tau).unwrap();
        st
    }

    pub fn set_target(&mut self, p: Vector3<f64>, q: UnitQuaternion<f64>, v: Vector6, a: Vector6) {
        self.input.target_position = p;
        self.input.target_orientation = q;
        self.input.target_velocity = v;
        self.input.target_acceleration = a;
        self.input.target_time = self.sim.time;
    }

    /// Holds the current target (re-stamps it, so the watchdog stays quiet).
    pub fn refresh_target(&mut self) {
        self.input.target_time = self.sim.time;
    }
}

/// Every command: finite, within the Panda limits, within 0.9 N·m of the previous one.
pub fn check_output(tau: &Vector7, prev: &Vector7) {
    for i in 0..7 {
        assert!(tau[i].is_finite(), "non-finite torque {tau}");
        assert!(tau[i].abs() <= TAU_MAX[i] + 1e-9, "joint {i} torque {} over limit", tau[i]);
        assert!((tau[i] - prev[i]).abs() <= 0.9 + 1e-9, "joint {i} rate {}", tau[i] - prev[i]);
    }
}

/// Minimum-jerk profile from 0 to 1 over duration `t_end`: (s, ṡ, s̈).
pub fn min_jerk(t: f64, t_end: f64) -> (f64, f64, f64) {
    let x = (t / t_end).clamp(0.0, 1.0);
    let s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
    let ds = 30.0 * x * x * (1.0 - x) * (1.0 - x) / t_end;
    let dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (t_end * t_end);
    if t >= t_end {
        (1.0, 0.0, 0.0)
    } else {
        (s, ds, dds)
    }
}

pub fn lin6(v: Vector3<f64>) -> Vector6 {
    Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0)
}

/// Presses on a plane 1 cm below the tip: impedance brings it into light contact, then the
/// controller switches (blend) to hybrid with 10 N down; returns (overshoot over 10 N after
/// the switch [N], mean |error| over the last second [N]).
pub fn press(force: f64) -> (f64, f64, Rig) {
    let mut cfg = default_config();
    cfg.hybrid.position_axes = [true, true, false, true, true, true];
    let q0 = Q_READY;
    let model = panda();
    let mut probe = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::pipeline(&model, &mut probe, &q0, &[0.0; 7]).unwrap();
    let z_plane = probe.o_t_tip.p.z - 0.01;
    let sim_cfg = SimConfig { plane: Some(PlaneContact::horizontal(z_plane)), ..SimConfig::default() };
    let mut rig = Rig::new(cfg, sim_cfg, &q0);
    let (p0, q_0) = rig.tip();
    // approach: min-jerk to 1 mm below the plane
    let delta = Vector3::new(0.0, 0.0, -0.011);
    for _ in 0..1500 {
        let (s, ds, dds) = min_jerk(rig.sim.time, 1.0);
        rig.set_target(p0 + delta * s, q_0, lin6(delta * ds), lin6(delta * dds));
        rig.tick();
    }
    let f_contact = rig.sim.contact_wrench()[2];
    assert!(f_contact > 0.5, "no contact before switching: {f_contact}");
    rig.input.mode = Mode::Hybrid;
    rig.input.desired_wrench = Vector6::new(0.0, 0.0, -force, 0.0, 0.0, 0.0);
    let mut max_f: f64 = 0.0;
    let mut tail = 0.0;
    let n = 3000;
    for k in 0..n {
        rig.refresh_target();
        rig.tick();
        let f = rig.sim.contact_wrench()[2];
        max_f = max_f.max(f);
        if k >= n - 1000 {
            tail += (f - force).abs() / 1000.0;
        }
    }
    (max_f - force, tail, rig)
}

