//! Compliant torque controllers for a 7-DoF arm, one safety layer, and a forward-dynamics
//! simulator, over the `teleskill` dynamics.
//!
//! - [`controller`]: [`controller::TaskController`] — Cartesian impedance (thesis §3.3.1,
//!   eqs 3.14–3.15, 7.25–7.31), hybrid force/position (§5.3.2, eqs 5.15–5.19), the linear mode
//!   blend (eq 5.20) and the null-space posture task (eqs 7.8–7.13), in the
//!   Config / Input / Output / Status shape;
//! - [`contact`]: guarded approach, contact detection, force ramp and loss handling of the
//!   hybrid law's force axes;
//! - [`orientation`]: quaternion orientation error with sign continuity;
//! - [`nullspace`]: joint-centring gradient and posture PD, projected with Nᵀ;
//! - [`safety`]: the one function every torque leaves through, plus its supervisory stages;
//! - [`health`]: loop-health counters (compute time, late and missed cycles);
//! - [`bridge`]: jerk-limited bridge from low-rate targets to a 1 kHz reference;
//! - [`teleop`]: follower/leader laws (eqs 3.18–3.19), frame mapping and scaling, clutch,
//!   SpaceMouse twist integration (eq 7.32);
//! - [`sim`]: semi-implicit forward-dynamics simulator with plane contact and external wrench,
//!   optional joint friction and armature;
//! - [`plant`]: the realistic plant — model mismatch, friction, quantised encoders, filtered
//!   velocity, noisy F/T through the wrench pipeline, actuation delay;
//! - [`friction`]: smooth Stribeck joint friction, identification from a slow sweep, compensation;
//! - [`observer`]: momentum-based joint disturbance observer (De Luca et al. 2006);
//! - [`estimator`]: 7-channel joint velocity estimator from quantised positions.
//!
//! Conventions (as in `teleskill`): SI units, base frame `O`, 6-vectors linear then angular,
//! quaternions Hamilton (w, x, y, z). Wrenches named `*_ext` are what the environment applies
//! to the robot's tip; wrenches named `desired_wrench` / `applied_wrench` are what the robot
//! applies to the environment.

// `!(x > 0.0)` is written on purpose: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bridge;
pub mod contact;
pub mod controller;
pub mod estimator;
pub mod friction;
pub mod health;
pub mod nullspace;
pub mod observer;
pub mod orientation;
pub mod plant;
pub mod safety;
pub mod sim;
pub mod teleop;

pub use contact::{ContactConfig, ContactReport, ContactState, LossAction, StopCause};
pub use controller::{ControlInput, ControlOutput, ControllerConfig, Mode, Status, TaskController};
pub use safety::{SafetyConfig, SafetyCounters, SafetyLayer};
pub use plant::{PlantConfig, RealisticPlant};
pub use sim::{PlaneContact, SimConfig, Simulator, SimulatorN};

/// Degrees of freedom of the fixed-size fast path (Franka Panda).
pub const DOF: usize = 7;
/// 7-vector of joint quantities.
pub type Vector7 = nalgebra::SVector<f64, 7>;
/// 7×7 joint-space matrix.
pub type Matrix7 = nalgebra::SMatrix<f64, 7, 7>;
/// 6-vector, linear then angular.
pub type Vector6 = nalgebra::Vector6<f64>;

/// A configuration value that failed validation (returned once, at construction).
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// Dotted name of the offending field, e.g. `impedance.stiffness[3]`.
    pub field: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "invalid config {}: {}", self.field, self.reason)
    }
}

impl std::error::Error for ConfigError {}

pub(crate) fn check_nonneg(field: &str, values: &[f64]) -> Result<(), ConfigError> {
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(ConfigError { field: format!("{field}[{i}]"), reason: "must be finite" });
        }
        if *v < 0.0 {
            return Err(ConfigError { field: format!("{field}[{i}]"), reason: "must be ≥ 0" });
        }
    }
    Ok(())
}

pub(crate) fn check_pos(field: &str, v: f64) -> Result<(), ConfigError> {
    if !(v.is_finite() && v > 0.0) {
        return Err(ConfigError { field: field.to_string(), reason: "must be finite and > 0" });
    }
    Ok(())
}
