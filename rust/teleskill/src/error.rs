//! One error type for the core crate. Each variant maps one to one onto a C status code
//! in `teleskill-ffi` (numbered in blocks per subsystem), so keep variants structured and stable.

use std::fmt;

/// Errors reported by the core. Nothing in the 1 kHz path formats strings: variants carry
/// `&'static str` field names and numbers, and `Display` is only used at the edges.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A vector or matrix had the wrong length.
    SizeMismatch { what: &'static str, expected: usize, got: usize },
    /// A NaN or infinite value was found in an input.
    NonFinite { field: &'static str },
    /// A URDF document could not be turned into a model; `element` names the offending element.
    Urdf { element: String, reason: String },
    /// A model-building request was inconsistent (unknown frame, bad payload, …).
    Model { reason: String },
    /// A matrix that must be symmetric positive definite was not (e.g. M(q)).
    NotPositiveDefinite { what: &'static str },
    /// A parameter was outside its valid range.
    InvalidParameter { name: &'static str, reason: &'static str },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::SizeMismatch { what, expected, got } => {
                write!(f, "{what}: expected length {expected}, got {got}")
            }
            Error::NonFinite { field } => write!(f, "{field} contains NaN or infinity"),
            Error::Urdf { element, reason } => write!(f, "URDF error at {element}: {reason}"),
            Error::Model { reason } => write!(f, "model error: {reason}"),
            Error::NotPositiveDefinite { what } => write!(f, "{what} is not positive definite"),
            Error::InvalidParameter { name, reason } => write!(f, "invalid parameter {name}: {reason}"),
        }
    }
}

impl std::error::Error for Error {}

/// Result alias used throughout the core.
pub type Result<T> = std::result::Result<T, Error>;

/// Returns `Err(NonFinite)` when any element of `values` is NaN or infinite.
#[inline]
pub fn check_finite(field: &'static str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite { field })
    }
}

/// Returns `Err(SizeMismatch)` when `got != expected`.
#[inline]
pub fn check_len(what: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::SizeMismatch { what, expected, got })
    }
}
