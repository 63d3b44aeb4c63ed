//! Filters and perception geometry over the C ABI: the 6-axis F/T Kalman filter, the
//! libfranka-convention low-pass (6 channels), the 4-point homography, Table 6.1 shape metrics
//! and the EMG chain. The rest of the filters crate is in `filters_signal.rs` (Butterworth,
//! moving average, reference smoothing, Savitzky–Golay), `filters_wrench.rs` (F/T Kalman
//! configuration, wrench pipeline, tool identification) and `filters_metrics.rs` (study and
//! perception metrics).

use crate::boundary::{guard, Handle};
use crate::errors::filter_error;
use crate::tsk_status;
use nalgebra::{SMatrix, SVector};
use teleskill_filters::kalman::{ft_constant_model, Gate, KalmanFilter, KalmanState};
use teleskill_filters::lowpass::FrankaLowPass;
use teleskill_filters::perception::Homography;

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

impl_handle!(tsk_ft_filter, tsk_lowpass6, tsk_emg);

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

/// Homography from 4 point correspondences by normalised DLT (thesis eqs 6.1–6.5): `src` and
/// `dst` hold 8 doubles (x0, y0, x1, y1, …); `h` receives the 3×3 matrix row-major with h33 = 1.
/// Collinear or repeated points give TSK_ERR_DEGENERATE.
#[no_mangle]
pub unsafe extern "C" fn tsk_homography_from_points(src: *const f64, dst: *const f64, h: *mut f64) -> tsk_status {
    guard(|| {
        let (s, d) = (try_points!(src, 4), try_points!(dst, 4));
        let (s, d) = ([s[0], s[1], s[2], s[3]], [d[0], d[1], d[2], d[3]]);
        let h = try_slice_mut!(h, 9);
        let hm = Homography::from_points(&s, &d).map_err(filter_error)?;
        for r in 0..3 {
            for c in 0..3 {
                h[r * 3 + c] = hm.matrix[(r, c)];
            }
        }
        Ok(())
    })
}

/// Shape metrics of a contour against a desired circle (thesis Table 6.1), plus its area and
/// centroid; all in the contour's units.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_shape_metrics {
    /// Extent along x minus the desired diameter.
    pub x_error: f64,
    /// Extent along y minus the desired diameter.
    pub y_error: f64,
    /// x extent / y extent.
    pub x_over_y: f64,
    /// Actual area / desired area π r².
    pub area_ratio: f64,
    /// Distance of the centroid from the desired centre.
    pub centre_offset: f64,
    /// Extent of the contour along x.
    pub x_extent: f64,
    /// Extent of the contour along y.
    pub y_extent: f64,
    /// Enclosed area.
    pub area: f64,
    /// Centroid (x, y) of the enclosed region.
    pub centroid: [f64; 2],
}

/// Table 6.1 metrics of the closed polygon `xy` (`n_points` points, 2·n_points doubles x0, y0,
/// x1, y1, …) against a circle of `radius` centred at `centre` (2 doubles). Fewer than 3
/// points or a zero-area contour give TSK_ERR_DEGENERATE.
#[no_mangle]
pub unsafe extern "C" fn tsk_shape_metrics_of_contour(xy: *const f64, n_points: usize, centre: *const f64, radius: f64, out: *mut tsk_shape_metrics) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let (contour, c): (_, [f64; 2]) = (try_points!(xy, n_points), try_array!(centre));
        ensure!(radius.is_finite() && c.iter().chain(contour.iter().flatten()).all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        let props = teleskill_filters::perception::contour_properties(contour).map_err(filter_error)?;
        let m = teleskill_filters::perception::shape_metrics(contour, c, radius).map_err(filter_error)?;
        out.write(tsk_shape_metrics {
            x_error: m.x_error,
            y_error: m.y_error,
            x_over_y: m.x_over_y,
            area_ratio: m.area_ratio,
            centre_offset: m.centre_offset,
            x_extent: m.x_extent,
            y_extent: m.y_extent,
            area: m.area,
            centroid: props.centroid,
        });
        Ok(())
    })
}

/// EMG chain configuration for an 8-channel armband (Myo: 200 Hz): rectification, envelope
/// low-pass, normalisation between rest and MVC envelopes, co-contraction of the agonist and
/// antagonist channel groups mapped linearly onto a stiffness scale.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_emg_config {
    /// Sample time [s] (Myo: 0.005).
    pub sample_time: f64,
    /// Cut-off of the envelope low-pass [Hz] (2–6 Hz usual).
    pub envelope_cutoff_hz: f64,
    /// Envelope at rest per channel (units of the raw signal).
    pub rest: [f64; 8],
    /// Envelope at maximum voluntary contraction per channel (> rest).
    pub mvc: [f64; 8],
    /// Non-zero: channel belongs to the agonist group (e.g. wrist flexors).
    pub agonist: [crate::tsk_bool; 8],
    /// Non-zero: channel belongs to the antagonist group (e.g. wrist extensors).
    pub antagonist: [crate::tsk_bool; 8],
    /// Co-contraction at or below which the stiffness scale is `min_scale`, in [0, 1).
    pub cocontraction_low: f64,
    /// Co-contraction at or above which the stiffness scale is `max_scale`, in (low, 1].
    pub cocontraction_high: f64,
    /// Smallest stiffness scale (> 0).
    pub min_scale: f64,
    /// Largest stiffness scale (≥ min_scale).
    pub max_scale: f64,
}

/// One EMG sample's result.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_emg_output {
    /// Low-passed rectified signal per channel.
    pub envelope: [f64; 8],
    /// (envelope − rest)/(mvc − rest), clamped to [0, 1].
    pub normalised: [f64; 8],
    /// Mean normalised activation of the agonist channels.
    pub agonist: f64,
    /// Mean normalised activation of the antagonist channels.
    pub antagonist: f64,
    /// min(agonist, antagonist) ∈ [0, 1].
    pub cocontraction: f64,
    /// Stiffness scale for the impedance controller.
    pub stiffness_scale: f64,
}

/// The EMG processor. Not thread-safe; `tsk_emg_step` allocates nothing. Ownership:
/// `tsk_emg_new`, released by `tsk_emg_free`.
pub struct tsk_emg {
    inner: teleskill_filters::emg::EmgProcessor,
}

/// Creates the EMG chain; an invalid configuration gives TSK_ERR_FILTER_CONFIG (or
/// TSK_ERR_NON_FINITE) with the field named in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_emg_new(config: *const tsk_emg_config, out: *mut *mut tsk_emg) -> tsk_status {
    guard(|| {
        require!(config, out);
        let c = try_ref!(config);
        let cfg = teleskill_filters::emg::EmgConfig {
            sample_time: c.sample_time,
            envelope_cutoff_hz: c.envelope_cutoff_hz,
            rest: c.rest,
            mvc: c.mvc,
            agonist: c.agonist.map(|b| b != 0),
            antagonist: c.antagonist.map(|b| b != 0),
            cocontraction_low: c.cocontraction_low,
            cocontraction_high: c.cocontraction_high,
            min_scale: c.min_scale,
            max_scale: c.max_scale,
        };
        let p = teleskill_filters::emg::EmgProcessor::new(cfg).map_err(filter_error)?;
        try_out!(out).write(tsk_emg { inner: p }.into_raw());
        Ok(())
    })
}

/// Releases the processor. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_emg_free(emg: *mut tsk_emg) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_emg_new).
    unsafe { tsk_emg::free(emg) }
}

/// Processes one raw sample (8 doubles). A non-finite sample is rejected with
/// TSK_ERR_NON_FINITE, the state kept and `out` not written.
#[no_mangle]
pub unsafe extern "C" fn tsk_emg_step(emg: *mut tsk_emg, raw: *const f64, out: *mut tsk_emg_output) -> tsk_status {
    guard(|| {
        require!(emg, out);
        let x = try_array!(raw);
        let p = &mut try_mut!(emg).inner;
        ensure!(p.step(&x) == teleskill_filters::Status::Updated, TSK_ERR_NON_FINITE);
        let o = p.output();
        try_out!(out).write(tsk_emg_output {
            envelope: o.envelope,
            normalised: o.normalised,
            agonist: o.agonist,
            antagonist: o.antagonist,
            cocontraction: o.cocontraction,
            stiffness_scale: o.stiffness_scale,
        });
        Ok(())
    })
}
