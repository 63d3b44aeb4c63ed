//! `teleskill demo dough`: rolling dough with a human-corrected force skill and perception
//! (thesis Ch. 5–6), on the built-in simulated Panda.
//!
//! - **Dough model** (this file, a phenomenological model — the thesis notes dough is hard to
//!   model): a layer of thickness h with a polar outline r(θ); the simulator's contact plane at
//!   its top (stiffness = the dough's contact stiffness) carries the normal force; rolling
//!   resistance F_t = F_n² / (σ_y·W·R) (σ_y the dough's yield pressure — its hardness — W the
//!   roller width, R its radius: a softer dough lets the roller sink deeper and resists more)
//!   acts against the rolling direction as an external wrench. After each stroke the dough
//!   thins by a strain proportional to the mean force and softness, and — volume conserved —
//!   its outline grows where it was rolled (weight cos⁶ around the stroke direction).
//! - **Skill**: the rolling motion is a DMP learned from a stroke teleoperated through the
//!   simulated haptic leader ([`super::stroke`], recorded to `demonstration.csv`); the
//!   pressing force is a force DMP learned from a demonstrated 5.5 N profile (the stiff dough of
//!   §5.4.1). Strokes run under hybrid force/position control (eqs 5.15–5.19): force along the
//!   tool axis, impedance on the others, blended in and out (eq 5.20).
//! - **Correction** (§5.3.3, §5.4.2): on the soft dough the uncorrected skill makes the roller
//!   stick (F_t > 3 N). A scripted operator who feels F_t through the haptic device lowers the
//!   force: their input drives δÿ + b_c δẏ + k_c δy = u (eq 5.22), the command is F = F_skill + δy
//!   (eq 5.21), and the interaction term H (eq 5.10) is learned online (`CorrectionTerm`) and then
//!   folded into the force skill's weights. The corrected skill then rolls this dough and a
//!   second dough of different hardness without the operator.
//! - **Perception** (§6.3.1): a pinhole camera renders a tilted view of the table with four
//!   ArUco markers (OpenCV's `DICT_4X4_50` ids 0–3 on white quiet zones, area-sampled so their
//!   edges are sub-pixel exact) and the dough; teleskill's own detector
//!   (`teleskill_filters::aruco`: quads, bit grid through the homography, dictionary match in
//!   four rotations, sub-pixel corners) finds them, the homography from their 16 corners to a
//!   500 px rectified top view (normalised DLT, `Homography::from_points`) rectifies the dough
//!   mask, its edge is traced and Table 6.1's metrics computed (`shape_metrics`). The next
//!   stroke rolls from the dough's centre to the detected edge where the outline is furthest
//!   inside the desired circle, until the metrics reach Table 6.1's values.
//!
//! Force error is |F_n − F*| with F* = √(F_t,ok·σ_y·W·R), the largest force at which the roller
//! still rolls freely (F_t ≤ F_t,ok = 1 N, §5.4.2: "the force along the Y-axis is less than 1 N").

use super::layup::{at_rest, min_jerk_pose, Reference};
use super::stroke::{teleoperate, StrokeScript};
use super::plot::{self, Panel, Series};
use nalgebra::{SVector, UnitQuaternion, Vector3, Vector6};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::controller::GainFrame;
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, Mode, PlaneContact, SimConfig, Simulator, TaskController};
use teleskill_filters::aruco::{self, rgb_to_grey, DetectorConfig, Dictionary, Marker, DICT_4X4_50_FIRST4};
use teleskill_filters::perception::{mask_properties, shape_metrics, Homography, ShapeMetrics};
use teleskill_skills::correction::CorrectionDynamics;
use teleskill_skills::demo::Demo;
use teleskill_skills::force::{fit_force, ForceDmp, ForceModel};
use teleskill_skills::learn::fit_cartesian;
use teleskill_skills::{CartesianDmp, CartesianInput, CartesianOutput, DmpConfig, LearnConfig, Pose, ScalingMode};

pub struct Options {
    pub out: PathBuf,
    pub seed: u64,
}

pub struct Report {
    pub out: PathBuf,
    pub failures: Vec<String>,
}

const DT: f64 = 1e-3;
/// Roller: width along its axis and radius [m]; flange → roller bottom [m].
pub const ROLLER_WIDTH: f64 = 0.06;
pub const ROLLER_RADIUS: f64 = 0.025;
pub const TOOL_LENGTH: f64 = 0.10;
/// Table top height [m] and the dough's centre on it (base frame) [m].
pub const TABLE_Z: f64 = 0.20;
pub const DOUGH_CENTRE: [f64; 2] = [0.50, 0.0];
/// Initial radius and thickness [m]; desired radius [m].
pub const DOUGH_RADIUS: f64 = 0.050;
pub const DOUGH_THICKNESS: f64 = 0.015;
pub const DESIRED_RADIUS: f64 = 0.058;
/// Demonstrated force on the stiff dough [N] (§5.4.1, ~5 N).
pub const NOMINAL_FORCE: f64 = 5.5;
/// Tangential force below which the roller rolls freely [N] (§5.4.2).
pub const FREE_ROLLING: f64 = 1.0;
/// The two doughs: name, yield pressure σ_y [Pa], contact stiffness [N/m].
pub const DOUGHS: [(&str, f64, f64); 2] = [("soft", 3000.0, 4000.0), ("second", 3800.0, 5000.0)];
/// Table 6.1 targets: X and Y error [m], X/Y, area ratio.
pub const TARGET_XY_ERROR: f64 = 0.0023;
pub const TARGET_RATIO: f64 = 0.98;
pub const TARGET_AREA: f64 = 0.94;
const BINS: usize = 180;
/// Markers: four ArUco markers (OpenCV `DICT_4X4_50` ids 0–3) centred on the corners of a
/// square of this side [m] around the dough; marker side [m] (6 cells: the 4×4 bits and the
/// black border) on a white quiet zone one cell wide.
pub const MARKER_SQUARE: f64 = 0.25;
pub const MARKER_SIZE: f64 = 0.048;
const RECTIFIED_PX: f64 = 500.0;
/// Camera image [px] and focal length [px].
pub const IMAGE: (usize, usize) = (800, 600);
const FOCAL: f64 = 700.0;
/// Sensor noise of the rendered image [grey levels] and the table's texture [grey levels].
const SENSOR_NOISE: f64 = 2.0;
const TABLE_TEXTURE: f64 = 15.0;
const MAX_PASSES: usize = 60;

/// The dough: outline r(θ) about its centre, thickness, hardness.
struct Dough {
    radius: Vec<f64>,
    thickness: f64,
    yield_pressure: f64,
    stiffness: f64,
}

impl Dough {
    fn new(yield_pressure: f64, stiffness: f64, seed: u64) -> Dough {
        let phase = (seed % 7) as f64 * 0.4;
        let radius = (0..BINS)
            .map(|k| {
                let th = k as f64 * std::f64::consts::TAU / BINS as f64;
                DOUGH_RADIUS * (1.0 + 0.05 * (2.0 * th + phase).cos() + 0.02 * (3.0 * th).sin())
            })
            .collect();
        Dough { radius, thickness: DOUGH_THICKNESS, yield_pressure, stiffness }
    }

    fn area(&self) -> f64 {
        let dth = std::f64::consts::TAU / BINS as f64;
        self.radius.iter().map(|r| 0.5 * r * r * dth).sum()
    }

    fn radius_at(&self, theta: f64) -> f64 {
        let k = theta.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU * BINS as f64;
        let (i, f) = (k.floor() as usize % BINS, k - k.floor());
        self.radius[i] * (1.0 - f) + self.radius[(i + 1) % BINS] * f
    }

    /// Rolling resistance for normal force `f` [N].
    fn resistance(&self, f: f64) -> f64 {
        // a stuck roller slides: at most 1.5 × the normal force
        (f.max(0.0).powi(2) / (self.yield_pressure * ROLLER_WIDTH * ROLLER_RADIUS)).min(1.5 * f.max(0.0))
    }

    /// Plastic flow after a stroke in direction `theta` with mean normal force `force` over
    /// `fraction` of the radius: thinning strain ∝ force/σ_y, area grows around `theta`.
    fn roll(&mut self, theta: f64, force: f64, fraction: f64) {
        let strain = (30.0 * force / self.yield_pressure * fraction.clamp(0.0, 1.0)).clamp(0.0, 0.08);
        let area = self.area();
        let grow = area * strain / (1.0 - strain);
        self.thickness *= 1.0 - strain;
        let dth = std::f64::consts::TAU / BINS as f64;
        let w: Vec<f64> = (0..BINS).map(|k| (k as f64 * dth - theta).cos().max(0.0).powi(12)).collect();
        let sw: f64 = w.iter().sum::<f64>() * dth;
        for (r, wk) in self.radius.iter_mut().zip(&w) {
            *r = (*r * *r + 2.0 * grow * wk / sw).sqrt();
        }
    }
}

/// The camera: pinhole, looking down at the dough from the −x side. Image coordinates here are
/// pixel-edge based (pixel (u, v) covers [u, u+1]×[v, v+1]); the marker detector's are
/// pixel-centre based (OpenCV's), half a pixel less.
pub(super) struct Camera {
    centre: Vector3<f64>,
    r: nalgebra::Matrix3<f64>,
    focal: f64,
}

impl Camera {
    pub(super) fn new() -> Camera {
        let target = Vector3::new(DOUGH_CENTRE[0], DOUGH_CENTRE[1], TABLE_Z);
        let centre = Vector3::new(DOUGH_CENTRE[0] - 0.35, DOUGH_CENTRE[1], TABLE_Z + 0.45);
        let fwd = (target - centre).normalize();
        let right = fwd.cross(&Vector3::z()).normalize();
        let down = fwd.cross(&right);
        // rows: camera x (right), y (down), z (forward), in base coordinates
        let r = nalgebra::Matrix3::from_rows(&[right.transpose(), down.transpose(), fwd.transpose()]);
        Camera { centre, r, focal: FOCAL }
    }

    /// The table point seen at pixel (u, v).
    fn table_point(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let d_cam = Vector3::new((u - IMAGE.0 as f64 / 2.0) / self.focal, (v - IMAGE.1 as f64 / 2.0) / self.focal, 1.0);
        let d = self.r.transpose() * d_cam;
        if d.z >= -1e-9 {
            return None;
        }
        let t = (TABLE_Z - self.centre.z) / d.z;
        Some((self.centre.x + d.x * t, self.centre.y + d.y * t))
    }

    /// The pixel (pixel-centre convention) where the table point (x, y) is seen.
    pub(super) fn project(&self, x: f64, y: f64) -> [f64; 2] {
        let d = self.r * (Vector3::new(x, y, TABLE_Z) - self.centre);
        [self.focal * d.x / d.z + IMAGE.0 as f64 / 2.0 - 0.5, self.focal * d.y / d.z + IMAGE.1 as f64 / 2.0 - 0.5]
    }
}

/// Base-frame centres of the markers, by id: rectified (0,0), (P,0), (P,P), (0,P) with the
/// rectified i along base x and j along base y, origin at marker 0 (the OpenCV adapter's order).
pub(super) fn marker_centres() -> [(f64, f64); 4] {
    let (x0, y0) = (DOUGH_CENTRE[0] - MARKER_SQUARE / 2.0, DOUGH_CENTRE[1] - MARKER_SQUARE / 2.0);
    [(x0, y0), (x0 + MARKER_SQUARE, y0), (x0 + MARKER_SQUARE, y0 + MARKER_SQUARE), (x0, y0 + MARKER_SQUARE)]
}

/// Corner `c` (OpenCV order: the marker's top-left, top-right, bottom-right, bottom-left) of
/// marker `id` on the table (base x, y). Each marker lies with its columns along base −y and
/// its rows along base −x, so it reads upright in the camera (which looks along +x).
pub(super) fn marker_corner(id: usize, c: usize) -> (f64, f64) {
    let (mx, my) = marker_centres()[id];
    let h = MARKER_SIZE / 2.0;
    match c {
        0 => (mx + h, my + h),
        1 => (mx + h, my - h),
        2 => (mx - h, my - h),
        _ => (mx - h, my + h),
    }
}

/// Grey level of the markers (with their quiet zones) at table point (x, y), if any.
fn marker_value(x: f64, y: f64) -> Option<f64> {
    let cell = MARKER_SIZE / 6.0;
    for (id, &(mx, my)) in marker_centres().iter().enumerate() {
        let col = 3.0 - (y - my) / cell;
        let row = 3.0 - (x - mx) / cell;
        if !((-1.0..7.0).contains(&col) && (-1.0..7.0).contains(&row)) {
            continue;
        }
        if !((0.0..6.0).contains(&col) && (0.0..6.0).contains(&row)) {
            return Some(245.0);
        }
        let (c, r) = (col.floor() as usize, row.floor() as usize);
        if (1..5).contains(&c) && (1..5).contains(&r) {
            let bit = (DICT_4X4_50_FIRST4[id] >> (15 - ((r - 1) * 4 + (c - 1)))) & 1;
            return Some(if bit == 1 { 245.0 } else { 15.0 });
        }
        return Some(15.0);
    }
    None
}

/// Renders the RGB camera image (row-major, 3 bytes per pixel): table (textured grey), the four
/// ArUco markers (area-sampled 4×4 per pixel near them, so their edges are sub-pixel exact), the
/// dough; sensor noise everywhere on the table.
fn render(cam: &Camera, dough: &Dough, seed: u64) -> Vec<u8> {
    let (w, h) = IMAGE;
    let mut img = vec![0u8; w * h * 3];
    let mut noise = super::layup::Rng(seed);
    let near = |x: f64, y: f64| marker_centres().iter().any(|&(mx, my)| (x - mx).abs() < 0.8 * MARKER_SIZE && (y - my).abs() < 0.8 * MARKER_SIZE);
    const SS: usize = 4;
    for v in 0..h {
        for u in 0..w {
            let mut c = [70.0, 75.0, 85.0];
            if let Some((x, y)) = cam.table_point(u as f64 + 0.5, v as f64 + 0.5) {
                let texture = TABLE_TEXTURE * noise.normal();
                let sensor = SENSOR_NOISE * noise.normal();
                if near(x, y) {
                    // area sampling: the mean over SS×SS sub-pixel samples
                    let (mut acc, mut table) = (0.0, 0.0);
                    for a in 0..SS {
                        for b in 0..SS {
                            let (su, sv) = (u as f64 + (b as f64 + 0.5) / SS as f64, v as f64 + (a as f64 + 0.5) / SS as f64);
                            match cam.table_point(su, sv).and_then(|(x, y)| marker_value(x, y)) {
                                Some(g) => acc += g,
                                None => {
                                    acc += 120.0;
                                    table += 1.0;
                                }
                            }
                        }
                    }
                    let n = (SS * SS) as f64;
                    let g = acc / n + texture * table / n + sensor;
                    c = [g, g, g + 8.0 * table / n];
                } else {
                    let g = 120.0 + texture + sensor;
                    c = [g, g, g + 8.0];
                }
                let (dx, dy) = (x - DOUGH_CENTRE[0], y - DOUGH_CENTRE[1]);
                if (dx * dx + dy * dy).sqrt() <= dough.radius_at(dy.atan2(dx)) {
                    c = [235.0 + sensor, 212.0 + sensor, 165.0 + sensor];
                }
            }
            for (k, ch) in c.iter().enumerate() {
                img[(v * w + u) * 3 + k] = ch.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    img
}

/// What perception found.
struct Perceived {
    metrics: ShapeMetrics,
    /// Dough centroid (base) [m] and the detected edge radius per direction about the desired centre.
    centre: (f64, f64),
    edge: Vec<f64>,
    mask: Vec<u8>,
    markers_px: [[f64; 2]; 4],
    markers: [Marker; 4],
}

/// The four markers in a camera image, by id (teleskill's own ArUco detector).
pub(super) fn detect_markers(img: &[u8]) -> Result<[Marker; 4], String> {
    let grey = rgb_to_grey(img);
    let found = aruco::detect(&grey, IMAGE.0, IMAGE.1, &Dictionary::aruco_4x4_50_first4(), &DetectorConfig::default()).map_err(|e| format!("perception: {e}"))?;
    if found.len() != 4 {
        return Err(format!("perception: found ArUco ids {:?}, need 0, 1, 2 and 3", found.iter().map(|m| m.id).collect::<Vec<_>>()));
    }
    Ok([found[0], found[1], found[2], found[3]])
}

/// ArUco markers → homography (all 16 corners) → rectified mask → edge → Table 6.1 metrics.
fn perceive(img: &[u8]) -> Result<Perceived, String> {
    let (w, h) = IMAGE;
    let markers = detect_markers(img)?;
    let p = RECTIFIED_PX as usize;
    let mpp = MARKER_SQUARE / RECTIFIED_PX;
    let origin = marker_centres()[0];
    let (mut src, mut dst) = (Vec::with_capacity(16), Vec::with_capacity(16));
    for m in &markers {
        for (c, px) in m.corners.iter().enumerate() {
            let (x, y) = marker_corner(m.id, c);
            src.push(*px);
            dst.push([(x - origin.0) / mpp, (y - origin.1) / mpp]);
        }
    }
    let to_rectified = Homography::from_points(&src, &dst).map_err(|e| format!("perception: {e}"))?;
    let back = to_rectified.inverse().map_err(|e| format!("perception: {e}"))?;
    let mut mask = vec![0u8; p * p];
    for j in 0..p {
        for i in 0..p {
            if let Some([u, v]) = back.map([i as f64 + 0.5, j as f64 + 0.5]) {
                let (u, v) = ((u + 0.5).floor(), (v + 0.5).floor());
                if u >= 0.0 && v >= 0.0 && (u as usize) < w && (v as usize) < h {
                    let k = (v as usize * w + u as usize) * 3;
                    // dough-coloured (yellow: red well above blue); the grey/white mixtures at the
                    // markers' quiet-zone edges pass the brightness tests but not this one
                    if img[k] > 190 && img[k + 1] > 170 && img[k + 2] > 120 && img[k + 2] < 210 && img[k] as i32 - img[k + 2] as i32 > 40 {
                        mask[j * p + i] = 1;
                    }
                }
            }
        }
    }
    let markers_px = [markers[0].centre(), markers[1].centre(), markers[2].centre(), markers[3].centre()];
    let props = mask_properties(&mask, p, p).map_err(|e| format!("perception: {e}"))?;
    let to_base = |i: f64, j: f64| (origin.0 + i * mpp, origin.1 + j * mpp);
    // edge: mask pixels with a background 4-neighbour; ordered by angle about the centroid
    let (ci, cj) = (props.centroid[0], props.centroid[1]);
    let mut far_bin = vec![(0.0f64, (0.0, 0.0)); 360];
    for j in 1..p - 1 {
        for i in 1..p - 1 {
            let k = j * p + i;
            if mask[k] == 1 && (mask[k - 1] == 0 || mask[k + 1] == 0 || mask[k - p] == 0 || mask[k + p] == 0) {
                let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
                let a = (y - cj).atan2(x - ci);
                let b = ((a.rem_euclid(std::f64::consts::TAU)) / std::f64::consts::TAU * 360.0) as usize % 360;
                let d = ((x - ci).powi(2) + (y - cj).powi(2)).sqrt();
                if d > far_bin[b].0 {
                    far_bin[b] = (d, (x, y));
                }
            }
        }
    }
    let contour: Vec<[f64; 2]> = far_bin.iter().filter(|b| b.0 > 0.0).map(|b| {
        let (x, y) = to_base(b.1 .0, b.1 .1);
        [x, y]
    }).collect();
    if contour.len() < 90 {
        return Err("perception: dough edge not found".into());
    }
    let metrics = shape_metrics(&contour, DOUGH_CENTRE, DESIRED_RADIUS).map_err(|e| format!("perception: {e}"))?;
    let centre = to_base(ci, cj);
    // detected edge radius per BINS direction about the desired centre
    let mut edge = vec![0.0; BINS];
    for (k, e) in edge.iter_mut().enumerate() {
        let th = k as f64 * std::f64::consts::TAU / BINS as f64;
        // the contour point closest in angle
        let mut best = (f64::INFINITY, 0.0);
        for c in &contour {
            let (dx, dy) = (c[0] - DOUGH_CENTRE[0], c[1] - DOUGH_CENTRE[1]);
            let da = ((dy.atan2(dx) - th + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI).abs();
            if da < best.0 {
                best = (da, (dx * dx + dy * dy).sqrt());
            }
        }
        *e = best.1;
    }
    Ok(Perceived { metrics, centre, edge, mask, markers_px, markers })
}

fn target_met(m: &ShapeMetrics) -> bool {
    m.x_error <= TARGET_XY_ERROR && m.y_error <= TARGET_XY_ERROR && m.x_over_y.min(1.0 / m.x_over_y) >= TARGET_RATIO && m.area_ratio >= TARGET_AREA
}

/// How the force of a pass is commanded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ForceMode {
    Uncorrected,
    Correcting,
    Corrected,
}

impl ForceMode {
    fn name(self) -> &'static str {
        match self {
            ForceMode::Uncorrected => "uncorrected",
            ForceMode::Correcting => "correcting",
            ForceMode::Corrected => "corrected",
        }
    }
}

struct PassResult {
    dough: usize,
    pass: usize,
    mode: ForceMode,
    force_mean: f64,
    force_error: f64,
    max_tangential: f64,
    metrics: ShapeMetrics,
    thickness: f64,
}

struct Row {
    t: f64,
    dough: usize,
    pass: usize,
    mode: ForceMode,
    rolling: bool,
    p: Vector3<f64>,
    f_n: f64,
    f_t: f64,
    f_cmd: f64,
    f_skill: f64,
}

struct Loop {
    sim: Simulator,
    ctrl: TaskController,
    input: ControlInput,
    out: ControlOutput,
    rows: Vec<Row>,
    steps: usize,
    tag: (usize, usize, ForceMode),
    lcm: super::lcmlog::LcmLog,
    last_status: i32,
}

impl Loop {
    /// One cycle: `reference` for position axes, `force` [N] pressed along −z in hybrid mode;
    /// the dough's rolling resistance is applied before stepping. Returns (F_n, F_t).
    fn step(&mut self, reference: &Reference, mode: Mode, force: f64, dough: &Dough, rolling: bool, f_skill: f64) -> Result<(f64, f64), String> {
        let wrench = *self.sim.contact_wrench();
        let f_n = wrench[2];
        let v = self.sim.dynamics().jacobian.matrix * self.sim.dq;
        let vt = Vector3::new(v[0], v[1], 0.0);
        let speed = vt.norm();
        let f_t = if f_n > 0.0 { dough.resistance(f_n) * (speed / 0.005).tanh() } else { 0.0 };
        let ft_vec = if speed > 1e-9 { -vt * (f_t / speed) } else { Vector3::zeros() };
        let (r, _) = self.sim.tip();
        let lever = r * Vector3::new(0.0, 0.0, TOOL_LENGTH);
        let m = lever.cross(&ft_vec);
        self.sim.external_wrench = Vector6::new(ft_vec.x, ft_vec.y, 0.0, m.x, m.y, m.z);
        if self.steps % 4 == 0 {
            let (_, p) = self.sim.tip();
            let (dough_i, pass, fm) = self.tag;
            self.rows.push(Row { t: self.sim.time, dough: dough_i, pass, mode: fm, rolling, p: *p, f_n, f_t, f_cmd: if mode == Mode::Hybrid { force } else { 0.0 }, f_skill });
            let (r, p) = self.sim.tip();
            self.lcm.state(&super::lcmlog::StateSample {
                t: self.sim.time,
                q: self.sim.q.as_slice(),
                dq: self.sim.dq.as_slice(),
                tau_cmd: self.out.tau.as_slice(),
                rotation: r,
                position: p,
                wrench: &wrench,
                mode: if mode == Mode::Hybrid { 3 } else { 2 },
                status_code: self.last_status,
                safety_flags: self.out.safety_flags as i32,
            })?;
        }
        self.input.time = self.sim.time;
        self.input.q = self.sim.q;
        self.input.dq = self.sim.dq;
        self.input.wrench_ext = self.sim.measured_wrench();
        self.input.target_position = reference.position;
        self.input.target_orientation = reference.orientation;
        self.input.target_velocity = reference.velocity;
        self.input.target_acceleration = reference.acceleration;
        self.input.target_time = self.sim.time;
        self.input.mode = mode;
        self.input.desired_wrench = Vector6::new(0.0, 0.0, -force, 0.0, 0.0, 0.0);
        self.last_status = self.ctrl.step(&self.input, &mut self.out) as i32;
        self.sim.step(&self.out.tau).map_err(|e| format!("simulator: {e}"))?;
        self.steps += 1;
        Ok((f_n, f_t))
    }

    fn move_to(&mut self, from: &Reference, to: Vector3<f64>, q: UnitQuaternion<f64>, duration: f64, dough: &Dough) -> Result<Reference, String> {
        for k in 0..(duration / DT).round() as usize {
            let r = min_jerk_pose(from, &to, &q, duration, k as f64 * DT);
            self.step(&r, Mode::Impedance, 0.0, dough, false, 0.0)?;
        }
        Ok(at_rest(to, q))
    }
}

fn dough_plane(d: &Dough) -> PlaneContact {
    let mut c = PlaneContact::horizontal(TABLE_Z + d.thickness);
    c.stiffness = d.stiffness;
    c.damping = 60.0;
    c.friction = 0.0;
    c.tool_offset = Vector3::new(0.0, 0.0, TOOL_LENGTH);
    c
}

pub fn run(opts: &Options) -> Result<Report, String> {
    let wall = std::time::Instant::now();
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("{}: {e}", opts.out.display()))?;
    let model = panda();
    let mut cfg = ControllerConfig::panda(&model);
    cfg.impedance.stiffness = [3000.0, 3000.0, 3000.0, 200.0, 200.0, 200.0];
    cfg.impedance.frame = GainFrame::EndEffector;
    cfg.nullspace.centring_gain = 5.0;
    cfg.blend_time = 0.2;
    cfg.hybrid.position_axes = [true, true, false, true, true, true];
    let ctrl = TaskController::new(&model, cfg).map_err(|e| e.to_string())?;
    let mut sim = Simulator::new(&model, SimConfig { dt: DT, ..SimConfig::default() }, &Q_READY).map_err(|e| e.to_string())?;
    let q_tool = {
        let z = -Vector3::z();
        let x = Vector3::x();
        quaternion_from_matrix(&nalgebra::Matrix3::from_columns(&[x, z.cross(&x), z]))
    };
    let (p0, q0) = {
        let (r, p) = sim.tip();
        (*p, quaternion_from_matrix(r))
    };
    let q_tool = {
        let f = q_tool * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        if f.angle_to(&q0) < q_tool.angle_to(&q0) { f } else { q_tool }
    };
    let mut doughs: Vec<Dough> = DOUGHS.iter().map(|&(_, s, k)| Dough::new(s, k, opts.seed)).collect();
    sim.cfg.plane = Some(dough_plane(&doughs[0]));

    let flange = |x: f64, y: f64, top: f64| Vector3::new(x, y, top + TOOL_LENGTH);
    // motion skill: a 5 cm rolling stroke teleoperated through the bilateral rig, recorded, learned
    let recording = teleoperate(&StrokeScript { stroke: Vector3::new(0.0, 0.05, 0.0), duration: 2.4, position_scale: 1.0, round_trip: 0.05, force_scale: 0.2, friction: 0.15, seed: opts.seed })?;
    std::fs::write(opts.out.join("demonstration.csv"), &recording.csv).map_err(|e| e.to_string())?;
    let demo = Demo::parse_csv(&recording.csv).map_err(|e| e.to_string())?;
    let motion = fit_cartesian(&demo, &LearnConfig { n_basis: 20, ..LearnConfig::default() }).map_err(|e| e.to_string())?;
    let mut dmp = CartesianDmp::new(&motion, &DmpConfig { dt: DT, ..DmpConfig::default() }).map_err(|e| e.to_string())?;
    // force skill: the demonstrated 5.5 N profile on the stiff dough (a small rise mid-stroke, Fig. 6.11)
    let n_force = (motion.demo_duration / DT) as usize;
    let force_demo: Vec<SVector<f64, 1>> = (0..n_force)
        .map(|i| {
            let s = i as f64 / n_force as f64;
            SVector::<f64, 1>::new(NOMINAL_FORCE * (1.0 + 0.06 * (std::f64::consts::PI * s).sin()))
        })
        .collect();
    let force_skill: ForceModel<1> = fit_force(&force_demo, DT, 20, ScalingMode::Identity).map_err(|e| e.to_string())?;
    let mut corrected_skill = force_skill.clone();
    let mut corrected_profile: Vec<SVector<f64, 1>> = Vec::new();
    // the operator's correction state persists across the passes they correct (they remember)
    let mut dyn_c = CorrectionDynamics::new(25.0, 10.0).map_err(|e| e.to_string())?;
    let mut u = 0.0;

    let mut lp = Loop { sim, ctrl, input: ControlInput::at_rest(&Q_READY, p0, q0), out: ControlOutput::default(), rows: Vec::new(), steps: 0, tag: (0, 0, ForceMode::Uncorrected), lcm: super::lcmlog::LcmLog::create(&opts.out.join("run.lcmlog"))?, last_status: 0 };
    let cam = Camera::new();
    let mut passes: Vec<PassResult> = Vec::new();
    let mut reference = at_rest(p0, q0);
    let mut final_perceived = Vec::new();
    let mut images = Vec::new();
    let mut table = String::new();
    let _ = writeln!(table, "{:<8}{:>5}  {:<12}{:>9}{:>7}{:>9}{:>9}{:>9}{:>9}{:>7}{:>7}{:>9}", "dough", "pass", "force", "F[N]", "F*[N]", "|F-F*|", "max Ft", "Xerr[mm]", "Yerr[mm]", "X/Y", "area", "h[mm]");
    println!("teleskill demo dough: force skill {NOMINAL_FORCE} N (stiff dough), doughs σ_y = {} Pa and {} Pa, target radius {} mm", DOUGHS[0].1, DOUGHS[1].1, DESIRED_RADIUS * 1e3);
    let mut corrected_passes = 0;
    let progress = super::progress::Progress::new((2 * MAX_PASSES) as u64);
    for di in 0..doughs.len() {
        if di > 0 {
            // a fresh dough of another hardness
            reference = lp.move_to(&reference, reference.position + Vector3::new(0.0, 0.0, 0.05), q_tool, 0.6, &doughs[di])?;
            lp.sim.cfg.plane = Some(dough_plane(&doughs[di]));
        }
        let f_star = (FREE_ROLLING * doughs[di].yield_pressure * ROLLER_WIDTH * ROLLER_RADIUS).sqrt();
        for pass in 0..MAX_PASSES {
            let img = render(&cam, &doughs[di], opts.seed + pass as u64);
            let seen = perceive(&img)?;
            if target_met(&seen.metrics) && (di > 0 || corrected_passes > 0) {
                final_perceived.push(seen);
                images.push(img);
                break;
            }
            if pass + 1 == MAX_PASSES {
                final_perceived.push(seen);
                images.push(img);
                break;
            }
            let mode = if di == 0 && pass == 0 {
                ForceMode::Uncorrected
            } else if di == 0 && pass <= 2 {
                ForceMode::Correcting
            } else {
                ForceMode::Corrected
            };
            if mode == ForceMode::Corrected && corrected_passes == 0 {
                // fold the correction into the skill: re-learn the force profile from the corrected
                // command of the last corrected pass (§5.4.2: the corrected force "is recorded to
                // update the force skill model"); a phase-gated interaction term alone would return
                // to the nominal level at the end of every stroke
                corrected_skill = fit_force(&corrected_profile, DT, 20, ScalingMode::Identity).map_err(|e| e.to_string())?;
            }
            if mode == ForceMode::Corrected {
                corrected_passes += 1;
            }
            lp.tag = (di, pass + 1, mode);
            // next stroke: from the centroid to the detected edge where the deficit is largest
            let (k, _) = seen.edge.iter().enumerate().map(|(k, r)| (k, DESIRED_RADIUS - r)).fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
            let theta = k as f64 * std::f64::consts::TAU / BINS as f64;
            let edge = seen.edge[k];
            let top = TABLE_Z + doughs[di].thickness;
            let start = flange(seen.centre.0, seen.centre.1, top);
            let goal = flange(DOUGH_CENTRE[0] + edge * theta.cos(), DOUGH_CENTRE[1] + edge * theta.sin(), top);
            // roller axis across the stroke
            let dir = Vector3::new(theta.cos(), theta.sin(), 0.0);
            let z = -Vector3::z();
            let axis = dir.cross(&z); // tool x along the roller axis, tool y along the stroke
            let mut q_roll = quaternion_from_matrix(&nalgebra::Matrix3::from_columns(&[axis, z.cross(&axis), z]));
            let flip = q_roll * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
            if flip.angle_to(&q_tool) < q_roll.angle_to(&q_tool) {
                q_roll = flip;
            }
            let hover = start + Vector3::new(0.0, 0.0, 0.03);
            let d = (hover - reference.position).norm();
            reference = lp.move_to(&reference, hover, q_roll, 0.8 + 6.0 * d + 0.5 * reference.orientation.angle_to(&q_roll), &doughs[di])?;
            reference = lp.move_to(&reference, start, q_roll, 0.9, &doughs[di])?;
            // press: blend into hybrid mode, ramp the force to the skill's first value
            let mut fdmp = ForceDmp::new(&corrected_skill_or(&force_skill, &corrected_skill, mode), DT, Some(motion.demo_duration)).map_err(|e| e.to_string())?;
            let skill_ref = corrected_skill_or(&force_skill, &corrected_skill, mode).clone();
            let f0 = skill_ref.demo_start[0];
            let offset = if mode == ForceMode::Correcting { dyn_c.offset[0] } else { 0.0 };
            for i in 0..400 {
                let f = (f0 + offset).max(0.3) * (i as f64 / 250.0).min(1.0);
                lp.step(&reference, Mode::Hybrid, f, &doughs[di], false, f)?;
            }
            // roll
            let start_pose = Pose { position: start, orientation: q_roll.into_inner() };
            let goal_pose = Pose { position: goal, orientation: q_roll.into_inner() };
            dmp.reset(&motion, &start_pose, &Vector3::zeros(), &Vector3::zeros(), &goal_pose).map_err(|e| e.to_string())?;
            if mode == ForceMode::Correcting {
                corrected_profile.clear();
            }
            let mut out = CartesianOutput::default();
            let (mut sum_f, mut n_f, mut max_ft) = (0.0, 0usize, 0.0f64);
            let mut f_t_last = 0.0;
            loop {
                let status = dmp.step(&motion, &CartesianInput::fixed(&goal_pose), &mut out);
                let f_skill = fdmp.step(&skill_ref)[0];
                let mut f_cmd = f_skill;
                if mode == ForceMode::Correcting {
                    // the operator feels F_t and keeps lowering the force until the roller rolls
                    u += 12.0 * (0.8 * FREE_ROLLING - f_t_last) * DT;
                    dyn_c.step(&Vector6::new(u, 0.0, 0.0, 0.0, 0.0, 0.0), DT);
                    f_cmd = f_skill + dyn_c.offset[0];
                    corrected_profile.push(SVector::<f64, 1>::new(f_cmd));
                }
                let r = Reference {
                    position: Vector3::new(out.position.x, out.position.y, start.z),
                    orientation: UnitQuaternion::from_quaternion(out.orientation),
                    velocity: Vector6::new(out.velocity.x, out.velocity.y, 0.0, 0.0, 0.0, 0.0),
                    acceleration: Vector6::new(out.acceleration.x, out.acceleration.y, 0.0, 0.0, 0.0, 0.0),
                };
                let (f_n, f_t) = lp.step(&r, Mode::Hybrid, f_cmd.max(0.3), &doughs[di], true, f_skill)?;
                f_t_last = f_t;
                sum_f += f_n;
                n_f += 1;
                max_ft = max_ft.max(f_t);
                reference = r;
                if status == teleskill_skills::Status::Finished {
                    break;
                }
            }
            let force_mean = sum_f / n_f.max(1) as f64;
            // release: back to impedance at the current pose, lift
            let (_, p_now) = lp.sim.tip();
            reference = at_rest(Vector3::new(reference.position.x, reference.position.y, p_now.z), reference.orientation);
            for i in 0..300 {
                let f = force_mean * (1.0 - i as f64 / 150.0).max(0.0);
                let m = if i < 150 { Mode::Hybrid } else { Mode::Impedance };
                lp.step(&reference, m, f, &doughs[di], false, 0.0)?;
            }
            reference = lp.move_to(&reference, reference.position + Vector3::new(0.0, 0.0, 0.03), reference.orientation, 0.5, &doughs[di])?;
            let fraction = (goal - start).norm() / DESIRED_RADIUS;
            doughs[di].roll(theta, force_mean, fraction);
            lp.sim.cfg.plane = Some(dough_plane(&doughs[di]));
            let res = PassResult {
                dough: di,
                pass: pass + 1,
                mode,
                force_mean,
                force_error: (force_mean - f_star).abs(),
                max_tangential: max_ft,
                metrics: seen.metrics,
                thickness: doughs[di].thickness,
            };
            let _ = writeln!(
                table,
                "{:<8}{:>5}  {:<12}{:>9.2}{:>7.2}{:>9.2}{:>9.2}{:>9.2}{:>9.2}{:>7.3}{:>7.3}{:>9.2}",
                DOUGHS[di].0,
                res.pass,
                mode.name(),
                force_mean,
                f_star,
                res.force_error,
                max_ft,
                seen.metrics.x_error * 1e3,
                seen.metrics.y_error * 1e3,
                seen.metrics.x_over_y,
                seen.metrics.area_ratio,
                res.thickness * 1e3
            );
            progress.set_position((di * MAX_PASSES + pass + 1) as u64);
            progress.milestone(&format!("{} dough: pass {} ({}) done, area ratio {:.3}", DOUGHS[di].0, pass + 1, mode.name(), seen.metrics.area_ratio));
            passes.push(res);
        }
    }
    progress.finish();
    print!("{table}");
    let mut failures = Vec::new();
    let uncorrected: Vec<&PassResult> = passes.iter().filter(|p| p.mode == ForceMode::Uncorrected).collect();
    let corrected: Vec<&PassResult> = passes.iter().filter(|p| p.mode == ForceMode::Corrected).collect();
    if !uncorrected.iter().all(|p| p.force_error > 3.0) {
        failures.push("the uncorrected skill's force error did not exceed 3 N".into());
    }
    if corrected.is_empty() || !corrected.iter().all(|p| p.force_error < 1.0 && p.max_tangential < 2.0) {
        failures.push("a corrected pass had a force error ≥ 1 N or a tangential force ≥ 2 N".into());
    }
    if !corrected.iter().any(|p| p.dough == 1) {
        failures.push("the corrected skill did not run on the second dough".into());
    }
    for (di, seen) in final_perceived.iter().enumerate() {
        let m = &seen.metrics;
        println!(
            "{} dough final shape: X error {:.2} mm, Y error {:.2} mm, X/Y {:.3}, area ratio {:.3} (Table 6.1: 2.3 mm, 2.1 mm, 0.98, 0.94)",
            DOUGHS[di].0,
            m.x_error * 1e3,
            m.y_error * 1e3,
            m.x_over_y,
            m.area_ratio
        );
        if !target_met(m) {
            failures.push(format!("{} dough did not reach the Table 6.1 shape", DOUGHS[di].0));
        }
    }
    write_outputs(&opts.out, &cam, &lp.rows, &passes, &final_perceived, &images, &failures)?;
    println!("simulated {:.1} s, total wall time {:.1} s", lp.sim.time, wall.elapsed().as_secs_f64());
    let out = std::fs::canonicalize(&opts.out).unwrap_or_else(|_| opts.out.clone());
    Ok(Report { out, failures })
}

fn corrected_skill_or<'a>(nominal: &'a ForceModel<1>, corrected: &'a ForceModel<1>, mode: ForceMode) -> &'a ForceModel<1> {
    if mode == ForceMode::Corrected {
        corrected
    } else {
        nominal
    }
}

fn write_outputs(out: &Path, cam: &Camera, rows: &[Row], passes: &[PassResult], seen: &[Perceived], images: &[Vec<u8>], failures: &[String]) -> Result<(), String> {
    let io = |e: std::io::Error| e.to_string();
    let mut w = std::io::BufWriter::new(std::fs::File::create(out.join("run.csv")).map_err(io)?);
    writeln!(w, "t,dough,pass,force_mode,rolling,x,y,z,f_n,f_t,f_cmd,f_skill").map_err(io)?;
    for r in rows {
        writeln!(w, "{:.4},{},{},{},{},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4},{:.4}", r.t, DOUGHS[r.dough].0, r.pass, r.mode.name(), r.rolling as u8, r.p.x, r.p.y, r.p.z, r.f_n, r.f_t, r.f_cmd, r.f_skill).map_err(io)?;
    }
    w.flush().map_err(io)?;
    let summary = serde_json::json!({
        "demo": "dough",
        "config": {
            "doughs": DOUGHS.iter().map(|(n, s, k)| serde_json::json!({"name": n, "yield_pressure_pa": s, "stiffness_n_per_m": k})).collect::<Vec<_>>(),
            "roller_width_m": ROLLER_WIDTH, "roller_radius_m": ROLLER_RADIUS, "free_rolling_n": FREE_ROLLING,
            "nominal_force_n": NOMINAL_FORCE, "desired_radius_m": DESIRED_RADIUS, "dough_centre_m": DOUGH_CENTRE,
            "marker_square_m": MARKER_SQUARE, "table_z_m": TABLE_Z, "rectified_px": RECTIFIED_PX,
        },
        "passes": passes.iter().map(|p| serde_json::json!({
            "dough": DOUGHS[p.dough].0, "pass": p.pass, "force_mode": p.mode.name(), "force_mean_n": p.force_mean,
            "force_error_n": p.force_error, "max_tangential_n": p.max_tangential, "thickness_m": p.thickness,
            "x_error_m": p.metrics.x_error, "y_error_m": p.metrics.y_error, "x_over_y": p.metrics.x_over_y, "area_ratio": p.metrics.area_ratio,
        })).collect::<Vec<_>>(),
        "final": seen.iter().enumerate().map(|(i, s)| serde_json::json!({
            "dough": DOUGHS[i].0,
            "camera_image": format!("camera_{}.png", DOUGHS[i].0),
            "x_error_m": s.metrics.x_error, "y_error_m": s.metrics.y_error, "x_over_y": s.metrics.x_over_y, "area_ratio": s.metrics.area_ratio,
            "markers_px": s.markers_px,
            "markers": s.markers.iter().map(|m| serde_json::json!({"id": m.id, "corners_px": m.corners, "hamming": m.hamming})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "markers": {
            "dictionary": "DICT_4X4_50", "ids": [0, 1, 2, 3], "marker_size_m": MARKER_SIZE, "detector": "teleskill-filters aruco",
            "pixel_convention": "integer coordinates at pixel centres (OpenCV)",
            "layout": (0..4).map(|id| serde_json::json!({
                "id": id,
                "corners_table_m": (0..4).map(|c| { let (x, y) = marker_corner(id, c); [x, y] }).collect::<Vec<_>>(),
                "corners_truth_px": (0..4).map(|c| { let (x, y) = marker_corner(id, c); cam.project(x, y) }).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
        },
        "passed": failures.is_empty(),
        "failures": failures,
    });
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?).map_err(io)?;
    for (i, img) in images.iter().enumerate() {
        let path = out.join(format!("camera_{}.png", DOUGHS[i].0));
        write_rgb_png(&path, img, IMAGE.0, IMAGE.1)?;
    }
    for (i, s) in seen.iter().enumerate() {
        let p = RECTIFIED_PX as usize;
        let rgb: Vec<u8> = s.mask.iter().flat_map(|m| if *m == 1 { [235u8, 212, 165] } else { [40, 40, 48] }).collect();
        write_rgb_png(&out.join(format!("top_view_{}.png", DOUGHS[i].0)), &rgb, p, p)?;
    }
    let t_end = rows.last().map(|r| r.t).unwrap_or(1.0);
    let series = |label: &str, color, f: fn(&Row) -> f64| Series { label: label.into(), color, points: rows.iter().map(|r| (r.t, f(r))).collect() };
    let panels = [
        Panel {
            title: "normal force: measured, commanded (skill + correction), skill".into(),
            y_label: "force [N]".into(),
            series: vec![series("skill", plot::GREY_, |r| if r.rolling { r.f_skill } else { f64::NAN }), series("commanded", plot::ORANGE_, |r| r.f_cmd), series("measured", plot::BLUE_, |r| r.f_n)],
            hlines: vec![],
            y_range: Some((-0.5, 8.0)),
        },
        Panel {
            title: "rolling resistance (roller sticks above 3 N)".into(),
            y_label: "force [N]".into(),
            series: vec![series("tangential", plot::PURPLE_, |r| r.f_t)],
            hlines: vec![(FREE_ROLLING, plot::GREEN_), (3.0, plot::RED_)],
            y_range: None,
        },
    ];
    plot::line_panels(&out.join("force.png"), (1200, 700), "teleskill demo dough: forces", "time [s]", (0.0, t_end), &panels)
}

fn write_rgb_png(path: &Path, rgb: &[u8], w: usize, h: usize) -> Result<(), String> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (w as u32, h as u32)).into_drawing_area();
    for y in 0..h {
        for x in 0..w {
            let k = (y * w + x) * 3;
            root.draw_pixel((x as i32, y as i32), &RGBColor(rgb[k], rgb[k + 1], rgb[k + 2])).map_err(|e| format!("{}: {e}", path.display()))?;
        }
    }
    root.present().map_err(|e| format!("{}: {e}", path.display()))
}
