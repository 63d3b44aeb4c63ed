//! Low-rate target bridge: targets arriving at 5–30 Hz (teleoperation, a learned policy), or
//! stepped by 10 cm / 90°, become a continuous 1 kHz reference with bounded velocity,
//! acceleration and jerk (online trajectory filtering), so the controller never sees a step.
//!
//! Per 3-vector (position, and orientation as a rotation vector relative to the reference),
//! a cascade runs each tick: desired speed v* = min(k·|e|, v_max, √(a_max·|e|)) along the error
//! e (the square-root term brakes in time), desired acceleration a* = k_v·(v* − v) clipped to
//! a_max, and the acceleration moves towards a* by at most j_max·dt. The jerk bound therefore
//! holds by construction; the reference then integrates v and x.

use crate::check_pos;
use crate::orientation::{exp_rotation, log_relative};
use crate::{ConfigError, Vector6};
use nalgebra::{UnitQuaternion, Vector3};

/// Default input watchdog of the bridge: off, because a bridge that is given one goal and then
/// stepped (a 10 cm step, a scripted move) is a supported use. A streaming source (teleoperation,
/// a policy) should set [`RECOMMENDED_STREAMING_TIMEOUT`] or its own bound.
pub const DEFAULT_INPUT_TIMEOUT: f64 = f64::INFINITY;
/// Input watchdog for a streaming source [s]: five periods of a 10 Hz policy.
pub const RECOMMENDED_STREAMING_TIMEOUT: f64 = 0.5;

/// Limits of the bridge, translation then rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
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
    /// Input watchdog [s]: when no (finite) target has arrived for this long, the bridge stops
    /// heading for the last one and brakes to rest within its limits (a teleoperation link or a
    /// policy that died must not leave the arm travelling). `f64::INFINITY` disables it.
    pub input_timeout: f64,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        BridgeConfig {
            gain: [4.0, 4.0],
            velocity_gain: [12.0, 12.0],
            max_velocity: [0.5, 1.0],
            max_acceleration: [2.0, 4.0],
            max_jerk: [40.0, 80.0],
            input_timeout: DEFAULT_INPUT_TIMEOUT,
        }
    }
}

impl BridgeConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        for k in 0..2 {
            check_pos("bridge.gain", self.gain[k])?;
            check_pos("bridge.velocity_gain", self.velocity_gain[k])?;
            check_pos("bridge.max_velocity", self.max_velocity[k])?;
            check_pos("bridge.max_acceleration", self.max_acceleration[k])?;
            check_pos("bridge.max_jerk", self.max_jerk[k])?;
        }
        if !(self.input_timeout > 0.0) {
            return Err(ConfigError { field: "bridge.input_timeout".into(), reason: "must be > 0 (infinity disables the watchdog)" });
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy)]
struct Axis3 {
    v: Vector3<f64>,
    a: Vector3<f64>,
}

impl Axis3 {
    fn advance(&mut self, e: Vector3<f64>, cfg: &BridgeConfig, k: usize, dt: f64) -> Vector3<f64> {
        let dist = e.norm();
        let speed = (cfg.gain[k] * dist).min(cfg.max_velocity[k]).min((cfg.max_acceleration[k] * dist).sqrt());
        let v_star = if dist > 0.0 { e * (speed / dist) } else { Vector3::zeros() };
        let mut a_star = (v_star - self.v) * cfg.velocity_gain[k];
        let an = a_star.norm();
        if an > cfg.max_acceleration[k] {
            a_star *= cfg.max_acceleration[k] / an;
        }
        let mut da = a_star - self.a;
        let step = cfg.max_jerk[k] * dt;
        let dn = da.norm();
        if dn > step {
            da *= step / dn;
        }
        self.a += da;
        self.v += self.a * dt;
        self.v * dt
    }
}

/// One 1 kHz reference sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
    /// Twist [m/s, rad/s, base] and acceleration [m/s², rad/s²].
    pub velocity: Vector6,
    pub acceleration: Vector6,
}

/// Where a reference at `position`/`orientation`, moving at `linear`/`angular` velocity (base
/// axes), comes to rest under the bridge's acceleration limits: p + v·|v|/(2·a_max), and the
/// rotation likewise. The goal the bridge latches when its input goes stale (and the policy
/// executor when a policy does), so the reference stops without turning back.
pub fn stopping_pose(cfg: &BridgeConfig, position: &Vector3<f64>, orientation: &UnitQuaternion<f64>, linear: &Vector3<f64>, angular: &Vector3<f64>) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let stop = |v: &Vector3<f64>, a: f64| v * (v.norm() / (2.0 * a));
    (position + stop(linear, cfg.max_acceleration[0]), exp_rotation(&stop(angular, cfg.max_acceleration[1])) * orientation)
}

/// The bridge state. `set_target` at any rate, `step` at 1 kHz.
#[derive(Debug, Clone)]
pub struct TargetBridge {
    cfg: BridgeConfig,
    position: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    lin: Axis3,
    ang: Axis3,
    goal_position: Vector3<f64>,
    goal_orientation: UnitQuaternion<f64>,
    /// Targets rejected because they were not finite.
    pub rejected: u64,
    /// Time since the last accepted target [s] (advanced by `step`).
    since_target: f64,
    stale: bool,
    /// How many times the input watchdog fired (each silence counts once).
    pub stale_events: u64,
}

impl TargetBridge {
    /// Starts at rest at the given pose (normally the robot's current pose).
    pub fn new(cfg: BridgeConfig, position: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let z = Axis3 { v: Vector3::zeros(), a: Vector3::zeros() };
        Ok(TargetBridge {
            cfg,
            position,
            orientation,
            lin: z,
            ang: z,
            goal_position: position,
            goal_orientation: orientation,
            rejected: 0,
            since_target: 0.0,
            stale: false,
            stale_events: 0,
        })
    }

    /// A new (low-rate) target; non-finite targets are ignored and counted.
    pub fn set_target(&mut self, position: Vector3<f64>, orientation: UnitQuaternion<f64>) {
        if position.iter().chain(orientation.coords.iter()).all(|v| v.is_finite()) {
            self.goal_position = position;
            self.goal_orientation = orientation;
            self.since_target = 0.0;
            self.stale = false;
        } else {
            self.rejected += 1;
        }
    }

    /// True while the input watchdog holds the bridge (no target for `input_timeout`).
    pub fn is_stale(&self) -> bool {
        self.stale
    }

    /// Advances by `dt` [s] and returns the reference. When the input watchdog fires, the goal
    /// becomes the point where the reference can come to rest from its current velocity at
    /// `max_acceleration` (x + v·|v|/(2a)), so it brakes without reversing.
    pub fn step(&mut self, dt: f64) -> Reference {
        self.since_target += dt;
        if !self.stale && self.since_target > self.cfg.input_timeout {
            self.stale = true;
            self.stale_events += 1;
            (self.goal_position, self.goal_orientation) = stopping_pose(&self.cfg, &self.position, &self.orientation, &self.lin.v, &self.ang.v);
        }
        let dp = self.lin.advance(self.goal_position - self.position, &self.cfg, 0, dt);
        self.position += dp;
        let e_o = log_relative(&self.orientation, &self.goal_orientation);
        let dw = self.ang.advance(e_o, &self.cfg, 1, dt);
        self.orientation = exp_rotation(&dw) * self.orientation;
        Reference {
            position: self.position,
            orientation: self.orientation,
            velocity: Vector6::new(self.lin.v.x, self.lin.v.y, self.lin.v.z, self.ang.v.x, self.ang.v.y, self.ang.v.z),
            acceleration: Vector6::new(self.lin.a.x, self.lin.a.y, self.lin.a.z, self.ang.a.x, self.ang.a.y, self.ang.a.z),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_target_becomes_jerk_limited_without_overshoot() {
        let cfg = BridgeConfig::default();
        let q0 = UnitQuaternion::identity();
        let mut b = TargetBridge::new(cfg.clone(), Vector3::zeros(), q0).unwrap();
        let goal_q = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        b.set_target(Vector3::new(0.1, 0.0, 0.0), goal_q);
        let dt = 1e-3;
        let mut prev = b.step(dt);
        let mut max_x: f64 = 0.0;
        let mut max_jerk: f64 = 0.0;
        let mut max_v: f64 = 0.0;
        for _ in 0..4000 {
            let r = b.step(dt);
            max_x = max_x.max(r.position.x);
            max_v = max_v.max(r.velocity.fixed_rows::<3>(0).norm());
            max_jerk = max_jerk.max((r.acceleration - prev.acceleration).fixed_rows::<3>(0).norm() / dt);
            prev = r;
        }
        assert!((prev.position.x - 0.1).abs() < 1e-4, "{}", prev.position.x);
        assert!(max_x < 0.1 + 1e-3, "overshoot {max_x}");
        assert!(max_jerk <= cfg.max_jerk[0] + 1e-6, "jerk {max_jerk}");
        assert!(max_v <= cfg.max_velocity[0] + 1e-2, "v {max_v}");
        assert!(prev.orientation.angle_to(&goal_q) < 1e-3, "{}", prev.orientation.angle_to(&goal_q));
    }

    #[test]
    fn input_watchdog_brakes_to_rest_when_targets_stop() {
        let cfg = BridgeConfig { input_timeout: RECOMMENDED_STREAMING_TIMEOUT, ..BridgeConfig::default() };
        let q0 = UnitQuaternion::identity();
        let mut b = TargetBridge::new(cfg.clone(), Vector3::zeros(), q0).unwrap();
        let dt = 1e-3;
        // a 10 Hz source that dies after 0.3 s while heading for a goal 2 m away
        let mut last = b.step(dt);
        for k in 0..3000 {
            if k % 100 == 0 && k <= 300 {
                b.set_target(Vector3::new(2.0, 0.0, 0.0), q0);
            }
            last = b.step(dt);
            if k < 300 + (cfg.input_timeout / dt) as usize - 1 {
                assert!(!b.is_stale(), "stale at {k}");
            }
        }
        assert!(b.is_stale());
        assert_eq!(b.stale_events, 1);
        // at rest, well short of the dead source's goal; travel bounded by what 0.8 s at
        // ≤ 0.5 m/s plus the braking distance allows
        assert!(last.velocity.norm() < 1e-6, "{}", last.velocity.norm());
        assert!(last.position.x > 0.05 && last.position.x < 0.5 * 0.8 + 0.5 * 0.5 / (2.0 * 2.0) + 1e-3, "{}", last.position.x);
        // a new target revives it
        b.set_target(Vector3::new(0.0, 0.0, 0.0), q0);
        assert!(!b.is_stale());
        for k in 0..4000 {
            if k % 100 == 0 {
                b.set_target(Vector3::new(0.0, 0.0, 0.0), q0); // a live 10 Hz source
            }
            last = b.step(dt);
        }
        assert!(!b.is_stale());
        assert!(last.position.norm() < 1e-3, "{}", last.position.norm());
        let mut c = cfg;
        c.input_timeout = f64::NAN;
        assert!(TargetBridge::new(c.clone(), Vector3::zeros(), q0).is_err());
        c.input_timeout = f64::INFINITY;
        assert!(TargetBridge::new(c, Vector3::zeros(), q0).is_ok());
    }
}
