//! The crate's error type: structured variants, one message each, no panics on bad input.

use std::fmt;

/// Everything that can go wrong building, learning, loading or running a skill.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A configuration value is out of range (`field`, why).
    InvalidConfig { field: &'static str, reason: String },
    /// A demonstration is unusable (too short, non-monotonic time, non-unit quaternion, …).
    InvalidDemo { reason: String },
    /// A value is NaN or infinite.
    NonFinite { field: String },
    /// Sizes disagree.
    SizeMismatch { field: &'static str, expected: usize, got: usize },
    /// CSV text could not be parsed (1-based line number, reason).
    Csv { line: usize, reason: String },
    /// A skill file is corrupt, truncated, or of another format.
    SkillFile { reason: String },
    /// A skill file was written by a newer format version than this build understands.
    UnsupportedVersion { found: u64, supported: u64 },
    /// An I/O operation failed (path, message).
    Io { path: String, reason: String },
    /// Geometry for the coverage planner is degenerate or not planar.
    Geometry { reason: String },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidConfig { field, reason } => write!(f, "invalid config `{field}`: {reason}"),
            Error::InvalidDemo { reason } => write!(f, "invalid demonstration: {reason}"),
            Error::NonFinite { field } => write!(f, "non-finite value in {field}"),
            Error::SizeMismatch { field, expected, got } => {
                write!(f, "size mismatch in {field}: expected {expected}, got {got}")
            }
            Error::Csv { line, reason } => write!(f, "CSV line {line}: {reason}"),
            Error::SkillFile { reason } => write!(f, "skill file: {reason}"),
            Error::UnsupportedVersion { found, supported } => write!(
                f,
                "skill file format version {found} is newer than this build supports (≤ {supported}); upgrade teleskill"
            ),
            Error::Io { path, reason } => write!(f, "{path}: {reason}"),
            Error::Geometry { reason } => write!(f, "coverage geometry: {reason}"),
        }
    }
}

impl std::error::Error for Error {}

/// Checks every value is finite, naming the field on failure.
pub(crate) fn check_finite(field: &str, values: &[f64]) -> Result<(), Error> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite { field: field.to_string() })
    }
}
