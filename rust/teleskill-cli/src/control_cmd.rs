//! `teleskill control …` and `teleskill bench control` (control crate front-end).
//!
//! # `teleskill control serve [--config CFG.json]` — lock-step pipe protocol
//!
//! Lets an external simulator (e.g. MuJoCo in Python) close the loop around the Rust
//! controller on the built-in Panda model. One JSON object per line in each direction; the
//! server answers every input line with exactly one output line and flushes, so the client
//! can run strictly in lock step. EOF on stdin ends the session (exit 0).
//!
//! Input line (robot → controller); every field but `t`, `q`, `dq` is optional and, when
//! absent, keeps its previous value:
//! ```text
//! {"t": 0.001,                         robot clock [s]
//!  "q": [7], "dq": [7],                joint positions [rad] / velocities [rad/s]
//!  "wrench": [6],                      external wrench on the tip (environment on robot),
//!                                      base axes, at the tip (panda_link8) origin [N, N·m]
//!  "target": {"p": [3], "q": [w,x,y,z], "v": [6], "a": [6], "t": stamp},
//!                                      tip target; v, a default 0; stamp defaults to "t"
//!                                      (a target never re-sent goes stale → watchdog hold)
//!  "mode": "impedance" | "hybrid",     a change blends over blend_time (eq 5.20)
//!  "desired_wrench": [6],              wrench the robot applies to the environment (hybrid)
//!  "posture": [7] | null,              null-space posture target
//!  "stiffness": [6],                   online gain change (filtered)
//!  "stop": true}                       soft ramp-down (latched)
//! ```
//! Before the first target arrives, the target is the tip pose of the first line.
//! If the config has a `"bridge"` object, targets go through the jerk-limited target bridge
//! and the controller follows its 1 kHz reference.
//!
//! Output line (controller → robot):
//! ```text
//! {"tau": [7], "status": 0, "status_name": "working", "flags": 0,
//!  "p": [3], "quat": [w,x,y,z], "pose_error": [6], "blend": 1.0, "ramp": 1.0,
//!  "compute_ns": 4100, "counters": {"non_finite": 0, …, "late_cycles": 0, "missed_cycles": 0}}
//! ```
//! `tau` excludes gravity unless the config sets `"gravity_compensation": true` (a Franka adds
//! gravity itself; so should a simulator emulating one).
//!
//! # `teleskill control sim [--config CFG.json] [--distance M] [--duration S]`
//! A min-jerk reach along +y in the built-in simulator; prints one JSON summary line.
//!
//! # Config file
//! A JSON object; every key optional (defaults: `ControllerConfig::panda`): `stiffness`,
//! `damping_ratio`, `nominal_inertia`, `extra_damping`, `integral_gain`, `integral_limit` ([6]),
//! `damping` ("ratio" | "lambda_aware"), `frame` ("base" | "ee"), `max_position_error`,
//! `max_orientation_error`, `gain_filter_time`, `inertia_feedforward`, `coriolis_compensation`,
//! `gravity_compensation`, `jdot_compensation`, `blend_time`, `hybrid` {`position_axes` [6 bool],
//! `force_p`, `force_i`, `force_integral_limit`, `force_damping`}, `nullspace` {`centring_gain`,
//! `centring_mass_weighted`, `posture_stiffness`, `damping`}, `safety` {`tau_rate_max`,
//! `stale_after`, `max_contact_force`, `max_contact_torque`, `workspace_min`, `workspace_max`,
//! `ramp_down_time`, `joint_margin`}, `bridge` {`max_velocity` [2], `max_acceleration` [2],
//! `max_jerk` [2], `gain` [2], `velocity_gain` [2]}.

use crate::args::{time_per_call, Args};
use nalgebra::{UnitQuaternion, Vector3};
use serde_json::{json, Value};
use std::io::{BufRead, Write};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use teleskill_control::controller::{DampingMode, GainFrame};
use teleskill_control::orientation::{quaternion_from_matrix, quaternion_wxyz};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, Mode, SimConfig, Simulator, Status, TaskController, Vector6, Vector7};

const HELP: &str = "teleskill control — controllers over the built-in Panda

usage:
  teleskill control serve [--config CFG.json]   lock-step JSON-lines controller on stdin/stdout
  teleskill control sim [--config CFG.json] [--distance M] [--duration S]
                                                min-jerk reach in the built-in simulator
  teleskill bench control                       median step times (JSON)
";

const SERVE_USAGE: &str = "usage: teleskill control serve [--config CFG.json]

Lock-step controller over stdin/stdout on the built-in Panda: one JSON object per input line,
one JSON reply per line (protocol: docs/control-serve.md).
  --config CFG.json   controller configuration (the schema ControllerConfig.to_dict() writes)";

pub fn run(argv: &[String]) -> Result<(), String> {
    match argv.first().map(String::as_str) {
        Some("serve") => serve(&argv[1..]),
        Some("sim") => sim(&argv[1..]),
        Some("help") | Some("-h") | Some("--help") | None => {
            print!("{HELP}");
            Ok(())
        }
        Some(other) => Err(format!("control: unknown subcommand '{other}'\n\n{HELP}")),
    }
}

fn arr<const N: usize>(v: &Value, what: &str) -> Result<[f64; N], String> {
    let a = v.as_array().ok_or_else(|| format!("{what}: expected an array of {N} numbers"))?;
    if a.len() != N {
        return Err(format!("{what}: expected {N} numbers, got {}", a.len()));
    }
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        // JSON has no NaN; null stands for a non-finite value (fault injection)
        *o = if x.is_null() { f64::NAN } else { x.as_f64().ok_or_else(|| format!("{what}: not a number"))? };
    }
    Ok(out)
}

fn num(v: &Value, what: &str) -> Result<f64, String> {
    v.as_f64().ok_or_else(|| format!("{what}: expected a number"))
}

fn boolean(v: &Value, what: &str) -> Result<bool, String> {
    v.as_bool().ok_or_else(|| format!("{what}: expected true/false"))
}

/// Controller (and optional bridge) config from a JSON object over the Panda defaults.
pub fn parse_config(v: &Value) -> Result<(ControllerConfig, Option<BridgeConfig>), String> {
    let model = panda();
    let mut c = ControllerConfig::panda(&model);
    let obj = v.as_object().ok_or("config: expected a JSON object")?;
    for (k, x) in obj {
        let i = &mut c.impedance;
        match k.as_str() {
            "stiffness" => i.stiffness = arr(x, k)?,
            "damping_ratio" => i.damping_ratio = arr(x, k)?,
            "nominal_inertia" => i.nominal_inertia = arr(x, k)?,
            "extra_damping" => i.extra_damping = arr(x, k)?,
            "integral_gain" => i.integral_gain = arr(x, k)?,
            "integral_limit" => i.integral_limit = arr(x, k)?,
            "max_position_error" => i.max_position_error = num(x, k)?,
            "max_orientation_error" => i.max_orientation_error = num(x, k)?,
            "gain_filter_time" => i.gain_filter_time = num(x, k)?,
            "inertia_feedforward" => i.inertia_feedforward = boolean(x, k)?,
            "max_model_force" => i.max_model_force = arr(x, k)?,
            "damping" => {
                i.damping = match x.as_str() {
                    Some("ratio") => DampingMode::Ratio,
                    Some("lambda_aware") => DampingMode::LambdaAware,
                    _ => return Err("damping: \"ratio\" or \"lambda_aware\"".into()),
                }
            }
            "frame" => {
                i.frame = match x.as_str() {
                    Some("base") => GainFrame::Base,
                    Some("ee") => GainFrame::EndEffector,
                    _ => return Err("frame: \"base\" or \"ee\"".into()),
                }
            }
            "coriolis_compensation" => c.coriolis_compensation = boolean(x, k)?,
            "gravity_compensation" => c.gravity_compensation = boolean(x, k)?,
            "jdot_compensation" => c.jdot_compensation = boolean(x, k)?,
            "blend_time" => c.blend_time = num(x, k)?,
            "hybrid" => {
                for (hk, hx) in x.as_object().ok_or("hybrid: expected an object")? {
                    let h = &mut c.hybrid;
                    match hk.as_str() {
                        "position_axes" => {
                            let a = hx.as_array().filter(|a| a.len() == 6).ok_or("hybrid.position_axes: 6 booleans")?;
                            for (o, b) in h.position_axes.iter_mut().zip(a) {
                                *o = b.as_bool().ok_or("hybrid.position_axes: 6 booleans")?;
                            }
                        }
                        "force_p" => h.force_p = arr(hx, hk)?,
                        "force_i" => h.force_i = arr(hx, hk)?,
                        "force_integral_limit" => h.force_integral_limit = arr(hx, hk)?,
                        "force_damping" => h.force_damping = arr(hx, hk)?,
                        _ => return Err(format!("config: unknown key hybrid.{hk}")),
                    }
                }
            }
            "nullspace" => {
                for (nk, nx) in x.as_object().ok_or("nullspace: expected an object")? {
                    let n = &mut c.nullspace;
                    match nk.as_str() {
                        "centring_gain" => n.centring_gain = num(nx, nk)?,
                        "centring_mass_weighted" => n.centring_mass_weighted = boolean(nx, nk)?,
                        "posture_stiffness" => n.posture_stiffness = num(nx, nk)?,
                        "damping" => n.damping = num(nx, nk)?,
                        _ => return Err(format!("config: unknown key nullspace.{nk}")),
                    }
                }
            }
            "safety" => {
                for (sk, sx) in x.as_object().ok_or("safety: expected an object")? {
                    let s = &mut c.safety;
                    match sk.as_str() {
                        "tau_rate_max" => s.tau_rate_max = num(sx, sk)?,
                        "stale_after" => s.stale_after = num(sx, sk)?,
                        "max_contact_force" => s.max_contact_force = num(sx, sk)?,
                        "max_contact_torque" => s.max_contact_torque = num(sx, sk)?,
                        "workspace_min" => s.workspace_min = arr(sx, sk)?,
                        "workspace_max" => s.workspace_max = arr(sx, sk)?,
                        "ramp_down_time" => s.ramp_down_time = num(sx, sk)?,
                        "joint_margin" => s.joint_margin = num(sx, sk)?,
                        _ => return Err(format!("config: unknown key safety.{sk}")),
                    }
                }
            }
            "bridge" => {}
            _ => return Err(format!("config: unknown key {k}")),
        }
    }
    let bridge = match obj.get("bridge") {
        None | Some(Value::Null) => None,
        Some(b) => {
            let mut bc = BridgeConfig::default();
            for (bk, bx) in b.as_object().ok_or("bridge: expected an object")? {
                match bk.as_str() {
                    "max_velocity" => bc.max_velocity = arr(bx, bk)?,
                    "max_acceleration" => bc.max_acceleration = arr(bx, bk)?,
                    "max_jerk" => bc.max_jerk = arr(bx, bk)?,
                    "gain" => bc.gain = arr(bx, bk)?,
                    "velocity_gain" => bc.velocity_gain = arr(bx, bk)?,
                    _ => return Err(format!("config: unknown key bridge.{bk}")),
                }
            }
            Some(bc)
        }
    };
    c.validate().map_err(|e| e.to_string())?;
    Ok((c, bridge))
}

fn load_config(args: &Args) -> Result<(ControllerConfig, Option<BridgeConfig>), String> {
    match args.get("config") {
        None => Ok((ControllerConfig::panda(&panda()), None)),
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
            let v: Value = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
            parse_config(&v)
        }
    }
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Working => "working",
        Status::Stopped => "stopped",
        Status::Holding => "holding",
        Status::CompliantStop => "compliant_stop",
        Status::NonFinite => "non_finite",
        Status::RampingDown => "ramping_down",
    }
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn serve(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["config"], SERVE_USAGE)?;
    let (cfg, bridge_cfg) = load_config(&args)?;
    let model = panda();
    let period = cfg.period;
    let mut ctrl = TaskController::new(&model, cfg).map_err(|e| e.to_string())?;
    let mut probe = teleskill::dynamics::DynamicsData7::new(&model).map_err(|e| e.to_string())?;
    let mut input: Option<ControlInput> = None;
    let mut bridge: Option<TargetBridge> = None;
    let mut out = ControlOutput::default();
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    for (lineno, line) in stdin.lock().lines().enumerate() {
        let line = line.map_err(|e| e.to_string())?;
        if line.trim().is_empty() {
            continue;
        }
        let v: Value = serde_json::from_str(&line).map_err(|e| format!("line {}: {e}", lineno + 1))?;
        let t = num(&v["t"], "t")?;
        let q: [f64; 7] = arr(&v["q"], "q")?;
        let dq: [f64; 7] = arr(&v["dq"], "dq")?;
        let inp = match input.as_mut() {
            Some(i) => i,
            None => {
                // the first line fixes the initial target at the current tip pose
                teleskill::dynamics::forward_kinematics(&model, &mut probe, &q).map_err(|e| format!("first line: {e}"))?;
                let mut i = ControlInput::at_rest(&q, probe.o_t_tip.p, quaternion_from_matrix(&probe.o_t_tip.r));
                i.target_time = t;
                if let Some(bc) = &bridge_cfg {
                    bridge = Some(TargetBridge::new(bc.clone(), i.target_position, i.target_orientation).map_err(|e| e.to_string())?);
                }
                input.insert(i)
            }
        };
        inp.time = t;
        inp.q = Vector7::from_column_slice(&q);
        inp.dq = Vector7::from_column_slice(&dq);
        if let Some(x) = v.get("wrench") {
            inp.wrench_ext = Vector6::from_column_slice(&arr::<6>(x, "wrench")?);
        }
        if let Some(tg) = v.get("target") {
            let p: [f64; 3] = arr(&tg["p"], "target.p")?;
            let o: [f64; 4] = arr(&tg["q"], "target.q")?;
            let quat = quaternion_wxyz(o).unwrap_or_else(|| UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0)));
            let vel = match tg.get("v") { Some(x) => Vector6::from_column_slice(&arr::<6>(x, "target.v")?), None => Vector6::zeros() };
            let acc = match tg.get("a") { Some(x) => Vector6::from_column_slice(&arr::<6>(x, "target.a")?), None => Vector6::zeros() };
            let stamp = match tg.get("t") { Some(x) => num(x, "target.t")?, None => t };
            match bridge.as_mut() {
                Some(b) => b.set_target(Vector3::from(p), quat),
                None => {
                    inp.target_position = Vector3::from(p);
                    inp.target_orientation = quat;
                    inp.target_velocity = vel;
                    inp.target_acceleration = acc;
                }
            }
            inp.target_time = stamp;
        }
        if let Some(b) = bridge.as_mut() {
            let r = b.step(period);
            inp.target_position = r.position;
            inp.target_orientation = r.orientation;
            inp.target_velocity = r.velocity;
            inp.target_acceleration = r.acceleration;
        }
        if let Some(m) = v.get("mode") {
            inp.mode = match m.as_str() {
                Some("impedance") => Mode::Impedance,
                Some("hybrid") => Mode::Hybrid,
                _ => return Err(format!("line {}: mode must be \"impedance\" or \"hybrid\"", lineno + 1)),
            };
        }
        if let Some(x) = v.get("desired_wrench") {
            inp.desired_wrench = Vector6::from_column_slice(&arr::<6>(x, "desired_wrench")?);
        }
        if let Some(x) = v.get("posture") {
            inp.posture = if x.is_null() { None } else { Some(Vector7::from_column_slice(&arr::<7>(x, "posture")?)) };
        }
        if let Some(x) = v.get("stiffness") {
            ctrl.set_stiffness(arr(x, "stiffness")?).map_err(|e| e.to_string())?;
        }
        if let Some(x) = v.get("stop") {
            inp.stop = boolean(x, "stop")?;
        }
        let st = ctrl.step(inp, &mut out);
        let c = out.safety_counters;
        let h = out.health;
        let reply = json!({
            "tau": out.tau.as_slice(),
            "status": st as i32,
            "status_name": status_name(st),
            "flags": out.safety_flags,
            "p": out.position.as_slice(),
            "quat": [out.orientation.w, out.orientation.i, out.orientation.j, out.orientation.k],
            "pose_error": out.pose_error.iter().map(|x| finite_or_null(*x)).collect::<Vec<_>>(),
            "blend": out.blend,
            "ramp": out.ramp,
            "compute_ns": h.last_compute_ns,
            "counters": {
                "non_finite": c.non_finite, "joint_limit": c.joint_limit, "saturated": c.saturated,
                "rate_limited": c.rate_limited, "stale_target": c.stale_target, "contact_force": c.contact_force,
                "workspace": c.workspace, "ramp_down": c.ramp_down, "singular": c.singular,
                "late_cycles": h.late_cycles, "missed_cycles": h.missed_cycles, "steps": h.steps
            }
        });
        writeln!(w, "{reply}").map_err(|e| e.to_string())?;
        w.flush().map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn min_jerk(t: f64, t_end: f64) -> (f64, f64, f64) {
    if t >= t_end {
        return (1.0, 0.0, 0.0);
    }
    let x = (t / t_end).max(0.0);
    (
        x * x * x * (10.0 - 15.0 * x + 6.0 * x * x),
        30.0 * x * x * (1.0 - x) * (1.0 - x) / t_end,
        60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (t_end * t_end),
    )
}

fn sim(argv: &[String]) -> Result<(), String> {
    let args = Args::parse(argv, &["config", "distance", "duration"])?;
    let (cfg, _) = load_config(&args)?;
    let distance: f64 = args.get("distance").unwrap_or("0.3").parse().map_err(|_| "--distance: a number")?;
    let duration: f64 = args.get("duration").unwrap_or("2.0").parse().map_err(|_| "--duration: a number")?;
    let model = panda();
    let mut ctrl = TaskController::new(&model, cfg).map_err(|e| e.to_string())?;
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).map_err(|e| e.to_string())?;
    let (r, p) = sim.tip();
    let (p0, q0) = (*p, quaternion_from_matrix(r));
    let mut input = ControlInput::at_rest(&Q_READY, p0, q0);
    let mut out = ControlOutput::default();
    let dir = Vector3::new(0.0, distance, 0.0);
    let (mut max_e, mut max_o) = (0.0f64, 0.0f64);
    let steps = ((duration + 0.5) / 1e-3) as usize;
    for _ in 0..steps {
        let (s, ds, dds) = min_jerk(sim.time, duration);
        input.time = sim.time;
        input.q = sim.q;
        input.dq = sim.dq;
        input.wrench_ext = sim.measured_wrench();
        input.target_position = p0 + dir * s;
        input.target_velocity = Vector6::new(0.0, distance * ds, 0.0, 0.0, 0.0, 0.0);
        input.target_acceleration = Vector6::new(0.0, distance * dds, 0.0, 0.0, 0.0, 0.0);
        input.target_time = sim.time;
        ctrl.step(&input, &mut out);
        sim.step(&out.tau).map_err(|e| e.to_string())?;
        let (s, _, _) = min_jerk(sim.time, duration);
        let (r, p) = sim.tip();
        max_e = max_e.max((p - (p0 + dir * s)).norm());
        max_o = max_o.max(quaternion_from_matrix(r).angle_to(&q0));
    }
    println!(
        "{}",
        json!({"scenario": "reach", "distance_m": distance, "duration_s": duration,
               "max_position_error_m": max_e, "max_orientation_error_rad": max_o,
               "max_compute_ns": out.health.max_compute_ns, "rate_limited": out.safety_counters.rate_limited})
    );
    Ok(())
}

/// Median ns per call of `a` and of `b`, measured in alternating batches so that load from
/// other processes affects both alike; also the median of the per-round ratios b/a.
fn interleaved<A: FnMut(), B: FnMut()>(mut a: A, mut b: B, rounds: usize, batch: usize) -> (f64, f64, f64) {
    for _ in 0..batch {
        a();
        b();
    }
    let (mut ta, mut tb, mut ratio) = (Vec::with_capacity(rounds), Vec::with_capacity(rounds), Vec::with_capacity(rounds));
    for _ in 0..rounds {
        let t = std::time::Instant::now();
        for _ in 0..batch {
            a();
        }
        let x = t.elapsed().as_nanos() as f64 / batch as f64;
        let t = std::time::Instant::now();
        for _ in 0..batch {
            b();
        }
        let y = t.elapsed().as_nanos() as f64 / batch as f64;
        ta.push(x);
        tb.push(y);
        ratio.push(y / x);
    }
    (crate::args::median(&mut ta), crate::args::median(&mut tb), crate::args::median(&mut ratio))
}

pub fn bench() -> Result<(), String> {
    let model = panda();
    let mut data = teleskill::dynamics::DynamicsData7::new(&model).map_err(|e| e.to_string())?;
    let q = Q_READY;
    let dq = [0.1, -0.2, 0.15, 0.1, -0.3, 0.2, 0.25];
    teleskill::dynamics::forward_kinematics(&model, &mut data, &q).map_err(|e| e.to_string())?;
    let target_p = data.o_t_tip.p + Vector3::new(0.01, -0.005, 0.002);
    let target_q = quaternion_from_matrix(&data.o_t_tip.r);
    let make = |cfg: ControllerConfig| -> Result<(TaskController, ControlInput), String> {
        let ctrl = TaskController::new(&model, cfg).map_err(|e| e.to_string())?;
        let mut input = ControlInput::at_rest(&q, target_p, target_q);
        input.dq = Vector7::from_column_slice(&dq);
        input.posture = Some(Vector7::from_column_slice(&q));
        Ok((ctrl, input))
    };
    let mut cfg = ControllerConfig::panda(&model);
    cfg.nullspace.centring_gain = 100.0;
    cfg.nullspace.posture_stiffness = 5.0;
    let mut la = cfg.clone();
    la.impedance.damping = DampingMode::LambdaAware;
    let mut out = ControlOutput::default();
    let (mut ctrl, mut input) = make(cfg)?;
    let mut t = 0.0;
    let (pipeline_ns, impedance, ratio) = interleaved(
        || {
            teleskill::dynamics::pipeline(&model, &mut data, std::hint::black_box(&q), std::hint::black_box(&dq)).unwrap();
        },
        || {
            t += 1e-3;
            input.time = t;
            input.target_time = t;
            ctrl.step(std::hint::black_box(&input), &mut out);
        },
        41,
        1000,
    );
    let (mut ctrl, mut input) = make(la)?;
    let lambda_aware = time_per_call(
        || {
            t += 1e-3;
            input.time = t;
            input.target_time = t;
            ctrl.step(std::hint::black_box(&input), &mut out);
        },
        21,
        1000,
    );
    let mut sim = Simulator::new(&model, SimConfig::default(), &q).map_err(|e| e.to_string())?;
    let tau = Vector7::zeros();
    let sim_ns = time_per_call(
        || {
            sim.step(std::hint::black_box(&tau)).unwrap();
        },
        21,
        1000,
    );
    println!(
        "{}",
        json!({
            "impedance_step": impedance,
            "pipeline": pipeline_ns,
            "ratio": ratio,
            "impedance_step_lambda_aware": lambda_aware,
            "sim_step": sim_ns,
            "unit": "ns (median); ratio = median over rounds of step/pipeline, measured interleaved",
            "model": "built-in panda (tip panda_link8, hand payload)",
            "step_includes": "pipeline + impedance (ratio damping) + null-space centring/posture + safety"
        })
    );
    Ok(())
}
