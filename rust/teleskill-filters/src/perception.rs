//! Perception geometry of the dough-rolling and sonography experiments (thesis Ch. 6, Ch. 8):
//! homography from point correspondences (normalised DLT, eqs 6.1–6.5), pixel→table mapping
//! through four ArUco markers, area/centroid/principal axes of a contour or binary mask, the
//! shape metrics of Table 6.1, thickness statistics of Table 6.2 and the ultrasound centre
//! deviation of eq 8.1.

use crate::error::{check_finite, check_positive, Error, Result};
use nalgebra::{DMatrix, Matrix2, Matrix3, Vector3};

/// Relative triangle area below which three points count as collinear.
const COLLINEAR_TOLERANCE: f64 = 1e-9;
/// Relative size of `w' = a31 u + a32 v + a33` below which a point maps to infinity.
const HORIZON_TOLERANCE: f64 = 1e-12;
/// Thesis §6.3.1: the rectified image is 500×500 px …
pub const THESIS_RECTIFIED_PX: f64 = 500.0;
/// … of a 12.5 cm × 12.5 cm square on the table.
pub const THESIS_TABLE_SQUARE_M: f64 = 0.125;

/// A planar projective map `[X', Y', ω']ᵀ = A [u, v, 1]ᵀ`, `x = X'/ω'`, `y = Y'/ω'` (eqs 6.1–6.5),
/// scaled so `a33 = 1` (the thesis' `k₁…k₈` form, also OpenCV's convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography {
    pub matrix: Matrix3<f64>,
}

/// Hartley normalisation: centroid to the origin, mean distance √2 (Hartley 1997,
/// "In defense of the eight-point algorithm"; Hartley & Zisserman 2003, Alg. 4.2).
fn normalising_transform(points: &[[f64; 2]]) -> Result<Matrix3<f64>> {
    let n = points.len() as f64;
    let (cx, cy) = points.iter().fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let mean_dist = points.iter().map(|p| ((p[0] - cx).powi(2) + (p[1] - cy).powi(2)).sqrt()).sum::<f64>() / n;
    if !(mean_dist > 0.0) {
        return Err(Error::Degenerate { what: "homography points", reason: "all points coincide" });
    }
    let s = std::f64::consts::SQRT_2 / mean_dist;
    Ok(Matrix3::new(s, 0.0, -s * cx, 0.0, s, -s * cy, 0.0, 0.0, 1.0))
}

fn triangle_area2(a: &[f64; 2], b: &[f64; 2], c: &[f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn check_no_three_collinear(points: &[[f64; 2]], what: &'static str) -> Result<()> {
    let scale = points.iter().flat_map(|p| points.iter().map(move |q| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))).fold(0.0, f64::max);
    let n = points.len();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                if triangle_area2(&points[i], &points[j], &points[k]).abs() <= COLLINEAR_TOLERANCE * scale {
                    return Err(Error::Degenerate { what, reason: "three of the four points are collinear" });
                }
            }
        }
    }
    Ok(())
}

impl Homography {
    /// Estimates `A` with `dst ≃ A·src` from `n ≥ 4` correspondences by the normalised direct
    /// linear transform (Hartley & Zisserman 2003, Alg. 4.2): both point sets are normalised,
    /// the 2n×9 system `A h = 0` is solved by SVD (the right singular vector of the smallest
    /// singular value), and the result is denormalised. With four points the solution is exact;
    /// with more it minimises the algebraic error in normalised coordinates.
    ///
    /// Errors: fewer than 4 points, length mismatch, non-finite values, three of four points
    /// collinear, or a rank-deficient system (e.g. all points on one line).
    pub fn from_points(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Self> {
        if src.len() != dst.len() {
            return Err(Error::SizeMismatch { field: "dst points", expected: src.len(), got: dst.len() });
        }
        if src.len() < 4 {
            return Err(Error::TooFew { field: "point correspondences", needed: 4, got: src.len() });
        }
        if src.iter().chain(dst).flatten().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "homography points" });
        }
        if src.len() == 4 {
            check_no_three_collinear(src, "homography source points")?;
            check_no_three_collinear(dst, "homography destination points")?;
        }
        let t_src = normalising_transform(src)?;
        let t_dst = normalising_transform(dst)?;
        let rows = (2 * src.len()).max(9); // zero padding gives a square SVD for n = 4
        let mut a = DMatrix::<f64>::zeros(rows, 9);
        for (i, (p, q)) in src.iter().zip(dst).enumerate() {
            let ps = t_src * Vector3::new(p[0], p[1], 1.0);
            let qs = t_dst * Vector3::new(q[0], q[1], 1.0);
            let (x, y, u, v) = (ps.x, ps.y, qs.x, qs.y);
            let r0 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
            let r1 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
            for c in 0..9 {
                a[(2 * i, c)] = r0[c];
                a[(2 * i + 1, c)] = r1[c];
            }
        }
        let svd = a.svd(false, true);
        let v_t = svd.v_t.as_ref().ok_or(Error::Degenerate { what: "homography", reason: "SVD failed" })?;
        let sv = &svd.singular_values;
        let mut order: Vec<usize> = (0..sv.len()).collect();
        order.sort_by(|&i, &j| sv[i].total_cmp(&sv[j]));
        let (smallest, second) = (order[0], order[1]);
        if sv[second] <= 1e-10 * sv.max() {
            return Err(Error::Degenerate { what: "homography", reason: "correspondences do not determine a unique homography (collinear points?)" });
        }
        let h = v_t.row(smallest);
        let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
        let t_dst_inv = t_dst.try_inverse().ok_or(Error::Degenerate { what: "homography", reason: "normalisation not invertible" })?;
        let m = t_dst_inv * hn * t_src;
        if m[(2, 2)].abs() <= HORIZON_TOLERANCE * m.amax() {
            return Err(Error::Degenerate { what: "homography", reason: "a33 ≈ 0 (the source origin maps to infinity)" });
        }
        let matrix = m / m[(2, 2)];
        if matrix.determinant().abs() <= HORIZON_TOLERANCE * matrix.amax().powi(3) {
            return Err(Error::Degenerate { what: "homography", reason: "singular map" });
        }
        Ok(Self { matrix })
    }

    /// Maps a point (eqs 6.4–6.5); `None` when it lies on the line sent to infinity.
    pub fn map(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let v = self.matrix * Vector3::new(p[0], p[1], 1.0);
        let scale = self.matrix.row(2).abs().sum() * (1.0 + p[0].abs() + p[1].abs());
        if !(v.z.abs() > HORIZON_TOLERANCE * scale) {
            return None;
        }
        Some([v.x / v.z, v.y / v.z])
    }

    /// The inverse map.
    pub fn inverse(&self) -> Result<Self> {
        let inv = self.matrix.try_inverse().ok_or(Error::Degenerate { what: "homography", reason: "singular" })?;
        Ok(Self { matrix: inv / inv[(2, 2)] })
    }
}

/// Image pixel → table coordinates through four marker positions (thesis §6.3.1): the markers
/// map to the rectified corners `(0,0), (0,P), (P,P), (P,0)` (`P` = rectified size in px, 500 in
/// the thesis), and one rectified pixel is `side/P` metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableMapping {
    pub image_to_rectified: Homography,
    /// Metres per rectified pixel.
    pub metres_per_px: f64,
}

impl TableMapping {
    /// `markers_px`: marker pixel positions in the order of the rectified corners above.
    pub fn new(markers_px: &[[f64; 2]; 4], rectified_px: f64, square_side_m: f64) -> Result<Self> {
        check_positive(rectified_px, "rectified_px")?;
        check_positive(square_side_m, "square_side_m")?;
        let p = rectified_px;
        let corners = [[0.0, 0.0], [0.0, p], [p, p], [p, 0.0]];
        Ok(Self { image_to_rectified: Homography::from_points(markers_px, &corners)?, metres_per_px: square_side_m / p })
    }

    /// The thesis setup: 500 px for a 12.5 cm square.
    pub fn thesis(markers_px: &[[f64; 2]; 4]) -> Result<Self> {
        Self::new(markers_px, THESIS_RECTIFIED_PX, THESIS_TABLE_SQUARE_M)
    }

    /// Rectified pixel of an image pixel.
    pub fn rectified(&self, pixel: [f64; 2]) -> Option<[f64; 2]> {
        self.image_to_rectified.map(pixel)
    }

    /// Table coordinates \[m\] of an image pixel (origin at the first marker).
    pub fn table(&self, pixel: [f64; 2]) -> Option<[f64; 2]> {
        self.rectified(pixel).map(|r| [r[0] * self.metres_per_px, r[1] * self.metres_per_px])
    }
}

/// Raw and central moments up to second order (OpenCV `Moments` naming). C layout: the C
/// ABI's `tsk_moments` has these fields in this order (asserted there).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct Moments {
    pub m00: f64,
    pub m10: f64,
    pub m01: f64,
    pub m20: f64,
    pub m11: f64,
    pub m02: f64,
    pub mu20: f64,
    pub mu11: f64,
    pub mu02: f64,
}

/// Area, centroid and principal axes of a region. C layout: `tsk_region_properties`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct RegionProperties {
    pub moments: Moments,
    pub area: f64,
    pub centroid: [f64; 2],
    /// Angle of the major axis from +x \[rad\], in (−π/2, π/2].
    pub orientation: f64,
    /// Full lengths `4√λ` of the equal-moment ellipse along the major/minor axes.
    pub major_axis: f64,
    pub minor_axis: f64,
}

impl Moments {
    fn finish(mut self) -> Result<RegionProperties> {
        if !(self.m00.abs() > 0.0) {
            return Err(Error::Degenerate { what: "region", reason: "zero area" });
        }
        let cx = self.m10 / self.m00;
        let cy = self.m01 / self.m00;
        self.mu20 = self.m20 - cx * self.m10;
        self.mu11 = self.m11 - cx * self.m01;
        self.mu02 = self.m02 - cy * self.m01;
        // Principal axes: eigen-decomposition of the covariance [[μ20, μ11], [μ11, μ02]]/m00.
        let cov = Matrix2::new(self.mu20, self.mu11, self.mu11, self.mu02) / self.m00;
        let half_trace = 0.5 * (cov[(0, 0)] + cov[(1, 1)]);
        let radius = (0.25 * (cov[(0, 0)] - cov[(1, 1)]).powi(2) + cov[(0, 1)].powi(2)).sqrt();
        let (l1, l2) = (half_trace + radius, (half_trace - radius).max(0.0));
        Ok(RegionProperties {
            area: self.m00,
            centroid: [cx, cy],
            orientation: 0.5 * (2.0 * cov[(0, 1)]).atan2(cov[(0, 0)] - cov[(1, 1)]),
            major_axis: 4.0 * l1.sqrt(),
            minor_axis: 4.0 * l2.sqrt(),
            moments: self,
        })
    }
}

/// Properties of the polygon bounded by a closed contour (last point joins the first), by
/// Green's theorem — the same definitions as OpenCV `contourArea` and `moments` on a contour
/// (Steger 1996, "On the calculation of arbitrary moments of polygons"). Orientation-independent.
pub fn contour_properties(contour: &[[f64; 2]]) -> Result<RegionProperties> {
    if contour.len() < 3 {
        return Err(Error::TooFew { field: "contour points", needed: 3, got: contour.len() });
    }
    if contour.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { field: "contour" });
    }
    let mut m = Moments::default();
    for i in 0..contour.len() {
        let [x0, y0] = contour[i];
        let [x1, y1] = contour[(i + 1) % contour.len()];
        let a = x0 * y1 - x1 * y0;
        m.m00 += a;
        m.m10 += a * (x0 + x1);
        m.m01 += a * (y0 + y1);
        m.m20 += a * (x0 * x0 + x0 * x1 + x1 * x1);
        m.m02 += a * (y0 * y0 + y0 * y1 + y1 * y1);
        m.m11 += a * (2.0 * x0 * y0 + x0 * y1 + x1 * y0 + 2.0 * x1 * y1);
    }
    let sign = if m.m00 < 0.0 { -1.0 } else { 1.0 };
    let scale = contour.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs())).max(1.0);
    if m.m00.abs() <= 1e-12 * scale * scale {
        return Err(Error::Degenerate { what: "contour", reason: "zero area (collinear or repeated points)" });
    }
    let m = Moments {
        m00: sign * m.m00 / 2.0,
        m10: sign * m.m10 / 6.0,
        m01: sign * m.m01 / 6.0,
        m20: sign * m.m20 / 12.0,
        m11: sign * m.m11 / 24.0,
        m02: sign * m.m02 / 12.0,
        ..Moments::default()
    };
    m.finish()
}

/// Properties of a binary mask (row-major, `width × height`, nonzero = inside) with pixel
/// `(x, y)` at column x, row y — OpenCV `moments(mask, binaryImage=true)`. Area in pixels.
pub fn mask_properties(mask: &[u8], width: usize, height: usize) -> Result<RegionProperties> {
    if mask.len() != width * height {
        return Err(Error::SizeMismatch { field: "mask", expected: width * height, got: mask.len() });
    }
    let mut m = Moments::default();
    for (y, row) in mask.chunks_exact(width.max(1)).enumerate() {
        let yf = y as f64;
        for (x, &v) in row.iter().enumerate() {
            if v != 0 {
                let xf = x as f64;
                m.m00 += 1.0;
                m.m10 += xf;
                m.m01 += yf;
                m.m20 += xf * xf;
                m.m11 += xf * yf;
                m.m02 += yf * yf;
            }
        }
    }
    if m.m00 == 0.0 {
        return Err(Error::Degenerate { what: "mask", reason: "no foreground pixels" });
    }
    m.finish()
}

/// Shape similarity against a desired circle (thesis Table 6.1; X/Y axes of Fig. 6.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeMetrics {
    /// Extent along x (`max x − min x`) minus the desired diameter, absolute \[unit of input\].
    pub x_error: f64,
    pub y_error: f64,
    /// x extent / y extent.
    pub x_over_y: f64,
    /// Actual area / `π r²`.
    pub area_ratio: f64,
    /// Centroid distance from the desired centre.
    pub centre_offset: f64,
    pub x_extent: f64,
    pub y_extent: f64,
    pub area: f64,
}

/// Table 6.1 metrics of a contour (e.g. mapped to the table in mm) against a circle of
/// `desired_radius` centred at `desired_centre`, both in the contour's units.
pub fn shape_metrics(contour: &[[f64; 2]], desired_centre: [f64; 2], desired_radius: f64) -> Result<ShapeMetrics> {
    check_positive(desired_radius, "desired_radius")?;
    check_finite(desired_centre[0], "desired_centre")?;
    check_finite(desired_centre[1], "desired_centre")?;
    let props = contour_properties(contour)?;
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in contour {
        xmin = xmin.min(p[0]);
        xmax = xmax.max(p[0]);
        ymin = ymin.min(p[1]);
        ymax = ymax.max(p[1]);
    }
    let (xe, ye) = (xmax - xmin, ymax - ymin);
    let d = 2.0 * desired_radius;
    Ok(ShapeMetrics {
        x_error: (xe - d).abs(),
        y_error: (ye - d).abs(),
        x_over_y: xe / ye,
        area_ratio: props.area / (std::f64::consts::PI * desired_radius * desired_radius),
        centre_offset: ((props.centroid[0] - desired_centre[0]).powi(2) + (props.centroid[1] - desired_centre[1]).powi(2)).sqrt(),
        x_extent: xe,
        y_extent: ye,
        area: props.area,
    })
}

/// Thickness (height) statistics of a flattened object (thesis Table 6.2: the hybrid
/// controller holds `F_z = 0` and records z). C layout: `tsk_thickness_statistics`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct ThicknessStatistics {
    pub mean: f64,
    /// Unbiased sample variance (n − 1).
    pub variance: f64,
    pub std_dev: f64,
    pub min: f64,
    pub max: f64,
}

pub fn thickness_statistics(heights: &[f64]) -> Result<ThicknessStatistics> {
    if heights.len() < 2 {
        return Err(Error::TooFew { field: "height samples", needed: 2, got: heights.len() });
    }
    if heights.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { field: "heights" });
    }
    let (mean, variance) = crate::metrics::mean_variance(heights);
    Ok(ThicknessStatistics {
        mean,
        variance,
        std_dev: variance.sqrt(),
        min: heights.iter().copied().fold(f64::INFINITY, f64::min),
        max: heights.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    })
}

/// Ultrasound image centre deviation `Δr = |L − 2r| / L` (thesis eq 8.1): `L` image width,
/// `r` x coordinate of the artery centre (same units). 0 when the artery is centred.
pub fn ultrasound_centre_deviation(image_width: f64, artery_centre_x: f64) -> Result<f64> {
    check_positive(image_width, "image_width")?;
    check_finite(artery_centre_x, "artery_centre_x")?;
    Ok((image_width - 2.0 * artery_centre_x).abs() / image_width)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn homography_recovers_a_known_map() {
        let truth = Matrix3::new(1.2, 0.1, 30.0, -0.05, 0.9, 12.0, 2e-4, -1e-4, 1.0);
        let h = Homography { matrix: truth };
        let src = [[10.0, 20.0], [400.0, 35.0], [380.0, 300.0], [25.0, 310.0], [200.0, 150.0]];
        let dst: Vec<[f64; 2]> = src.iter().map(|&p| h.map(p).unwrap()).collect();
        for n in [4, 5] {
            let est = Homography::from_points(&src[..n], &dst[..n]).unwrap();
            assert!((est.matrix - truth).amax() / truth.amax() < 1e-12, "{}", est.matrix);
        }
        let inv = h.inverse().unwrap();
        let back = inv.map(dst[2]).unwrap();
        assert!((back[0] - src[2][0]).abs() < 1e-9 && (back[1] - src[2][1]).abs() < 1e-9);
    }

    #[test]
    fn homography_degenerate_inputs() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 1.0]];
        assert!(matches!(Homography::from_points(&line, &sq), Err(Error::Degenerate { .. })));
        assert!(matches!(Homography::from_points(&sq, &line), Err(Error::Degenerate { .. })));
        let all_line: Vec<[f64; 2]> = (0..6).map(|i| [i as f64, 2.0 * i as f64]).collect();
        assert!(matches!(Homography::from_points(&all_line, &all_line), Err(Error::Degenerate { .. })));
        assert!(matches!(Homography::from_points(&sq[..3], &sq[..3]), Err(Error::TooFew { .. })));
        assert!(matches!(Homography::from_points(&sq, &sq[..3]), Err(Error::SizeMismatch { .. })));
        let mut nan = sq;
        nan[1][0] = f64::NAN;
        assert!(matches!(Homography::from_points(&nan, &sq), Err(Error::NonFinite { .. })));
    }

    #[test]
    fn table_mapping_of_the_thesis_setup() {
        // Markers seen at a perspective-distorted quadrilateral; the rectified square is 500 px.
        let markers = [[102.0, 95.0], [88.0, 610.0], [640.0, 580.0], [600.0, 120.0]];
        let map = TableMapping::thesis(&markers).unwrap();
        let corners = [[0.0, 0.0], [0.0, 0.125], [0.125, 0.125], [0.125, 0.0]];
        for (m, c) in markers.iter().zip(corners) {
            let t = map.table(*m).unwrap();
            assert!((t[0] - c[0]).abs() < 1e-12 && (t[1] - c[1]).abs() < 1e-12, "{t:?}");
        }
        assert_eq!(map.metres_per_px, 0.125 / 500.0);
    }

    #[test]
    fn contour_and_mask_moments() {
        // Rectangle 4×2 at (1, 1): area 8, centroid (3, 2), μ20/m00 = 16/12, μ02/m00 = 4/12.
        let rect = [[1.0, 1.0], [5.0, 1.0], [5.0, 3.0], [1.0, 3.0]];
        let p = contour_properties(&rect).unwrap();
        let reversed: Vec<[f64; 2]> = rect.iter().rev().copied().collect();
        assert_eq!(contour_properties(&reversed).unwrap().moments, p.moments);
        assert!((p.area - 8.0).abs() < 1e-12);
        assert!((p.centroid[0] - 3.0).abs() < 1e-12 && (p.centroid[1] - 2.0).abs() < 1e-12);
        assert!((p.moments.mu20 / p.area - 16.0 / 12.0).abs() < 1e-12);
        assert!((p.moments.mu02 / p.area - 4.0 / 12.0).abs() < 1e-12);
        assert!(p.orientation.abs() < 1e-12 && (p.major_axis - 4.0 * (16.0f64 / 12.0).sqrt()).abs() < 1e-12);
        // The same rectangle as a mask of pixel centres: 4×2 pixels.
        let (w, h) = (8, 6);
        let mut mask = vec![0u8; w * h];
        for y in 1..3 {
            for x in 1..5 {
                mask[y * w + x] = 255;
            }
        }
        let mp = mask_properties(&mask, w, h).unwrap();
        assert_eq!(mp.area, 8.0);
        assert_eq!(mp.centroid, [2.5, 1.5]);
        assert!(matches!(contour_properties(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), Err(Error::Degenerate { .. })));
        assert!(matches!(contour_properties(&[]), Err(Error::TooFew { .. })));
        assert!(matches!(mask_properties(&[0; 48], 8, 6), Err(Error::Degenerate { .. })));
        assert!(matches!(mask_properties(&[1; 5], 8, 6), Err(Error::SizeMismatch { .. })));
    }

    #[test]
    fn shape_metrics_of_an_ellipse() {
        // Ellipse with semi-axes 51 and 49 mm vs a 50 mm circle; 720-gon.
        let n = 720;
        let c: Vec<[f64; 2]> = (0..n)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                [10.0 + 51.0 * t.cos(), -5.0 + 49.0 * t.sin()]
            })
            .collect();
        let s = shape_metrics(&c, [10.0, -5.0], 50.0).unwrap();
        assert!((s.x_error - 2.0).abs() < 1e-9 && (s.y_error - 2.0).abs() < 1e-3);
        assert!((s.x_over_y - 51.0 / 49.0).abs() < 1e-4);
        // Polygon area of an inscribed n-gon: (n/2)·ab·sin(2π/n).
        let poly = 0.5 * n as f64 * 51.0 * 49.0 * (2.0 * std::f64::consts::PI / n as f64).sin();
        assert!((s.area_ratio - poly / (std::f64::consts::PI * 2500.0)).abs() < 1e-12);
        assert!(s.centre_offset < 1e-9);
        assert!(shape_metrics(&c, [0.0, 0.0], 0.0).is_err());
    }

    #[test]
    fn thickness_and_ultrasound() {
        let t = thickness_statistics(&[3.0, 3.2, 2.8, 3.4, 2.6]).unwrap();
        assert!((t.mean - 3.0).abs() < 1e-12 && (t.variance - 0.1).abs() < 1e-12);
        assert!(thickness_statistics(&[1.0]).is_err());
        assert_eq!(ultrasound_centre_deviation(640.0, 320.0).unwrap(), 0.0);
        assert!((ultrasound_centre_deviation(640.0, 160.0).unwrap() - 0.5).abs() < 1e-15);
        assert!(ultrasound_centre_deviation(0.0, 1.0).is_err());
        assert!(ultrasound_centre_deviation(640.0, f64::NAN).is_err());
    }
}
