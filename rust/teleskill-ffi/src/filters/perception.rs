//! Perception geometry (filters crate `perception`): the 4-point homography and Table 6.1 shape
//! metrics; region moments and table mapping are in `metrics.rs`.

use crate::boundary::guard;
use crate::errors::filter_error;
use crate::tsk_status;
use teleskill_filters::perception::Homography;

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
