//! SpaceMouse leader → follower: the reading filter (drift, dead band, scaling), the operating
//! modes of thesis §7.4.2 with debounced buttons, and a follower that integrates the twist into
//! the impedance target of the built-in Panda simulator (eq 7.32).
//!
//! The filter has the semantics and defaults of the C driver `cpp/spacemouse/teleskill_spacemouse.c`
//! (the same numbers are checked against the real spacenavd by `tests/python/test_teleop_spacemouse.py`
//! for both): readings normalised by the full-scale count; while every axis is within
//! `drift_window` of zero the at-rest zero is tracked with time constant `drift_time`
//! (a released puck's zero drifts slowly); a continuous dead band x ↦ sign(x)·max(|x| − b, 0)/(1 − b)
//! (full deflection stays 1) on the drift-corrected reading; then m/s and rad/s scales.
//!
//! Axes are libspnav's (spacenavd flips z and rz of a serial Magellan to the Spaceball
//! convention); `device_rotation` maps them into the robot base.
//!
//! Modes (§7.4.2): **teleoperation** — the twist moves the target; **autonomous** — the operator's
//! input is ignored and the target holds (a skill would drive it); **collaboration** — the twist
//! moves every axis but `free_axis`, and the follower's stiffness on that axis is zero so the
//! person next to the robot guides it. Button 0 toggles teleoperation ↔ autonomous, button 1
//! teleoperation/autonomous → collaboration → teleoperation; presses of one button closer than
//! `debounce` are contact bounce.

use crate::{check, ConfigError};
use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector6};
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::teleop::SpaceMouseIntegrator;
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, SimConfig, Simulator, Status, TaskController, Vector7};

/// Operating mode (stable numbers, as `tsk_sm_mode` in the C driver).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Mode {
    Teleoperation = 0,
    Autonomous = 1,
    Collaboration = 2,
}

/// Filter settings; the defaults equal `tsk_sm_config_default`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpaceMouseConfig {
    /// Device counts at full deflection (Magellan ≈ 350).
    pub full_scale: f64,
    /// Dead band on the normalised, drift-corrected reading [-], in [0, 1).
    pub dead_band: f64,
    /// m/s and rad/s at full deflection.
    pub linear_scale: f64,
    pub angular_scale: f64,
    /// |normalised reading| below this on all axes = at rest [-].
    pub drift_window: f64,
    /// Time constant of the at-rest zero estimate [s].
    pub drift_time: f64,
    /// Presses of one button closer than this are contact bounce [s].
    pub debounce: f64,
    /// Axis (0..5, linear then angular) given zero stiffness in collaboration mode.
    pub free_axis: usize,
}

impl Default for SpaceMouseConfig {
    fn default() -> Self {
        SpaceMouseConfig { full_scale: 350.0, dead_band: 0.1, linear_scale: 0.1, angular_scale: 0.5, drift_window: 0.08, drift_time: 1.0, debounce: 0.05, free_axis: 2 }
    }
}

impl SpaceMouseConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check("spacemouse.full_scale", self.full_scale, 0.0, true)?;
        check("spacemouse.dead_band", self.dead_band, 0.0, false)?;
        if !(self.dead_band < 1.0) {
            return Err(ConfigError { field: "spacemouse.dead_band", reason: "must be < 1" });
        }
        check("spacemouse.linear_scale", self.linear_scale, 0.0, false)?;
        check("spacemouse.angular_scale", self.angular_scale, 0.0, false)?;
        check("spacemouse.drift_window", self.drift_window, 0.0, false)?;
        check("spacemouse.drift_time", self.drift_time, 0.0, true)?;
        check("spacemouse.debounce", self.debounce, 0.0, false)?;
        if self.free_axis > 5 {
            return Err(ConfigError { field: "spacemouse.free_axis", reason: "must be 0..5" });
        }
        Ok(())
    }
}

/// The reading filter and mode machine. Allocation-free.
#[derive(Debug, Clone)]
pub struct SpaceMouseFilter {
    cfg: SpaceMouseConfig,
    /// Last reading, normalised [-].
    pub raw: Vector6<f64>,
    /// Drift estimate, normalised [-].
    pub bias: Vector6<f64>,
    button_down: [bool; 16],
    last_accept: [f64; 16],
    pub mode: Mode,
    /// Accepted presses and presses ignored as contact bounce.
    pub presses: u64,
    pub bounces: u64,
}

fn dead_band(x: f64, b: f64) -> f64 {
    let m = x.abs() - b;
    if !(m > 0.0) {
        return 0.0;
    }
    (m / (1.0 - b)).copysign(x)
}

impl SpaceMouseFilter {
    pub fn new(cfg: SpaceMouseConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(SpaceMouseFilter { cfg, raw: Vector6::zeros(), bias: Vector6::zeros(), button_down: [false; 16], last_accept: [f64::NEG_INFINITY; 16], mode: Mode::Teleoperation, presses: 0, bounces: 0 })
    }

    pub fn config(&self) -> &SpaceMouseConfig {
        &self.cfg
    }

    /// One motion reading in device counts (x y z rx ry rz as libspnav reports them).
    pub fn motion(&mut self, counts: &[i32; 6]) {
        for i in 0..6 {
            self.raw[i] = counts[i] as f64 / self.cfg.full_scale;
        }
    }

    /// A button edge at time `now` [s]; returns true when the press was accepted (not bounce).
    /// Buttons 0 and 1 switch modes; every accepted press is reported so a caller can give
    /// other buttons other jobs (e.g. starting a recording).
    pub fn button(&mut self, button: usize, pressed: bool, now: f64) -> bool {
        if button >= 16 {
            return false;
        }
        let was = self.button_down[button];
        self.button_down[button] = pressed;
        if !pressed || was {
            return false;
        }
        if now - self.last_accept[button] < self.cfg.debounce {
            self.bounces += 1;
            return false;
        }
        self.last_accept[button] = now;
        self.presses += 1;
        self.mode = match (button, self.mode) {
            (0, Mode::Autonomous) => Mode::Teleoperation,
            (0, _) => Mode::Autonomous,
            (1, Mode::Collaboration) => Mode::Teleoperation,
            (1, _) => Mode::Collaboration,
            (_, m) => m,
        };
        true
    }

    /// Advances the drift filter by `dt` [s] and returns the twist [m/s, rad/s, device axes]:
    /// zero in autonomous mode, zero on the free axis in collaboration mode.
    pub fn twist(&mut self, dt: f64) -> Vector6<f64> {
        let at_rest = self.raw.iter().all(|r| r.abs() < self.cfg.drift_window);
        if at_rest && dt.is_finite() && dt > 0.0 {
            let a = (dt / self.cfg.drift_time).min(1.0);
            self.bias += (self.raw - self.bias) * a;
        }
        let mut tw = Vector6::zeros();
        for i in 0..6 {
            let s = if i < 3 { self.cfg.linear_scale } else { self.cfg.angular_scale };
            tw[i] = dead_band(self.raw[i] - self.bias[i], self.cfg.dead_band) * s;
        }
        match self.mode {
            Mode::Autonomous => Vector6::zeros(),
            Mode::Collaboration => {
                tw[self.cfg.free_axis] = 0.0;
                tw
            }
            Mode::Teleoperation => tw,
        }
    }
}

/// What one [`SpaceMouseFollower::step`] produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpaceMouseSample {
    pub time: f64,
    pub mode: Mode,
    /// Twist commanded this tick [m/s, rad/s, robot base].
    pub twist: Vector6<f64>,
    /// Integrated impedance target and the robot's tool pose (robot base).
    pub target_position: Vector3<f64>,
    pub target_orientation: UnitQuaternion<f64>,
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
    pub controller_status: Status,
}

/// The SpaceMouse follower: twist → target (eq 7.32, integrated in the robot base) → the
/// default impedance controller on the built-in Panda simulator. Construction allocates;
/// [`Self::step`] does not.
pub struct SpaceMouseFollower {
    pub filter: SpaceMouseFilter,
    integrator: SpaceMouseIntegrator,
    pub sim: Simulator,
    pub controller: TaskController,
    input: ControlInput,
    output: ControlOutput,
    stiffness: [f64; 6],
    mode_applied: Mode,
    /// Tool pose at the start (robot base).
    pub start_position: Vector3<f64>,
    pub start_orientation: UnitQuaternion<f64>,
    pub time: f64,
}

impl SpaceMouseFollower {
    /// A follower at the Panda's ready pose; `device_rotation` maps device axes to the robot base.
    pub fn new(cfg: SpaceMouseConfig, device_rotation: Matrix3<f64>) -> Result<Self, String> {
        let r = device_rotation;
        if !r.iter().all(|v| v.is_finite()) || (r.transpose() * r - Matrix3::identity()).amax() > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
            return Err("spacemouse device rotation: must be a rotation matrix".into());
        }
        let filter = SpaceMouseFilter::new(cfg).map_err(|e| e.to_string())?;
        let model = teleskill::panda::panda();
        let q0 = teleskill::panda::Q_READY;
        let sim = Simulator::new(&model, SimConfig::default(), &q0).map_err(|e| e.to_string())?;
        let (r0, p0) = sim.tip();
        let (q_start, p0) = (quaternion_from_matrix(r0), *p0);
        let ccfg = ControllerConfig::panda(&model);
        let stiffness = ccfg.impedance.stiffness;
        let controller = TaskController::new(&model, ccfg).map_err(|e| e.to_string())?;
        let mut integrator = SpaceMouseIntegrator::new(p0, q_start);
        // the filter has applied dead band and scales already
        integrator.dead_band = 0.0;
        integrator.linear_scale = 1.0;
        integrator.angular_scale = 1.0;
        integrator.device_rotation = device_rotation;
        Ok(SpaceMouseFollower {
            filter,
            integrator,
            input: ControlInput::at_rest(&q0, p0, q_start),
            output: ControlOutput::default(),
            sim,
            controller,
            stiffness,
            mode_applied: Mode::Teleoperation,
            start_position: p0,
            start_orientation: q_start,
            time: 0.0,
        })
    }

    /// One 1 kHz tick of `dt` [s] with the filter's latest reading (feed it with
    /// [`SpaceMouseFilter::motion`] / [`SpaceMouseFilter::button`] as events arrive).
    pub fn step(&mut self, dt: f64) -> SpaceMouseSample {
        let tw_dev = self.filter.twist(dt);
        let mode = self.filter.mode;
        if mode != self.mode_applied {
            // collaboration: zero stiffness on the free axis (filtered in the controller, no step)
            let mut k = self.stiffness;
            if mode == Mode::Collaboration {
                k[self.filter.config().free_axis] = 0.0;
            }
            let _ = self.controller.set_stiffness(k);
            if self.mode_applied == Mode::Collaboration {
                // leaving collaboration: hold where the person left the robot on the free axis
                let (_, p) = self.sim.tip();
                let axis = self.filter.config().free_axis;
                if axis < 3 {
                    self.integrator.position[axis] = p[axis];
                }
            }
            self.mode_applied = mode;
        }
        let (tp, tq) = self.integrator.update(&tw_dev, dt);
        let r = self.integrator.device_rotation;
        let lin = r * Vector3::new(tw_dev[0], tw_dev[1], tw_dev[2]);
        let ang = r * Vector3::new(tw_dev[3], tw_dev[4], tw_dev[5]);
        self.input.time = self.time;
        self.input.q = Vector7::from_column_slice(self.sim.q.as_slice());
        self.input.dq = Vector7::from_column_slice(self.sim.dq.as_slice());
        self.input.wrench_ext = self.sim.measured_wrench();
        self.input.target_position = tp;
        self.input.target_orientation = tq;
        self.input.target_velocity = Vector6::zeros();
        self.input.target_acceleration = Vector6::zeros();
        self.input.target_time = self.time;
        let status = self.controller.step(&self.input, &mut self.output);
        let _ = self.sim.step(&self.output.tau);
        self.time += dt;
        let (rr, p) = self.sim.tip();
        SpaceMouseSample {
            time: self.time,
            mode,
            twist: Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z),
            target_position: tp,
            target_orientation: tq,
            position: *p,
            orientation: quaternion_from_matrix(rr),
            controller_status: status,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_matches_the_c_driver_numbers() {
        // the same cases as cpp/spacemouse/test_spacemouse_filter.c
        let mut f = SpaceMouseFilter::new(SpaceMouseConfig::default()).unwrap();
        f.motion(&[350, -350, 0, 0, 0, 175]);
        let tw = f.twist(1e-3);
        assert!((tw[0] - 0.1).abs() < 1e-12 && (tw[1] + 0.1).abs() < 1e-12 && tw[2] == 0.0);
        assert!((tw[5] - (0.5 - 0.1) / 0.9 * 0.5).abs() < 1e-12);
        f.motion(&[30, 0, 0, 0, 0, 0]);
        assert_eq!(f.twist(1e-3)[0], 0.0);
        let mut f = SpaceMouseFilter::new(SpaceMouseConfig::default()).unwrap();
        f.motion(&[20, 0, 0, 0, 0, 0]);
        for _ in 0..3000 {
            f.twist(1e-3);
        }
        assert!((f.bias[0] - 20.0 / 350.0 * (1.0 - (-3.0f64).exp())).abs() < 1e-4);
        assert!(f.button(0, true, 1.0) && f.mode == Mode::Autonomous);
        f.button(0, false, 1.01);
        assert!(!f.button(0, true, 1.02) && f.bounces == 1 && f.mode == Mode::Autonomous);
        f.button(1, true, 1.3);
        assert_eq!(f.mode, Mode::Collaboration);
        assert!(!f.button(99, true, 2.0));
        assert!(SpaceMouseFilter::new(SpaceMouseConfig { dead_band: 1.0, ..Default::default() }).is_err());
        assert!(SpaceMouseFilter::new(SpaceMouseConfig { free_axis: 6, ..Default::default() }).is_err());
    }

    #[test]
    fn the_simulated_robot_moves_the_commanded_way() {
        let mut fo = SpaceMouseFollower::new(SpaceMouseConfig::default(), Matrix3::identity()).unwrap();
        // half a second of +x at 200 counts, then 1 s at rest
        fo.filter.motion(&[200, 0, 0, 0, 0, 0]);
        for _ in 0..500 {
            fo.step(1e-3);
        }
        fo.filter.motion(&[0; 6]);
        let mut s = fo.step(1e-3);
        for _ in 0..1000 {
            s = fo.step(1e-3);
        }
        let v = (200.0 / 350.0 - 0.1) / 0.9 * 0.1;
        let d = s.position - fo.start_position;
        assert!((s.target_position.x - fo.start_position.x - 0.5 * v).abs() < 1e-9);
        assert!((d.x - 0.5 * v).abs() < 0.03 * 0.5 * v, "{d}");
        assert!(d.y.abs() < 5e-4 && d.z.abs() < 5e-4, "{d}");
        assert_eq!(s.controller_status, Status::Working);
    }
}
