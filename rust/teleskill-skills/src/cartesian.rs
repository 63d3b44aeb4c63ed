//! Composite Cartesian DMP: a position DMP and a unit-quaternion orientation DMP sharing one
//! integrated canonical system (thesis §4.3.1, eqs. 4.11–4.16), with phase stopping, temporal
//! coupling for moving goals (eqs. 4.20–4.22), a non-zero goal (junction) velocity and an additive
//! coupling term for the human correction H (eq. 5.10).
//!
//! The attractor is not the fixed goal but a minimum-jerk transport from the start to the goal
//! (see `CartesianDmp::position_transport`; Ijspeert et al. 2013's delayed goal with a fifth-order
//! profile): the forcing term only carries the demo's deviation from that transport, which makes
//! goal = start demos, constant-orientation demos generalised to a rotated goal and the start of
//! every rollout well-posed (no division by g − y₀, no acceleration step at t = 0).
//!
//! Model/state split: [`CartesianModel`] holds what learning produced (basis, weights, gains,
//! demonstrated geometry) and is never mutated by a rollout; [`CartesianDmp`] holds the phase, τ,
//! the pose and the spatial scaling, is sized at construction and steps without allocating.
//!
//! A position-only skill is a composite skill whose orientation weights are zero and whose
//! demonstrated orientation is constant: it keeps the start orientation (or rotates to a new goal
//! orientation along the minimum-jerk transport).

use crate::basis::{Basis, CanonicalSystem};
use crate::error::{check_finite, Error};
use crate::quat;
use crate::transform::{critically_damped_step, min_jerk, spatial_scaling3, validate_alpha_z, ScalingMode, MIN_DISPLACEMENT};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector6};

/// Largest magnitude accepted for a pose coordinate, a rotation or a velocity in a model, and for
/// a reference position in a rollout (a skill works in metres, radians and seconds: 1e6 is far
/// beyond any real value, and keeps every product in a rollout finite).
pub const MAX_MODEL_MAGNITUDE: f64 = 1e6;
/// Largest magnitude accepted for a forcing-term weight. Weights of the `diagonal` scaling mode
/// are divided by the demonstrated displacement (down to 1e-6), so they reach ~1e9 on legitimate
/// demos; 1e12 leaves room for that while keeping `S·f` (|S| ≤ 1e6·1e6) far from overflow.
pub const MAX_WEIGHT_MAGNITUDE: f64 = 1e12;


/// A Cartesian pose: position \[m\] and unit quaternion (w, x, y, z), both in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position \[m\], base frame.
    pub position: Vector3<f64>,
    /// Orientation, unit quaternion (Hamilton), base frame.
    pub orientation: Quaternion<f64>,
}

impl Pose {
    /// A pose from position and `[w, x, y, z]`.
    pub fn new(position: Vector3<f64>, wxyz: [f64; 4]) -> Pose {
        Pose { position, orientation: quat::from_wxyz(&wxyz) }
    }
}

/// Gains the weights were learned with; stored with the model because the weights depend on them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DmpGains {
    /// α_z of the transformation system (β_z = α_z/4, critical damping). Thesis Table 4.1: 60.
    pub alpha_z: f64,
    /// Canonical-system gain α_x.
    pub alpha_x: f64,
    /// Spatial scaling of the forcing term for new starts/goals.
    pub scaling: ScalingMode,
}

impl Default for DmpGains {
    fn default() -> Self {
        DmpGains { alpha_z: 60.0, alpha_x: CanonicalSystem::default().alpha_x, scaling: ScalingMode::RotationScale }
    }
}

impl DmpGains {
    /// Validates every gain.
    pub fn validate(&self) -> Result<(), Error> {
        validate_alpha_z(self.alpha_z)?;
        CanonicalSystem { alpha_x: self.alpha_x, phase_stop_gain: 0.0 }.validate()
    }
}

/// A learned composite Cartesian skill (immutable during rollouts).
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianModel {
    /// Gains used for learning.
    pub gains: DmpGains,
    /// Basis functions (N).
    pub basis: Basis,
    /// Weights, N rows of (position x,y,z | orientation x,y,z) in the demonstration's units/frame.
    pub weights: Vec<Vector6<f64>>,
    /// Demonstrated start pose.
    pub demo_start: Pose,
    /// Demonstrated goal pose.
    pub demo_goal: Pose,
    /// Demonstrated duration τ_d \[s\].
    pub demo_duration: f64,
    /// Demonstrated goal (junction) velocity \[m/s\], base frame; zero for a movement ending at rest.
    pub demo_goal_velocity: Vector3<f64>,
    /// Demonstrated goal (junction) angular velocity \[rad/s\], base frame; zero for a movement
    /// ending at rest (the orientation counterpart of `demo_goal_velocity`).
    pub demo_goal_angular_velocity: Vector3<f64>,
    /// Demonstrated orientation displacement at the start, `2 log(q_g,d * q̄₀,d)` \[rad\], on the
    /// branch the demonstration actually took (its norm exceeds π for rotations beyond 180°).
    pub demo_rotation: Vector3<f64>,
    /// Whether the demonstration carried orientation.
    pub has_orientation: bool,
    /// Whether the demonstrated start→goal displacement is a usable reference for spatial scaling
    /// (false for a loop / out-and-back demo: its shape is then used unscaled, see
    /// [`crate::transform::displacement_is_scalable`]).
    pub position_scalable: bool,
    /// The same for the demonstrated rotation (false for a constant orientation).
    pub orientation_scalable: bool,
}

impl CartesianModel {
    /// Demonstrated displacement `g_d − p₀_d` \[m\].
    pub fn demo_displacement(&self) -> Vector3<f64> {
        self.demo_goal.position - self.demo_start.position
    }

    /// Demonstrated orientation displacement (see the `demo_rotation` field) \[rad\].
    pub fn demo_rotation(&self) -> Vector3<f64> {
        self.demo_rotation
    }

    /// `2 log(q_g * q̄₀)` for a new start/goal, on the branch closest to the demonstrated rotation:
    /// at (or beyond) 180° the shortest path is ambiguous, and the demo's direction is kept.
    pub fn rotation_like_demo(&self, goal: &Quaternion<f64>, start: &Quaternion<f64>) -> Vector3<f64> {
        quat::rotation_near(goal, start, &self.demo_rotation)
    }

    /// Checks sizes and finiteness (used after loading from a file).
    pub fn validate(&self) -> Result<(), Error> {
        self.gains.validate()?;
        if self.weights.len() != self.basis.len() {
            return Err(Error::SizeMismatch { field: "weights", expected: self.basis.len(), got: self.weights.len() });
        }
        for w in &self.weights {
            check_finite("weights", w.as_slice())?;
            check_bounded("weights", w.as_slice(), MAX_WEIGHT_MAGNITUDE)?;
        }
        if !(self.demo_duration.is_finite() && self.demo_duration >= MIN_DURATION && self.demo_duration <= MAX_DURATION) {
            return Err(Error::InvalidConfig {
                field: "demo_duration",
                reason: format!("must be in [{MIN_DURATION}, {MAX_DURATION}] s, got {}", self.demo_duration),
            });
        }
        for (name, q) in [("demo_start", &self.demo_start), ("demo_goal", &self.demo_goal)] {
            check_finite(name, q.position.as_slice())?;
            check_bounded(name, q.position.as_slice(), MAX_MODEL_MAGNITUDE)?;
            check_finite(name, &quat::to_wxyz(&q.orientation))?;
            if (q.orientation.norm() - 1.0).abs() > 1e-6 {
                return Err(Error::InvalidConfig { field: "orientation", reason: format!("{name} quaternion is not unit") });
            }
        }
        check_finite("demo_rotation", self.demo_rotation.as_slice())?;
        check_bounded("demo_rotation", self.demo_rotation.as_slice(), MAX_MODEL_MAGNITUDE)?;
        check_finite("demo_goal_velocity", self.demo_goal_velocity.as_slice())?;
        check_bounded("demo_goal_velocity", self.demo_goal_velocity.as_slice(), MAX_MODEL_MAGNITUDE)?;
        check_finite("demo_goal_angular_velocity", self.demo_goal_angular_velocity.as_slice())?;
        check_bounded("demo_goal_angular_velocity", self.demo_goal_angular_velocity.as_slice(), MAX_MODEL_MAGNITUDE)
    }
}

/// Shortest duration \[s\] a skill may be learned with or rolled out over (one 1 kHz period: a
/// shorter one is not a motion a controller can follow).
pub const MIN_DURATION: f64 = 1e-3;
/// Longest duration \[s\] (one day).
pub const MAX_DURATION: f64 = 86_400.0;

/// A rollout needs at least one control period within its duration (`dt` > duration would give
/// a "rollout" of its start pose only).
fn check_period(dt: f64, duration: f64) -> Result<(), Error> {
    if dt > duration {
        return Err(Error::InvalidConfig { field: "dt", reason: format!("the period {dt} s exceeds the rollout duration {duration} s") });
    }
    Ok(())
}

fn check_bounded(field: &'static str, values: &[f64], limit: f64) -> Result<(), Error> {
    match values.iter().find(|v| v.abs() > limit) {
        None => Ok(()),
        Some(v) => Err(Error::InvalidConfig { field, reason: format!("|{v}| exceeds the limit {limit:e}") }),
    }
}

/// Rollout settings, validated once by [`CartesianDmp::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DmpConfig {
    /// Control period \[s\] (> 0).
    pub dt: f64,
    /// Nominal duration τ \[s\] for a motion the size of the demonstration (> 0); `None` = the demo's.
    pub duration: Option<f64>,
    /// Phase-stopping gain α_e \[1/m²\] (Ijspeert et al. 2013); 0 disables it.
    pub phase_stop_gain: f64,
    /// Temporal coupling gain γ \[1/s\] of eq. 4.20; 0 keeps τ fixed.
    pub temporal_coupling_gain: f64,
}

impl Default for DmpConfig {
    fn default() -> Self {
        DmpConfig { dt: 1e-3, duration: None, phase_stop_gain: 0.0, temporal_coupling_gain: 0.0 }
    }
}

impl DmpConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(Error::InvalidConfig { field: "dt", reason: format!("must be > 0, got {}", self.dt) });
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d >= MIN_DURATION && d <= MAX_DURATION) {
                return Err(Error::InvalidConfig {
                    field: "duration",
                    reason: format!("must be in [{MIN_DURATION}, {MAX_DURATION}] s, got {d}"),
                });
            }
        }
        CanonicalSystem { alpha_x: 1.0, phase_stop_gain: self.phase_stop_gain }.validate()?;
        if !(self.temporal_coupling_gain.is_finite() && self.temporal_coupling_gain >= 0.0) {
            return Err(Error::InvalidConfig {
                field: "temporal_coupling_gain",
                reason: format!("must be ≥ 0, got {}", self.temporal_coupling_gain),
            });
        }
        Ok(())
    }
}

/// What may change every cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianInput {
    /// Goal position g \[m\] (may move every step).
    pub goal_position: Vector3<f64>,
    /// Goal velocity ġ \[m/s\] (feed-forward for a moving goal; zero for a fixed goal).
    pub goal_velocity: Vector3<f64>,
    /// Goal orientation q_g (unit); changing it re-anchors the orientation error at the current pose.
    pub goal_orientation: Quaternion<f64>,
    /// Tracking error ε \[m\] of the robot w.r.t. the last reference, for phase stopping.
    pub tracking_error: f64,
    /// Additive coupling on the forcing term (position x,y,z | orientation x,y,z), e.g. the human
    /// correction H(·) of eq. 5.10; zero in autonomous mode (eq. 5.11).
    pub coupling: Vector6<f64>,
}

impl CartesianInput {
    /// A fixed goal, no tracking error, no coupling.
    pub fn fixed(goal: &Pose) -> CartesianInput {
        CartesianInput {
            goal_position: goal.position,
            goal_velocity: Vector3::zeros(),
            goal_orientation: goal.orientation,
            tracking_error: 0.0,
            coupling: Vector6::zeros(),
        }
    }
}

/// What a step produces (the reference for the controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianOutput {
    /// Reference position \[m\].
    pub position: Vector3<f64>,
    /// Reference velocity \[m/s\].
    pub velocity: Vector3<f64>,
    /// Reference acceleration \[m/s²\].
    pub acceleration: Vector3<f64>,
    /// Reference orientation (unit quaternion).
    pub orientation: Quaternion<f64>,
    /// Reference angular velocity \[rad/s\], base frame.
    pub angular_velocity: Vector3<f64>,
    /// Phase x ∈ (0, 1].
    pub phase: f64,
    /// Normalised canonical time s = t/τ (1 at the demonstrated end).
    pub canonical_time: f64,
    /// Current temporal scale τ \[s\].
    pub tau: f64,
}

impl Default for CartesianOutput {
    fn default() -> Self {
        CartesianOutput {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            orientation: Quaternion::identity(),
            angular_velocity: Vector3::zeros(),
            phase: 1.0,
            canonical_time: 0.0,
            tau: 1.0,
        }
    }
}

/// Step result; numbers are stable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Status {
    /// The primitive is running (s < 1).
    Working = 0,
    /// The demonstrated duration has elapsed (s ≥ 1); stepping further converges to the goal.
    Finished = 1,
    /// An input or the state was not finite; the state was left unchanged.
    NonFinite = -1,
}

/// Rollout state of a composite Cartesian DMP (phase, τ, pose, scaling).
#[derive(Debug, Clone)]
pub struct CartesianDmp {
    config: DmpConfig,
    canonical: CanonicalSystem,
    nominal_tau: f64,
    tau: f64,
    s: f64,
    x: f64,
    start: Pose,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    acceleration: Vector3<f64>,
    orientation: Quaternion<f64>,
    angular_velocity: Vector3<f64>,
    e_o: Vector3<f64>,
    z_o: Vector3<f64>,
    goal_orientation: Quaternion<f64>,
    /// Goal angular velocity ω_g \[rad/s\] of the last step (a change re-anchors like a new goal).
    goal_angular_velocity: Vector3<f64>,
    goal_position: Vector3<f64>,
    /// Rotation of the minimum-jerk orientation transport, `2 log(q_g q̄₀)` on the demo's branch.
    rotation: Vector3<f64>,
    scale_p: Matrix3<f64>,
    scale_o: Matrix3<f64>,
}

impl CartesianDmp {
    /// A rollout state for `model`, at the demonstrated start, aimed at the demonstrated goal.
    pub fn new(model: &CartesianModel, config: &DmpConfig) -> Result<CartesianDmp, Error> {
        config.validate()?;
        model.validate()?;
        let nominal_tau = config.duration.unwrap_or(model.demo_duration);
        check_period(config.dt, nominal_tau)?;
        let mut dmp = CartesianDmp {
            config: *config,
            canonical: CanonicalSystem { alpha_x: model.gains.alpha_x, phase_stop_gain: config.phase_stop_gain },
            nominal_tau,
            tau: nominal_tau,
            s: 0.0,
            x: 1.0,
            start: model.demo_start,
            position: model.demo_start.position,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            orientation: model.demo_start.orientation,
            angular_velocity: Vector3::zeros(),
            e_o: Vector3::zeros(),
            z_o: Vector3::zeros(),
            goal_orientation: model.demo_goal.orientation,
            goal_angular_velocity: Vector3::zeros(),
            goal_position: model.demo_goal.position,
            rotation: Vector3::zeros(),
            scale_p: Matrix3::identity(),
            scale_o: Matrix3::identity(),
        };
        dmp.reset(model, &model.demo_start, &Vector3::zeros(), &Vector3::zeros(), &model.demo_goal)?;
        Ok(dmp)
    }

    /// Restarts at `start` with velocity `velocity` \[m/s\] and angular velocity `angular_velocity`
    /// \[rad/s\] (non-zero when sequencing, eqs. 5.12–5.13), aimed at `goal`. Does not allocate.
    pub fn reset(
        &mut self,
        model: &CartesianModel,
        start: &Pose,
        velocity: &Vector3<f64>,
        angular_velocity: &Vector3<f64>,
        goal: &Pose,
    ) -> Result<(), Error> {
        check_finite("start", start.position.as_slice())?;
        check_finite("goal", goal.position.as_slice())?;
        check_finite("velocity", velocity.as_slice())?;
        check_finite("angular_velocity", angular_velocity.as_slice())?;
        for q in [&start.orientation, &goal.orientation] {
            check_finite("orientation", &quat::to_wxyz(q))?;
            if (q.norm() - 1.0).abs() > 1e-6 {
                return Err(Error::InvalidConfig { field: "orientation", reason: "quaternion is not unit".into() });
            }
        }
        self.start = *start;
        self.position = start.position;
        self.velocity = *velocity;
        self.acceleration = Vector3::zeros();
        self.orientation = start.orientation;
        self.angular_velocity = *angular_velocity;
        self.goal_position = goal.position;
        self.goal_orientation = goal.orientation;
        self.goal_angular_velocity = Vector3::zeros();
        self.scale_p = spatial_scaling3(
            model.gains.scaling,
            &model.demo_displacement(),
            &(goal.position - start.position),
            model.position_scalable,
        );
        let rotation = model.rotation_like_demo(&goal.orientation, &start.orientation);
        self.scale_o = spatial_scaling3(model.gains.scaling, &model.demo_rotation(), &rotation, model.orientation_scalable);
        self.rotation = rotation;
        self.s = 0.0;
        self.x = 1.0;
        self.tau = if self.config.temporal_coupling_gain > 0.0 {
            self.tau_attractor(model, &goal.position)
        } else {
            self.nominal_tau
        };
        // The orientation error is taken to the transport q_v(s), which starts at the start pose.
        self.e_o = Vector3::zeros();
        self.z_o = quat::error_rate_from_angular_velocity(&self.e_o, angular_velocity) * self.tau;
        Ok(())
    }

    /// τ_a = ‖e‖/‖e_d‖ · τ_d (eqs. 4.21–4.22) with e the current goal-minus-start displacement
    /// (position and orientation stacked) and e_d the demonstrated one.
    fn tau_attractor(&self, model: &CartesianModel, goal: &Vector3<f64>) -> f64 {
        let e = (goal - self.start.position).norm_squared()
            + quat::orientation_error(&self.goal_orientation, &self.start.orientation).norm_squared();
        let ed = model.demo_displacement().norm_squared() + model.demo_rotation().norm_squared();
        if ed < MIN_DISPLACEMENT * MIN_DISPLACEMENT {
            self.nominal_tau
        } else {
            (e / ed).sqrt() * self.nominal_tau
        }
    }

    /// Advances one control period: canonical system, position and orientation transformation
    /// systems, temporal coupling. Writes the reference into `out`. Allocation-free.
    ///
    /// Position (eqs. 4.11–4.12 written on the error to a moving attractor): `e = g_v(s) − p`,
    /// `τ²ë = −α_z(β_z e + τė) + S_p f(x) + H_p`, where `g_v` is the minimum-jerk transport from
    /// the start to the (junction) goal, see `position_transport`; the pose is `p = g_v − e`, so
    /// the attractor's velocity and acceleration are fed forward.
    /// Orientation (eqs. 4.13–4.16 on the same idea): `e_o = 2 log(q_v * q̄)` with the
    /// minimum-jerk rotation `q_v(s) = exp(m(s) r/2) q₀`, same dynamics with `S_o`.
    ///
    /// The orientation goal is held (ω_g = 0); [`CartesianDmp::step_with_goal_rate`] takes a
    /// moving orientation goal.
    pub fn step(&mut self, model: &CartesianModel, input: &CartesianInput, out: &mut CartesianOutput) -> Status {
        self.step_with_goal_rate(model, input, &Vector3::zeros(), out)
    }

    /// [`CartesianDmp::step`] with a moving orientation goal: `goal_angular_velocity` ω_g
    /// \[rad/s, base frame\] is the rate of `input.goal_orientation` (the full-pose counterpart of
    /// `input.goal_velocity`). The transport's rotation `r(t) = 2 log(q_g(t) q̄₀)` then moves with
    /// `ṙ = J_l⁻¹(r) ω_g` and the attractor's angular velocity `ω_v = J_l(m r)(m′ṡ r + m ṙ)` is fed
    /// forward (J_l the left Jacobian of SO(3), [`quat::left_jacobian`]), so after the
    /// demonstrated end the reference rotates with the goal without lag, as the position follows
    /// a goal moving at ġ. This is the moving-goal quaternion DMP of Ude et al. 2014 ("Orientation
    /// in Cartesian space dynamic movement primitives", ICRA, goal term 2 log(g * q̄)) written, as
    /// Koutras & Doulgeri 2020 ("A correct formulation for the orientation dynamic movement
    /// primitives for robot control in the Cartesian space", CoRL 2019, PMLR 100) do, on the
    /// logarithmic error so that its rate, and hence the goal's angular velocity, enters
    /// explicitly. Allocation-free.
    pub fn step_with_goal_rate(
        &mut self,
        model: &CartesianModel,
        input: &CartesianInput,
        goal_angular_velocity: &Vector3<f64>,
        out: &mut CartesianOutput,
    ) -> Status {
        let finite = input.goal_position.iter().chain(input.goal_velocity.iter()).chain(input.coupling.iter()).all(|v| v.is_finite())
            && goal_angular_velocity.iter().all(|v| v.is_finite() && v.abs() <= MAX_MODEL_MAGNITUDE)
            && [input.goal_orientation.w, input.goal_orientation.i, input.goal_orientation.j, input.goal_orientation.k]
                .iter()
                .all(|v| v.is_finite())
            && input.tracking_error.is_finite()
            && input.goal_orientation.norm() > 0.5;
        if !finite {
            self.write(out);
            return Status::NonFinite;
        }
        let dt = self.config.dt;
        let gains = &model.gains;
        // What the goal re-anchoring below may change, kept so that a step ending non-finite
        // leaves the state exactly as it was (all small Copy values: allocation-free).
        let kept = (self.e_o, self.z_o, self.goal_orientation, self.scale_o, self.goal_position, self.scale_p, self.rotation, self.goal_angular_velocity);

        // Canonical system (integrated, with phase stopping): ṡ = ds/dt over this period.
        let ds = self.canonical.advance(dt, self.tau, input.tracking_error);
        let s_dot = ds / dt;

        // The junction goal moves during the whole step that crosses s = 1 (decided at its start),
        // so the velocity handed to a following primitive is the junction velocity.
        let moving = self.s < 1.0;
        // Goal changes (a new orientation or a new goal rate): re-anchor the orientation error at
        // the current pose against the new transport (the pose and angular velocity stay
        // continuous), rescale.
        if input.goal_orientation != self.goal_orientation || *goal_angular_velocity != self.goal_angular_velocity {
            let q_g = input.goal_orientation.normalize();
            // A moving goal keeps the branch it is on; a jump to a new goal takes the demo's.
            let goal_moves = *goal_angular_velocity != Vector3::zeros() || self.goal_angular_velocity != Vector3::zeros();
            let reference = if goal_moves { self.rotation } else { model.demo_rotation };
            let rotation = quat::rotation_near(&q_g, &self.start.orientation, &reference);
            self.scale_o = spatial_scaling3(gains.scaling, &model.demo_rotation(), &rotation, model.orientation_scalable);
            self.goal_orientation = q_g;
            self.goal_angular_velocity = *goal_angular_velocity;
            self.rotation = rotation;
            let (q_v, w_v) = self.orientation_transport(model, &q_g, goal_angular_velocity, &rotation, self.s, s_dot, moving);
            self.e_o = quat::orientation_error(&q_v, &self.orientation);
            let w_rel = self.angular_velocity - rotate(&quat::orientation_from_error(&self.e_o, &Quaternion::identity()), &w_v);
            self.z_o = quat::error_rate_from_angular_velocity(&self.e_o, &w_rel) * self.tau;
        }
        if input.goal_position != self.goal_position {
            self.goal_position = input.goal_position;
            self.scale_p = spatial_scaling3(
                gains.scaling,
                &model.demo_displacement(),
                &(input.goal_position - self.start.position),
                model.position_scalable,
            );
        }

        let x_mid = self.x * (-0.5 * gains.alpha_x * ds).exp();
        let f = model.basis.forcing(x_mid, &model.weights);
        let f_p = self.scale_p * f.fixed_rows::<3>(0) + input.coupling.fixed_rows::<3>(0);
        let f_o = self.scale_o * f.fixed_rows::<3>(3) + input.coupling.fixed_rows::<3>(3);

        let tau = self.tau;
        let h = dt / tau;
        let s1 = self.s + ds;
        // Position: the error to the minimum-jerk transport g_v(s) follows the critically damped
        // law exactly (zero-order hold on f); the pose is g_v − e.
        let (g_v, g_v_dot, _) = self.position_transport(model, &input.goal_position, &input.goal_velocity, self.s, s_dot, moving);
        let e_p = g_v - self.position;
        let z_p = (g_v_dot - self.velocity) * tau;
        let (e_p1, z_p1) = critically_damped_step(&e_p, &z_p, &f_p, gains.alpha_z, h);
        let (g_v1, g_v1_dot, g_v1_dd) =
            self.position_transport(model, &(input.goal_position + input.goal_velocity * dt), &input.goal_velocity, s1, s_dot, moving);
        let (e_o1, z_o1) = critically_damped_step(&self.e_o, &self.z_o, &f_o, gains.alpha_z, h);

        let beta = 0.25 * gains.alpha_z;
        let e_p_dd = (f_p - (e_p1 * beta + z_p1) * gains.alpha_z) / (tau * tau);
        let position = g_v1 - e_p1;
        let velocity = g_v1_dot - z_p1 / tau;
        let acceleration = g_v1_dd - e_p_dd;
        // Orientation: q = exp(e_o/2)⁻¹ q_v(s), ω = ω_rel + R(exp(e_o/2)⁻¹) ω_v.
        // The goal at the end of the period: q_g rotated by ω_g dt (the next input's goal when it
        // moves as announced, so the re-anchoring above then changes nothing).
        let (q_g1, rotation1) = if *goal_angular_velocity == Vector3::zeros() {
            (self.goal_orientation, self.rotation)
        } else {
            let q = quat::exp_half(&(goal_angular_velocity * (0.5 * dt))) * self.goal_orientation;
            (q, quat::rotation_near(&q, &self.start.orientation, &self.rotation))
        };
        let (q_v1, w_v1) = self.orientation_transport(model, &q_g1, goal_angular_velocity, &rotation1, s1, s_dot, moving);
        let q_rel = quat::orientation_from_error(&e_o1, &Quaternion::identity());
        let orientation = q_rel * q_v1;
        let angular_velocity = quat::angular_velocity_from_error_rate(&e_o1, &(z_o1 / tau)) + rotate(&q_rel, &w_v1);
        if !(position.iter().chain(velocity.iter()).chain(acceleration.iter()).chain(angular_velocity.iter()).all(|v| v.is_finite())
            && orientation.w.is_finite()
            && position.iter().all(|v| v.abs() <= MAX_MODEL_MAGNITUDE))
        {
            (self.e_o, self.z_o, self.goal_orientation, self.scale_o, self.goal_position, self.scale_p, self.rotation, self.goal_angular_velocity) =
                kept;
            self.write(out);
            return Status::NonFinite;
        }
        self.position = position;
        self.velocity = velocity;
        self.acceleration = acceleration;
        self.orientation = orientation;
        self.angular_velocity = angular_velocity;
        self.e_o = e_o1;
        self.z_o = z_o1;
        self.s = s1;
        self.x *= (-gains.alpha_x * ds).exp();
        self.goal_orientation = q_g1;
        self.rotation = rotation1;

        // Temporal coupling τ̇ = −γ(τ − τ_a) + τ̇_a (eq. 4.20).
        let gamma = self.config.temporal_coupling_gain;
        if gamma > 0.0 {
            let tau_a = self.tau_attractor(model, &input.goal_position);
            // τ̇_a = τ_d (e·ė)/(‖e‖‖e_d‖), with ė = [ġ; ṙ], ṙ = J_l⁻¹(r) ω_g.
            let d = input.goal_position - self.start.position;
            let rot = quat::orientation_error(&self.goal_orientation, &self.start.orientation);
            let ed = (model.demo_displacement().norm_squared() + model.demo_rotation().norm_squared()).sqrt();
            let en = (d.norm_squared() + rot.norm_squared()).sqrt();
            let rot_rate = if *goal_angular_velocity == Vector3::zeros() {
                Vector3::zeros()
            } else {
                quat::left_jacobian_inverse(&rot) * goal_angular_velocity
            };
            let tau_a_dot = if ed > MIN_DISPLACEMENT && en > MIN_DISPLACEMENT {
                self.nominal_tau * (d.dot(&input.goal_velocity) + rot.dot(&rot_rate)) / (en * ed)
            } else {
                0.0
            };
            self.tau = (self.tau + dt * (-gamma * (self.tau - tau_a) + tau_a_dot)).max(1e-3);
        }
        self.write(out);
        if self.s >= 1.0 {
            Status::Finished
        } else {
            Status::Working
        }
    }

    /// Minimum-jerk position transport at canonical time `s` (phase rate `s_dot` \[1/s\]):
    /// `g_v = p₀ + m(s)(g_m − p₀)` with its velocity and acceleration, where
    /// `g_m = g + S_p ġ_d τ_d (s − 1)` (s < 1) is the junction goal moving at the demonstrated end
    /// velocity (Mülling et al. 2013) and m the minimum-jerk profile. This is the delayed goal of
    /// Ijspeert et al. 2013 (§2.1.4: the attractor moves smoothly from the start to the goal
    /// instead of jumping there) with a fifth-order profile in place of the first-order filter, so
    /// the attractor's velocity *and* acceleration vanish at the start: a rollout from rest
    /// starts without an acceleration step, and a new start/goal changes the motion by a
    /// minimum-jerk displacement only (peak acceleration 5.77·Δ/τ²). The start offset plays the
    /// role of Hoffmann et al. 2009's `−K(g − y₀)s` term, which likewise removes the forcing
    /// term's dependence on `g − y₀` (goal = start demos are learned like any other).
    fn position_transport(
        &self,
        model: &CartesianModel,
        goal: &Vector3<f64>,
        goal_velocity: &Vector3<f64>,
        s: f64,
        s_dot: f64,
        junction_moving: bool,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (g_m, g_m_dot) = if junction_moving {
            let v = self.scale_p * model.demo_goal_velocity * model.demo_duration;
            (goal + v * (s - 1.0), goal_velocity + v * s_dot)
        } else {
            (*goal, *goal_velocity)
        };
        let (m, m1, m2) = min_jerk(s);
        let d = g_m - self.start.position;
        (self.start.position + d * m, g_m_dot * m + d * (m1 * s_dot), g_m_dot * (2.0 * m1 * s_dot) + d * (m2 * s_dot * s_dot))
    }

    /// Minimum-jerk orientation transport `q_v(s) = exp(m(s)·r/2) q₀` and its angular velocity
    /// (base frame), the orientation counterpart of `position_transport`:
    /// - r = 2 log(q_m q̄₀) on the branch of `rotation` (the rotation to the goal q_g), where
    ///   `q_m = exp(φ/2) q_g`, `φ = S_o ω_d τ_d (s − 1)` (s < 1), is the junction goal rotating at
    ///   the demonstrated end angular velocity ω_d (identity when the demo ends at rest);
    /// - its rate `ṙ = J_l⁻¹(r) ω_m`, `ω_m = J_l(φ) φ̇ + R(exp(φ/2)) ω_g` (ω_g the goal's own rate);
    /// - `ω_v = J_l(m r)(m′ ṡ r + m ṙ)`, which is `m′ṡ r` for a fixed goal (`J_l(φ)φ = φ`).
    ///
    /// At s ≥ 1 (m = 1, m′ = 0) ω_v = ω_m: the reference leaves the primitive at the junction's
    /// angular velocity, and follows a moving goal with its rate.
    #[allow(clippy::too_many_arguments)]
    fn orientation_transport(
        &self,
        model: &CartesianModel,
        goal: &Quaternion<f64>,
        goal_angular_velocity: &Vector3<f64>,
        rotation: &Vector3<f64>,
        s: f64,
        s_dot: f64,
        junction_moving: bool,
    ) -> (Quaternion<f64>, Vector3<f64>) {
        let (m, m1, _) = min_jerk(s);
        let junction = junction_moving && model.demo_goal_angular_velocity != Vector3::zeros();
        if !junction && *goal_angular_velocity == Vector3::zeros() {
            return (quat::exp_half(&(rotation * (0.5 * m))) * self.start.orientation, rotation * (m1 * s_dot));
        }
        let (r, w_m) = if junction {
            let phi_rate = self.scale_o * model.demo_goal_angular_velocity * model.demo_duration;
            let phi = phi_rate * (s - 1.0);
            let q_phi = quat::exp_half(&(phi * 0.5));
            let q_m = q_phi * goal;
            let w_m = quat::left_jacobian(&phi) * phi_rate * s_dot + rotate(&q_phi, goal_angular_velocity);
            (quat::rotation_near(&q_m, &self.start.orientation, rotation), w_m)
        } else {
            (*rotation, *goal_angular_velocity)
        };
        let r_dot = quat::left_jacobian_inverse(&r) * w_m;
        let phi_v = r * m;
        let w_v = quat::left_jacobian(&phi_v) * (r * (m1 * s_dot) + r_dot * m);
        (quat::exp_half(&(phi_v * 0.5)) * self.start.orientation, w_v)
    }

    fn write(&self, out: &mut CartesianOutput) {
        out.position = self.position;
        out.velocity = self.velocity;
        out.acceleration = self.acceleration;
        out.orientation = self.orientation;
        out.angular_velocity = self.angular_velocity;
        out.phase = self.x;
        out.canonical_time = self.s;
        out.tau = self.tau;
    }

    /// The current reference (as the last `step` wrote it).
    pub fn output(&self) -> CartesianOutput {
        let mut o = CartesianOutput::default();
        self.write(&mut o);
        o
    }

    /// Normalised canonical time s (1 at the demonstrated end).
    pub fn canonical_time(&self) -> f64 {
        self.s
    }

    /// Current phase x.
    pub fn phase(&self) -> f64 {
        self.x
    }

    /// Current τ \[s\].
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// Changes the nominal duration online (the motion speeds up or slows down from here on):
    /// τ and the temporal-coupling attractor τ_a (eq. 4.21) scale by `duration / old`, the phase
    /// and the pose are kept, and the orientation state `z_o = τ ė_o` is rescaled so the angular
    /// velocity does not jump (the position state is held as a velocity already). Right after
    /// `reset` this equals a rollout built with `DmpConfig::duration = Some(duration)`.
    /// Allocation-free.
    pub fn set_duration(&mut self, duration: f64) -> Result<(), Error> {
        if !(duration.is_finite() && duration >= MIN_DURATION && duration <= MAX_DURATION) {
            return Err(Error::InvalidConfig {
                field: "duration",
                reason: format!("must be in [{MIN_DURATION}, {MAX_DURATION}] s, got {duration}"),
            });
        }
        check_period(self.config.dt, duration)?;
        let ratio = duration / self.nominal_tau;
        self.nominal_tau = duration;
        self.config.duration = Some(duration);
        self.tau *= ratio;
        self.z_o *= ratio;
        Ok(())
    }

    /// Spatial scaling of the position forcing term S_p (3×3).
    pub fn position_scaling(&self) -> &Matrix3<f64> {
        &self.scale_p
    }

    /// Spatial scaling of the orientation forcing term S_o (3×3).
    pub fn orientation_scaling(&self) -> &Matrix3<f64> {
        &self.scale_o
    }

    /// The rollout configuration.
    pub fn config(&self) -> &DmpConfig {
        &self.config
    }
}

/// `R(q) v` for a unit quaternion q.
#[inline]
fn rotate(q: &Quaternion<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    UnitQuaternion::new_unchecked(*q).transform_vector(v)
}
