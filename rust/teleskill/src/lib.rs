//! teleskill core: manipulator models and dynamics for 1 kHz control loops.
//!
//! - [`model`]: the immutable [`model::RobotModel`] (serial chain, frames, payloads);
//! - [`urdf`]: URDF loading and tree→chain reduction;
//! - [`panda`]: the built-in Franka Panda with the Franka Hand;
//! - [`dynamics`]: FK, Jacobians, CRBA, RNEA and operational-space quantities over a
//!   preallocated [`dynamics::DynamicsData`] workspace.
//!
//! Conventions: SI units; Jacobian rows linear then angular; quaternions (w, x, y, z).

// `!(x > 0.0)` is written on purpose: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod dynamics;
pub mod error;
pub mod fr3;
pub mod linalg;
pub mod model;
pub mod panda;
pub mod spatial;
pub mod urdf;

pub use error::{Error, Result};
pub use model::RobotModel;
