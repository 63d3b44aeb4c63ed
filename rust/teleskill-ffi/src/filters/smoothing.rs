//! Reference smoothing (filters crate `smoothing`): the critically damped and jerk-limited
//! second/third-order filters and Savitzky–Golay weights and filtering. Shares the lane layout
//! and step checks of `biquad.rs`.

use crate::boundary::{guard, Handle};
use crate::errors::filter_error;
use crate::{set_last_error, tsk_status};
use super::biquad::{check_channels, read_lanes, reset_initial, step_input, LANES};
use nalgebra::SVector;
use teleskill_filters::smoothing::{
    savgol_filter, savgol_weights, CriticallyDampedConfig, CriticallyDampedFilter, JerkLimitedConfig, JerkLimitedFilter,
};
use teleskill_filters::Status;

impl_handle!(tsk_critically_damped, tsk_jerk_limited);

/// Configuration of the critically-damped reference filter; the limits apply per axis.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_critically_damped_config {
    /// Sample time [s] > 0.
    pub sample_time: f64,
    /// Natural frequency ω [rad/s] > 0; a step is 95 % done after ≈ 4.74/ω.
    pub natural_frequency: f64,
    /// Speed limit [unit/s] > 0; INFINITY for none.
    pub max_velocity: f64,
    /// Acceleration limit [unit/s²] > 0; INFINITY for none.
    pub max_acceleration: f64,
}

impl tsk_critically_damped_config {
    fn to_core(self) -> CriticallyDampedConfig {
        CriticallyDampedConfig {
            dt: self.sample_time,
            natural_frequency: self.natural_frequency,
            max_velocity: self.max_velocity,
            max_acceleration: self.max_acceleration,
        }
    }
}

/// Online reference filter `ẍ = ω²(r − x) − 2ω ẋ` (critical damping: the fastest step response
/// without overshoot), discretised exactly under a zero-order hold on the target, with per-axis
/// velocity and acceleration limits — the smoothing stage between a learned policy and the
/// impedance controller (thesis §8.3, which raised the phantom success rate from 75 % to 90 %).
/// Not thread-safe; `tsk_critically_damped_step` allocates nothing. Ownership:
/// `tsk_critically_damped_new`, released by `tsk_critically_damped_free`.
pub struct tsk_critically_damped {
    inner: CriticallyDampedFilter<LANES>,
    config: CriticallyDampedConfig,
    channels: usize,
}

/// Starts at rest at `initial` (`channels` doubles, 1 ≤ channels ≤ TSK_FILTER_MAX_CHANNELS). An
/// invalid configuration gives TSK_ERR_FILTER_CONFIG (reason in tsk_last_error_message), a
/// non-finite `initial` TSK_ERR_NON_FINITE. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn tsk_critically_damped_new(
    config: *const tsk_critically_damped_config,
    initial: *const f64,
    channels: usize,
    out: *mut *mut tsk_critically_damped,
) -> tsk_status {
    guard(|| {
        require!(config, out);
        check_channels(channels)?;
        // SAFETY: forwarded ABI contract (`channels` ≤ LANES doubles).
        let x0 = unsafe { read_lanes(initial, channels) }?;
        let cfg = try_ref!(config).to_core();
        let f = CriticallyDampedFilter::new(cfg, SVector::from(x0)).map_err(filter_error)?;
        try_out!(out).write(tsk_critically_damped { inner: f, config: cfg, channels }.into_raw());
        Ok(())
    })
}

/// Releases the filter. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_critically_damped_free(filter: *mut tsk_critically_damped) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_critically_damped_new*).
    unsafe { tsk_critically_damped::free(filter) }
}

/// Advances one sample towards `target`; `position` (required) and `velocity` (NULL = not
/// wanted; either may be `target`) receive the reference. All buffers hold `channels` doubles (the construction count, else
/// TSK_ERR_SIZE_MISMATCH). A non-finite target gives TSK_ERR_NON_FINITE with the state kept and
/// nothing written.
#[no_mangle]
pub unsafe extern "C" fn tsk_critically_damped_step(
    filter: *mut tsk_critically_damped,
    target: *const f64,
    position: *mut f64,
    velocity: *mut f64,
    channels: usize,
) -> tsk_status {
    guard(|| {
        let f = try_mut!(filter);
        // SAFETY: forwarded ABI contract (`channels` doubles in every buffer).
        let r = unsafe { step_input(&[target.is_null(), position.is_null()], target, channels, f.channels) }?;
        ensure!(f.inner.step(&SVector::from(r)) == Status::Updated, TSK_ERR_NON_FINITE);
        write_to!(position, &f.inner.position().as_slice()[..channels]);
        write_to!(velocity, &f.inner.velocity().as_slice()[..channels]);
        Ok(())
    })
}

/// Restarts at rest at `initial` (`channels` doubles); a non-finite value gives
/// TSK_ERR_NON_FINITE and keeps the current state. Allocates nothing.
#[no_mangle]
pub unsafe extern "C" fn tsk_critically_damped_reset(filter: *mut tsk_critically_damped, initial: *const f64, channels: usize) -> tsk_status {
    guard(|| {
        let f = try_mut!(filter);
        // SAFETY: forwarded ABI contract (`channels` doubles).
        let x0 = unsafe { reset_initial(initial, channels, f.channels) }?;
        f.inner = CriticallyDampedFilter::new(f.config, SVector::from(x0)).map_err(|_| tsk_status::TSK_ERR_FILTER_CONFIG)?;
        Ok(())
    })
}

/// Configuration of the jerk-limited reference filter; the limits apply per axis.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_jerk_limited_config {
    /// Sample time [s] > 0.
    pub sample_time: f64,
    /// Triple-pole frequency ω [rad/s] > 0 of the unconstrained response.
    pub natural_frequency: f64,
    /// Speed limit [unit/s] > 0; INFINITY for none.
    pub max_velocity: f64,
    /// Acceleration limit [unit/s²] > 0; INFINITY for none.
    pub max_acceleration: f64,
    /// Jerk limit [unit/s³] > 0, finite.
    pub max_jerk: f64,
}

impl tsk_jerk_limited_config {
    fn to_core(self) -> JerkLimitedConfig {
        JerkLimitedConfig {
            dt: self.sample_time,
            natural_frequency: self.natural_frequency,
            max_velocity: self.max_velocity,
            max_acceleration: self.max_acceleration,
            max_jerk: self.max_jerk,
        }
    }
}

/// Online third-order reference filter with a triple pole at −ω,
/// `j = −ω³(x − r) − 3ω² ẋ − 3ω ẍ`, its jerk saturated and bounded so the acceleration stays
/// within its limit and the braking envelope `|ẍ| ≤ √(2 j_max (v_max ∓ ẋ))` (the time-optimal
/// braking curve of Kröger & Wahl 2010). Constant jerk is integrated exactly per sample. Not
/// thread-safe; `tsk_jerk_limited_step` allocates nothing. Ownership: `tsk_jerk_limited_new`,
/// released by `tsk_jerk_limited_free`.
pub struct tsk_jerk_limited {
    inner: JerkLimitedFilter<LANES>,
    config: JerkLimitedConfig,
    channels: usize,
}

/// Starts at rest at `initial` (`channels` doubles). Errors as in `tsk_critically_damped_new`.
#[no_mangle]
pub unsafe extern "C" fn tsk_jerk_limited_new(
    config: *const tsk_jerk_limited_config,
    initial: *const f64,
    channels: usize,
    out: *mut *mut tsk_jerk_limited,
) -> tsk_status {
    guard(|| {
        require!(config, out);
        check_channels(channels)?;
        // SAFETY: forwarded ABI contract (`channels` ≤ LANES doubles).
        let x0 = unsafe { read_lanes(initial, channels) }?;
        let cfg = try_ref!(config).to_core();
        let f = JerkLimitedFilter::new(cfg, SVector::from(x0)).map_err(filter_error)?;
        try_out!(out).write(tsk_jerk_limited { inner: f, config: cfg, channels }.into_raw());
        Ok(())
    })
}

/// Releases the filter. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_jerk_limited_free(filter: *mut tsk_jerk_limited) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_jerk_limited_new*).
    unsafe { tsk_jerk_limited::free(filter) }
}

/// Advances one sample towards `target`; `position`, and `velocity` / `acceleration` (each may
/// be NULL) receive the reference, `channels` doubles each. A non-finite target gives
/// TSK_ERR_NON_FINITE with the state kept and nothing written.
#[no_mangle]
pub unsafe extern "C" fn tsk_jerk_limited_step(
    filter: *mut tsk_jerk_limited,
    target: *const f64,
    position: *mut f64,
    velocity: *mut f64,
    acceleration: *mut f64,
    channels: usize,
) -> tsk_status {
    guard(|| {
        let f = try_mut!(filter);
        // SAFETY: forwarded ABI contract (`channels` doubles in every buffer).
        let r = unsafe { step_input(&[target.is_null(), position.is_null()], target, channels, f.channels) }?;
        ensure!(f.inner.step(&SVector::from(r)) == Status::Updated, TSK_ERR_NON_FINITE);
        write_to!(position, &f.inner.position().as_slice()[..channels]);
        write_to!(velocity, &f.inner.velocity().as_slice()[..channels]);
        write_to!(acceleration, &f.inner.acceleration().as_slice()[..channels]);
        Ok(())
    })
}

/// Restarts at rest (zero velocity and acceleration) at `initial` (`channels` doubles); a
/// non-finite value gives TSK_ERR_NON_FINITE and keeps the current state.
#[no_mangle]
pub unsafe extern "C" fn tsk_jerk_limited_reset(filter: *mut tsk_jerk_limited, initial: *const f64, channels: usize) -> tsk_status {
    guard(|| {
        let f = try_mut!(filter);
        // SAFETY: forwarded ABI contract (`channels` doubles).
        let x0 = unsafe { reset_initial(initial, channels, f.channels) }?;
        f.inner = JerkLimitedFilter::new(f.config, SVector::from(x0)).map_err(|_| tsk_status::TSK_ERR_FILTER_CONFIG)?;
        Ok(())
    })
}

/// Savitzky–Golay weights (Savitzky & Golay 1964): `weights[j]` multiplies sample j of a window
/// of `window` equally spaced samples `delta` apart, to evaluate the `deriv`-th derivative of the
/// least-squares polynomial of degree `polyorder` at window index `eval_at` (0…window−1;
/// (window−1)/2 is the centre) — scipy `savgol_coeffs(window, polyorder, deriv, delta, pos=eval_at,
/// use='dot')`. `window` odd, `polyorder` < `window`, `delta` > 0, finite `eval_at`, else
/// TSK_ERR_FILTER_CONFIG; `len` must equal `window` (TSK_ERR_SIZE_MISMATCH). Offline call: it
/// allocates (an SVD of the window's Vandermonde matrix).
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_savgol_weights(
    window: usize,
    polyorder: usize,
    deriv: usize,
    delta: f64,
    eval_at: f64,
    weights: *mut f64,
    len: usize,
) -> tsk_status {
    guard(|| {
        require!(weights);
        ensure!(len == window, TSK_ERR_SIZE_MISMATCH);
        ensure!(eval_at.is_finite(), TSK_ERR_NON_FINITE);
        let out = try_slice_mut!(weights, len);
        out.copy_from_slice(&savgol_weights(window, polyorder, deriv, delta, eval_at).map_err(filter_error)?);
        Ok(())
    })
}

/// Offline Savitzky–Golay smoothing (`deriv` = 0) or differentiation of `x` (`n` uniformly
/// spaced samples, `delta` apart) into `y` (`y_len` = `n` doubles), with scipy
/// `savgol_filter(…, mode="interp")` edges: the first and last `window/2` outputs come from the
/// polynomial fitted to the first/last full window. `n` ≥ `window` (else TSK_ERR_SIZE_MISMATCH);
/// other parameters as in `tsk_savgol_weights`; NaN in `x` gives TSK_ERR_NON_FINITE. `y` is
/// written only on success and may be `x` itself (in place). Offline call: it allocates.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_savgol_filter(
    x: *const f64,
    n: usize,
    window: usize,
    polyorder: usize,
    deriv: usize,
    delta: f64,
    y: *mut f64,
    y_len: usize,
) -> tsk_status {
    guard(|| {
        require!(x, y);
        ensure!(y_len == n, TSK_ERR_SIZE_MISMATCH);
        let v = savgol_filter(try_slice!(x, n), window, polyorder, deriv, delta).map_err(|e| match e {
            e @ teleskill_filters::Error::TooFew { .. } => {
                set_last_error(e.to_string());
                tsk_status::TSK_ERR_SIZE_MISMATCH
            }
            e => filter_error(e),
        })?;
        // `x` is no longer borrowed: `y` may be the same buffer.
        write_to!(y, &v);
        Ok(())
    })
}
