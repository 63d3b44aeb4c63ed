//! teleskill-filters: signal filters, force/torque processing, reference smoothing, EMG,
//! perception geometry and task metrics. Every per-sample `step`/`update` is allocation-free
//! (proved by `tests/alloc.rs`); configurations are validated once, at construction.

pub mod emg;
pub mod error;
pub mod kalman;
pub mod lowpass;
pub mod smoothing;
pub mod wrench;

pub use error::{Error, Result, Status};
