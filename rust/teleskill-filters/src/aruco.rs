//! ArUco fiducial markers: detection and identification in a grey image (the four table
//! markers of the dough-rolling set-up, thesis §6.3.1).
//!
//! The marker design is ArUco's (Garrido-Jurado, Muñoz-Salinas, Madrid-Cuevas, Marín-Jiménez,
//! "Automatic generation and detection of highly reliable fiducial markers under occlusion",
//! Pattern Recognition 47(6), 2014): an n×n grid of bits (white = 1) inside a one-cell black
//! border, identified against a dictionary in all four rotations with a bounded number of
//! corrected bits. The pipeline follows the steps of that paper and of OpenCV's `aruco`
//! documentation ("Detection of ArUco Markers"); the code is this crate's own:
//!
//! 1. **Binarisation**: adaptive threshold — a pixel is dark when it is `offset` below the mean
//!    of its `(2r+1)²` window (integral image);
//! 2. **Quad finding**: 4-connected components of dark pixels; the convex hull of each is
//!    reduced to its largest inscribed quadrilateral (the farthest hull pair as one diagonal,
//!    the farthest points on either side as the other two corners) and kept when the quad
//!    explains the hull (area ratio) and is large enough;
//! 3. **Corner refinement**: along each side, the sub-pixel edge (the mid-level crossing of the
//!    grey profile across the side, bilinear samples) at ~1 px spacing away from the corners; a
//!    total-least-squares line per side; the corners are the intersections of adjacent lines
//!    (projective images of straight edges stay straight without lens distortion);
//! 4. **Bit sampling**: the homography of the refined quad to the canonical `(n+2)×(n+2)` cell
//!    grid ([`Homography::from_points`]); each cell is the mean of 3×3 bilinear samples over
//!    its centre; Otsu's threshold over the cells separates black from white;
//! 5. **Identification**: the border must be black (at most 20 % of its cells wrong); the inner
//!    bits, read in each of the four corner orders, are matched to the dictionary by Hamming
//!    distance (at most `max_correction` bits).
//!
//! Pixel convention (OpenCV's): integer coordinates are pixel *centres*; pixel (u, v) covers
//! `[u−½, u+½]×[v−½, v+½]`. Corners are returned clockwise on the screen starting at the
//! marker's own top-left corner, as OpenCV's `detectMarkers` returns them.
//!
//! Detection allocates (images, components); it is a per-frame (camera-rate) call, not part
//! of the 1 kHz path.

use crate::error::{Error, Result};
use crate::perception::Homography;

/// The first four codes of OpenCV's predefined dictionary `DICT_4X4_50` (ids 0–3), as 16 bits
/// row-major from the top-left inner cell, most significant bit first, white = 1. Source: the
/// first two bytes of each marker's rotation-0 entry in OpenCV's `DICT_4X4_50Bytes`
/// (`modules/objdetect/src/aruco/predefined_dictionaries.hpp`; 4.x:
/// `modules/aruco/src/predefined_dictionaries.hpp` in opencv_contrib): {181, 50}, {15, 154},
/// {51, 45}, {153, 70}. `DICT_4X4_50` corrects up to one bit.
pub const DICT_4X4_50_FIRST4: [u64; 4] = [0xb532, 0x0f9a, 0x332d, 0x9946];

/// Largest image side accepted [px] (a bound before allocating).
pub const MAX_IMAGE_SIDE: usize = 16384;

/// A marker dictionary: `bits`×`bits` codes (row-major, MSB first, white = 1).
#[derive(Debug, Clone, PartialEq)]
pub struct Dictionary {
    pub bits: usize,
    pub codes: Vec<u64>,
    /// Largest Hamming distance still accepted as a match.
    pub max_correction: u32,
}

impl Dictionary {
    /// Validates the size (3…8 bits per side) and that every code fits.
    pub fn new(bits: usize, codes: Vec<u64>, max_correction: u32) -> Result<Self> {
        if !(3..=8).contains(&bits) {
            return Err(Error::OutOfRange { field: "dictionary.bits", reason: "must be 3..=8" });
        }
        if codes.is_empty() {
            return Err(Error::TooFew { field: "dictionary.codes", needed: 1, got: 0 });
        }
        let n = bits * bits;
        if n < 64 && codes.iter().any(|c| c >> n != 0) {
            return Err(Error::OutOfRange { field: "dictionary.codes", reason: "a code has bits beyond bits×bits" });
        }
        if max_correction as usize >= n / 2 {
            return Err(Error::OutOfRange { field: "dictionary.max_correction", reason: "must be below half the bit count" });
        }
        Ok(Self { bits, codes, max_correction })
    }

    /// Ids 0–3 of OpenCV's `DICT_4X4_50` ([`DICT_4X4_50_FIRST4`]), one corrected bit.
    pub fn aruco_4x4_50_first4() -> Self {
        Self { bits: 4, codes: DICT_4X4_50_FIRST4.to_vec(), max_correction: 1 }
    }
}

/// Detector settings; [`Default`] suits images of a few hundred to a few thousand px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// Half-size r of the adaptive-threshold window [px]; 0 = `max(7, max(w, h) / 40)`.
    pub window: usize,
    /// A pixel is dark when this far below its window mean [grey levels].
    pub offset: f64,
    /// Smallest marker side accepted [px].
    pub min_side: f64,
    /// Smallest (quad area / hull area) accepted.
    pub min_fill: f64,
    /// Refine corners to sub-pixel (edge lines); otherwise the hull corners are returned.
    pub refine: bool,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self { window: 0, offset: 10.0, min_side: 16.0, min_fill: 0.90, refine: true }
    }
}

/// One identified marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Index into the dictionary's codes.
    pub id: usize,
    /// Corners [px], clockwise on screen from the marker's top-left (OpenCV order).
    pub corners: [[f64; 2]; 4],
    /// Corrected bits.
    pub hamming: u32,
}

impl Marker {
    /// The marker centre: where the diagonals cross (projectively exact).
    pub fn centre(&self) -> [f64; 2] {
        let [a, b, c, d] = self.corners;
        let r = [c[0] - a[0], c[1] - a[1]];
        let s = [d[0] - b[0], d[1] - b[1]];
        let den = r[0] * s[1] - r[1] * s[0];
        if den.abs() < 1e-12 {
            return [(a[0] + c[0]) / 2.0, (a[1] + c[1]) / 2.0];
        }
        let t = ((b[0] - a[0]) * s[1] - (b[1] - a[1]) * s[0]) / den;
        [a[0] + r[0] * t, a[1] + r[1] * t]
    }
}

/// Grey value of an RGB pixel with ITU-R BT.601 luma weights (OpenCV's `COLOR_RGB2GRAY`).
pub fn rgb_to_grey(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3).map(|p| (0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64).round().min(255.0) as u8).collect()
}

struct Image<'a> {
    data: &'a [u8],
    w: usize,
    h: usize,
}

impl Image<'_> {
    /// Bilinear sample at (x, y) in the pixel-centre convention, clamped to the image.
    fn sample(&self, x: f64, y: f64) -> f64 {
        let x = x.clamp(0.0, (self.w - 1) as f64);
        let y = y.clamp(0.0, (self.h - 1) as f64);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.w - 1), (y0 + 1).min(self.h - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let p = |u: usize, v: usize| self.data[v * self.w + u] as f64;
        (p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx) * (1.0 - fy) + (p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx) * fy
    }
}

/// Detects and identifies markers of `dict` in the 8-bit grey image `grey` (`width`×`height`,
/// row-major). Markers found twice (same id) keep the detection with fewer corrected bits.
///
/// Errors: sizes that do not match the buffer, sides of 0 or above [`MAX_IMAGE_SIDE`],
/// non-finite or non-positive settings.
pub fn detect(grey: &[u8], width: usize, height: usize, dict: &Dictionary, cfg: &DetectorConfig) -> Result<Vec<Marker>> {
    if width < 8 || height < 8 || width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
        return Err(Error::OutOfRange { field: "image size", reason: "each side must be 8..=16384 px" });
    }
    if grey.len() != width * height {
        return Err(Error::SizeMismatch { field: "grey image", expected: width * height, got: grey.len() });
    }
    if !(cfg.offset.is_finite() && cfg.min_side.is_finite() && cfg.min_side > 3.0 && cfg.min_fill.is_finite() && (0.0..1.0).contains(&cfg.min_fill)) {
        return Err(Error::OutOfRange { field: "detector config", reason: "offset finite, min_side > 3 px, min_fill in [0, 1)" });
    }
    let img = Image { data: grey, w: width, h: height };
    let dark = threshold(&img, cfg);
    let mut found: Vec<Marker> = Vec::new();
    for hull in candidate_hulls(&dark, width, height, cfg) {
        let Some(quad) = quad_of_hull(&hull, cfg) else { continue };
        let corners = if cfg.refine { refine(&img, &quad, dict.bits).unwrap_or(quad) } else { quad };
        if let Some(m) = identify(&img, &corners, dict) {
            match found.iter_mut().find(|f| f.id == m.id) {
                Some(f) if f.hamming > m.hamming => *f = m,
                Some(_) => {}
                None => found.push(m),
            }
        }
    }
    found.sort_by_key(|m| m.id);
    Ok(found)
}

/// Adaptive threshold: dark = `I < mean(window) − offset`.
fn threshold(img: &Image, cfg: &DetectorConfig) -> Vec<bool> {
    let (w, h) = (img.w, img.h);
    let r = if cfg.window == 0 { (w.max(h) / 40).max(7) } else { cfg.window };
    let mut integral = vec![0u64; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0u64;
        for x in 0..w {
            row += img.data[y * w + x] as u64;
            integral[(y + 1) * (w + 1) + x + 1] = integral[y * (w + 1) + x + 1] + row;
        }
    }
    let mut dark = vec![false; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let s = integral[y1 * (w + 1) + x1] + integral[y0 * (w + 1) + x0] - integral[y0 * (w + 1) + x1] - integral[y1 * (w + 1) + x0];
            let mean = s as f64 / ((x1 - x0) * (y1 - y0)) as f64;
            dark[y * w + x] = (img.data[y * w + x] as f64) < mean - cfg.offset;
        }
    }
    dark
}

/// Convex hulls (pixel centres) of the 4-connected dark components that could be markers.
fn candidate_hulls(dark: &[bool], w: usize, h: usize, cfg: &DetectorConfig) -> Vec<Vec<[f64; 2]>> {
    let mut seen = vec![false; w * h];
    let mut stack = Vec::new();
    let mut pixels: Vec<usize> = Vec::new();
    let mut hulls = Vec::new();
    let min_pixels = (cfg.min_side * cfg.min_side * 0.25) as usize;
    for start in 0..w * h {
        if !dark[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        pixels.clear();
        let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
        while let Some(i) = stack.pop() {
            pixels.push(i);
            let (x, y) = (i % w, i / w);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
            let mut visit = |j: usize| {
                if dark[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        let touches_border = x0 == 0 || y0 == 0 || x1 + 1 == w || y1 + 1 == h;
        if touches_border || pixels.len() < min_pixels || ((x1 - x0) as f64) < cfg.min_side * 0.7 || ((y1 - y0) as f64) < cfg.min_side * 0.7 {
            continue;
        }
        // hull of the component's boundary pixels (row extremes suffice for a hull)
        let rows = y1 - y0 + 1;
        let mut lo = vec![usize::MAX; rows];
        let mut hi = vec![0usize; rows];
        for &i in &pixels {
            let (x, y) = (i % w, i / w - y0);
            lo[y] = lo[y].min(x);
            hi[y] = hi[y].max(x);
        }
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(2 * rows);
        for (k, (&a, &b)) in lo.iter().zip(&hi).enumerate() {
            if a != usize::MAX {
                pts.push([a as f64, (y0 + k) as f64]);
                pts.push([b as f64, (y0 + k) as f64]);
            }
        }
        hulls.push(convex_hull(pts));
    }
    hulls
}

fn cross(o: &[f64; 2], a: &[f64; 2], b: &[f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Andrew's monotone chain; counter-clockwise in (x, y) coordinates (clockwise on a y-down screen
/// is the opposite sign: see [`quad_of_hull`]).
fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(pts.len() + 1);
    for p in pts.iter().chain(pts.iter().rev().skip(1)) {
        while hull.len() >= 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(*p);
    }
    hull.pop();
    hull
}

fn polygon_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i][0] * p[(i + 1) % n][1] - p[(i + 1) % n][0] * p[i][1]).sum::<f64>() / 2.0
}

/// The largest-area quadrilateral on the hull, ordered with positive shoelace area in image
/// coordinates (clockwise on a y-down screen), or `None` when it does not explain the hull.
fn quad_of_hull(hull: &[[f64; 2]], cfg: &DetectorConfig) -> Option<[[f64; 2]; 4]> {
    if hull.len() < 4 {
        return None;
    }
    let d2 = |a: &[f64; 2], b: &[f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let (mut ia, mut ic, mut best) = (0, 0, -1.0);
    for i in 0..hull.len() {
        for j in i + 1..hull.len() {
            let d = d2(&hull[i], &hull[j]);
            if d > best {
                (ia, ic, best) = (i, j, d);
            }
        }
    }
    let (a, c) = (hull[ia], hull[ic]);
    let (mut b, mut d) = ((0.0, a), (0.0, a));
    for p in hull {
        let s = cross(&a, &c, p);
        if s > b.0 {
            b = (s, *p);
        }
        if s < d.0 {
            d = (s, *p);
        }
    }
    let mut quad = [a, b.1, c, d.1];
    let area = polygon_area(&quad);
    if area < 0.0 {
        quad.swap(1, 3);
    }
    let hull_area = polygon_area(hull).abs();
    if !(hull_area > 0.0) || area.abs() / hull_area < cfg.min_fill {
        return None;
    }
    let sides: Vec<f64> = (0..4).map(|k| d2(&quad[k], &quad[(k + 1) % 4]).sqrt()).collect();
    let (smin, smax) = sides.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), s| (lo.min(*s), hi.max(*s)));
    if smin < cfg.min_side || smax > 4.0 * smin {
        return None;
    }
    Some(quad)
}

/// Sub-pixel corners from edge lines (step 3 of the module notes); `None` if a side has too
/// few edge points.
fn refine(img: &Image, quad: &[[f64; 2]; 4], bits: usize) -> Option<[[f64; 2]; 4]> {
    let mut lines = [([0.0; 2], [0.0; 2]); 4];
    // centroid: the outward normal points away from it
    let cx = quad.iter().map(|p| p[0]).sum::<f64>() / 4.0;
    let cy = quad.iter().map(|p| p[1]).sum::<f64>() / 4.0;
    let mut points: Vec<[f64; 2]> = Vec::new();
    for k in 0..4 {
        let (p, q) = (quad[k], quad[(k + 1) % 4]);
        let len = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        let t = [(q[0] - p[0]) / len, (q[1] - p[1]) / len];
        let mut n = [t[1], -t[0]];
        let mid = [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
        if n[0] * (mid[0] - cx) + n[1] * (mid[1] - cy) < 0.0 {
            n = [-n[0], -n[1]];
        }
        // search ±span across the edge: less than half a border cell inwards
        let span = (0.4 * len / (bits + 2) as f64).clamp(1.5, 3.0);
        let step = 0.05;
        let m = (2.0 * span / step).round() as usize;
        points.clear();
        let samples = (len * 0.6).floor().max(4.0) as usize;
        for s in 0..samples {
            let f = 0.2 + 0.6 * (s as f64 + 0.5) / samples as f64;
            let c = [p[0] + (q[0] - p[0]) * f, p[1] + (q[1] - p[1]) * f];
            let at = |i: usize| {
                let o = -span + i as f64 * step;
                img.sample(c[0] + n[0] * o, c[1] + n[1] * o)
            };
            let ends = 8.min(m / 4);
            let inside = (0..ends).map(at).sum::<f64>() / ends as f64;
            let outside = (m + 1 - ends..=m).map(at).sum::<f64>() / ends as f64;
            if !(outside - inside > 20.0) {
                continue;
            }
            let level = (inside + outside) / 2.0;
            // the crossing nearest the rough edge
            let mut best: Option<f64> = None;
            let mut prev = at(0);
            for i in 1..=m {
                let v = at(i);
                if (prev < level) != (v < level) {
                    let o = -span + (i as f64 - 1.0 + (level - prev) / (v - prev)) * step;
                    if best.map_or(true, |b: f64| o.abs() < b.abs()) {
                        best = Some(o);
                    }
                }
                prev = v;
            }
            if let Some(o) = best {
                points.push([c[0] + n[0] * o, c[1] + n[1] * o]);
            }
        }
        if points.len() < 4 {
            return None;
        }
        lines[k] = fit_line(&points);
    }
    let mut out = [[0.0; 2]; 4];
    for k in 0..4 {
        // corner k is where side k−1 (into it) meets side k (out of it)
        out[k] = intersect(&lines[(k + 3) % 4], &lines[k])?;
        let moved = ((out[k][0] - quad[k][0]).powi(2) + (out[k][1] - quad[k][1]).powi(2)).sqrt();
        if !(moved < 4.0) {
            return None;
        }
    }
    Some(out)
}

/// Total least squares line: (point on it, unit direction).
fn fit_line(pts: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // principal direction of the 2×2 scatter matrix
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    ([mx, my], [theta.cos(), theta.sin()])
}

fn intersect(a: &([f64; 2], [f64; 2]), b: &([f64; 2], [f64; 2])) -> Option<[f64; 2]> {
    let (p, r) = a;
    let (q, s) = b;
    let den = r[0] * s[1] - r[1] * s[0];
    if den.abs() < 1e-9 {
        return None;
    }
    let t = ((q[0] - p[0]) * s[1] - (q[1] - p[1]) * s[0]) / den;
    Some([p[0] + r[0] * t, p[1] + r[1] * t])
}

/// Otsu's threshold over a few values (the split that maximises the between-class variance).
fn otsu(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let total: f64 = v.iter().sum();
    let (mut best, mut split, mut sum0) = (-1.0, (v[0] + v[v.len() - 1]) / 2.0, 0.0);
    for k in 1..v.len() {
        sum0 += v[k - 1];
        let (n0, n1) = (k as f64, n - k as f64);
        let (m0, m1) = (sum0 / n0, (total - sum0) / n1);
        let between = n0 * n1 * (m0 - m1).powi(2);
        if between > best {
            best = between;
            split = (v[k - 1] + v[k]) / 2.0;
        }
    }
    split
}

/// Steps 4–5: reads the cells through the quad's homography and matches the dictionary.
fn identify(img: &Image, corners: &[[f64; 2]; 4], dict: &Dictionary) -> Option<Marker> {
    let n = dict.bits;
    let cells = n + 2;
    let c = cells as f64;
    let canonical = [[0.0, 0.0], [c, 0.0], [c, c], [0.0, c]];
    let h = Homography::from_points(&canonical, corners).ok()?;
    let mut value = vec![0.0; cells * cells];
    for r in 0..cells {
        for col in 0..cells {
            let mut s = 0.0;
            for a in 0..3 {
                for b in 0..3 {
                    let p = h.map([col as f64 + 0.3 + 0.2 * b as f64, r as f64 + 0.3 + 0.2 * a as f64])?;
                    s += img.sample(p[0], p[1]);
                }
            }
            value[r * cells + col] = s / 9.0;
        }
    }
    let t = otsu(&value);
    let white = |r: usize, col: usize| value[r * cells + col] > t;
    let border_white = (0..cells).flat_map(|r| (0..cells).map(move |col| (r, col))).filter(|&(r, col)| (r == 0 || col == 0 || r == cells - 1 || col == cells - 1) && white(r, col)).count();
    if border_white as f64 > 0.2 * (4 * cells - 4) as f64 {
        return None;
    }
    // inner bits in the detected corner order, then the three other starting corners: starting
    // at corner k turns the grid by k quarter turns
    let mut best: Option<(u32, usize, usize)> = None;
    for k in 0..4 {
        let mut code = 0u64;
        for r in 0..n {
            for col in 0..n {
                // cell (r, col) of the frame starting at corner k, in the frame of corner 0
                let (rr, cc) = match k {
                    0 => (r, col),
                    1 => (col, n - 1 - r),
                    2 => (n - 1 - r, n - 1 - col),
                    _ => (n - 1 - col, r),
                };
                code = (code << 1) | white(rr + 1, cc + 1) as u64;
            }
        }
        for (id, want) in dict.codes.iter().enumerate() {
            let d = (code ^ want).count_ones();
            if d <= dict.max_correction && best.map_or(true, |b| d < b.0) {
                best = Some((d, id, k));
            }
        }
    }
    let (hamming, id, k) = best?;
    let corners = [corners[k], corners[(k + 1) % 4], corners[(k + 2) % 4], corners[(k + 3) % 4]];
    Some(Marker { id, corners, hamming })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// A grey test image of markers placed by homographies (marker cell coordinates → image
    /// px, pixel-centre convention), area-sampled 8×8 per pixel, plus Gaussian noise.
    fn render(w: usize, h: usize, markers: &[(usize, Matrix3<f64>)], noise: f64, seed: u64) -> Vec<u8> {
        let dict = Dictionary::aruco_4x4_50_first4();
        let inv: Vec<(usize, Matrix3<f64>)> = markers.iter().map(|(id, m)| (*id, m.try_inverse().unwrap())).collect();
        let mut state = seed;
        let mut gauss = || {
            let mut u = || {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let mut img = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..8 {
                    for sx in 0..8 {
                        let (px, py) = (x as f64 - 0.5 + (sx as f64 + 0.5) / 8.0, y as f64 - 0.5 + (sy as f64 + 0.5) / 8.0);
                        let mut v = 110.0;
                        for (id, m) in &inv {
                            let q = m * nalgebra::Vector3::new(px, py, 1.0);
                            let (cu, cv) = (q.x / q.z, q.y / q.z);
                            if (-1.0..7.0).contains(&cu) && (-1.0..7.0).contains(&cv) {
                                v = 250.0;
                                if (0.0..6.0).contains(&cu) && (0.0..6.0).contains(&cv) {
                                    let (c, r) = (cu.floor() as usize, cv.floor() as usize);
                                    v = 20.0;
                                    if (1..5).contains(&c) && (1..5).contains(&r) {
                                        let bit = (dict.codes[*id] >> (15 - ((r - 1) * 4 + c - 1))) & 1;
                                        v = if bit == 1 { 250.0 } else { 20.0 };
                                    }
                                }
                            }
                        }
                        acc += v;
                    }
                }
                img[y * w + x] = (acc / 64.0 + noise * gauss()).round().clamp(0.0, 255.0) as u8;
            }
        }
        img
    }

    fn place(centre: (f64, f64), side: f64, angle: f64, tilt: (f64, f64)) -> Matrix3<f64> {
        let s = side / 6.0;
        let (c, sn) = (angle.cos(), angle.sin());
        // cell (u, v) → centred square, rotated, scaled, shifted, then a projective tilt about the centre
        let affine = Matrix3::new(s * c, -s * sn, centre.0, s * sn, s * c, centre.1, 0.0, 0.0, 1.0) * Matrix3::new(1.0, 0.0, -3.0, 0.0, 1.0, -3.0, 0.0, 0.0, 1.0);
        let to_c = Matrix3::new(1.0, 0.0, -centre.0, 0.0, 1.0, -centre.1, 0.0, 0.0, 1.0);
        let back = Matrix3::new(1.0, 0.0, centre.0, 0.0, 1.0, centre.1, 0.0, 0.0, 1.0);
        let proj = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, tilt.0, tilt.1, 1.0);
        back * proj * to_c * affine
    }

    fn truth(m: &Matrix3<f64>) -> [[f64; 2]; 4] {
        let map = |u: f64, v: f64| {
            let q = m * nalgebra::Vector3::new(u, v, 1.0);
            [q.x / q.z, q.y / q.z]
        };
        [map(0.0, 0.0), map(6.0, 0.0), map(6.0, 6.0), map(0.0, 6.0)]
    }

    #[test]
    fn finds_ids_and_sub_pixel_corners_of_rotated_tilted_noisy_markers() {
        let markers = [
            (0, place((60.0, 60.0), 48.0, 0.0, (0.0, 0.0))),
            (1, place((180.0, 62.0), 44.0, 0.5, (0.0008, 0.0))),
            (2, place((185.0, 170.0), 50.0, 2.0, (0.0, -0.001))),
            (3, place((62.0, 175.0), 40.0, -2.6, (0.0006, 0.0006))),
        ];
        for (noise, tol) in [(0.0, 0.08), (4.0, 0.2)] {
            let img = render(250, 240, &markers, noise, 3);
            let found = detect(&img, 250, 240, &Dictionary::aruco_4x4_50_first4(), &DetectorConfig::default()).unwrap();
            assert_eq!(found.iter().map(|m| m.id).collect::<Vec<_>>(), vec![0, 1, 2, 3], "noise {noise}");
            for m in &found {
                let t = truth(&markers[m.id].1);
                for k in 0..4 {
                    let e = ((m.corners[k][0] - t[k][0]).powi(2) + (m.corners[k][1] - t[k][1]).powi(2)).sqrt();
                    assert!(e < tol, "id {} corner {k}: {:?} vs {:?} ({e:.3} px, noise {noise})", m.id, m.corners[k], t[k]);
                }
                assert_eq!(m.hamming, 0);
            }
            // without refinement the corners are the pixel hull's, about half a pixel in
            let rough = detect(&img, 250, 240, &Dictionary::aruco_4x4_50_first4(), &DetectorConfig { refine: false, ..DetectorConfig::default() }).unwrap();
            assert_eq!(rough.len(), 4);
        }
    }

    #[test]
    fn one_flipped_bit_is_corrected_and_other_codes_are_not_matched() {
        let m = place((50.0, 50.0), 48.0, 0.3, (0.0, 0.0));
        let img = render(100, 100, &[(2, m)], 0.0, 1);
        // a dictionary holding only id 2 with one bit flipped still finds it, with hamming 1
        let flipped = Dictionary::new(4, vec![DICT_4X4_50_FIRST4[2] ^ 0x0100], 1).unwrap();
        let f = detect(&img, 100, 100, &flipped, &DetectorConfig::default()).unwrap();
        assert_eq!(f.len(), 1);
        assert_eq!((f[0].id, f[0].hamming), (0, 1));
        // a dictionary of the other three ids finds nothing
        let others = Dictionary::new(4, vec![DICT_4X4_50_FIRST4[0], DICT_4X4_50_FIRST4[1], DICT_4X4_50_FIRST4[3]], 1).unwrap();
        assert!(detect(&img, 100, 100, &others, &DetectorConfig::default()).unwrap().is_empty());
        let c = f[0].centre();
        assert!((c[0] - 50.0).abs() < 0.05 && (c[1] - 50.0).abs() < 0.05, "{c:?}");
    }

    #[test]
    fn blank_images_and_bad_input() {
        let d = Dictionary::aruco_4x4_50_first4();
        let cfg = DetectorConfig::default();
        assert!(detect(&vec![128u8; 64 * 48], 64, 48, &d, &cfg).unwrap().is_empty());
        assert!(detect(&vec![0u8; 64 * 48], 64, 48, &d, &cfg).unwrap().is_empty());
        assert!(matches!(detect(&[0u8; 10], 64, 48, &d, &cfg), Err(Error::SizeMismatch { .. })));
        assert!(detect(&[], 0, 0, &d, &cfg).is_err());
        assert!(detect(&[0u8; 64], 100_000, 1, &d, &cfg).is_err());
        assert!(detect(&vec![0u8; 64 * 48], 64, 48, &d, &DetectorConfig { min_side: f64::NAN, ..cfg }).is_err());
        assert!(Dictionary::new(4, vec![1 << 16], 1).is_err());
        assert!(Dictionary::new(2, vec![1], 0).is_err());
        assert!(Dictionary::new(4, vec![], 0).is_err());
        assert!(Dictionary::new(4, vec![1], 8).is_err());
        assert_eq!(rgb_to_grey(&[255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255]), vec![76, 150, 29, 255]);
    }
}
