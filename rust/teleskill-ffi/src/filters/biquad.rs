//! Signal filters over the C ABI with a runtime channel count: the second-order Butterworth
//! biquad, the moving average, the critically-damped and jerk-limited reference filters
//! (thesis Ch. 8, "trajectory smooth process"), and offline Savitzky–Golay smoothing over
//! caller buffers.
//!
//! Channel count: every online filter here takes `channels` in 1..=[`TSK_FILTER_MAX_CHANNELS`]
//! at construction, so one C type serves a wrench (6), a Panda joint vector (7), an EMG armband
//! (8) or a Cartesian position (3). Internally the crate's fixed-size filter runs on
//! `TSK_FILTER_MAX_CHANNELS` lanes and the unused lanes carry zeros; the channels are
//! independent, so the padding never changes a result, and the extra lanes cost a few
//! multiplications — cheaper than a C type per size and still allocation-free per sample.
//!
//! NaN policy (all online filters): a sample with any non-finite channel is rejected with
//! TSK_ERR_NON_FINITE, the filter state is kept and no output is written.

use crate::boundary::{fail_with, finite, guard, AbiResult, Handle};
use crate::errors::filter_error;
use crate::tsk_status;
use teleskill_filters::lowpass::{Biquad, BiquadFilter, BiquadInit, MovingAverage};
use teleskill_filters::Status;

/// Largest channel count of the runtime-sized filters (8: the Myo EMG armband; 6 for a wrench,
/// 7 for Panda joints fit too).
pub const TSK_FILTER_MAX_CHANNELS: usize = 8;
/// Largest moving-average window [samples] (65 s at 1 kHz; bounds the buffer to 4 MiB).
pub const TSK_MOVING_AVERAGE_MAX_WINDOW: usize = 65536;

/// `init` of the biquad constructors: zero initial conditions (scipy `lfilter` without `zi`).
pub const TSK_BIQUAD_INIT_ZERO: i32 = 0;
/// `init` of the biquad constructors: steady state at the first accepted sample (scipy
/// `lfilter_zi(b, a) * x[0]`), so a constant signal passes without a start-up transient.
pub const TSK_BIQUAD_INIT_FIRST_SAMPLE: i32 = 1;

pub(super) const LANES: usize = TSK_FILTER_MAX_CHANNELS;

pub(super) fn check_channels(channels: usize) -> AbiResult {
    if channels == 0 || channels > LANES {
        return fail_with(tsk_status::TSK_ERR_FILTER_CONFIG, format!("channels must be 1..={LANES}, got {channels}"));
    }
    Ok(())
}

/// Reads `len` doubles at `x` into zero-padded lanes (the borrow ends here, so an output
/// buffer may alias `x`: in-place filtering is allowed).
/// The first `len` (≤ LANES, checked before) lanes of a caller sample; the rest zero.
pub(super) unsafe fn read_lanes(x: *const f64, len: usize) -> AbiResult<[f64; LANES]> {
    let x = try_slice!(x, len);
    let mut v = [0.0; LANES];
    v[..len].copy_from_slice(x);
    Ok(v)
}

pub(super) unsafe fn reset_initial(initial: *const f64, channels: usize, expected: usize) -> AbiResult<[f64; LANES]> {
    require!(initial);
    ensure!(channels == expected, TSK_ERR_SIZE_MISMATCH);
    // SAFETY: forwarded contract (`channels` doubles).
    finite(unsafe { read_lanes(initial, channels) }?)
}

/// Checks a step call's required pointers and channel count, then reads its input sample.
pub(super) unsafe fn step_input(required: &[bool], x: *const f64, len: usize, channels: usize) -> AbiResult<[f64; LANES]> {
    check_step(required, len, channels)?;
    // SAFETY: forwarded contract (`len` = channels ≤ LANES doubles).
    unsafe { read_lanes(x, len) }
}

fn check_step(required: &[bool], len: usize, channels: usize) -> Result<(), tsk_status> {
    if required.iter().any(|&null| null) {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    if len != channels {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    Ok(())
}

fn biquad_init(init: i32) -> Result<BiquadInit, tsk_status> {
    match init {
        TSK_BIQUAD_INIT_ZERO => Ok(BiquadInit::Zero),
        TSK_BIQUAD_INIT_FIRST_SAMPLE => Ok(BiquadInit::FirstSample),
        _ => Err(tsk_status::TSK_ERR_INVALID_PARAMETER),
    }
}

/// A biquad `H(z) = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²)` in direct form II transposed
/// (the structure of scipy `lfilter`) on `channels` independent channels. Not thread-safe (one
/// handle per thread); `tsk_biquad_step` allocates nothing. Ownership: `tsk_biquad_new*`,
/// released by `tsk_biquad_free`.
pub struct tsk_biquad {
    inner: BiquadFilter<LANES>,
    channels: usize,
}

fn new_biquad(coeffs: Result<Biquad, teleskill_filters::Error>, init: i32, channels: usize, out: *mut *mut tsk_biquad) -> AbiResult {
    let out = try_out!(out);
    let init = biquad_init(init)?;
    check_channels(channels)?;
    let f = coeffs.and_then(|c| BiquadFilter::new(c, init)).map_err(filter_error)?;
    out.write(tsk_biquad { inner: f, channels }.into_raw());
    Ok(())
}

impl_handle!(tsk_biquad, tsk_moving_average);

/// Second-order Butterworth low-pass designed by the bilinear transform with prewarping,
/// `K = tan(π f_c T)`, `H(s) = 1/(s² + √2 s + 1)` — the same coefficients as scipy
/// `butter(2, f_c/(f_s/2))`. `sample_time` T [s] > 0, 0 < `cutoff_hz` < 1/(2T) (Nyquist),
/// `init` TSK_BIQUAD_INIT_ZERO or TSK_BIQUAD_INIT_FIRST_SAMPLE (other values:
/// TSK_ERR_INVALID_PARAMETER), 1 ≤ `channels` ≤ TSK_FILTER_MAX_CHANNELS. Bad rates or channel
/// counts give TSK_ERR_FILTER_CONFIG (or TSK_ERR_NON_FINITE) with the reason in
/// tsk_last_error_message; `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn tsk_biquad_new_butterworth(
    sample_time: f64,
    cutoff_hz: f64,
    init: i32,
    channels: usize,
    out: *mut *mut tsk_biquad,
) -> tsk_status {
    guard(|| new_biquad(Biquad::butterworth_lowpass(sample_time, cutoff_hz), init, channels, out))
}

/// A biquad with caller-designed coefficients `b` (3 doubles) and `a` (3 doubles, scipy's
/// `(b, a)` order, normalised: a[0] must be 1, else TSK_ERR_FILTER_CONFIG). Other arguments as
/// in `tsk_biquad_new_butterworth`.
#[no_mangle]
pub unsafe extern "C" fn tsk_biquad_new(b: *const f64, a: *const f64, init: i32, channels: usize, out: *mut *mut tsk_biquad) -> tsk_status {
    guard(|| {
        let coeffs = Biquad { b: try_array!(b), a: try_array!(a) };
        new_biquad(Ok(coeffs), init, channels, out)
    })
}

/// Releases the filter. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_biquad_free(filter: *mut tsk_biquad) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_biquad_new*).
    unsafe { tsk_biquad::free(filter) }
}

/// Filters one sample: `x` and `y` hold `channels` doubles each (`channels` must equal the
/// count given at construction, else TSK_ERR_SIZE_MISMATCH; `y` may be `x`, in place). A
/// non-finite sample gives TSK_ERR_NON_FINITE; the delay line is kept and `y` is not written.
#[no_mangle]
pub unsafe extern "C" fn tsk_biquad_step(filter: *mut tsk_biquad, x: *const f64, y: *mut f64, channels: usize) -> tsk_status {
    guard(|| {
        let f = try_mut!(filter);
        // SAFETY: forwarded ABI contract (`channels` doubles in x and y).
        let xl = unsafe { step_input(&[x.is_null(), y.is_null()], x, channels, f.channels) }?;
        ensure!(f.inner.step(&xl) == Status::Updated, TSK_ERR_NON_FINITE);
        write_to!(y, &f.inner.output()[..channels]);
        Ok(())
    })
}

/// Clears the delay line; the next sample starts again as chosen by `init` at construction.
#[no_mangle]
pub unsafe extern "C" fn tsk_biquad_reset(filter: *mut tsk_biquad) -> tsk_status {
    guard(|| {
        try_mut!(filter).inner.reset();
        Ok(())
    })
}

/// Copies the coefficients into `b` and `a` (3 doubles each, a[0] = 1), e.g. to compare a
/// Butterworth design with scipy `butter`.
#[no_mangle]
pub unsafe extern "C" fn tsk_biquad_coefficients(filter: *const tsk_biquad, b: *mut f64, a: *mut f64) -> tsk_status {
    guard(|| {
        let c = try_ref!(filter).inner.coeffs();
        // one output after the other: `b` and `a` may even overlap without two live &mut
        let (b, a) = (try_out!(b as *mut [f64; 3]), try_out!(a as *mut [f64; 3]));
        b.write(c.b);
        a.write(c.a);
        Ok(())
    })
}

/// Moving average over the last `window` accepted samples on `channels` channels; until the
/// window has filled, the mean of the samples so far. The running sum is recomputed from the
/// buffer once per window so rounding error does not accumulate. Not thread-safe;
/// `tsk_moving_average_step` allocates nothing (the buffer is allocated once, at creation).
/// Ownership: `tsk_moving_average_new`, released by `tsk_moving_average_free`.
pub struct tsk_moving_average {
    inner: MovingAverage<LANES>,
    channels: usize,
}

/// 1 ≤ `window` ≤ TSK_MOVING_AVERAGE_MAX_WINDOW samples, 1 ≤ `channels` ≤
/// TSK_FILTER_MAX_CHANNELS; otherwise TSK_ERR_FILTER_CONFIG. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn tsk_moving_average_new(window: usize, channels: usize, out: *mut *mut tsk_moving_average) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        check_channels(channels)?;
        if window > TSK_MOVING_AVERAGE_MAX_WINDOW {
            return fail_with(tsk_status::TSK_ERR_FILTER_CONFIG, format!("window must be ≤ {TSK_MOVING_AVERAGE_MAX_WINDOW} samples, got {window}"));
        }
        let f = MovingAverage::<LANES>::new(window).map_err(filter_error)?;
        out.write(tsk_moving_average { inner: f, channels }.into_raw());
        Ok(())
    })
}

/// Releases the filter. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_moving_average_free(filter: *mut tsk_moving_average) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_moving_average_new*).
    unsafe { tsk_moving_average::free(filter) }
}

/// Adds one sample (`x`, `channels` doubles) and writes the mean into `y` (`channels` doubles,
/// may be `x`).
/// A non-finite sample gives TSK_ERR_NON_FINITE: it does not enter the window, `y` is not written.
#[no_mangle]
pub unsafe extern "C" fn tsk_moving_average_step(filter: *mut tsk_moving_average, x: *const f64, y: *mut f64, channels: usize) -> tsk_status {
    guard(|| {
        let f = try_mut!(filter);
        // SAFETY: forwarded ABI contract (`channels` doubles in x and y).
        let xl = unsafe { step_input(&[x.is_null(), y.is_null()], x, channels, f.channels) }?;
        ensure!(f.inner.step(&xl) == Status::Updated, TSK_ERR_NON_FINITE);
        write_to!(y, &f.inner.output()[..channels]);
        Ok(())
    })
}

/// Empties the window; the next sample starts a fresh mean. Allocates nothing.
#[no_mangle]
pub unsafe extern "C" fn tsk_moving_average_reset(filter: *mut tsk_moving_average) -> tsk_status {
    guard(|| {
        try_mut!(filter).inner.reset();
        Ok(())
    })
}
