//! `teleskill demo layup`: robot-assisted composite layup (thesis §7.5), end to end in simulation.
//!
//! 1. **Demonstration** (§7.5.3), by teleoperation ([`super::stroke`]): a scripted operator hand
//!    (bell-shaped speed profile, a slow lateral bow, 8–12 Hz tremor) holds the simulated Touch
//!    of `teleskill-teleop`'s bilateral rig; the follower (the built-in Panda under impedance)
//!    presses onto the rig's surface and rolls a 0.26 m stroke over a 50 ms link while the
//!    stylus renders the scaled contact force. The recorder keeps the follower's path at 1 kHz
//!    between two presses of the record button (`demonstration.csv`, the `dmp fit` format).
//! 2. **Learning**: the CSV is read back through the demo parser and learned as a composite
//!    Cartesian DMP (`fit_cartesian`, its smoothing differentiator removes the tremor).
//! 3. **Planning** (§7.5.4–7.5.5): the coverage planner splits a flat 0.26 m × 0.27 m part
//!    (Fig. 7.9's x 0.34…0.60 m, y −0.17…0.10 m) and the inclined part of §7.5.5 (key points
//!    P1…P4) into strips, ⌈width / effective roller width⌉ of them.
//! 4. **Execution**: for every strip the DMP is generalised to the strip's start and goal
//!    (spatial scaling by rotation and length, Koutras & Doulgeri 2020); between strips the tool
//!    lifts clear of the part. The built-in Panda runs in the built-in simulator (1 kHz, contact
//!    plane under the roller) under the Cartesian impedance + null-space controller with the
//!    thesis' gains, K_x = K_y = 3000 N/m and K_z = 6000 N/m in the end-effector frame (§7.5.3).
//!    As in the thesis, the contact force comes from a small motion along the tool axis: the
//!    set point is pressed δ = F_c/K_z below the surface, trimmed by a slow integral on the
//!    measured normal force (so an unknown surface stiffness does not change the force). Contact
//!    is entered gently: a minimum-jerk descent along the normal ends at the surface at rest,
//!    then the press ramps in.
//!
//! Outputs (in `--out`): `demonstration.csv`, `skill.json`, `run.csv` (250 Hz log with the raw
//! reference, measured pose, contact point and wrench), `summary.json`, `tracking.png`,
//! `force.png`, `coverage.png`.
//!
//! Tracking error is measured against the skill's reference (the DMP pose on the surface, before
//! the press offset), as in Fig. 7.10; along the normal it is then the roller's penetration into
//! the (compliant) surface.

use super::plot::{self, Panel, Series, TopView};
use super::progress::Progress;
use super::stroke::{teleoperate, StrokeScript};
use nalgebra::{UnitQuaternion, Vector3};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use teleskill::panda::{panda, Q_READY};
use teleskill_control::controller::GainFrame;
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, PlaneContact, SimConfig, Simulator, Status, TaskController, Vector6};
use teleskill_skills::coverage;
use teleskill_skills::demo::Demo;
use teleskill_skills::learn::fit_cartesian;
use teleskill_skills::library::{Metadata, Skill};
use teleskill_skills::{CartesianDmp, CartesianInput, CartesianModel, CartesianOutput, DmpConfig, LearnConfig, Pose};

/// Command-line options.
pub struct Options {
    pub out: PathBuf,
    /// Commanded contact force F_c [N].
    pub force: f64,
    /// Seed of the scripted operator's tremor and noise.
    pub seed: u64,
}

/// What the run produced.
pub struct Report {
    pub out: PathBuf,
    /// Acceptance figures that were missed (empty = passed).
    pub failures: Vec<String>,
}

/// Flange → roller contact line, along the tool z axis [m].
pub const TOOL_LENGTH: f64 = 0.10;
/// Physical roller width [m].
pub const ROLLER_WIDTH: f64 = 0.020;
/// Width the planner divides the part by [m]: the roller minus a 3 mm overlap, so neighbouring
/// strips overlap and small lateral deviations leave no gap (Fig. 7.9 has 16 strips on the flat part).
pub const PLAN_WIDTH: f64 = 0.017;
/// Length of the roller's contact patch along the rolling direction counted as covered [m].
pub const CONTACT_PATCH: f64 = 0.004;
/// Lift height of transitions above the part [m].
pub const CLEARANCE: f64 = 0.03;
/// Translational stiffness in the end-effector frame (§7.5.3) [N/m].
pub const K_XY: f64 = 3000.0;
pub const K_Z: f64 = 6000.0;
/// Rotational stiffness [N·m/rad] (the thesis gives none; stiff enough for < 0.01 rad).
pub const K_ROT: f64 = 200.0;
/// Surface model of the simulator's contact plane: stiffness [N/m], damping [N·s/m], Coulomb
/// friction of a roller on prepreg (rolling resistance, not sliding) [-].
pub const SURFACE_STIFFNESS: f64 = 2.0e4;
pub const SURFACE_DAMPING: f64 = 300.0;
pub const SURFACE_FRICTION: f64 = 0.15;
/// Integral gain of the force trim on the press depth [m/(N·s)] (time constant ≈ 0.1 s).
pub const FORCE_TRIM_GAIN: f64 = 2.0e-3;
/// Bound of the force trim [m].
pub const FORCE_TRIM_LIMIT: f64 = 0.003;
/// A sample is in contact (for coverage) when the normal force exceeds this fraction of F_c.
pub const CONTACT_FRACTION: f64 = 0.5;
/// One CSV row every this many control cycles (250 Hz).
pub const LOG_EVERY: usize = 4;
/// Acceptance: tracking error bounds everywhere [m], [rad] and force band along strips [N].
pub const MAX_POSITION_ERROR: f64 = 0.005;
pub const MAX_ORIENTATION_ERROR: f64 = 0.02;
pub const FORCE_BAND: f64 = 2.0;
const DT: f64 = 1e-3;
/// The teleoperated demonstration (§7.5.3): a stroke of the part's length on the rig's surface,
/// its duration, the Touch's workspace scale, the link's round trip and the force feedback scale.
pub const DEMO_STROKE: f64 = 0.26;
pub const DEMO_DURATION: f64 = 2.4;
pub const DEMO_POSITION_SCALE: f64 = 2.0;
pub const DEMO_ROUND_TRIP: f64 = 0.05;
pub const DEMO_FORCE_SCALE: f64 = 0.2;

/// The two parts: name and vertices P1…P4 of the contact surface (base frame) [m].
pub fn parts() -> [(&'static str, [Vector3<f64>; 4]); 2] {
    let z = 0.30;
    [
        (
            "flat",
            [Vector3::new(0.60, -0.17, z), Vector3::new(0.34, -0.17, z), Vector3::new(0.34, 0.10, z), Vector3::new(0.60, 0.10, z)],
        ),
        (
            "inclined",
            // §7.5.5 key points P1(0.36, −0.14, 0.38), P2(0.37, 0.01, 0.42), P3(0.50, 0, 0.42), P4(0.50, −0.18, 0.38)
            [Vector3::new(0.36, -0.14, 0.38), Vector3::new(0.37, 0.01, 0.42), Vector3::new(0.50, 0.0, 0.42), Vector3::new(0.50, -0.18, 0.38)],
        ),
    ]
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Move,
    Approach,
    Press,
    Roll,
    Release,
    Lift,
    Transition,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Phase::Move => "move",
            Phase::Approach => "approach",
            Phase::Press => "press",
            Phase::Roll => "roll",
            Phase::Release => "release",
            Phase::Lift => "lift",
            Phase::Transition => "transition",
        }
    }
}

/// A reference pose with its twist and acceleration (base frame).
#[derive(Debug, Clone, Copy)]
pub(super) struct Reference {
    pub(super) position: Vector3<f64>,
    pub(super) orientation: UnitQuaternion<f64>,
    pub(super) velocity: Vector6,
    pub(super) acceleration: Vector6,
}

fn min_jerk(s: f64) -> (f64, f64, f64) {
    let s = s.clamp(0.0, 1.0);
    let s2 = s * s;
    (s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - s) * (1.0 - s), 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s))
}

/// Minimum-jerk pose interpolation (position line, orientation about the fixed relative axis).
pub(super) fn min_jerk_pose(from: &Reference, to_p: &Vector3<f64>, to_q: &UnitQuaternion<f64>, duration: f64, t: f64) -> Reference {
    let (s, ds, dds) = min_jerk(t / duration);
    let d = to_p - from.position;
    let rel = from.orientation.inverse() * to_q;
    let (axis_body, angle) = rel.axis_angle().map(|(a, th)| (a.into_inner(), th)).unwrap_or((Vector3::z(), 0.0));
    let axis = from.orientation * axis_body;
    let orientation = from.orientation * UnitQuaternion::from_scaled_axis(axis_body * (angle * s));
    let w = axis * (angle * ds / duration);
    let a = axis * (angle * dds / (duration * duration));
    let v = d * (ds / duration);
    let acc = d * (dds / (duration * duration));
    Reference {
        position: from.position + d * s,
        orientation,
        velocity: Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z),
        acceleration: Vector6::new(acc.x, acc.y, acc.z, a.x, a.y, a.z),
    }
}

pub(super) fn at_rest(p: Vector3<f64>, q: UnitQuaternion<f64>) -> Reference {
    Reference { position: p, orientation: q, velocity: Vector6::zeros(), acceleration: Vector6::zeros() }
}

/// splitmix64: a small seeded generator for the scripted operator (reproducible runs).
pub(super) struct Rng(pub(super) u64);
impl Rng {
    pub(super) fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box–Muller).
    pub(super) fn normal(&mut self) -> f64 {
        let u = self.next_f64().max(1e-300);
        let v = self.next_f64();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Coverage grid over one part, in the part's plane: 1 mm cells inside the quadrilateral.
struct Grid {
    origin: Vector3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
    cell: f64,
    u0: f64,
    v0: f64,
    nu: usize,
    nv: usize,
    inside: Vec<bool>,
    covered: Vec<bool>,
    /// Strip whose centre line is nearest (−1 outside the part).
    owner: Vec<i32>,
    corners_uv: [(f64, f64); 4],
}

impl Grid {
    fn new(corners: &[Vector3<f64>; 4], normal: &Vector3<f64>, strips: &[(Vector3<f64>, Vector3<f64>)], cell: f64) -> Grid {
        let origin = corners[0];
        let u = (corners[1] - corners[0]).normalize();
        let v = normal.cross(&u);
        let uv = |p: &Vector3<f64>| ((p - origin).dot(&u), (p - origin).dot(&v));
        let corners_uv = [uv(&corners[0]), uv(&corners[1]), uv(&corners[2]), uv(&corners[3])];
        let (mut u0, mut u1, mut v0, mut v1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(a, b) in &corners_uv {
            u0 = u0.min(a);
            u1 = u1.max(a);
            v0 = v0.min(b);
            v1 = v1.max(b);
        }
        let nu = ((u1 - u0) / cell).ceil() as usize;
        let nv = ((v1 - v0) / cell).ceil() as usize;
        let mut inside = vec![false; nu * nv];
        let mut owner = vec![-1; nu * nv];
        let strips_uv: Vec<((f64, f64), (f64, f64))> = strips.iter().map(|(a, b)| (uv(a), uv(b))).collect();
        for j in 0..nv {
            for i in 0..nu {
                let c = (u0 + (i as f64 + 0.5) * cell, v0 + (j as f64 + 0.5) * cell);
                if point_in_convex(&corners_uv, c) {
                    inside[j * nu + i] = true;
                    let mut best = (f64::INFINITY, -1);
                    for (k, (a, b)) in strips_uv.iter().enumerate() {
                        let d = segment_distance(*a, *b, c);
                        if d < best.0 {
                            best = (d, k as i32);
                        }
                    }
                    owner[j * nu + i] = best.1;
                }
            }
        }
        Grid { origin, u, v, cell, u0, v0, nu, nv, inside, covered: vec![false; nu * nv], owner, corners_uv }
    }

    fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        (self.u0 + (i as f64 + 0.5) * self.cell, self.v0 + (j as f64 + 0.5) * self.cell)
    }

    /// Marks the cells under the roller's contact patch: centre `contact`, roller axis `axis`,
    /// rolling direction `dir` (unit vectors in the plane).
    fn mark(&mut self, contact: &Vector3<f64>, axis: &Vector3<f64>, dir: &Vector3<f64>) {
        let reach = 0.5 * ROLLER_WIDTH + 0.5 * CONTACT_PATCH;
        let (cu, cv) = ((contact - self.origin).dot(&self.u), (contact - self.origin).dot(&self.v));
        let lo_i = (((cu - reach - self.u0) / self.cell).floor().max(0.0)) as usize;
        let hi_i = ((((cu + reach - self.u0) / self.cell).ceil()).max(0.0) as usize).min(self.nu);
        let lo_j = (((cv - reach - self.v0) / self.cell).floor().max(0.0)) as usize;
        let hi_j = ((((cv + reach - self.v0) / self.cell).ceil()).max(0.0) as usize).min(self.nv);
        let (au, av) = (axis.dot(&self.u), axis.dot(&self.v));
        let (du, dv) = (dir.dot(&self.u), dir.dot(&self.v));
        for j in lo_j..hi_j {
            for i in lo_i..hi_i {
                let (x, y) = self.centre(i, j);
                let (ex, ey) = (x - cu, y - cv);
                if (ex * au + ey * av).abs() <= 0.5 * ROLLER_WIDTH && (ex * du + ey * dv).abs() <= 0.5 * CONTACT_PATCH {
                    self.covered[j * self.nu + i] = true;
                }
            }
        }
    }

    fn coverage(&self) -> f64 {
        let total = self.inside.iter().filter(|b| **b).count();
        let hit = self.inside.iter().zip(&self.covered).filter(|(a, b)| **a && **b).count();
        hit as f64 / total.max(1) as f64
    }

    fn strip_coverage(&self, k: usize) -> f64 {
        let mine = self.owner.iter().filter(|o| **o == k as i32).count();
        let hit = self.owner.iter().zip(&self.covered).filter(|(o, c)| **o == k as i32 && **c).count();
        hit as f64 / mine.max(1) as f64
    }
}

fn point_in_convex(poly: &[(f64, f64); 4], p: (f64, f64)) -> bool {
    let mut sign = 0.0;
    for k in 0..4 {
        let a = poly[k];
        let b = poly[(k + 1) % 4];
        let cross = (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0);
        if cross.abs() < 1e-15 {
            continue;
        }
        if sign == 0.0 {
            sign = cross.signum();
        } else if cross.signum() != sign {
            return false;
        }
    }
    true
}

fn segment_distance(a: (f64, f64), b: (f64, f64), p: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 { (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let (x, y) = (a.0 + t * dx - p.0, a.1 + t * dy - p.1);
    (x * x + y * y).sqrt()
}

/// Per-strip statistics (every 1 kHz cycle counts, not only logged rows).
#[derive(Debug, Clone, Default)]
struct StripStats {
    part: usize,
    index: usize,
    count: usize,
    sum_sq_error: f64,
    max_error: f64,
    max_orientation_error: f64,
    force_n: usize,
    force_sum: f64,
    force_sum_sq: f64,
    max_force_deviation: f64,
    roll_time: f64,
    coverage: f64,
}

impl StripStats {
    fn rms_error(&self) -> f64 {
        (self.sum_sq_error / self.count.max(1) as f64).sqrt()
    }
    fn force_mean(&self) -> f64 {
        self.force_sum / self.force_n.max(1) as f64
    }
    fn force_std(&self) -> f64 {
        let m = self.force_mean();
        (self.force_sum_sq / self.force_n.max(1) as f64 - m * m).max(0.0).sqrt()
    }
}

/// One logged row.
#[derive(Debug, Clone, Copy)]
struct Row {
    t: f64,
    part: usize,
    strip: usize,
    phase: Phase,
    reference: Reference,
    position: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    contact: Vector3<f64>,
    force: Vector3<f64>,
    normal: Vector3<f64>,
    force_cmd: f64,
    error: f64,
    orientation_error: f64,
}

/// The closed loop: simulator, controller, press state, statistics, log.
struct Runner {
    sim: Simulator,
    ctrl: TaskController,
    input: ControlInput,
    out: ControlOutput,
    normal: Vector3<f64>,
    force_cmd: f64,
    /// Press ramp s ∈ [0, 1] and the force trim [m].
    press: f64,
    trim: f64,
    steps: usize,
    stats: Vec<StripStats>,
    rows: Vec<Row>,
    grid_index: usize,
    grids: Vec<Grid>,
    max_error: f64,
    max_orientation_error: f64,
    not_working: usize,
    safety_flags: u32,
    progress: Progress,
    /// run.lcmlog, the running skill's (phase, tau) while rolling, the last controller status.
    lcm: super::lcmlog::LcmLog,
    skill_phase: Option<(f64, f64)>,
    strips_total: usize,
    last_status: Status,
}

impl Runner {
    fn tip(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let (r, p) = self.sim.tip();
        (*p, quaternion_from_matrix(r))
    }

    /// One 1 kHz cycle towards `reference` (the skill's pose; the press offset is added here).
    fn step(&mut self, reference: &Reference, phase: Phase, strip: usize) -> Result<(), String> {
        let (p, q) = self.tip();
        let error = (p - reference.position).norm();
        let orientation_error = q.angle_to(&reference.orientation);
        let wrench = self.sim.measured_wrench();
        let force = Vector3::new(wrench[0], wrench[1], wrench[2]);
        let normal_force = force.dot(&self.normal);
        let in_contact_phase = matches!(phase, Phase::Press | Phase::Roll | Phase::Release);
        let force_target = self.press * self.force_cmd;
        if matches!(phase, Phase::Press | Phase::Roll) {
            self.trim = (self.trim + FORCE_TRIM_GAIN * (force_target - normal_force) * DT).clamp(-FORCE_TRIM_LIMIT, FORCE_TRIM_LIMIT);
        }
        let depth = if in_contact_phase { self.press * self.force_cmd / K_Z + self.trim } else { 0.0 };

        // statistics of this cycle
        let st = &mut self.stats[strip];
        st.count += 1;
        st.sum_sq_error += error * error;
        st.max_error = st.max_error.max(error);
        st.max_orientation_error = st.max_orientation_error.max(orientation_error);
        if phase == Phase::Roll {
            st.force_n += 1;
            st.force_sum += normal_force;
            st.force_sum_sq += normal_force * normal_force;
            st.max_force_deviation = st.max_force_deviation.max((normal_force - self.force_cmd).abs());
            st.roll_time += DT;
        }
        self.max_error = self.max_error.max(error);
        self.max_orientation_error = self.max_orientation_error.max(orientation_error);
        let contact = self.sim.tool_point();
        if in_contact_phase && normal_force >= CONTACT_FRACTION * self.force_cmd {
            let r = q.to_rotation_matrix();
            let (dir, axis) = (r * Vector3::x(), r * Vector3::y());
            self.grids[self.grid_index].mark(&contact, &axis, &dir);
        }
        if self.steps % LOG_EVERY == 0 {
            self.rows.push(Row {
                t: self.sim.time,
                part: self.grid_index,
                strip,
                phase,
                reference: *reference,
                position: p,
                orientation: q,
                contact,
                force,
                normal: self.normal,
                force_cmd: if in_contact_phase { force_target } else { 0.0 },
                error,
                orientation_error,
            });
            let (r, _) = self.sim.tip();
            let mode = if phase == Phase::Roll { 5 } else { 2 };
            self.lcm.state(&super::lcmlog::StateSample {
                t: self.sim.time,
                q: self.sim.q.as_slice(),
                dq: self.sim.dq.as_slice(),
                tau_cmd: self.out.tau.as_slice(),
                rotation: r,
                position: &p,
                wrench: &wrench,
                mode,
                status_code: self.last_status as i32,
                safety_flags: self.out.safety_flags as i32,
            })?;
            if let Some((x, tau)) = self.skill_phase {
                self.lcm.skill(self.sim.time, "layup_stroke", x, tau, strip as i32, self.strips_total as i32)?;
            }
        }
        if self.steps % 500 == 0 {
            self.progress.set_position(self.steps as u64);
        }

        // control and simulation
        self.input.time = self.sim.time;
        self.input.q = self.sim.q;
        self.input.dq = self.sim.dq;
        self.input.wrench_ext = wrench;
        self.input.target_position = reference.position - self.normal * depth;
        self.input.target_orientation = reference.orientation;
        self.input.target_velocity = reference.velocity;
        self.input.target_acceleration = reference.acceleration;
        self.input.target_time = self.sim.time;
        let status = self.ctrl.step(&self.input, &mut self.out);
        self.last_status = status;
        if status != Status::Working {
            self.not_working += 1;
        }
        self.safety_flags |= self.out.safety_flags;
        self.sim.step(&self.out.tau).map_err(|e| format!("simulator: {e}"))?;
        self.steps += 1;
        Ok(())
    }

    /// Runs a minimum-jerk move to `to` over `duration`, returns the final reference.
    fn move_to(&mut self, from: &Reference, to_p: Vector3<f64>, to_q: UnitQuaternion<f64>, duration: f64, phase: Phase, strip: usize) -> Result<Reference, String> {
        let n = (duration / DT).round() as usize;
        for k in 0..n {
            let r = min_jerk_pose(from, &to_p, &to_q, duration, k as f64 * DT);
            self.step(&r, phase, strip)?;
        }
        Ok(at_rest(to_p, to_q))
    }

    fn hold(&mut self, r: &Reference, duration: f64, phase: Phase, strip: usize) -> Result<(), String> {
        for _ in 0..(duration / DT).round() as usize {
            self.step(r, phase, strip)?;
        }
        Ok(())
    }
}

/// Orientation of the tool over a part: z along −normal (pressing into the part), x along the
/// strip's rolling direction, y = z × x — turned half about the tool axis if that is closer to
/// `current` (a roller rolls both ways, so every strip of a part keeps one wrist orientation and
/// transitions never spin the wrist). Built from the strip geometry with the closed-form
/// matrix → quaternion conversion: the planner's own quaternion comes from nalgebra's iterative
/// `UnitQuaternion::from_matrix`, which does not converge for a half-turn from the identity (a
/// tool pointing down, rolling along −x) and then returns a wrong orientation.
fn part_orientation(strip: &coverage::Strip, normal: &Vector3<f64>, current: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let z = -normal;
    let d = strip.goal.position - strip.start.position;
    let x = (d - normal * d.dot(normal)).normalize();
    let y = z.cross(&x);
    let q = quaternion_from_matrix(&nalgebra::Matrix3::from_columns(&[x, y, z]));
    let flipped = q * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    if flipped.angle_to(current) < q.angle_to(current) {
        flipped
    } else {
        q
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

pub fn run(opts: &Options) -> Result<Report, String> {
    let wall = Instant::now();
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("{}: {e}", opts.out.display()))?;
    let model = panda();
    let parts = parts();

    // --- plans (contact-point strips) for both parts
    let mut plans = Vec::new();
    for (name, vertices) in &parts {
        let plan = coverage::plan(vertices, PLAN_WIDTH, CLEARANCE, 0.01).map_err(|e| format!("coverage plan of the {name} part: {e}"))?;
        plans.push(plan);
    }

    // --- simulator and controller
    let mut cfg = ControllerConfig::panda(&model);
    cfg.impedance.stiffness = [K_XY, K_XY, K_Z, K_ROT, K_ROT, K_ROT];
    cfg.impedance.frame = GainFrame::EndEffector;
    cfg.nullspace.centring_gain = 5.0;
    let ctrl = TaskController::new(&model, cfg).map_err(|e| e.to_string())?;
    let sim_cfg = SimConfig { dt: DT, ..SimConfig::default() };
    let mut sim = Simulator::new(&model, sim_cfg, &Q_READY).map_err(|e| e.to_string())?;
    let plane_of = |plan: &coverage::CoveragePlan, vertices: &[Vector3<f64>; 4]| {
        let centroid = (vertices[0] + vertices[1] + vertices[2] + vertices[3]) / 4.0;
        let mut c = PlaneContact::horizontal(0.0);
        c.point = centroid;
        c.normal = plan.normal;
        c.stiffness = SURFACE_STIFFNESS;
        c.damping = SURFACE_DAMPING;
        c.friction = SURFACE_FRICTION;
        c.tool_offset = Vector3::new(0.0, 0.0, TOOL_LENGTH);
        c
    };
    sim.cfg.plane = Some(plane_of(&plans[0], &parts[0].1));
    let (p0, q0) = {
        let (r, p) = sim.tip();
        (*p, quaternion_from_matrix(r))
    };
    let input = ControlInput::at_rest(&Q_READY, p0, q0);

    // --- the operator's stroke, teleoperated through the bilateral rig, recorded and learned
    let flange = |contact: &Vector3<f64>, normal: &Vector3<f64>| contact + normal * TOOL_LENGTH;
    let recording = teleoperate(&StrokeScript {
        stroke: Vector3::new(DEMO_STROKE, 0.0, 0.0),
        duration: DEMO_DURATION,
        position_scale: DEMO_POSITION_SCALE,
        round_trip: DEMO_ROUND_TRIP,
        force_scale: DEMO_FORCE_SCALE,
        friction: SURFACE_FRICTION,
        seed: opts.seed,
    })?;
    let stroke_path = opts.out.join("demonstration.csv");
    write_file(&stroke_path, recording.csv.as_bytes())?;
    let text = std::fs::read_to_string(&stroke_path).map_err(|e| format!("{}: {e}", stroke_path.display()))?;
    let demo = Demo::parse_csv(&text).map_err(|e| format!("{}: {e}", stroke_path.display()))?;
    let learn = LearnConfig { n_basis: 30, ..LearnConfig::default() };
    let skill_model: CartesianModel = fit_cartesian(&demo, &learn).map_err(|e| format!("learning the stroke: {e}"))?;
    let skill = Skill { name: "layup_stroke".into(), metadata: Metadata::new("demonstration.csv (teleoperated on the simulated haptic leader)", demo.len()), model: skill_model.clone() };
    skill.save(&opts.out.join("skill.json")).map_err(|e| e.to_string())?;
    println!(
        "teleoperated stroke: {:.0} mm along the rig's surface through the simulated Touch (x{DEMO_POSITION_SCALE} workspace scale, {:.0} ms round trip, k_f {DEMO_FORCE_SCALE}); contact {:.2} N, device force {:.3} N; {} samples recorded",
        DEMO_STROKE * 1e3,
        DEMO_ROUND_TRIP * 1e3,
        recording.contact_force,
        recording.device_force,
        recording.rows.len()
    );
    let mut dmp = CartesianDmp::new(&skill_model, &DmpConfig { dt: DT, ..DmpConfig::default() }).map_err(|e| e.to_string())?;

    // --- run budget for the progress bar (simulated ms, an estimate)
    let strips_total: usize = plans.iter().map(|p| p.strips.len()).sum();
    let estimate = (strips_total as f64 * (skill_model.demo_duration + 3.4) + 8.0) * 1000.0;
    let progress = Progress::new(estimate as u64);
    println!(
        "teleskill demo layup: stroke learned ({} samples, {:.2} s, {} basis functions); {} strips on the flat part, {} on the inclined part; F_c = {} N, K_z = {K_Z} N/m",
        demo.len(),
        skill_model.demo_duration,
        learn.n_basis,
        plans[0].strips.len(),
        plans[1].strips.len(),
        opts.force
    );

    let mut stats = Vec::new();
    let mut grids = Vec::new();
    for (pi, plan) in plans.iter().enumerate() {
        for k in 0..plan.strips.len() {
            stats.push(StripStats { part: pi, index: k, ..StripStats::default() });
        }
        let lines: Vec<_> = plan.strips.iter().map(|s| (s.start.position, s.goal.position)).collect();
        // the planner's projected corners: the strips' end points lie on the part's edges
        let n = plan.normal;
        let v = &parts[pi].1;
        let centroid = (v[0] + v[1] + v[2] + v[3]) / 4.0;
        let project = |p: Vector3<f64>| p - n * (p - centroid).dot(&n);
        let corners = [project(v[0]), project(v[1]), project(v[2]), project(v[3])];
        grids.push(Grid::new(&corners, &n, &lines, 0.001));
    }
    let mut runner = Runner {
        sim,
        ctrl,
        input,
        out: ControlOutput::default(),
        normal: plans[0].normal,
        force_cmd: opts.force,
        press: 0.0,
        trim: 0.0,
        steps: 0,
        stats,
        rows: Vec::with_capacity((estimate as usize) / LOG_EVERY + 1000),
        grid_index: 0,
        grids,
        max_error: 0.0,
        max_orientation_error: 0.0,
        not_working: 0,
        safety_flags: 0,
        progress,
        lcm: super::lcmlog::LcmLog::create(&opts.out.join("run.lcmlog"))?,
        skill_phase: None,
        strips_total,
        last_status: Status::Working,
    };

    let mut reference = at_rest(p0, q0);
    let mut strip_base = 0;
    let mut dmp_out = CartesianOutput::default();
    for (pi, plan) in plans.iter().enumerate() {
        let n = plan.normal;
        let q_part = part_orientation(&plan.strips[0], &plan.normal, &reference.orientation);
        if pi > 0 {
            // leave the previous part upwards, switch the simulated surface only when the
            // tool is well above the new part
            let first = flange(&plan.strips[0].start.position, &n) + n * (CLEARANCE + 0.08);
            let up = reference.position + runner.normal * 0.05;
            reference = runner.move_to(&reference, up, reference.orientation, 0.8, Phase::Move, strip_base)?;
            reference = runner.move_to(&reference, first, q_part, 2.0, Phase::Move, strip_base)?;
            runner.sim.cfg.plane = Some(plane_of(plan, &parts[pi].1));
            runner.normal = n;
            runner.grid_index = pi;
        }
        for (k, strip) in plan.strips.iter().enumerate() {
            let gi = strip_base + k;
            let start = flange(&strip.start.position, &n);
            let goal = flange(&strip.goal.position, &n);
            let hover = start + n * CLEARANCE;
            // transition (lifted clear of the part) or the first move from the ready pose
            let (phase, duration) = if k == 0 {
                (Phase::Move, 0.8 + 6.0 * (hover - reference.position).norm() + 0.6 * reference.orientation.angle_to(&q_part))
            } else {
                (Phase::Transition, 0.4 + 6.0 * (hover - reference.position).norm())
            };
            reference = runner.move_to(&reference, hover, q_part, duration, phase, gi)?;
            // approach along the normal: fast to 4 mm above, then slowly, arriving at rest
            reference = runner.move_to(&reference, start + n * 0.004, q_part, 0.5, Phase::Approach, gi)?;
            reference = runner.move_to(&reference, start, q_part, 0.6, Phase::Approach, gi)?;
            // press: ramp the force in
            runner.trim = 0.0;
            let ramp = 0.25;
            for i in 0..500 {
                runner.press = (i as f64 * DT / ramp).min(1.0);
                runner.step(&reference, Phase::Press, gi)?;
            }
            runner.press = 1.0;
            // roll: the skill generalised to this strip (normal component held on the surface;
            // the force governs the normal axis)
            let start_pose = Pose { position: start, orientation: q_part.into_inner() };
            let goal_pose = Pose { position: goal, orientation: q_part.into_inner() };
            dmp.reset(&skill_model, &start_pose, &Vector3::zeros(), &Vector3::zeros(), &goal_pose).map_err(|e| e.to_string())?;
            let dmp_in = CartesianInput::fixed(&goal_pose);
            let settle = 0.25;
            let mut after = 0.0;
            loop {
                let status = dmp.step(&skill_model, &dmp_in, &mut dmp_out);
                if status == teleskill_skills::Status::NonFinite {
                    return Err(format!("DMP rollout of strip {} became non-finite", gi + 1));
                }
                let r = on_plane(&dmp_out, &start, &n);
                runner.skill_phase = Some((dmp_out.phase, skill_model.demo_duration));
                runner.step(&r, Phase::Roll, gi)?;
                reference = r;
                if status == teleskill_skills::Status::Finished {
                    after += DT;
                    if after >= settle {
                        break;
                    }
                }
            }
            runner.skill_phase = None;
            reference = at_rest(reference.position, reference.orientation);
            // release: ramp the press out, then lift along the normal
            let (p_trim, ramp) = (runner.trim, 0.25);
            for i in 0..300 {
                let s = (1.0 - i as f64 * DT / ramp).max(0.0);
                runner.press = s;
                runner.trim = p_trim * s;
                runner.step(&reference, Phase::Release, gi)?;
            }
            runner.press = 0.0;
            runner.trim = 0.0;
            reference = runner.move_to(&reference, goal + n * CLEARANCE, q_part, 0.5, Phase::Lift, gi)?;
            runner.progress.milestone(&format!("{} part: strip {}/{} done", parts[pi].0, k + 1, plan.strips.len()));
        }
        strip_base += plan.strips.len();
    }
    runner.hold(&reference, 0.3, Phase::Lift, strip_base - 1)?;
    runner.progress.finish();
    let sim_time = runner.sim.time;
    let loop_wall = wall.elapsed().as_secs_f64();

    // --- per-strip coverage
    for st in runner.stats.iter_mut() {
        st.coverage = runner.grids[st.part].strip_coverage(st.index);
    }
    let coverage: Vec<f64> = runner.grids.iter().map(Grid::coverage).collect();

    // --- acceptance
    let mut failures = Vec::new();
    if runner.max_error >= MAX_POSITION_ERROR {
        failures.push(format!("max tracking error {:.2} mm ≥ {:.0} mm", runner.max_error * 1e3, MAX_POSITION_ERROR * 1e3));
    }
    if runner.max_orientation_error >= MAX_ORIENTATION_ERROR {
        failures.push(format!("max orientation error {:.4} rad ≥ {MAX_ORIENTATION_ERROR} rad", runner.max_orientation_error));
    }
    for (pi, c) in coverage.iter().enumerate() {
        if *c < 1.0 {
            failures.push(format!("{} part covered {:.2} % (< 100 %)", parts[pi].0, c * 100.0));
        }
    }
    let worst_force = runner.stats.iter().map(|s| s.max_force_deviation).fold(0.0, f64::max);
    if worst_force > FORCE_BAND {
        failures.push(format!("contact force off by {worst_force:.2} N along a strip (band ±{FORCE_BAND} N)"));
    }
    if runner.not_working > 0 {
        failures.push(format!("controller left normal operation in {} cycles", runner.not_working));
    }

    // --- summary table
    let mut table = String::new();
    let _ = writeln!(table, "{:<9}{:>6}{:>11}{:>11}{:>15}{:>11}{:>10}{:>15}{:>10}", "part", "strip", "rms e[mm]", "max e[mm]", "max e_o[mrad]", "F mean[N]", "F std[N]", "max|F-Fc|[N]", "coverage");
    for st in &runner.stats {
        let _ = writeln!(
            table,
            "{:<9}{:>6}{:>11.3}{:>11.3}{:>15.3}{:>11.2}{:>10.3}{:>15.3}{:>9.1}%",
            parts[st.part].0,
            format!("{}/{}", st.index + 1, plans[st.part].strips.len()),
            st.rms_error() * 1e3,
            st.max_error * 1e3,
            st.max_orientation_error * 1e3,
            st.force_mean(),
            st.force_std(),
            st.max_force_deviation,
            st.coverage * 100.0
        );
    }
    // --- artefacts
    write_csv(&opts.out.join("run.csv"), &runner.rows, &parts)?;
    write_summary(&opts.out.join("summary.json"), opts, &runner, &plans, &coverage, &failures, sim_time, loop_wall, &parts)?;
    plot_tracking(&opts.out.join("tracking.png"), &runner.rows, sim_time)?;
    plot_force(&opts.out.join("force.png"), &runner.rows, sim_time, opts.force)?;
    plot_coverage(&opts.out.join("coverage.png"), &runner, &parts, &coverage)?;
    print!("{table}");
    for (pi, c) in coverage.iter().enumerate() {
        println!("{} part: {} strips, coverage {:.2} %", parts[pi].0, plans[pi].strips.len(), c * 100.0);
    }
    println!(
        "everywhere: max tracking error {:.3} mm (target < 2, limit < 5), max orientation error {:.4} rad (target < 0.01, limit < 0.02); worst force deviation along strips {:.3} N (limit {FORCE_BAND} N)",
        runner.max_error * 1e3,
        runner.max_orientation_error,
        worst_force
    );
    println!("simulated {sim_time:.1} s in {loop_wall:.1} s wall ({} control cycles)", runner.steps);

    println!("total wall time {:.1} s", wall.elapsed().as_secs_f64());
    let out = std::fs::canonicalize(&opts.out).unwrap_or_else(|_| opts.out.clone());
    Ok(Report { out, failures })
}

/// The DMP reference with its component along the normal removed (the roller stays on the
/// surface through `start`; the normal axis is governed by the press force).
fn on_plane(o: &CartesianOutput, start: &Vector3<f64>, n: &Vector3<f64>) -> Reference {
    let p = o.position - n * (o.position - start).dot(n);
    let v = o.velocity - n * o.velocity.dot(n);
    let a = o.acceleration - n * o.acceleration.dot(n);
    let w = o.angular_velocity;
    Reference {
        position: p,
        orientation: UnitQuaternion::from_quaternion(o.orientation),
        velocity: Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z),
        acceleration: Vector6::new(a.x, a.y, a.z, 0.0, 0.0, 0.0),
    }
}

/// CSV header of `run.csv` (one row per 4 ms). Columns: time [s]; part and strip (1-based within
/// the part); phase; reference flange pose (ref_*); measured flange pose; roller contact point
/// (contact_*); wrench force the surface applies to the robot (f_*, base) [N]; surface normal
/// (n_*); commanded normal force (0 outside contact phases) [N].
pub const CSV_HEADER: &str = "t,part,strip,phase,ref_x,ref_y,ref_z,ref_qw,ref_qx,ref_qy,ref_qz,x,y,z,qw,qx,qy,qz,contact_x,contact_y,contact_z,f_x,f_y,f_z,n_x,n_y,n_z,f_cmd";

fn write_csv(path: &Path, rows: &[Row], parts: &[(&str, [Vector3<f64>; 4]); 2]) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let io = |e: std::io::Error| format!("{}: {e}", path.display());
    writeln!(w, "{CSV_HEADER}").map_err(io)?;
    let mut first_strip = [0usize; 2];
    for r in rows {
        if r.part == 1 && first_strip[1] == 0 {
            first_strip[1] = r.strip;
        }
    }
    for r in rows {
        let rq = r.reference.orientation.quaternion();
        let q = r.orientation.quaternion();
        let strip_in_part = r.strip - first_strip[r.part] + 1;
        writeln!(
            w,
            "{:.4},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4},{:.6},{:.6},{:.6},{:.3}",
            r.t,
            parts[r.part].0,
            strip_in_part,
            r.phase.name(),
            r.reference.position.x,
            r.reference.position.y,
            r.reference.position.z,
            rq.w,
            rq.i,
            rq.j,
            rq.k,
            r.position.x,
            r.position.y,
            r.position.z,
            q.w,
            q.i,
            q.j,
            q.k,
            r.contact.x,
            r.contact.y,
            r.contact.z,
            r.force.x,
            r.force.y,
            r.force.z,
            r.normal.x,
            r.normal.y,
            r.normal.z,
            r.force_cmd
        )
        .map_err(io)?;
    }
    w.flush().map_err(io)
}

#[allow(clippy::too_many_arguments)]
fn write_summary(
    path: &Path,
    opts: &Options,
    runner: &Runner,
    plans: &[coverage::CoveragePlan],
    coverage: &[f64],
    failures: &[String],
    sim_time: f64,
    loop_wall: f64,
    parts: &[(&str, [Vector3<f64>; 4]); 2],
) -> Result<(), String> {
    let strips: Vec<serde_json::Value> = runner
        .stats
        .iter()
        .map(|s| {
            serde_json::json!({
                "part": parts[s.part].0, "strip": s.index + 1,
                "rms_error_m": s.rms_error(), "max_error_m": s.max_error,
                "max_orientation_error_rad": s.max_orientation_error,
                "force_mean_n": s.force_mean(), "force_std_n": s.force_std(),
                "max_force_deviation_n": s.max_force_deviation, "roll_time_s": s.roll_time,
                "coverage": s.coverage,
            })
        })
        .collect();
    let parts_json: Vec<serde_json::Value> = parts
        .iter()
        .enumerate()
        .map(|(i, (name, v))| {
            serde_json::json!({
                "name": name,
                "vertices_m": v.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
                "normal": [plans[i].normal.x, plans[i].normal.y, plans[i].normal.z],
                "strips": plans[i].strips.len(),
                "coverage": coverage[i],
            })
        })
        .collect();
    let v = serde_json::json!({
        "demo": "layup",
        "config": {
            "force_cmd_n": opts.force, "seed": opts.seed,
            "stiffness_ee": [K_XY, K_XY, K_Z, K_ROT, K_ROT, K_ROT],
            "roller_width_m": ROLLER_WIDTH, "plan_width_m": PLAN_WIDTH, "contact_patch_m": CONTACT_PATCH,
            "tool_length_m": TOOL_LENGTH, "clearance_m": CLEARANCE,
            "contact_fraction": CONTACT_FRACTION,
            "surface": {"stiffness": SURFACE_STIFFNESS, "damping": SURFACE_DAMPING, "friction": SURFACE_FRICTION},
            "log_rate_hz": 1.0 / (DT * LOG_EVERY as f64),
        },
        "parts": parts_json,
        "strips": strips,
        "max_error_m": runner.max_error,
        "max_orientation_error_rad": runner.max_orientation_error,
        "controller_cycles_not_working": runner.not_working,
        "safety_flags_seen": runner.safety_flags,
        "simulated_s": sim_time,
        "loop_wall_s": loop_wall,
        "passed": failures.is_empty(),
        "failures": failures,
    });
    let text = serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?;
    write_file(path, text.as_bytes())
}

fn plot_tracking(path: &Path, rows: &[Row], t_end: f64) -> Result<(), String> {
    let pos = |f: fn(&Row) -> f64, label: &str, color| Series { label: label.into(), color, points: rows.iter().map(|r| (r.t, f(r))).collect() };
    let panels = [
        Panel {
            title: "flange position and the skill reference (grey)".into(),
            y_label: "position [m]".into(),
            series: vec![
                pos(|r| r.reference.position.x, "", plot::GREY_),
                pos(|r| r.reference.position.y, "", plot::GREY_),
                pos(|r| r.reference.position.z, "", plot::GREY_),
                pos(|r| r.position.x, "x", plot::BLUE_),
                pos(|r| r.position.y, "y", plot::ORANGE_),
                pos(|r| r.position.z, "z", plot::GREEN_),
            ],
            hlines: vec![],
            y_range: None,
        },
        Panel {
            title: "position tracking error (target 2 mm, limit 5 mm)".into(),
            y_label: "error [mm]".into(),
            series: vec![pos(|r| r.error * 1e3, "|p - p_ref|", plot::BLUE_)],
            hlines: vec![(2.0, plot::ORANGE_), (5.0, plot::RED_)],
            y_range: Some((0.0, 5.5)),
        },
        Panel {
            title: "orientation tracking error (target 10 mrad, limit 20 mrad)".into(),
            y_label: "error [mrad]".into(),
            series: vec![pos(|r| r.orientation_error * 1e3, "angle(q, q_ref)", plot::PURPLE_)],
            hlines: vec![(10.0, plot::ORANGE_), (20.0, plot::RED_)],
            y_range: Some((0.0, 22.0)),
        },
    ];
    plot::line_panels(path, (1200, 900), "teleskill demo layup: tracking", "time [s]", (0.0, t_end), &panels)
}

fn plot_force(path: &Path, rows: &[Row], t_end: f64, force: f64) -> Result<(), String> {
    let normal = Series { label: "normal force".into(), color: plot::BLUE_, points: rows.iter().map(|r| (r.t, r.force.dot(&r.normal))).collect() };
    let cmd = Series { label: "commanded".into(), color: plot::ORANGE_, points: rows.iter().map(|r| (r.t, r.force_cmd)).collect() };
    let tangential = Series {
        label: "friction (tangential)".into(),
        color: plot::PURPLE_,
        points: rows.iter().map(|r| (r.t, (r.force - r.normal * r.force.dot(&r.normal)).norm())).collect(),
    };
    let panels = [
        Panel {
            title: "contact force along the part normal (band: commanded +-2 N)".into(),
            y_label: "force [N]".into(),
            series: vec![cmd, normal],
            hlines: vec![(force - FORCE_BAND, plot::RED_), (force + FORCE_BAND, plot::RED_)],
            y_range: Some((-1.0, force + 5.0)),
        },
        Panel { title: "tangential contact force".into(), y_label: "force [N]".into(), series: vec![tangential], hlines: vec![], y_range: None },
    ];
    plot::line_panels(path, (1200, 700), "teleskill demo layup: contact force", "time [s]", (0.0, t_end), &panels)
}

fn plot_coverage(path: &Path, runner: &Runner, parts: &[(&str, [Vector3<f64>; 4]); 2], coverage: &[f64]) -> Result<(), String> {
    let mut views = Vec::new();
    for (pi, grid) in runner.grids.iter().enumerate() {
        let flat = pi == 0;
        // the flat part in base x-y; the inclined part in its own plane (u along P1→P2)
        let to_view = |p: &Vector3<f64>| -> (f64, f64) {
            if flat {
                (p.x, p.y)
            } else {
                ((p - grid.origin).dot(&grid.u), (p - grid.origin).dot(&grid.v))
            }
        };
        let mut cells = Vec::new();
        for j in 0..grid.nv {
            for i in 0..grid.nu {
                let k = j * grid.nu + i;
                if grid.inside[k] {
                    let (a, b) = grid.centre(i, j);
                    let p = grid.origin + grid.u * a + grid.v * b;
                    cells.push((to_view(&p), grid.covered[k]));
                }
            }
        }
        let outline: Vec<(f64, f64)> = grid.corners_uv.iter().map(|&(a, b)| to_view(&(grid.origin + grid.u * a + grid.v * b))).collect();
        let mut paths: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut last: Option<usize> = None;
        for r in runner.rows.iter().filter(|r| r.part == pi && r.phase == Phase::Roll) {
            if last != Some(r.strip) {
                paths.push(Vec::new());
                last = Some(r.strip);
            }
            if let Some(p) = paths.last_mut() {
                p.push(to_view(&r.contact));
            }
        }
        views.push(TopView {
            title: format!("{} part: {} strips, coverage {:.1} %", parts[pi].0, paths.len(), coverage[pi] * 100.0),
            x_label: if flat { "x [m] (base)".into() } else { "along P1-P2 [m] (part plane)".into() },
            y_label: if flat { "y [m] (base)".into() } else { "across [m] (part plane)".into() },
            outline,
            cells,
            cell: grid.cell,
            paths,
        });
    }
    plot::top_views(path, (1300, 650), "teleskill demo layup: covered area (green), roller contact paths (blue)", &views)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_pose_derivatives_match_finite_differences() {
        let from = at_rest(Vector3::new(0.3, 0.0, 0.5), UnitQuaternion::from_euler_angles(3.0, 0.1, -0.4));
        let to_p = Vector3::new(0.5, -0.2, 0.35);
        let to_q = UnitQuaternion::from_euler_angles(3.1, -0.05, 0.6);
        let (d, h) = (1.7, 1e-5);
        for t in [0.1, 0.5, 0.85, 1.3] {
            let r = min_jerk_pose(&from, &to_p, &to_q, d, t);
            let (a, b) = (min_jerk_pose(&from, &to_p, &to_q, d, t - h), min_jerk_pose(&from, &to_p, &to_q, d, t + h));
            let v = (b.position - a.position) / (2.0 * h);
            let w = (b.orientation * a.orientation.inverse()).scaled_axis() / (2.0 * h);
            let acc = (b.velocity - a.velocity) / (2.0 * h);
            assert!((v - r.velocity.fixed_rows::<3>(0)).norm() < 1e-6, "v at {t}");
            assert!((w - r.velocity.fixed_rows::<3>(3)).norm() < 1e-6, "w at {t}");
            assert!((acc - r.acceleration).norm() < 1e-4, "a at {t}");
        }
        let end = min_jerk_pose(&from, &to_p, &to_q, d, d);
        assert!((end.position - to_p).norm() < 1e-12 && end.orientation.angle_to(&to_q) < 1e-9);
    }

    #[test]
    fn part_orientation_points_the_tool_into_the_part_along_the_strip() {
        let [(_, flat), (_, inclined)] = parts();
        for v in [flat, inclined] {
            let plan = coverage::plan(&v, PLAN_WIDTH, CLEARANCE, 0.01).unwrap();
            for current in [UnitQuaternion::identity(), UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.3)] {
                let q = part_orientation(&plan.strips[0], &plan.normal, &current);
                let r = q.to_rotation_matrix();
                assert!((r * Vector3::z() + plan.normal).norm() < 1e-9);
                let dir = (plan.strips[0].goal.position - plan.strips[0].start.position).normalize();
                assert!((r * Vector3::x()).dot(&dir).abs() > 1.0 - 1e-9);
                // and it is the closer of the two roller-equivalent orientations
                let other = q * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
                assert!(q.angle_to(&current) <= other.angle_to(&current) + 1e-12);
            }
        }
    }

    #[test]
    fn one_straight_pass_covers_exactly_the_roller_band() {
        let corners = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.1, 0.05, 0.0), Vector3::new(0.0, 0.05, 0.0)];
        let line = (Vector3::new(0.0, 0.02, 0.0), Vector3::new(0.1, 0.02, 0.0));
        let mut g = Grid::new(&corners, &Vector3::z(), &[line], 0.001);
        assert_eq!(g.inside.iter().filter(|b| **b).count(), 100 * 50);
        for k in 0..=1000 {
            let x = k as f64 * 1e-4;
            g.mark(&Vector3::new(x, 0.02, 0.0), &Vector3::y(), &Vector3::x());
        }
        // a 20 mm roller centred at y = 20 mm covers cell rows 10..30 (centres 10.5 … 29.5 mm)
        let expected = 100 * 20;
        assert_eq!(g.covered.iter().filter(|b| **b).count(), expected);
        assert!((g.coverage() - 0.4).abs() < 1e-12);
        assert!(point_in_convex(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], (0.5, 0.5)));
        assert!(!point_in_convex(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], (1.5, 0.5)));
    }

    #[test]
    fn the_teleoperated_stroke_is_recorded_through_the_rig() {
        let script = StrokeScript { stroke: Vector3::new(DEMO_STROKE, 0.0, 0.0), duration: DEMO_DURATION, position_scale: DEMO_POSITION_SCALE, round_trip: DEMO_ROUND_TRIP, force_scale: DEMO_FORCE_SCALE, friction: SURFACE_FRICTION, seed: 7 };
        let rec = teleoperate(&script).unwrap();
        let demo = Demo::parse_csv(&rec.csv).unwrap();
        // the button cut: 0.1 s before and 0.2 s after the stroke at 1 kHz
        assert!((demo.len() as f64 - (DEMO_DURATION + 0.3) * 1000.0).abs() < 5.0, "{}", demo.len());
        let x0 = demo.position[0].x;
        let x1 = demo.position[demo.len() - 1].x;
        // the follower covered the stroke (less its friction lag) and pressed the surface
        assert!((x1 - x0 - DEMO_STROKE).abs() < 0.006, "{x0} {x1}");
        assert!(rec.contact_force > 2.0, "{}", rec.contact_force);
        // the leader felt about the scaled contact force (the leader's passivity damper takes
        // off part of it while the tremor moves the stylus against the feedback: ~12 %)
        assert!((rec.device_force / rec.contact_force - DEMO_FORCE_SCALE).abs() < 0.15 * DEMO_FORCE_SCALE, "{} {}", rec.device_force, rec.contact_force);
        // another seed, another tremor
        let other = teleoperate(&StrokeScript { seed: 8, ..script }).unwrap();
        assert_ne!(rec.csv, other.csv);
    }
}
