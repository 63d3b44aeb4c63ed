//! `tsk_lowpass6`: libfranka's first-order low-pass on 6 channels (filters crate `lowpass`); the
//! biquad and moving average are in `biquad.rs`.

use crate::boundary::{guard, Handle};
use crate::errors::filter_error;
use crate::tsk_status;
use teleskill_filters::lowpass::FrankaLowPass;

impl_handle!(tsk_lowpass6);

/// libfranka's first-order low-pass (`lowpassFilter` convention) on 6 channels. Not
/// thread-safe; `tsk_lowpass6_step` allocates nothing. Ownership: `tsk_lowpass6_new`, released
/// by `tsk_lowpass6_free`.
pub struct tsk_lowpass6 {
    inner: FrankaLowPass<6>,
}

/// `sample_time` [s] > 0 and 0 < `cutoff_hz` ≤ 1000 (libfranka's limit).
#[no_mangle]
pub unsafe extern "C" fn tsk_lowpass6_new(sample_time: f64, cutoff_hz: f64, out: *mut *mut tsk_lowpass6) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let f = FrankaLowPass::<6>::new(sample_time, cutoff_hz).map_err(filter_error)?;
        out.write(tsk_lowpass6 { inner: f }.into_raw());
        Ok(())
    })
}

/// Releases the filter. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_lowpass6_free(filter: *mut tsk_lowpass6) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_lowpass6_new).
    unsafe { tsk_lowpass6::free(filter) }
}

/// Filters one 6-channel sample into `y`. A non-finite sample is rejected with
/// TSK_ERR_NON_FINITE; the state is kept and `y` is not written.
#[no_mangle]
pub unsafe extern "C" fn tsk_lowpass6_step(filter: *mut tsk_lowpass6, x: *const f64, y: *mut f64) -> tsk_status {
    guard(|| {
        let f = &mut try_mut!(filter).inner;
        let y = try_out!(y as *mut [f64; 6]);
        // `x` is copied: `y` may be the same buffer.
        ensure!(f.step(&try_array!(x)) == teleskill_filters::Status::Updated, TSK_ERR_NON_FINITE);
        y.write(*f.output());
        Ok(())
    })
}
