//! `tsk_ft_filter`: the 6-axis F/T Kalman filter (filters crate `kalman`); its configuration,
//! diagnostics and the wrench pipelines built on it are in `wrench.rs`.

use crate::boundary::{guard, Handle};
use crate::errors::filter_error;
use crate::tsk_status;
use nalgebra::{SMatrix, SVector};
use teleskill_filters::kalman::{ft_constant_model, Gate, KalmanFilter, KalmanState};

/// The two F/T state models behind one handle (which is boxed, so the variants' size
/// difference costs nothing).
#[allow(clippy::large_enum_variant)]
pub(crate) enum FtKalman {
    /// x = wrench (6).
    Constant(KalmanFilter<6, 6>),
    /// x = (wrench, wrench rate) (12).
    ConstantRate(KalmanFilter<12, 6>),
}

/// Kalman filter for a 6-axis force/torque signal (Joseph-form update, optional χ² innovation
/// gate): the constant-wrench model (`tsk_ft_filter_new`) or, through
/// `tsk_ft_filter_new_with_config`, the constant-rate model whose state also holds the wrench
/// rate. Not thread-safe (one handle per thread); `tsk_ft_filter_step` allocates nothing.
/// Ownership: created by `tsk_ft_filter_new*`, released by `tsk_ft_filter_free`.
pub struct tsk_ft_filter {
    pub(crate) inner: FtKalman,
}

/// Creates the filter: sample time `dt` [s], process noise `q` and measurement noise `r`
/// (6 variances each [N², (N·m)²]), initial variance `p0` of every axis, and a gate threshold on
/// the squared Mahalanobis distance (≤ 0 disables gating). The state starts at zero wrench.
#[no_mangle]
pub unsafe extern "C" fn tsk_ft_filter_new(dt: f64, q: *const f64, r: *const f64, p0: f64, gate: f64, out: *mut *mut tsk_ft_filter) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let (qa, ra) = (try_array!(q), try_array!(r));
        ensure!(p0.is_finite() && p0 > 0.0 && gate.is_finite(), TSK_ERR_FILTER_CONFIG);
        let model = ft_constant_model(dt, &qa, &ra).map_err(filter_error)?;
        let initial = KalmanState { x: SVector::<f64, 6>::zeros(), p: SMatrix::<f64, 6, 6>::identity() * p0 };
        let gate = if gate > 0.0 { Gate::Mahalanobis(gate) } else { Gate::Off };
        let f = KalmanFilter::new(model, initial, gate).map_err(filter_error)?;
        out.write(tsk_ft_filter { inner: FtKalman::Constant(f) }.into_raw());
        Ok(())
    })
}

impl_handle!(tsk_ft_filter);

/// Releases the filter. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_ft_filter_free(filter: *mut tsk_ft_filter) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_ft_filter_new*).
    unsafe { tsk_ft_filter::free(filter) }
}

/// One sample `z` (6 doubles): predict, then update. `estimate` (6 doubles) receives the
/// filtered wrench; `*sample_status` (may be NULL) 0 = fused, 1 = rejected as non-finite (state
/// kept, time update ran), 2 = rejected by the gate.
#[no_mangle]
pub unsafe extern "C" fn tsk_ft_filter_step(filter: *mut tsk_ft_filter, z: *const f64, estimate: *mut f64, sample_status: *mut i32) -> tsk_status {
    guard(|| {
        let f = try_mut!(filter);
        let est = try_out!(estimate as *mut [f64; 6]);
        // Copied before `estimate` is written, so the two may alias.
        let z = SVector::<f64, 6>::from(try_array!(z; 6));
        let (s, x) = match &mut f.inner {
            FtKalman::Constant(f) => (f.step(&z), f.state().x),
            FtKalman::ConstantRate(f) => (f.step(&z), f.state().x.fixed_rows::<6>(0).into_owned()),
        };
        est.write(x.into());
        if let Some(st) = opt_out!(sample_status) {
            st.write(s as i32);
        }
        Ok(())
    })
}
