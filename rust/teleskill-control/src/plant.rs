//! A realistic simulated arm: the [`Simulator`] of a *perturbed* copy of the controller's model,
//! with joint friction, imperfect sensing and actuation delay, seeded and reproducible.
//!
//! What differs from the ideal simulator ([`PlantConfig::realistic`] values, issue 14):
//! - **Model mismatch**: every link mass scaled by an independent factor in 1 ± `mass_error`
//!   (10 %), its rotational inertia by the same factor (same shape, density changed), its centre
//!   of mass moved by a random vector of length ≤ `com_error` (5 mm). The payloads (hand, load)
//!   are not perturbed: they are what the user declared. [`perturbed_model`].
//! - **Joint friction**: [`crate::friction::JointFriction`] with Coulomb levels drawn uniformly
//!   in [`coulomb_min`, `coulomb_max`] (0.3–0.8 N·m) and viscous 0.1 N·m·s/rad, integrated
//!   linearly implicitly by the simulator.
//! - **Gravity**: with `firmware_gravity` (default) the "robot" adds g(q) of the *nominal* model
//!   to the command, as a Franka adds g of its own model — the true arm feels g_true, so the
//!   difference is a disturbance. Without it the command must carry gravity (the controller's
//!   `gravity_compensation`).
//! - **Actuation delay**: the torque commanded at cycle k acts during cycle k + `delay_cycles`
//!   (1); before the first command, zero (plus firmware gravity).
//! - **Encoders**: q rounded to multiples of `encoder_resolution` (2e-5 rad).
//! - **Velocity**: backward differences of the quantised q, low-passed by a first-order filter
//!   with cutoff `velocity_cutoff_hz` (200 Hz; α = 1 − exp(−2π·f_c·dt)).
//! - **F/T sensor** at the tip (flange) frame: reads the environment's wrench on the tool in
//!   sensor axes, plus the tool's weight (the end-effector payload), a constant bias and white
//!   Gaussian noise (σ `ft_force_noise` 0.3 N, `ft_torque_noise` 0.02 N·m). The reading goes
//!   through the library's [`WrenchPipeline`] (tool-gravity compensation with the nominal
//!   payload, Kalman filter with R = σ² and a random-walk Q giving a `ft_filter_hz` (30 Hz)
//!   steady-state bandwidth), tared at the start from 500 readings. The inertial load of the
//!   tool on the sensor is not modelled (quasi-static sensor).
//!
//! The noise generator is SplitMix64 (Steele, Lea, Flood, "Fast splittable pseudorandom number
//! generators", OOPSLA 2014) with Box–Muller normals: the same seed gives the same plant and
//! the same noise on every platform. [`RealisticPlant::step`] allocates nothing.

use crate::friction::JointFriction;
use crate::sim::{SimConfig, Simulator};
use crate::{Vector6, Vector7};
use nalgebra::{Matrix3, Vector3};
use teleskill::dynamics::{gravity, DynamicsData7};
use teleskill::RobotModel;
use teleskill_filters::kalman::Gate;
use teleskill_filters::wrench::{default_ft_kalman, ToolPayload, WrenchInput, WrenchPipeline, WrenchPipelineConfig};

/// Longest supported actuation delay [cycles].
pub const MAX_DELAY_CYCLES: usize = 8;

/// Settings of [`RealisticPlant`]; see the module doc for what each does.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Seed of the model perturbation, friction draw and sensor noise.
    pub seed: u64,
    /// Relative link-mass error bound (0.1 = ±10 %).
    pub mass_error: f64,
    /// Centre-of-mass displacement bound [m].
    pub com_error: f64,
    /// Coulomb friction range [N·m] (drawn per joint, uniform).
    pub coulomb_min: f64,
    pub coulomb_max: f64,
    /// Breakaway / Coulomb ratio F_s/F_c (1 = no Stribeck hump).
    pub static_ratio: f64,
    /// Viscous friction [N·m·s/rad].
    pub viscous: f64,
    /// Friction regularisation velocity v_ε [rad/s].
    pub smoothing_velocity: f64,
    /// Reflected rotor inertia per joint [kg·m²] (known to the plant only).
    pub armature: [f64; 7],
    /// The robot adds the nominal model's gravity to the command (Franka-like).
    pub firmware_gravity: bool,
    /// Actuation delay [cycles], 0..=MAX_DELAY_CYCLES.
    pub delay_cycles: usize,
    /// Encoder resolution [rad] (0: exact).
    pub encoder_resolution: f64,
    /// Cutoff of the velocity low-pass [Hz] (infinite: raw differences).
    pub velocity_cutoff_hz: f64,
    /// F/T noise standard deviations [N], [N·m].
    pub ft_force_noise: f64,
    pub ft_torque_noise: f64,
    /// Constant F/T bias magnitude bound per axis [N], [N·m] (removed by the tare).
    pub ft_force_bias: f64,
    pub ft_torque_bias: f64,
    /// Steady-state bandwidth of the F/T Kalman filter [Hz].
    pub ft_filter_hz: f64,
}

impl PlantConfig {
    /// No mismatch, no friction, exact sensing, no delay (the F/T filter still runs, on a
    /// noise-free reading, at a high bandwidth). Firmware gravity on.
    pub fn ideal() -> Self {
        PlantConfig {
            seed: 0,
            mass_error: 0.0,
            com_error: 0.0,
            coulomb_min: 0.0,
            coulomb_max: 0.0,
            static_ratio: 1.0,
            viscous: 0.0,
            smoothing_velocity: crate::friction::DEFAULT_SMOOTHING_VELOCITY,
            armature: [0.0; 7],
            firmware_gravity: true,
            delay_cycles: 0,
            encoder_resolution: 0.0,
            velocity_cutoff_hz: f64::INFINITY,
            ft_force_noise: 0.0,
            ft_torque_noise: 0.0,
            ft_force_bias: 0.0,
            ft_torque_bias: 0.0,
            ft_filter_hz: 200.0,
        }
    }

    /// The realistic plant of issue 14 (module doc), drawn from `seed`.
    pub fn realistic(seed: u64) -> Self {
        PlantConfig {
            seed,
            mass_error: 0.10,
            com_error: 0.005,
            coulomb_min: 0.3,
            coulomb_max: 0.8,
            static_ratio: 1.0,
            viscous: 0.1,
            delay_cycles: 1,
            encoder_resolution: 2e-5,
            velocity_cutoff_hz: 200.0,
            ft_force_noise: 0.3,
            ft_torque_noise: 0.02,
            ft_force_bias: 2.0,
            ft_torque_bias: 0.2,
            ft_filter_hz: 30.0,
            ..Self::ideal()
        }
    }

    /// Checks every field (names the first bad one).
    pub fn validate(&self) -> Result<(), String> {
        let nonneg = [
            ("mass_error", self.mass_error),
            ("com_error", self.com_error),
            ("coulomb_min", self.coulomb_min),
            ("coulomb_max", self.coulomb_max),
            ("viscous", self.viscous),
            ("encoder_resolution", self.encoder_resolution),
            ("ft_force_noise", self.ft_force_noise),
            ("ft_torque_noise", self.ft_torque_noise),
            ("ft_force_bias", self.ft_force_bias),
            ("ft_torque_bias", self.ft_torque_bias),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("plant config {name}: must be finite and ≥ 0"));
            }
        }
        if !(self.mass_error < 0.9) {
            return Err("plant config mass_error: must be < 0.9 (masses stay positive)".into());
        }
        if self.coulomb_max < self.coulomb_min {
            return Err("plant config coulomb_max: must be ≥ coulomb_min".into());
        }
        if !(self.static_ratio.is_finite() && self.static_ratio >= 1.0) {
            return Err("plant config static_ratio: must be finite and ≥ 1".into());
        }
        if !(self.smoothing_velocity.is_finite() && self.smoothing_velocity > 0.0) {
            return Err("plant config smoothing_velocity: must be finite and > 0".into());
        }
        if !self.armature.iter().all(|a| a.is_finite() && *a >= 0.0) {
            return Err("plant config armature: must be finite and ≥ 0".into());
        }
        if self.delay_cycles > MAX_DELAY_CYCLES {
            return Err(format!("plant config delay_cycles: must be ≤ {MAX_DELAY_CYCLES}"));
        }
        if !(self.velocity_cutoff_hz > 0.0) {
            return Err("plant config velocity_cutoff_hz: must be > 0 (infinity: no filter)".into());
        }
        if !(self.ft_filter_hz.is_finite() && self.ft_filter_hz > 0.0) {
            return Err("plant config ft_filter_hz: must be finite and > 0".into());
        }
        Ok(())
    }
}

/// SplitMix64 (module doc) with Box–Muller normals.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng { state: seed, spare: None }
    }
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
    /// Uniform in the ball of radius `r`.
    pub fn in_ball(&mut self, r: f64) -> Vector3<f64> {
        loop {
            let v = Vector3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            if v.norm_squared() <= 1.0 {
                return v * r;
            }
        }
    }
}

/// A copy of `nominal` with every link's mass (and rotational inertia) scaled by a factor in
/// 1 ± `mass_error` and its centre of mass moved by ≤ `com_error` [m], drawn from `rng`;
/// payloads unchanged.
pub fn perturbed_model(nominal: &RobotModel, mass_error: f64, com_error: f64, rng: &mut Rng) -> Result<RobotModel, teleskill::Error> {
    let mut m = nominal.clone();
    for j in m.joints.iter_mut() {
        let scale = 1.0 + rng.range(-mass_error, mass_error);
        j.inertia.mass *= scale;
        j.inertia.inertia_com *= scale;
        if j.inertia.mass > 0.0 {
            j.inertia.com += rng.in_ball(com_error);
        }
    }
    // re-derive the last body with the payloads (the model keeps them apart)
    let ee = *m.end_effector();
    m.set_end_effector(ee)?;
    Ok(m)
}

/// The realistic plant (module doc). `step` takes the controller's command; the `measured_*`
/// accessors are what a controller may read, [`Self::truth`] is the simulator underneath.
pub struct RealisticPlant {
    sim: Simulator,
    cfg: PlantConfig,
    nominal: RobotModel,
    nominal_data: DynamicsData7,
    friction: [JointFriction; 7],
    delay: [Vector7; MAX_DELAY_CYCLES + 1],
    head: usize,
    rng: Rng,
    velocity_alpha: f64,
    q_meas: Vector7,
    q_prev: Vector7,
    dq_meas: Vector7,
    ft: WrenchPipeline<6>,
    ft_bias: Vector6,
    ft_tool: ToolPayload,
    ft_raw: Vector6,
    wrench_meas: Vector6,
    applied: Vector7,
}

impl RealisticPlant {
    /// A plant around `nominal` (the controller's model), starting at rest at `q0`. `sim`
    /// gives the step, plane contact and extra viscous damping; its `robot_adds_gravity` is
    /// replaced by `plant.firmware_gravity` (nominal gravity).
    pub fn new(nominal: &RobotModel, sim: SimConfig, plant: PlantConfig, q0: &[f64]) -> Result<Self, String> {
        plant.validate()?;
        if nominal.nq() != 7 || q0.len() != 7 {
            return Err(format!("realistic plant: a 7-DoF model and 7 joint positions are needed (model {}, q0 {})", nominal.nq(), q0.len()));
        }
        if !q0.iter().all(|v| v.is_finite()) {
            return Err("realistic plant: q0 must be finite".into());
        }
        let mut rng = Rng::new(plant.seed);
        let truth = perturbed_model(nominal, plant.mass_error, plant.com_error, &mut rng).map_err(|e| e.to_string())?;
        let mut friction = [JointFriction::NONE; 7];
        for f in friction.iter_mut() {
            let fc = rng.range(plant.coulomb_min, plant.coulomb_max);
            *f = JointFriction {
                coulomb: fc,
                static_level: fc * plant.static_ratio,
                viscous: plant.viscous,
                smoothing_velocity: plant.smoothing_velocity,
                ..JointFriction::NONE
            };
        }
        let dt = sim.dt;
        let mut s = Simulator::new(&truth, SimConfig { robot_adds_gravity: false, ..sim }, q0).map_err(|e| e.to_string())?;
        s.set_joint_friction(&friction).map_err(|e| e.to_string())?;
        s.set_armature(&plant.armature).map_err(|e| e.to_string())?;
        let nominal_data = DynamicsData7::new(nominal).map_err(|e| e.to_string())?;
        // F/T: the hand (end-effector payload) hangs on the sensor
        let ee = nominal.end_effector();
        let tool = ToolPayload { mass: ee.mass, com_in_flange: ee.com };
        let r_force = plant.ft_force_noise.max(1e-3).powi(2);
        let r_torque = plant.ft_torque_noise.max(1e-4).powi(2);
        let r = [r_force, r_force, r_force, r_torque, r_torque, r_torque];
        // steady-state gain K of a random walk filtered at f_c: K = 1 − exp(−2π f_c dt);
        // Q·dt = R·K²/(1 − K) gives that gain (scalar Riccati equation at steady state)
        let k = 1.0 - (-2.0 * std::f64::consts::PI * plant.ft_filter_hz * dt).exp();
        let k = k.min(0.99);
        let q: [f64; 6] = std::array::from_fn(|i| r[i] * k * k / ((1.0 - k) * dt));
        let kalman = default_ft_kalman(dt, &q, &r, Gate::Off).map_err(|e| e.to_string())?;
        let ft = WrenchPipeline::new(WrenchPipelineConfig::new(tool), kalman).map_err(|e| e.to_string())?;
        let ft_bias = Vector6::new(
            rng.range(-plant.ft_force_bias, plant.ft_force_bias),
            rng.range(-plant.ft_force_bias, plant.ft_force_bias),
            rng.range(-plant.ft_force_bias, plant.ft_force_bias),
            rng.range(-plant.ft_torque_bias, plant.ft_torque_bias),
            rng.range(-plant.ft_torque_bias, plant.ft_torque_bias),
            rng.range(-plant.ft_torque_bias, plant.ft_torque_bias),
        );
        let velocity_alpha = if plant.velocity_cutoff_hz.is_infinite() {
            1.0
        } else {
            1.0 - (-2.0 * std::f64::consts::PI * plant.velocity_cutoff_hz * dt).exp()
        };
        let mut p = RealisticPlant {
            sim: s,
            cfg: plant,
            nominal: nominal.clone(),
            nominal_data,
            friction,
            delay: [Vector7::zeros(); MAX_DELAY_CYCLES + 1],
            head: 0,
            rng,
            velocity_alpha,
            q_meas: Vector7::zeros(),
            q_prev: Vector7::zeros(),
            dq_meas: Vector7::zeros(),
            ft,
            ft_bias,
            ft_tool: tool,
            ft_raw: Vector6::zeros(),
            wrench_meas: Vector6::zeros(),
            applied: Vector7::zeros(),
        };
        p.quantise();
        p.q_prev = p.q_meas;
        // tare from the mean of 500 contact-free readings at the start pose
        let mut mean = Vector6::zeros();
        for _ in 0..500 {
            p.read_ft();
            mean += p.ft_raw / 500.0;
        }
        let o_r_ee = *p.sim.tip().0;
        p.ft.tare(&WrenchInput { raw_in_sensor: mean, o_r_ee }).map_err(|e| e.to_string())?;
        p.sense_wrench();
        Ok(p)
    }

    fn quantise(&mut self) {
        let res = self.cfg.encoder_resolution;
        for i in 0..7 {
            self.q_meas[i] = if res > 0.0 { (self.sim.q[i] / res).round() * res } else { self.sim.q[i] };
        }
    }

    /// One raw sensor reading (sensor = tip frame axes, about the tip origin).
    fn read_ft(&mut self) {
        let r: Matrix3<f64> = *self.sim.tip().0;
        let w = self.sim.measured_wrench();
        let f = r.transpose() * Vector3::new(w[0], w[1], w[2]);
        let t = r.transpose() * Vector3::new(w[3], w[4], w[5]);
        let fg = r.transpose() * (self.sim.model().gravity * self.ft_tool.mass);
        let tg = self.ft_tool.com_in_flange.cross(&fg);
        for i in 0..3 {
            self.ft_raw[i] = f[i] + fg[i] + self.ft_bias[i] + self.cfg.ft_force_noise * self.rng.normal();
            self.ft_raw[i + 3] = t[i] + tg[i] + self.ft_bias[i + 3] + self.cfg.ft_torque_noise * self.rng.normal();
        }
    }

    fn sense_wrench(&mut self) {
        self.read_ft();
        let o_r_ee = *self.sim.tip().0;
        let _ = self.ft.step(&WrenchInput { raw_in_sensor: self.ft_raw, o_r_ee });
        self.wrench_meas = self.ft.output().in_base;
    }

    /// Advances one cycle with the controller's command `tau` [N·m] (in the controller's
    /// convention: without gravity when `firmware_gravity`). Non-finite entries act as 0.
    /// Allocation-free.
    pub fn step(&mut self, tau: &Vector7) -> Result<(), teleskill::Error> {
        let d = self.cfg.delay_cycles;
        let n = MAX_DELAY_CYCLES + 1;
        self.delay[self.head] = *tau;
        let acting = self.delay[(self.head + n - d) % n];
        self.head = (self.head + 1) % n;
        self.applied = acting.map(|t| if t.is_finite() { t } else { 0.0 });
        if self.cfg.firmware_gravity {
            gravity(&self.nominal, &mut self.nominal_data, self.sim.q.as_slice())?;
            for i in 0..7 {
                self.applied[i] += self.nominal_data.gravity_torque[i];
            }
        }
        let applied = self.applied;
        self.sim.step(&applied)?;
        self.quantise();
        for i in 0..7 {
            let raw = (self.q_meas[i] - self.q_prev[i]) / self.sim.cfg.dt;
            self.dq_meas[i] += self.velocity_alpha * (raw - self.dq_meas[i]);
        }
        self.q_prev = self.q_meas;
        self.sense_wrench();
        Ok(())
    }

    /// Measured (quantised) joint positions [rad].
    pub fn measured_q(&self) -> &Vector7 {
        &self.q_meas
    }
    /// Measured joint velocities (filtered differences) [rad/s].
    pub fn measured_dq(&self) -> &Vector7 {
        &self.dq_meas
    }
    /// Filtered contact wrench from the F/T pipeline, base axes, environment on robot, about
    /// the tip origin [N, N·m] (the controller's `wrench_ext`).
    pub fn measured_wrench(&self) -> &Vector6 {
        &self.wrench_meas
    }
    /// The F/T pipeline (covariances, counters).
    pub fn wrench_pipeline(&self) -> &WrenchPipeline<6> {
        &self.ft
    }
    /// Last raw F/T reading in the sensor frame [N, N·m].
    pub fn raw_wrench(&self) -> &Vector6 {
        &self.ft_raw
    }
    /// The torque that acted on the joints in the last step (delayed command + firmware
    /// gravity) [N·m].
    pub fn applied_torque(&self) -> &Vector7 {
        &self.applied
    }
    /// The true joint friction of each joint.
    pub fn friction(&self) -> &[JointFriction; 7] {
        &self.friction
    }
    /// The settings.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }
    /// The true (perturbed) simulated arm: state, model, contact.
    pub fn truth(&self) -> &Simulator {
        &self.sim
    }
    /// Mutable access to the true arm (external wrench, load).
    pub fn truth_mut(&mut self) -> &mut Simulator {
        &mut self.sim
    }
    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.sim.time
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perturbation_stays_within_its_bounds_and_is_seeded() {
        let nominal = teleskill::panda::panda();
        let a = perturbed_model(&nominal, 0.1, 0.005, &mut Rng::new(7)).unwrap();
        let b = perturbed_model(&nominal, 0.1, 0.005, &mut Rng::new(7)).unwrap();
        let c = perturbed_model(&nominal, 0.1, 0.005, &mut Rng::new(8)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        let mut max_rel = 0.0f64;
        for (jn, jp) in nominal.joints.iter().zip(&a.joints) {
            let rel = (jp.inertia.mass / jn.inertia.mass - 1.0).abs();
            assert!(rel <= 0.1 + 1e-12);
            assert!((jp.inertia.com - jn.inertia.com).norm() <= 0.005 + 1e-12);
            max_rel = max_rel.max(rel);
        }
        assert!(max_rel > 0.02, "the draw perturbed nothing: {max_rel}");
        assert_eq!(a.end_effector(), nominal.end_effector());
    }

    #[test]
    fn rng_normals_have_unit_variance() {
        let mut r = Rng::new(1);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = r.normal();
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "{mean} {var}");
    }
}
