//! Study and perception metrics over the C ABI: NASA-TLX (thesis §3.4), contact-force and
//! thickness statistics (Table 6.2), region moments of a contour or binary mask, pixel → table
//! mapping through four markers (§6.3.1) and the ultrasound centre deviation (eq 8.1). All are
//! plain functions over caller buffers; none allocates on success (an error formats its
//! message for tsk_last_error_message) except `tsk_table_mapping_new`, whose homography solve
//! runs once at set-up — `tsk_table_mapping_apply`, the per-frame call, allocates nothing.
//!
//! Not exposed: the study-CSV reader and per-interface summary (`metrics::parse_study_csv`,
//! `summarise`). They return string-keyed, variable-length tables, which would need an owning
//! result handle with per-row string accessors — a file tool, served by `teleskill metrics tlx`;
//! C and Python callers compose the same numbers from `tsk_tlx_*` and `tsk_force_statistics_of`.

use crate::boundary::guard;
use crate::errors::{filter_error, metric_error};
use crate::tsk_status;
use teleskill_filters::metrics::{force_statistics, raw_tlx, weighted_tlx, ForceStatistics};
use teleskill_filters::perception::{
    contour_properties, mask_properties, thickness_statistics, ultrasound_centre_deviation, Homography, Moments, RegionProperties, TableMapping,
    ThicknessStatistics,
};

/// Rating scale maximum of the thesis' NASA-TLX questionnaires (0–21).
pub const TSK_THESIS_TLX_SCALE_MAX: f64 = 21.0;
/// Thesis §6.3.1: the rectified table image is 500 × 500 px …
pub const TSK_THESIS_RECTIFIED_PX: f64 = 500.0;
/// … of a 12.5 cm square between the four markers [m].
pub const TSK_THESIS_TABLE_SQUARE_M: f64 = 0.125;

/// Raw TLX (RTLX, Hart 2006): the mean of the six ratings MD, PD, TD, PE, EF, FR (`ratings`, 6
/// doubles, each in [0, scale_max]; the thesis uses TSK_THESIS_TLX_SCALE_MAX = 21), on the rating
/// scale. A rating out of range or `scale_max` ≤ 0 gives TSK_ERR_INVALID_PARAMETER, NaN
/// TSK_ERR_NON_FINITE; `*out` is written only on success.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_tlx_raw(ratings: *const f64, scale_max: f64, out: *mut f64) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        out.write(raw_tlx(&try_array!(ratings), scale_max).map_err(metric_error)?);
        Ok(())
    })
}

/// Weighted TLX (Hart & Staveland 1988): Σ wᵢ rᵢ / 15, where `weights` (6 doubles) are the
/// integer tallies 0…5 of the 15 pairwise comparisons and sum to 15. Errors as in `tsk_tlx_raw`;
/// weights that are not such tallies give TSK_ERR_INVALID_PARAMETER.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_tlx_weighted(ratings: *const f64, weights: *const f64, scale_max: f64, out: *mut f64) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let (r, w) = (try_array!(ratings), try_finite!(weights));
        out.write(weighted_tlx(&r, &w, scale_max).map_err(metric_error)?);
        Ok(())
    })
}

/// Contact-force statistics of one trial (thesis §3.4: mean and variance against the desired force).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_force_statistics {
    /// Mean [N].
    pub mean: f64,
    /// Unbiased sample variance (n − 1; 0 for one sample) [N²].
    pub variance: f64,
    /// Mean absolute error against the desired force [N]; NaN when none was given.
    pub mean_abs_error: f64,
    /// Number of samples.
    pub samples: usize,
}

/// Statistics of `n` force samples [N] (n ≥ 1, else TSK_ERR_SIZE_MISMATCH; NaN gives
/// TSK_ERR_NON_FINITE) against `*desired` [N] (NULL = no desired force). `*out` is written only
/// on success.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_force_statistics_of(samples: *const f64, n: usize, desired: *const f64, out: *mut tsk_force_statistics) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let s = try_slice!(samples, n);
        let d = if desired.is_null() { None } else { Some(*try_ref!(desired)) };
        ensure!(!d.is_some_and(|d| !d.is_finite()), TSK_ERR_NON_FINITE);
        let f = force_statistics(s, d).map_err(metric_error)?;
        out.write((&f).into());
        Ok(())
    })
}

/// Raw and central moments up to second order, OpenCV `cv::Moments` naming.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_moments {
    /// Raw moment m00 (the area).
    pub m00: f64,
    /// Raw moment m10 = Σx.
    pub m10: f64,
    /// Raw moment m01 = Σy.
    pub m01: f64,
    /// Raw moment m20 = Σx².
    pub m20: f64,
    /// Raw moment m11 = Σxy.
    pub m11: f64,
    /// Raw moment m02 = Σy².
    pub m02: f64,
    /// Central moment μ20 (about the centroid).
    pub mu20: f64,
    /// Central moment μ11.
    pub mu11: f64,
    /// Central moment μ02.
    pub mu02: f64,
}

/// Area, centroid and principal axes of a region (in the units of its coordinates).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_region_properties {
    /// Raw and central moments.
    pub moments: tsk_moments,
    /// Area (m00).
    pub area: f64,
    /// Centroid (m10/m00, m01/m00).
    pub centroid: [f64; 2],
    /// Angle of the major axis from +x [rad], in (−π/2, π/2].
    pub orientation: f64,
    /// Full length 4√λ_max of the equal-moment ellipse along the major axis.
    pub major_axis: f64,
    /// Full length 4√λ_min of the equal-moment ellipse along the minor axis.
    pub minor_axis: f64,
}

mirror_fields!(#[same_layout] Moments => tsk_moments { m00, m10, m01, m20, m11, m02, mu20, mu11, mu02 });
mirror_fields!(#[same_layout] RegionProperties => tsk_region_properties { moments: into, area, centroid, orientation, major_axis, minor_axis });
mirror_fields!(#[same_layout] ForceStatistics => tsk_force_statistics { mean, variance, mean_abs_error, samples });
mirror_fields!(#[same_layout] ThicknessStatistics => tsk_thickness_statistics { mean, variance, std_dev, min, max });

/// Properties of the polygon bounded by the closed contour `xy` (`n_points` points, 2·n_points
/// doubles x0, y0, x1, y1, …; the last point joins the first), by Green's theorem (Steger 1996)
/// — the definitions of OpenCV `contourArea` and `moments` on a contour, independent of the
/// winding direction. Fewer than 3 points or zero area give TSK_ERR_DEGENERATE, NaN
/// TSK_ERR_NON_FINITE.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_contour_properties(xy: *const f64, n_points: usize, out: *mut tsk_region_properties) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        out.write((&contour_properties(try_points!(xy, n_points)).map_err(filter_error)?).into());
        Ok(())
    })
}

/// Properties of a binary mask: `width`·`height` bytes, row-major, nonzero = inside, pixel (x, y)
/// at column x, row y — OpenCV `moments(mask, binaryImage=true)`; area in pixels. An empty mask
/// gives TSK_ERR_DEGENERATE; a size that overflows TSK_ERR_SIZE_MISMATCH.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_mask_properties(mask: *const u8, width: usize, height: usize, out: *mut tsk_region_properties) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let len = width.checked_mul(height).ok_or(tsk_status::TSK_ERR_SIZE_MISMATCH)?;
        let m: &[u8] = try_slice!(mask, len);
        out.write((&mask_properties(m, width, height).map_err(filter_error)?).into());
        Ok(())
    })
}

/// Image pixel → table coordinates through four markers (thesis §6.3.1). Plain data: copy it
/// freely; nothing to free.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_table_mapping {
    /// Homography image pixel → rectified pixel, 3×3 row-major with h33 = 1 (eqs 6.1–6.5).
    pub image_to_rectified: [f64; 9],
    /// Metres per rectified pixel (square side / rectified size).
    pub metres_per_px: f64,
}

/// Builds the mapping from the pixel positions of the four markers (`markers_px`, 8 doubles
/// x0, y0, …) that map to the rectified corners (0, 0), (0, P), (P, P), (P, 0) with
/// P = `rectified_px` (thesis: TSK_THESIS_RECTIFIED_PX) for a square of side `square_side_m`
/// (thesis: TSK_THESIS_TABLE_SQUARE_M) [m]; the table origin is the first marker. Non-positive
/// sizes give TSK_ERR_FILTER_CONFIG, three collinear markers TSK_ERR_DEGENERATE.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_table_mapping_new(markers_px: *const f64, rectified_px: f64, square_side_m: f64, out: *mut tsk_table_mapping) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let m = try_points!(markers_px, 4);
        let t = TableMapping::new(&[m[0], m[1], m[2], m[3]], rectified_px, square_side_m).map_err(filter_error)?;
        let mut h = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                h[r * 3 + c] = t.image_to_rectified.matrix[(r, c)];
            }
        }
        out.write(tsk_table_mapping { image_to_rectified: h, metres_per_px: t.metres_per_px });
        Ok(())
    })
}

/// Maps `n_points` image pixels (`pixels`, 2·n_points doubles x, y, …) to table coordinates [m]
/// in `table_xy` (2·n_points doubles; may be `pixels`, in place). A non-finite mapping or pixel
/// gives TSK_ERR_NON_FINITE, `metres_per_px` ≤ 0 TSK_ERR_INVALID_PARAMETER, a pixel on the line
/// the homography sends to infinity TSK_ERR_DEGENERATE; on any failure nothing is written.
/// Allocates nothing (usable per camera frame).
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_table_mapping_apply(
    mapping: *const tsk_table_mapping,
    pixels: *const f64,
    n_points: usize,
    table_xy: *mut f64,
) -> tsk_status {
    guard(|| {
        require!(mapping);
        ensure!(n_points == 0 || !table_xy.is_null(), TSK_ERR_NULL_POINTER);
        let t = *try_ref!(mapping);
        ensure!(t.image_to_rectified.iter().chain(std::iter::once(&t.metres_per_px)).all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        ensure!(t.metres_per_px > 0.0, TSK_ERR_INVALID_PARAMETER);
        let h = &t.image_to_rectified;
        let map = TableMapping {
            image_to_rectified: Homography { matrix: nalgebra::Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]) },
            metres_per_px: t.metres_per_px,
        };
        // First pass: every pixel must map, so a failure writes nothing.
        let px = try_points!(pixels, n_points);
        ensure!(px.iter().flatten().all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        ensure!(px.iter().all(|&p| map.table(p).is_some()), TSK_ERR_DEGENERATE);
        // Second pass through raw pointers: each point is read before it is overwritten, so
        // `table_xy` may alias `pixels`.
        for i in 0..n_points {
            // SAFETY: 2·n_points readable (pixels) and writable (table_xy) doubles, checked
            // above; `px` is not used after this point, so no reference aliases the writes.
            unsafe {
                let p = [*pixels.add(2 * i), *pixels.add(2 * i + 1)];
                let q = map.table(p).unwrap_or([f64::NAN; 2]);
                *table_xy.add(2 * i) = q[0];
                *table_xy.add(2 * i + 1) = q[1];
            }
        }
        Ok(())
    })
}

/// Thickness (height) statistics of a flattened object (thesis Table 6.2).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_thickness_statistics {
    /// Mean height.
    pub mean: f64,
    /// Unbiased sample variance (n − 1).
    pub variance: f64,
    /// Sample standard deviation √variance.
    pub std_dev: f64,
    /// Smallest height.
    pub min: f64,
    /// Largest height.
    pub max: f64,
}

/// Statistics of `n` ≥ 2 heights (units of the input; fewer give TSK_ERR_SIZE_MISMATCH, NaN
/// TSK_ERR_NON_FINITE). `*out` is written only on success.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_thickness_statistics_of(heights: *const f64, n: usize, out: *mut tsk_thickness_statistics) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let t = thickness_statistics(try_slice!(heights, n)).map_err(metric_error)?;
        out.write((&t).into());
        Ok(())
    })
}

/// Ultrasound image centre deviation Δr = |L − 2r| / L (thesis eq 8.1): `image_width` L > 0
/// (else TSK_ERR_INVALID_PARAMETER), `artery_centre_x` r in the same units; 0 when the artery
/// is centred. NaN gives TSK_ERR_NON_FINITE.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_ultrasound_centre_deviation(image_width: f64, artery_centre_x: f64, out: *mut f64) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        out.write(ultrasound_centre_deviation(image_width, artery_centre_x).map_err(metric_error)?);
        Ok(())
    })
}
