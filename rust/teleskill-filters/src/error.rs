//! The crate's single error type. Variants are structured so a future C ABI can map each
//! one to a status code without parsing messages.

use std::fmt;

/// Everything that can go wrong when configuring a filter or evaluating a metric.
///
/// Construction-time checks (`…Config::validate`, `new`) return these; the per-sample
/// `step`/`update` paths never allocate or format and report a [`crate::Status`] instead.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A configuration value or input is NaN or infinite.
    NonFinite { field: &'static str },
    /// A configuration value is outside its admissible range.
    OutOfRange { field: &'static str, reason: &'static str },
    /// An input sequence is empty or too short.
    TooFew { field: &'static str, needed: usize, got: usize },
    /// Two inputs that must have the same length do not.
    SizeMismatch { field: &'static str, expected: usize, got: usize },
    /// Geometry with no unique answer (collinear points, zero-area contour, rank-deficient fit).
    Degenerate { what: &'static str, reason: &'static str },
    /// A matrix that must be invertible or positive definite is not.
    NotPositiveDefinite { field: &'static str },
    /// Malformed tabular input (CSV/JSON) with a human-readable reason.
    Parse { line: usize, reason: String },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NonFinite { field } => write!(f, "{field} is NaN or infinite"),
            Error::OutOfRange { field, reason } => write!(f, "{field} out of range: {reason}"),
            Error::TooFew { field, needed, got } => write!(f, "{field}: need at least {needed}, got {got}"),
            Error::SizeMismatch { field, expected, got } => write!(f, "{field}: expected {expected} values, got {got}"),
            Error::Degenerate { what, reason } => write!(f, "degenerate {what}: {reason}"),
            Error::NotPositiveDefinite { field } => write!(f, "{field} is not symmetric positive definite"),
            Error::Parse { line, reason } => write!(f, "line {line}: {reason}"),
        }
    }
}

impl std::error::Error for Error {}

/// Crate-wide result alias.
pub type Result<T> = std::result::Result<T, Error>;

/// Outcome of one filter step, numbered stably for a C ABI.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Status {
    /// The sample was fused; the output is fresh.
    Updated = 0,
    /// The sample contained NaN/inf and was ignored; the state is unchanged (for the Kalman
    /// filter: the time update still ran, see [`crate::kalman::KalmanFilter::step`]).
    RejectedNonFinite = 1,
    /// The sample failed the innovation gate (Mahalanobis distance too large) and was ignored.
    RejectedOutlier = 2,
}

pub(crate) fn check_finite(value: f64, field: &'static str) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::NonFinite { field })
    }
}

pub(crate) fn check_positive(value: f64, field: &'static str) -> Result<f64> {
    check_finite(value, field)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(Error::OutOfRange { field, reason: "must be > 0" })
    }
}
