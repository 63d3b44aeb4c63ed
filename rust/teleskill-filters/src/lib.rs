//! teleskill-filters: signal filters, force/torque processing, reference smoothing, EMG,
//! perception geometry and task metrics. Every per-sample `step`/`update` is allocation-free
//! (proved by `tests/alloc.rs`); configurations are validated once, at construction.
//!
//! | module | contents |
//! |---|---|
//! | [`lowpass`] | libfranka first-order low-pass, 2nd-order Butterworth, moving average |
//! | [`kalman`] | fixed-size Kalman filter (Joseph form, χ² gate), F/T constant / constant-rate models |
//! | [`wrench`] | F/T pipeline: tare, tool gravity, frames, covariance; `O_F_ext_hat_K` front-end; tool identification |
//! | [`smoothing`] | critically-damped and jerk-limited online reference filters, Savitzky–Golay |
//! | [`emg`] | Myo 8-channel envelope, MVC normalisation, co-contraction → stiffness scale |
//! | [`perception`] | homography (normalised DLT), pixel→table, contour/mask moments, Table 6.1/6.2 metrics, eq 8.1 |
//! | [`metrics`] | NASA-TLX, study summaries, contact-force statistics |

// `!(x > 0.0)` is deliberate throughout: it is also true for NaN. Index loops over `0..N`
// walk several fixed-size arrays in lock-step, which reads clearer than nested zips.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod aruco;
pub mod emg;
pub mod error;
pub mod kalman;
pub mod lowpass;
pub mod metrics;
pub mod perception;
pub mod smoothing;
pub mod wrench;

pub use error::{Error, Result, Status};
