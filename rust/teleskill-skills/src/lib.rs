//! Skills for teleskill: dynamic movement primitives (DMPs) over Cartesian poses and wrenches,
//! their learning from demonstrations, the human correction term, sequencing, a versioned skill
//! library, a behaviour tree and the layup coverage planner.
//!
//! Everything follows the model/state split of the rest of teleskill: a learned model (weights,
//! basis, gains, demo geometry) is immutable and shareable, a state (phase, pose, scaling) is sized
//! once and stepped without allocation. Equations refer to the reference thesis
//! (`docs/reference-thesis.md`, chapters 4–5) and to the papers it cites.
//!
//! Conventions: SI units (m, rad, s, N), quaternions Hamilton (w, x, y, z), angular velocity in the
//! base frame.

// `!(x > 0.0)` is written on purpose: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over basis functions mirror the sums of the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod basis;
pub mod bt;
pub mod cartesian;
pub mod correction;
pub mod coverage;
pub mod demo;
pub mod error;
pub mod force;
pub mod learn;
pub mod library;
pub mod lwpr;
pub mod quat;
pub mod sequence;
pub mod transform;
pub mod wrench_drive;

pub use basis::{Basis, CanonicalSystem};
pub use cartesian::{CartesianDmp, CartesianInput, CartesianModel, CartesianOutput, DmpConfig, DmpGains, Pose, Status};
pub use transform::ScalingMode;
pub use error::Error;
pub use learn::LearnConfig;
