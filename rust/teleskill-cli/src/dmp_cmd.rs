//! `teleskill dmp fit|rollout` and `teleskill bench dmp` (front-end of `teleskill-skills`).

use crate::args::{median, time_per_call, Args};
use nalgebra::{Quaternion, Vector3};
use std::path::Path;
use teleskill_skills::cartesian::{CartesianDmp, CartesianInput, CartesianModel, CartesianOutput, DmpConfig, Pose, Status};
use teleskill_skills::demo::{format_csv, Demo};
use teleskill_skills::learn::{fit_cartesian, LearnConfig};
use teleskill_skills::library::{write_atomic, Metadata, Skill};
use teleskill_skills::{quat, ScalingMode};

const USAGE: &str = "usage:
  teleskill dmp fit --demo DEMO.csv --out SKILL.json [--basis N] [--name NAME]
                    [--scaling rotation_scale|diagonal|identity] [--cutoff HZ]
  teleskill dmp fit --log LOG.lcmlog --channel C [--from S] [--to S] --out SKILL.json [...]
    (demonstration_sample_t or robot_state_t events on C of an LCM log; --from/--to [s] on the
     demonstration clock, as `teleskill lcm log-to-csv` reads them)
  teleskill dmp rollout --skill SKILL.json [--start x,y,z[,qw,qx,qy,qz]] [--goal x,y,z[,qw,qx,qy,qz]]
                        [--duration S] [--dt S] [--hold S] --out TRAJ.csv
  teleskill dmp sequence --skill A.json --skill B.json ... [--start POSE] [--goal POSE ...]
                         [--dt S] [--hold S] --out TRAJ.csv
    (primitives chained with continuous pose/velocity; the i-th --goal is the i-th skill's goal)
CSV columns: t,x,y,z,qw,qx,qy,qz (or t,x,y,z); SI units, quaternion w first.";

/// Entry point of `teleskill dmp …`.
pub fn run(argv: &[String]) -> Result<(), String> {
    match argv.first().map(String::as_str) {
        Some("fit") => fit(&argv[1..]),
        Some("rollout") => rollout(&argv[1..]),
        Some("sequence") => sequence(&argv[1..]),
        Some("help") | Some("--help") | Some("-h") => Err(crate::args::help(USAGE)),
        None => Err(USAGE.into()),
        Some(other) => Err(format!("unknown dmp command '{other}'\n{USAGE}")),
    }
}

fn fit(argv: &[String]) -> Result<(), String> {
    let a = Args::parse(argv, &["demo", "out", "basis", "name", "scaling", "cutoff", "log", "channel", "from", "to"])?;
    let (demo_path, text) = fit_source(&a)?;
    let demo_path = demo_path.as_str();
    let out = a.require("out")?;
    let demo = Demo::parse_csv(&text).map_err(|e| format!("{demo_path}: {e}"))?;
    let mut cfg = LearnConfig::default();
    if let Some(b) = a.get("basis") {
        cfg.n_basis = b.parse().map_err(|_| format!("--basis: '{b}' is not a positive integer"))?;
    }
    if let Some(s) = a.get("scaling") {
        cfg.gains.scaling = match s {
            "rotation_scale" => ScalingMode::RotationScale,
            "diagonal" => ScalingMode::Diagonal,
            "identity" => ScalingMode::Identity,
            _ => return Err(format!("--scaling: unknown mode '{s}' (rotation_scale, diagonal, identity)")),
        };
    }
    if let Some(c) = a.get("cutoff") {
        cfg.cutoff_hz = Some(c.parse().map_err(|_| format!("--cutoff: '{c}' is not a number"))?);
    }
    let model = fit_cartesian(&demo, &cfg).map_err(|e| format!("{demo_path}: {e}"))?;
    let name = a.get("name").map(str::to_string).unwrap_or_else(|| {
        Path::new(demo_path).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "skill".into())
    });
    let skill = Skill { name, metadata: Metadata::new(demo_path, demo.len()), model };
    skill.save(Path::new(out)).map_err(|e| e.to_string())
}

/// The demonstration text and its name: `--demo CSV`, or `--log LOG --channel C [--from] [--to]`.
fn fit_source(a: &Args) -> Result<(String, String), String> {
    match (a.get("demo"), a.get("log")) {
        (Some(_), Some(_)) => Err("give --demo or --log, not both".into()),
        (Some(p), None) => {
            if ["channel", "from", "to"].iter().any(|f| a.get(f).is_some()) {
                return Err("--channel/--from/--to go with --log".into());
            }
            Ok((p.to_string(), std::fs::read_to_string(p).map_err(|e| format!("{p}: {e}"))?))
        }
        (None, Some(log)) => {
            let channel = a.get("channel").ok_or("--log needs --channel C (the LCM channel of the demonstration)")?;
            let secs = |f: &str| -> Result<Option<f64>, String> {
                a.get(f).map(|v| v.parse::<f64>().map_err(|_| format!("--{f}: '{v}' is not a number of seconds"))).transpose()
            };
            let csv = crate::lcm_cmd::demo_csv_from_log(log, channel, secs("from")?, secs("to")?)?;
            Ok((log.to_string(), csv))
        }
        (None, None) => Err(format!("dmp fit needs --demo DEMO.csv or --log LOG --channel C\n{USAGE}")),
    }
}

fn parse_pose(flag: &str, text: &str, default: &Pose) -> Result<Pose, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>().map_err(|_| format!("--{flag}: '{s}' is not a number")))
        .collect::<Result<_, _>>()?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format!("--{flag}: non-finite value"));
    }
    match v.len() {
        3 => Ok(Pose { position: Vector3::new(v[0], v[1], v[2]), orientation: default.orientation }),
        7 => {
            let q = Quaternion::new(v[3], v[4], v[5], v[6]);
            let n = q.norm();
            if (n - 1.0).abs() > teleskill_skills::demo::UNIT_TOLERANCE {
                return Err(format!("--{flag}: quaternion is not unit (norm {n:.6})"));
            }
            Ok(Pose { position: Vector3::new(v[0], v[1], v[2]), orientation: q / n })
        }
        n => Err(format!("--{flag}: expected 3 (x,y,z) or 7 (x,y,z,qw,qx,qy,qz) values, got {n}")),
    }
}

fn positive(a: &Args, flag: &str) -> Result<Option<f64>, String> {
    match a.get(flag) {
        None => Ok(None),
        Some(s) => {
            let v: f64 = s.parse().map_err(|_| format!("--{flag}: '{s}' is not a number"))?;
            if v.is_finite() && v > 0.0 {
                Ok(Some(v))
            } else {
                Err(format!("--{flag}: must be > 0, got {s}"))
            }
        }
    }
}

/// Most rows a rollout or sequence writes (33 min at 1 kHz, ~200 MB of CSV): the row count comes
/// from user input (duration/dt), so it is bounded before anything is allocated.
pub const MAX_ROLLOUT_STEPS: usize = 2_000_000;

fn step_count(total: f64, dt: f64) -> Result<usize, String> {
    let steps = (total / dt).round();
    if !(steps <= MAX_ROLLOUT_STEPS as f64) {
        return Err(format!(
            "{total} s at --dt {dt} s is {steps:e} steps, more than the limit of {MAX_ROLLOUT_STEPS} (raise --dt or shorten the motion)"
        ));
    }
    Ok(steps as usize)
}

fn rollout(argv: &[String]) -> Result<(), String> {
    let a = Args::parse(argv, &["skill", "start", "goal", "duration", "dt", "hold", "out"])?;
    let skill_path = a.require("skill")?;
    let out = a.require("out")?;
    let skill = Skill::load(Path::new(skill_path)).map_err(|e| e.to_string())?;
    let model = &skill.model;
    let start = match a.get("start") {
        Some(s) => parse_pose("start", s, &model.demo_start)?,
        None => model.demo_start,
    };
    let goal = match a.get("goal") {
        Some(s) => parse_pose("goal", s, &model.demo_goal)?,
        None => model.demo_goal,
    };
    let duration = positive(&a, "duration")?.unwrap_or(model.demo_duration);
    let dt = positive(&a, "dt")?.unwrap_or(1e-3);
    let hold = match a.get("hold") {
        None => 0.0,
        Some(_) => positive(&a, "hold")?.unwrap_or(0.0),
    };
    if hold > teleskill_skills::cartesian::MAX_DURATION {
        return Err(format!("--hold: at most {} s, got {hold}", teleskill_skills::cartesian::MAX_DURATION));
    }
    let cfg = DmpConfig { dt, duration: Some(duration), ..DmpConfig::default() };
    let steps = step_count(duration + hold, dt)?;
    let (t, p, q) = simulate(model, &cfg, &start, &goal, steps).map_err(|e| e.to_string())?;
    let text = format_csv(&t, &p, if model.has_orientation { Some(&q) } else { None });
    write_atomic(Path::new(out), text.as_bytes()).map_err(|e| e.to_string())
}

fn sequence(argv: &[String]) -> Result<(), String> {
    use teleskill_skills::sequence::{Sequence, SequenceItem, SequenceStatus};
    let a = Args::parse(argv, &["skill", "start", "goal", "dt", "hold", "out"])?;
    let out = a.require("out")?;
    let skills: Vec<Skill> = a.all("skill").map(|p| Skill::load(Path::new(p)).map_err(|e| e.to_string())).collect::<Result<_, _>>()?;
    if skills.is_empty() {
        return Err("--skill is required (one per primitive, in order)".into());
    }
    let goals: Vec<&str> = a.all("goal").collect();
    if goals.len() > skills.len() {
        return Err(format!("{} --goal values for {} skills", goals.len(), skills.len()));
    }
    let models: Vec<CartesianModel> = skills.iter().map(|s| s.model.clone()).collect();
    let mut items = Vec::with_capacity(models.len());
    for (i, m) in models.iter().enumerate() {
        let goal = match goals.get(i) {
            Some(g) => parse_pose("goal", g, &m.demo_goal)?,
            None => m.demo_goal,
        };
        items.push(SequenceItem { model: i, goal });
    }
    let start = match a.get("start") {
        Some(s) => parse_pose("start", s, &models[0].demo_start)?,
        None => models[0].demo_start,
    };
    let dt = positive(&a, "dt")?.unwrap_or(1e-3);
    let hold = positive(&a, "hold")?.unwrap_or(0.0);
    let cfg = DmpConfig { dt, ..DmpConfig::default() };
    let mut seq = Sequence::new(&models, &items, &start, &cfg).map_err(|e| e.to_string())?;
    if hold > teleskill_skills::cartesian::MAX_DURATION {
        return Err(format!("--hold: at most {} s, got {hold}", teleskill_skills::cartesian::MAX_DURATION));
    }
    let limit = step_count(models.iter().map(|m| m.demo_duration).sum::<f64>() * 4.0 + hold, dt)? + 10;
    let mut o = CartesianOutput { position: start.position, orientation: start.orientation, ..CartesianOutput::default() };
    let (mut t, mut p, mut q) = (vec![0.0], vec![start.position], vec![start.orientation]);
    let mut k = 0usize;
    let mut hold_steps: Option<usize> = None;
    loop {
        k += 1;
        if k > limit {
            return Err("sequence did not finish".into());
        }
        let st = seq.step(&models, &mut o);
        if st == SequenceStatus::NonFinite {
            return Err(format!("non-finite state at step {k}"));
        }
        t.push(k as f64 * dt);
        p.push(o.position);
        q.push(o.orientation);
        if st == SequenceStatus::Finished && hold_steps.is_none() {
            hold_steps = Some((hold / dt).round() as usize);
        }
        match hold_steps.as_mut() {
            Some(0) => break,
            Some(n) => *n -= 1,
            None => {}
        }
    }
    let any_q = models.iter().any(|m| m.has_orientation);
    let text = format_csv(&t, &p, if any_q { Some(&q) } else { None });
    write_atomic(Path::new(out), text.as_bytes()).map_err(|e| e.to_string())
}

type Trajectory = (Vec<f64>, Vec<Vector3<f64>>, Vec<Quaternion<f64>>);

fn simulate(model: &CartesianModel, cfg: &DmpConfig, start: &Pose, goal: &Pose, steps: usize) -> Result<Trajectory, teleskill_skills::Error> {
    let mut dmp = CartesianDmp::new(model, cfg)?;
    dmp.reset(model, start, &Vector3::zeros(), &Vector3::zeros(), goal)?;
    let input = CartesianInput::fixed(goal);
    let mut o = dmp.output();
    let (mut t, mut p, mut q) = (Vec::with_capacity(steps + 1), Vec::with_capacity(steps + 1), Vec::with_capacity(steps + 1));
    t.push(0.0);
    p.push(o.position);
    q.push(o.orientation);
    for k in 1..=steps {
        if dmp.step(model, &input, &mut o) == Status::NonFinite {
            return Err(teleskill_skills::Error::NonFinite { field: format!("rollout at step {k}") });
        }
        t.push(k as f64 * cfg.dt);
        p.push(o.position);
        q.push(o.orientation);
    }
    Ok((t, p, q))
}

/// A curved reach with a 150° rotation, `n` samples over 2 s (bench input).
fn bench_demo(n: usize) -> Demo {
    let (mut t, mut p, mut q) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let axis = Vector3::new(0.2, 0.3, 1.0).normalize();
    for i in 0..n {
        let ti = 2.0 * i as f64 / (n - 1) as f64;
        let s = ti / 2.0;
        let s = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let bump = (std::f64::consts::PI * s).sin();
        t.push(ti);
        p.push(Vector3::new(0.4 + 0.2 * s, -0.2 + 0.35 * s, 0.3 - 0.05 * s + 0.08 * bump));
        q.push(quat::exp_half(&(axis * (0.5 * 150f64.to_radians() * s))));
    }
    Demo::new(t, p, Some(q)).expect("bench demo is valid")
}

/// Entry point of `teleskill bench dmp`: one JSON object on stdout.
pub fn bench() -> Result<(), String> {
    let demo = bench_demo(10_000);
    let cfg = LearnConfig::default();
    let mut learn = Vec::new();
    for _ in 0..11 {
        let t0 = std::time::Instant::now();
        let m = fit_cartesian(&demo, &cfg).map_err(|e| e.to_string())?;
        learn.push(t0.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(&m);
    }
    let learn_ms = median(&mut learn);
    // The same learn with the buffers kept between calls (a skill re-fitted again and again).
    let mut ws = teleskill_skills::learn::LearnWorkspace::default();
    let mut reused = Vec::new();
    for _ in 0..11 {
        let t0 = std::time::Instant::now();
        let m = teleskill_skills::learn::fit_cartesian_with(&demo, &cfg, &mut ws).map_err(|e| e.to_string())?;
        reused.push(t0.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(&m);
    }
    let reused_ms = median(&mut reused);
    let model = fit_cartesian(&bench_demo(2001), &cfg).map_err(|e| e.to_string())?;
    let mut dmp = CartesianDmp::new(&model, &DmpConfig::default()).map_err(|e| e.to_string())?;
    let goal = Pose { position: model.demo_goal.position + Vector3::new(0.05, -0.02, 0.03), orientation: model.demo_goal.orientation };
    let start = model.demo_start;
    dmp.reset(&model, &start, &Vector3::zeros(), &Vector3::zeros(), &goal).map_err(|e| e.to_string())?;
    let input = CartesianInput::fixed(&goal);
    let mut out = CartesianOutput::default();
    let step_ns = time_per_call(
        || {
            if dmp.step(&model, &input, &mut out) != Status::Working {
                let _ = dmp.reset(&model, &start, &Vector3::zeros(), &Vector3::zeros(), &goal);
            }
            std::hint::black_box(&out);
        },
        31,
        2000,
    );
    println!(
        "{{\"cartesian_step_ns\": {step_ns:.1}, \"learn_10000_ms\": {learn_ms:.3}, \"learn_10000_reused_workspace_ms\": {reused_ms:.3}, \"basis\": {}, \"learn_samples\": 10000}}",
        cfg.n_basis
    );
    Ok(())
}
