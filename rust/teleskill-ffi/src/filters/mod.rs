//! The filters crate over the C ABI, one file per handle or family: the F/T Kalman filter
//! (kalman.rs), libfranka's low-pass (lowpass.rs), perception geometry (perception.rs), the EMG
//! chain (emg.rs), study and perception metrics (metrics.rs), biquad and moving average
//! (biquad.rs), reference smoothing and Savitzky–Golay (smoothing.rs), and the F/T Kalman
//! configuration with the wrench pipelines (wrench.rs). The module order is the header's order.

mod kalman;
mod lowpass;
mod perception;
mod emg;
mod metrics;
mod biquad;
mod smoothing;
mod wrench;

#[allow(unused_imports)]
pub(crate) use crate::errors::filter_error;

pub use biquad::*;
pub use emg::*;
pub use kalman::*;
pub use lowpass::*;
pub use metrics::*;
pub use perception::*;
pub use smoothing::*;
pub use wrench::*;
