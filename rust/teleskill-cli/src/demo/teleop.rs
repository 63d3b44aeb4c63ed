//! `teleskill demo teleop`: bilateral teleoperation → recorded demonstration → DMP → playback,
//! all on the built-in simulator, reusing `teleskill-teleop`'s rig (thesis §3.3, Fig. 3.9).
//!
//! 1. A scripted operator hand holds the simulated haptic stylus (Touch-like: 0.08 kg, 3.3 N)
//!    and pushes the follower (the built-in Panda under the default impedance controller) onto a
//!    stiff surface 2 cm below its start, slides 4 cm along it while pressing, and holds — over a
//!    simulated link with the chosen round-trip delay and the passivity layer on. The stylus
//!    renders the contact force scaled by `--force-scale` (`f_dev = k_f·f_ext`).
//! 2. The follower's path is recorded at 1 kHz (`teleskill_teleop::recorder`, the CSV format
//!    `teleskill dmp fit --demo` reads: DIR/demonstration.csv), learned as a Cartesian DMP
//!    (DIR/skill.json) and played back on a fresh follower against the same surface.
//!
//! Outputs (in `--out`): `demonstration.csv`, `skill.json`, `run.csv` (250 Hz), `run.lcmlog`,
//! `summary.json`, `teleop.png`, `playback.png`.

use super::lcmlog::{LcmLog, StateSample};
use super::plot::{self, Panel, Series};
use super::progress::Progress;
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use teleskill_control::Status;
use teleskill_skills::demo::Demo;
use teleskill_skills::learn::fit_cartesian;
use teleskill_skills::library::{Metadata, Skill};
use teleskill_skills::{CartesianDmp, CartesianInput, CartesianOutput, DmpConfig, LearnConfig, Pose};
use teleskill_teleop::recorder::{RecordRow, Recorder};
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};

pub struct Options {
    pub out: PathBuf,
    /// Round-trip delay of the simulated link [s].
    pub round_trip: f64,
    /// Force feedback scale k_f (device force per contact force).
    pub force_scale: f64,
}

pub struct Report {
    pub out: PathBuf,
    pub failures: Vec<String>,
}

const DT: f64 = 1e-3;
const LOG_EVERY: usize = 4;
/// Script timing [s]: rest, press down, slide along the surface, hold.
const T_PRESS: (f64, f64) = (0.2, 1.2);
const T_SLIDE: (f64, f64) = (1.4, 2.6);
const T_END: f64 = 3.6;
/// Slide length along x [m]; the hand goes this far below the surface [m].
const SLIDE: f64 = 0.04;
const HAND_BEYOND: f64 = 0.009;
/// The operator's grip: the rig's default 300 N/m hand with a firm 20 N·s/m damping (the
/// rig's relaxed 7 N·s/m grip lets a 100 ms loop chatter on the stiff surface).
const HAND_DAMPING: f64 = 20.0;
/// Acceptance: feedback ratio within this relative band of k_f during the hold; playback
/// (executed on the follower) within this distance of the recorded path everywhere.
const RATIO_BAND: f64 = 0.05;
const PLAYBACK_LIMIT: f64 = 0.005;
const MODE_TELEOPERATION: i8 = 4;
const MODE_SKILL: i8 = 5;

/// Minimum-jerk position and rate (per unit time) of `t` over [t0, t1].
fn min_jerk(t: f64, (t0, t1): (f64, f64)) -> (f64, f64) {
    let d = t1 - t0;
    let s = ((t - t0) / d).clamp(0.0, 1.0);
    (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5), (30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / d)
}

/// The scripted hand (leader base) at `t`: down through the surface, along x, hold.
fn hand(t: f64, depth: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (mz, dmz) = min_jerk(t, T_PRESS);
    let (mx, dmx) = min_jerk(t, T_SLIDE);
    (Vector3::new(SLIDE * mx, 0.0, -depth * mz), Vector3::new(SLIDE * dmx, 0.0, -depth * dmz))
}

struct Row {
    t: f64,
    phase: u8,
    t_phase: f64,
    hand: Vector3<f64>,
    stylus: Vector3<f64>,
    device_force: Vector3<f64>,
    follower: Vector3<f64>,
    wrench: Vector6<f64>,
    energy: f64,
    target: Vector3<f64>,
}

pub const CSV_HEADER: &str = "t,phase,t_phase,hand_x,hand_y,hand_z,stylus_x,stylus_y,stylus_z,device_fx,device_fy,device_fz,\
follower_x,follower_y,follower_z,fext_x,fext_y,fext_z,energy,target_x,target_y,target_z";

fn write_csv(path: &Path, rows: &[Row]) -> Result<(), String> {
    let mut s = String::with_capacity(rows.len() * 200);
    s.push_str(CSV_HEADER);
    s.push('\n');
    for r in rows {
        let _ = write!(s, "{:.4},{},{:.4}", r.t, r.phase, r.t_phase);
        for v in [&r.hand, &r.stylus, &r.device_force, &r.follower] {
            let _ = write!(s, ",{:.7e},{:.7e},{:.7e}", v.x, v.y, v.z);
        }
        let _ = write!(s, ",{:.7e},{:.7e},{:.7e},{:.7e}", r.wrench[0], r.wrench[1], r.wrench[2], r.energy);
        let _ = writeln!(s, ",{:.7e},{:.7e},{:.7e}", r.target.x, r.target.y, r.target.z);
    }
    let tmp = path.with_extension("csv.part");
    std::fs::write(&tmp, s).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

fn log_state(log: &mut LcmLog, rig: &BilateralRig, t: f64, wrench: &Vector6<f64>, mode: i8, status: Status) -> Result<(), String> {
    let (r, p) = rig.sim.tip();
    log.state(&StateSample {
        t,
        q: rig.sim.q.as_slice(),
        dq: rig.sim.dq.as_slice(),
        tau_cmd: rig.output.tau.as_slice(),
        rotation: r,
        position: p,
        wrench,
        mode,
        status_code: status as i32,
        safety_flags: rig.output.safety_flags as i32,
    })
}

pub fn run(opts: &Options) -> Result<Report, String> {
    let wall = std::time::Instant::now();
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("{}: {e}", opts.out.display()))?;
    let cfg = RigConfig { round_trip: opts.round_trip, force_scale: opts.force_scale, hand_damping: HAND_DAMPING, ..RigConfig::default() };
    let depth = cfg.wall_depth + HAND_BEYOND;
    let mut log = LcmLog::create(&opts.out.join("run.lcmlog"))?;
    let teleop_steps = (T_END / DT).round() as usize;
    let progress = Progress::new((2 * teleop_steps) as u64);
    println!(
        "teleskill demo teleop: scripted hand on the simulated stylus, round trip {:.0} ms, force scale {}, surface {:.0} mm below the start",
        opts.round_trip * 1e3,
        opts.force_scale,
        cfg.wall_depth * 1e3
    );

    // --- 1. teleoperation, recorded
    let mut rig = BilateralRig::new(cfg)?;
    let mut recorder = Recorder::new(teleop_steps + 1)?;
    recorder.start();
    let mut rows = Vec::with_capacity(2 * teleop_steps / LOG_EVERY + 16);
    let mut s = RigSample::default();
    let mut peak_force: f64 = 0.0;
    let (mut hold_dev, mut hold_ext, mut hold_n) = (0.0, 0.0, 0usize);
    let mut min_energy = f64::INFINITY;
    let mut last_status = Status::Working;
    for k in 0..teleop_steps {
        let t = k as f64 * DT;
        let (h, hv) = hand(t, depth);
        if k % LOG_EVERY == 0 {
            // the state the rig's tick at t reads (pose, wrench), as the CSV row below records it
            let f_ext = rig.sim.measured_wrench();
            log_state(&mut log, &rig, t, &f_ext, MODE_TELEOPERATION, last_status)?;
        }
        rig.step(&h, &hv, true, &mut s);
        last_status = s.controller_status.unwrap_or(Status::Working);
        if !s.wrench.iter().all(|v| v.is_finite()) || !s.follower.iter().all(|v| v.is_finite()) {
            return Err(format!("teleoperation became non-finite at t = {t:.3} s"));
        }
        recorder.push(&RecordRow::from_rig(&s));
        peak_force = peak_force.max(s.wrench[2]);
        min_energy = min_energy.min(s.energy);
        if t >= T_END - 0.4 {
            hold_dev += s.device_force.z;
            hold_ext += s.wrench[2];
            hold_n += 1;
        }
        if k % LOG_EVERY == 0 {
            rows.push(Row {
                t,
                phase: 0,
                t_phase: t,
                hand: h,
                stylus: s.stylus,
                device_force: s.device_force,
                follower: s.follower,
                wrench: s.wrench,
                energy: s.energy,
                target: rig.input.target_position,
            });
        }
        if k % 100 == 0 {
            progress.set_position(k as u64);
        }
    }
    recorder.stop();
    let hold_force = hold_ext / hold_n.max(1) as f64;
    let hold_device = hold_dev / hold_n.max(1) as f64;
    let ratio = if hold_force.abs() > 1e-9 { hold_device / hold_force } else { f64::NAN };
    progress.milestone(&format!("teleoperation done: hold contact {hold_force:.2} N, device {hold_device:.3} N (ratio {ratio:.4}, k_f {})", opts.force_scale));

    // --- 2. learn the recorded follower path
    let demo_path = opts.out.join("demonstration.csv");
    {
        let f = std::fs::File::create(&demo_path).map_err(|e| format!("{}: {e}", demo_path.display()))?;
        recorder.write_csv(std::io::BufWriter::new(f)).map_err(|e| format!("{}: {e}", demo_path.display()))?;
    }
    let text = std::fs::read_to_string(&demo_path).map_err(|e| format!("{}: {e}", demo_path.display()))?;
    let demo = Demo::parse_csv(&text).map_err(|e| format!("{}: {e}", demo_path.display()))?;
    let learn = LearnConfig { n_basis: 60, ..LearnConfig::default() };
    let model = fit_cartesian(&demo, &learn).map_err(|e| format!("learning the demonstration: {e}"))?;
    let skill = Skill { name: "teleop_press_slide".into(), metadata: Metadata::new("demonstration.csv (scripted teleoperation)", demo.len()), model: model.clone() };
    skill.save(&opts.out.join("skill.json")).map_err(|e| e.to_string())?;
    let recorded: Vec<(Vector3<f64>, UnitQuaternion<f64>)> = recorder.rows().iter().map(|r| (r.follower_position, r.follower_orientation)).collect();
    let (first, last) = (recorded[0], recorded[recorded.len() - 1]);
    progress.milestone(&format!("learned a DMP from {} samples ({:.2} s, {} basis functions)", demo.len(), model.demo_duration, learn.n_basis));

    // --- 3. playback on a fresh follower against the same surface (no leader)
    let mut rig2 = BilateralRig::new(RigConfig { round_trip: 0.0, ..cfg })?;
    let mut dmp = CartesianDmp::new(&model, &DmpConfig { dt: DT, ..DmpConfig::default() }).map_err(|e| e.to_string())?;
    let start = Pose { position: first.0, orientation: first.1.into_inner() };
    let goal = Pose { position: last.0, orientation: last.1.into_inner() };
    dmp.reset(&model, &start, &Vector3::zeros(), &Vector3::zeros(), &goal).map_err(|e| e.to_string())?;
    let input = CartesianInput::fixed(&goal);
    let mut out = CartesianOutput::default();
    let play_steps = recorded.len();
    let (mut dmp_sq, mut dmp_max, mut exec_sq, mut exec_max) = (0.0, 0.0f64, 0.0, 0.0f64);
    let t_offset = T_END;
    for k in 0..play_steps {
        let t = k as f64 * DT;
        if dmp.step(&model, &input, &mut out) == teleskill_skills::Status::NonFinite {
            return Err(format!("DMP playback became non-finite at t = {t:.3} s"));
        }
        let p = *rig2.sim.tip().1;
        let f_ext = rig2.sim.measured_wrench();
        let inp = &mut rig2.input;
        inp.time = t;
        inp.q = teleskill_control::Vector7::from_column_slice(rig2.sim.q.as_slice());
        inp.dq = teleskill_control::Vector7::from_column_slice(rig2.sim.dq.as_slice());
        inp.wrench_ext = f_ext;
        inp.target_position = out.position;
        inp.target_orientation = UnitQuaternion::from_quaternion(out.orientation);
        inp.target_velocity = Vector6::new(out.velocity.x, out.velocity.y, out.velocity.z, out.angular_velocity.x, out.angular_velocity.y, out.angular_velocity.z);
        inp.target_time = t;
        let cs = rig2.controller.step(&rig2.input, &mut rig2.output);
        // error of the follower (and of the DMP reference) against the recorded path at the same time
        let rec = recorded[k].0;
        let e_exec = (p - rec).norm();
        let e_dmp = (out.position - rec).norm();
        exec_sq += e_exec * e_exec;
        exec_max = exec_max.max(e_exec);
        dmp_sq += e_dmp * e_dmp;
        dmp_max = dmp_max.max(e_dmp);
        if k % LOG_EVERY == 0 {
            rows.push(Row {
                t: t_offset + t,
                phase: 1,
                t_phase: t,
                hand: Vector3::zeros(),
                stylus: Vector3::zeros(),
                device_force: Vector3::zeros(),
                follower: p,
                wrench: f_ext,
                energy: 0.0,
                target: out.position,
            });
            log_state(&mut log, &rig2, t_offset + t, &f_ext, MODE_SKILL, cs)?;
            log.skill(t_offset + t, &skill.name, out.phase, model.demo_duration, 0, 1)?;
        }
        rig2.sim.step(&rig2.output.tau).map_err(|e| format!("playback simulation at t = {t:.3} s: {e}"))?;
        if k % 100 == 0 {
            progress.set_position((teleop_steps + k) as u64);
        }
    }
    progress.finish();
    let n = play_steps as f64;
    let (dmp_rms, exec_rms) = ((dmp_sq / n).sqrt(), (exec_sq / n).sqrt());
    write_csv(&opts.out.join("run.csv"), &rows)?;
    drop(log);

    // --- plots
    let teleop_rows: Vec<&Row> = rows.iter().filter(|r| r.phase == 0).collect();
    let play_rows: Vec<&Row> = rows.iter().filter(|r| r.phase == 1).collect();
    let z0 = recorded[0].0.z;
    let ser = |rs: &[&Row], label: &str, color, f: &dyn Fn(&Row) -> f64| Series { label: label.into(), color, points: rs.iter().map(|r| (r.t_phase, f(r))).collect() };
    let panels = vec![
        Panel {
            title: "vertical motion (relative to the start)".into(),
            y_label: "z [mm]".into(),
            series: vec![
                ser(&teleop_rows, "hand", plot::GREY_, &|r| r.hand.z * 1e3),
                ser(&teleop_rows, "stylus", plot::ORANGE_, &|r| r.stylus.z * 1e3),
                ser(&teleop_rows, "follower", plot::BLUE_, &|r| (r.follower.z - z0) * 1e3),
            ],
            hlines: vec![(-cfg.wall_depth * 1e3, plot::RED_)],
            y_range: None,
        },
        Panel {
            title: format!("contact force and device force / k_f (k_f = {}, round trip {:.0} ms)", opts.force_scale, opts.round_trip * 1e3),
            y_label: "force z [N]".into(),
            series: vec![
                ser(&teleop_rows, "contact f_ext,z", plot::BLUE_, &|r| r.wrench[2]),
                ser(&teleop_rows, "device f_z / k_f", plot::ORANGE_, &|r| r.device_force.z / opts.force_scale),
            ],
            hlines: vec![],
            y_range: None,
        },
        Panel {
            title: "net port energy (passivity layer)".into(),
            y_label: "E [J]".into(),
            series: vec![ser(&teleop_rows, "energy", plot::PURPLE_, &|r| r.energy)],
            hlines: vec![(0.0, plot::GREY_)],
            y_range: None,
        },
    ];
    plot::line_panels(&opts.out.join("teleop.png"), (1200, 900), "teleskill demo teleop: bilateral teleoperation", "time [s]", (0.0, T_END), &panels)?;
    let rec_at = |t: f64| recorded[((t / DT).round() as usize).min(recorded.len() - 1)].0;
    let panels = vec![
        Panel {
            title: "recorded (grey) vs DMP reference vs follower".into(),
            y_label: "x, z [mm]".into(),
            series: vec![
                ser(&play_rows, "", plot::GREY_, &|r| (rec_at(r.t_phase).x - recorded[0].0.x) * 1e3),
                ser(&play_rows, "", plot::GREY_, &|r| (rec_at(r.t_phase).z - z0) * 1e3),
                ser(&play_rows, "x DMP", plot::ORANGE_, &|r| (r.target.x - recorded[0].0.x) * 1e3),
                ser(&play_rows, "z DMP", plot::GREEN_, &|r| (r.target.z - z0) * 1e3),
                ser(&play_rows, "x follower", plot::BLUE_, &|r| (r.follower.x - recorded[0].0.x) * 1e3),
                ser(&play_rows, "z follower", plot::PURPLE_, &|r| (r.follower.z - z0) * 1e3),
            ],
            hlines: vec![],
            y_range: None,
        },
        Panel {
            title: "playback error against the recorded path".into(),
            y_label: "error [mm]".into(),
            series: vec![
                ser(&play_rows, "|p_follower - p_recorded|", plot::BLUE_, &|r| (r.follower - rec_at(r.t_phase)).norm() * 1e3),
                ser(&play_rows, "|p_DMP - p_recorded|", plot::ORANGE_, &|r| (r.target - rec_at(r.t_phase)).norm() * 1e3),
            ],
            hlines: vec![(PLAYBACK_LIMIT * 1e3, plot::RED_)],
            y_range: None,
        },
    ];
    plot::line_panels(&opts.out.join("playback.png"), (1200, 700), "teleskill demo teleop: learned skill played back", "time [s]", (0.0, n * DT), &panels)?;

    // --- acceptance and summary
    let mut failures = Vec::new();
    if !(peak_force > 1.0) {
        failures.push(format!("the follower never pressed the surface (peak contact {peak_force:.2} N)"));
    }
    if !((ratio - opts.force_scale).abs() <= RATIO_BAND * opts.force_scale) {
        failures.push(format!("device/contact force ratio {ratio:.4} is not within {:.0} % of k_f = {}", RATIO_BAND * 100.0, opts.force_scale));
    }
    if !(exec_max <= PLAYBACK_LIMIT) {
        failures.push(format!("playback max error {:.2} mm > {:.1} mm", exec_max * 1e3, PLAYBACK_LIMIT * 1e3));
    }
    println!("  phase       | quantity                         | value");
    println!("  teleop      | peak contact force               | {peak_force:8.2} N");
    println!("  teleop      | hold contact force / device force | {hold_force:8.2} N / {hold_device:.3} N (ratio {ratio:.4}, k_f {})", opts.force_scale);
    println!("  teleop      | min net port energy              | {min_energy:+8.4} J");
    println!("  playback    | DMP reference RMS / max error    | {:8.3} / {:.3} mm", dmp_rms * 1e3, dmp_max * 1e3);
    println!("  playback    | follower RMS / max error         | {:8.3} / {:.3} mm", exec_rms * 1e3, exec_max * 1e3);
    println!("  run time {:.1} s; LCM log: {} events", wall.elapsed().as_secs_f64(), log_events(&rows));
    let summary = serde_json::json!({
        "round_trip_s": opts.round_trip,
        "force_scale": opts.force_scale,
        "surface_depth_m": cfg.wall_depth,
        "peak_contact_force_n": peak_force,
        "hold_contact_force_n": hold_force,
        "hold_device_force_n": hold_device,
        "feedback_ratio": ratio,
        "min_net_energy_j": min_energy,
        "demonstration_samples": demo.len(),
        "dmp_basis_functions": learn.n_basis,
        "dmp_rms_error_m": dmp_rms,
        "dmp_max_error_m": dmp_max,
        "playback_rms_error_m": exec_rms,
        "playback_max_error_m": exec_max,
        "lcm_channels": [super::lcmlog::STATE_CHANNEL, super::lcmlog::WRENCH_CHANNEL, super::lcmlog::SKILL_CHANNEL],
        "failures": failures,
        "wall_time_s": wall.elapsed().as_secs_f64(),
    });
    std::fs::write(opts.out.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap_or_default()).map_err(|e| format!("summary.json: {e}"))?;
    Ok(Report { out: opts.out.clone(), failures })
}

/// Events in run.lcmlog: state + wrench per logged row, plus a skill status per playback row.
fn log_events(rows: &[Row]) -> usize {
    rows.len() * 2 + rows.iter().filter(|r| r.phase == 1).count()
}
