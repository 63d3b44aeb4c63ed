//! `teleskill control …` and `teleskill bench control` (control crate front-end).
//!
//! # `teleskill control serve [--config CFG.json]` — lock-step pipe protocol
//!
//! One JSON object per line each way; every input line gets exactly one reply line. The input
//! keys are the fields of the C ABI's `tsk_control_input` (`time`, `q`, `dq`, `wrench_ext`,
//! `target_position`, `target_orientation`, `target_velocity`, `target_acceleration`,
//! `target_time`, `desired_wrench`, `posture`, `use_posture`, `mode` (0 impedance, 1 hybrid),
//! `stop`) plus the command `set_stiffness`; the reply holds the fields of `tsk_control_output`,
//! `status_name` and `counters` (`tsk_controller_counters`). A malformed line gets
//! `{"error": …, "line": n}` and changes nothing. The full protocol: docs/control-serve.md.
//!
//! # `teleskill control sim [--config CFG.json] [--distance M] [--duration S]`
//! A min-jerk reach along +y in the built-in simulator; prints one JSON summary line.
//!
//! # Config file
//! The fields of `tsk_controller_config` as a JSON object (what Python's
//! `ControllerConfig.to_dict()` writes; every key optional over the Panda defaults; unknown keys
//! are errors), plus an optional `"bridge"` object with the `tsk_bridge_config` fields. The
//! schema follows the C struct (serde derive), so new fields flow through. `teleskill control
//! config` prints the effective configuration in this schema.

use crate::args::{time_per_call, Args};
use crate::cjson;
use teleskill_control::controller::DampingMode;
use nalgebra::{UnitQuaternion, Vector3};
use teleskill_ffi::{config_from_c, config_to_c, tsk_control_input, tsk_control_output, tsk_controller_config, tsk_controller_counters, tsk_status};
use serde_json::{json, Value};
use std::io::{BufRead, Write};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use teleskill_control::orientation::{quaternion_from_matrix, quaternion_wxyz};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, SimConfig, Simulator, TaskController, Vector6, Vector7};

const HELP: &str = "teleskill control — controllers over the built-in Panda

usage:
  teleskill control serve [--config CFG.json]   lock-step JSON-lines controller on stdin/stdout
  teleskill control sim [--config CFG.json] [--distance M] [--duration S]
                                                min-jerk reach in the built-in simulator
  teleskill control config [--config CFG.json]  the effective configuration as JSON (the shared schema)
  teleskill bench control                       median step times (JSON)
";

const SERVE_USAGE: &str = "usage: teleskill control serve [--config CFG.json]

Lock-step controller over stdin/stdout on the built-in Panda: one JSON object per input line,
one JSON reply per line (protocol: docs/control-serve.md).
  --config CFG.json   controller configuration (the schema ControllerConfig.to_dict() writes)";

const CONFIG_USAGE: &str = "usage: teleskill control config [--config CFG.json]

Prints the validated controller configuration (the Panda defaults overlaid with CFG.json) as one
JSON object with the tsk_controller_config field names - the schema Python's
ControllerConfig.to_dict() writes and --config reads.
  --config CFG.json   configuration to overlay on the defaults";

pub fn run(argv: &[String]) -> Result<(), String> {
    match argv.first().map(String::as_str) {
        Some("serve") => serve(&argv[1..]),
        Some("sim") => sim(&argv[1..]),
        Some("config") => config_cmd(&argv[1..]),
        Some("help") | Some("-h") | Some("--help") | None => {
            print!("{HELP}");
            Ok(())
        }
        Some(other) => Err(format!("control: unknown subcommand '{other}'\n\n{HELP}")),
    }
}

/// Target-bridge settings from the config's optional `"bridge"` object (the fields of
/// `tsk_bridge_config` / Python `BridgeConfig.to_dict()`), over the bridge defaults.
fn parse_bridge(v: &Value) -> Result<BridgeConfig, String> {
    let obj = v.as_object().ok_or("config.bridge: expected an object")?;
    let mut bc = BridgeConfig::default();
    const KEYS: &[&str] = &["gain", "velocity_gain", "max_velocity", "max_acceleration", "max_jerk", "input_timeout"];
    crate::dynamics_cmd::reject_unknown_keys(obj, KEYS, "config.bridge")?;
    for (k, x) in obj {
        if k == "input_timeout" {
            // one value [s]; JSON has no infinity, so null means "no watchdog" (the default)
            bc.input_timeout = if x.is_null() { f64::INFINITY } else { x.as_f64().ok_or("config.bridge.input_timeout: expected a number")? };
            continue;
        }
        let mut slot = json!([0.0, 0.0]);
        cjson::merge(&mut slot, x, &format!("config.bridge.{k}"))?;
        let pair = [slot[0].as_f64().unwrap_or(f64::NAN), slot[1].as_f64().unwrap_or(f64::NAN)];
        match k.as_str() {
            "gain" => bc.gain = pair,
            "velocity_gain" => bc.velocity_gain = pair,
            "max_velocity" => bc.max_velocity = pair,
            "max_acceleration" => bc.max_acceleration = pair,
            _ => bc.max_jerk = pair,
        }
    }
    Ok(bc)
}

/// The C configuration a config JSON object describes: the `tsk_controller_config` fields
/// (what Python's `ControllerConfig.to_dict()` writes; every key optional, over the Panda
/// defaults; unknown keys are errors), plus an optional `"bridge"` object.
pub fn parse_config_c(v: &Value) -> Result<(tsk_controller_config, Option<BridgeConfig>), String> {
    let mut obj = v.as_object().ok_or("config: expected a JSON object")?.clone();
    let bridge = match obj.remove("bridge") {
        None | Some(Value::Null) => None,
        Some(b) => Some(parse_bridge(&b)?),
    };
    let default = config_to_c(&ControllerConfig::panda(&panda()));
    let c = cjson::overlay(&default, &Value::Object(obj), "config").map_err(|e| e.replace("config: : ", "config: "))?;
    Ok((c, bridge))
}

/// Controller (and optional bridge) config from a JSON object over the Panda defaults,
/// validated (errors name the field, e.g. `impedance.stiffness[2]`).
pub fn parse_config(v: &Value) -> Result<(ControllerConfig, Option<BridgeConfig>), String> {
    let (c, bridge) = parse_config_c(v)?;
    let cfg = config_from_c(&c).map_err(|s| format!("config: {}", status_text(s as i32)))?;
    cfg.validate().map_err(|e| e.to_string())?;
    Ok((cfg, bridge))
}

fn read_config_file(path: &str) -> Result<Value, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))
}

fn load_config(args: &Args) -> Result<(ControllerConfig, Option<BridgeConfig>), String> {
    match args.get("config") {
        None => Ok((ControllerConfig::panda(&panda()), None)),
        Some(path) => parse_config(&read_config_file(path)?).map_err(|e| format!("{path}: {e}")),
    }
}

fn status_text(code: i32) -> String {
    unsafe { std::ffi::CStr::from_ptr(teleskill_ffi::tsk_status_str(code)) }.to_string_lossy().into_owned()
}

/// The status text of a failed C call, with the library's last error message.
fn c_error(code: tsk_status) -> String {
    let mut buf = [0 as std::ffi::c_char; 512];
    let mut written = 0usize;
    let detail = unsafe {
        if teleskill_ffi::tsk_last_error_message(buf.as_mut_ptr(), buf.len(), &mut written) == tsk_status::TSK_OK {
            std::ffi::CStr::from_ptr(buf.as_ptr()).to_string_lossy().into_owned()
        } else {
            String::new()
        }
    };
    let text = status_text(code as i32);
    if detail.is_empty() { text } else { format!("{text}: {detail}") }
}

fn status_name(s: i32) -> &'static str {
    match s {
        0 => "working",
        1 => "stopped",
        2 => "holding",
        3 => "compliant_stop",
        4 => "non_finite",
        5 => "ramping_down",
        _ => "unknown",
    }
}

/// `teleskill control config [--config CFG.json]`: the validated configuration the controller
/// would run with, as one JSON object in the shared schema (read back by `--config`, by
/// Python's `ControllerConfig.from_dict`).
fn config_cmd(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["config"], CONFIG_USAGE)?;
    let (cfg, bridge) = load_config(&args)?;
    let mut v = cjson::to_json(&config_to_c(&cfg));
    if let Some(b) = bridge {
        v["bridge"] = json!({"gain": b.gain, "velocity_gain": b.velocity_gain, "max_velocity": b.max_velocity,
                             "max_acceleration": b.max_acceleration, "max_jerk": b.max_jerk});
    }
    println!("{v}");
    Ok(())
}

/// Keys of a serve line that are commands rather than `tsk_control_input` fields.
const SERVE_COMMANDS: &[&str] = &["set_stiffness"];

/// One serve session over the C ABI (the same calls a C program makes).
struct Session {
    model: *mut teleskill_ffi::tsk_model,
    ctrl: *mut teleskill_ffi::tsk_controller,
    period: f64,
    bridge_cfg: Option<BridgeConfig>,
    bridge: Option<TargetBridge>,
    input: Option<tsk_control_input>,
    out: tsk_control_output,
}

impl Drop for Session {
    fn drop(&mut self) {
        unsafe {
            teleskill_ffi::tsk_controller_free(self.ctrl);
            teleskill_ffi::tsk_model_free(self.model);
        }
    }
}

impl Session {
    fn new(cfg: &tsk_controller_config, bridge_cfg: Option<BridgeConfig>) -> Result<Session, String> {
        let mut model = std::ptr::null_mut();
        let s = unsafe { teleskill_ffi::tsk_model_new_panda(&mut model) };
        if s != tsk_status::TSK_OK {
            return Err(c_error(s));
        }
        let mut session = Session {
            model,
            ctrl: std::ptr::null_mut(),
            period: cfg.period,
            bridge_cfg,
            bridge: None,
            input: None,
            out: unsafe { std::mem::zeroed() },
        };
        let s = unsafe { teleskill_ffi::tsk_controller_new(session.model, cfg, &mut session.ctrl) };
        if s != tsk_status::TSK_OK {
            return Err(format!("config: {}", c_error(s)));
        }
        Ok(session)
    }

    /// Handles one input line; on error nothing of the session's state has changed.
    fn line(&mut self, v: &Value) -> Result<Value, String> {
        let obj = v.as_object().ok_or("expected a JSON object")?;
        let mut fields = obj.clone();
        let stiffness = fields.remove("set_stiffness");
        let base = match self.input {
            Some(i) => i,
            None => self.first_input(&fields)?,
        };
        let mut inp: tsk_control_input = cjson::overlay(&base, &Value::Object(fields.clone()), "").map_err(|e| {
            if e.contains("unknown key") {
                format!("{e}; or a command: {}", SERVE_COMMANDS.join(", "))
            } else {
                e
            }
        }).map_err(|e| e.trim_start_matches(": ").to_string())?;
        if inp.mode != teleskill_ffi::TSK_MODE_IMPEDANCE && inp.mode != teleskill_ffi::TSK_MODE_HYBRID {
            return Err(format!("mode: expected {} (TSK_MODE_IMPEDANCE) or {} (TSK_MODE_HYBRID), got {}",
                teleskill_ffi::TSK_MODE_IMPEDANCE, teleskill_ffi::TSK_MODE_HYBRID, inp.mode));
        }
        let new_target = fields.contains_key("target_position") || fields.contains_key("target_orientation");
        if new_target && !fields.contains_key("target_time") {
            inp.target_time = inp.time; // a target sent now is fresh (the stale-target watchdog)
        }
        let mut stiff = [0.0; 6];
        if let Some(k) = &stiffness {
            let mut slot = json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
            cjson::merge(&mut slot, k, "set_stiffness")?;
            for (o, x) in stiff.iter_mut().zip(slot.as_array().into_iter().flatten()) {
                *o = x.as_f64().unwrap_or(f64::NAN);
            }
        }
        // the bridge (if configured) turns a sent target into the 1 kHz reference
        let mut sent = inp;
        let mut bridge = self.bridge.clone();
        if let Some(b) = bridge.as_mut() {
            if new_target {
                let o = inp.target_orientation;
                let quat = quaternion_wxyz(o).unwrap_or_else(|| UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0)));
                b.set_target(Vector3::from(inp.target_position), quat);
            }
            let r = b.step(self.period);
            sent.target_position = [r.position.x, r.position.y, r.position.z];
            let q = r.orientation.quaternion();
            sent.target_orientation = [q.w, q.i, q.j, q.k];
            sent.target_velocity.copy_from_slice(r.velocity.as_slice());
            sent.target_acceleration.copy_from_slice(r.acceleration.as_slice());
        }
        if stiffness.is_some() {
            let s = unsafe { teleskill_ffi::tsk_controller_set_stiffness(self.ctrl, stiff.as_ptr(), 6) };
            if s != tsk_status::TSK_OK {
                return Err(format!("set_stiffness: {}", c_error(s)));
            }
        }
        let s = unsafe { teleskill_ffi::tsk_controller_step(self.ctrl, &sent, &mut self.out) };
        if s != tsk_status::TSK_OK {
            return Err(format!("step: {}", c_error(s)));
        }
        self.input = Some(inp);
        self.bridge = bridge;
        let mut counters: tsk_controller_counters = unsafe { std::mem::zeroed() };
        let s = unsafe { teleskill_ffi::tsk_controller_counters_get(self.ctrl, &mut counters) };
        if s != tsk_status::TSK_OK {
            return Err(c_error(s));
        }
        let mut reply = cjson::to_json(&self.out);
        reply["status_name"] = json!(status_name(self.out.status));
        reply["counters"] = cjson::to_json(&counters);
        Ok(reply)
    }

    /// The input before the first line: zeros, the first line's `q`, and the target at the tip
    /// pose of that `q` (so a session starts holding still).
    fn first_input(&mut self, fields: &serde_json::Map<String, Value>) -> Result<tsk_control_input, String> {
        let mut zero: tsk_control_input = unsafe { std::mem::zeroed() };
        zero.target_orientation[0] = 1.0;
        let q_only: serde_json::Map<String, Value> = fields.iter().filter(|(k, _)| k.as_str() == "q" || k.as_str() == "time").map(|(k, v)| (k.clone(), v.clone())).collect();
        if !q_only.contains_key("q") {
            return Err("the first line needs \"q\" (the tip pose at q is the initial target)".into());
        }
        let mut i: tsk_control_input = cjson::overlay(&zero, &Value::Object(q_only), "").map_err(|e| e.trim_start_matches(": ").to_string())?;
        let model = panda();
        let mut probe = teleskill::dynamics::DynamicsData7::new(&model).map_err(|e| e.to_string())?;
        teleskill::dynamics::forward_kinematics(&model, &mut probe, &i.q).map_err(|e| format!("first line: {e}"))?;
        let p = probe.o_t_tip.p;
        let o = quaternion_from_matrix(&probe.o_t_tip.r);
        i.target_position = [p.x, p.y, p.z];
        i.target_orientation = [o.w, o.i, o.j, o.k];
        i.target_time = i.time;
        if let Some(bc) = &self.bridge_cfg {
            self.bridge = Some(TargetBridge::new(bc.clone(), p, o).map_err(|e| e.to_string())?);
        }
        Ok(i)
    }
}

fn serve(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["config"], SERVE_USAGE)?;
    let (cfg, bridge_cfg) = match args.get("config") {
        None => (config_to_c(&ControllerConfig::panda(&panda())), None),
        Some(path) => parse_config_c(&read_config_file(path)?).map_err(|e| format!("{path}: {e}"))?,
    };
    // the same validation (and field-naming errors) as the C constructor, before serving
    let (checked, _) = (config_from_c(&cfg).map_err(|s| format!("config: {}", status_text(s as i32)))?, ());
    checked.validate().map_err(|e| e.to_string())?;
    let mut session = Session::new(&cfg, bridge_cfg)?;
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    let mut w = std::io::BufWriter::new(stdout.lock());
    for (lineno, line) in stdin.lock().lines().enumerate() {
        let line = line.map_err(|e| e.to_string())?;
        if line.trim().is_empty() {
            continue;
        }
        let reply = serde_json::from_str::<Value>(&line)
            .map_err(|e| format!("not valid JSON: {e}"))
            .and_then(|v| session.line(&v))
            .unwrap_or_else(|e| json!({"error": e, "line": lineno + 1}));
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

/// Longest `control sim` run [s] (bounds the step count before anything runs).
const MAX_SIM_DURATION: f64 = 600.0;

fn sim(argv: &[String]) -> Result<(), String> {
    let args = Args::parse(argv, &["config", "distance", "duration"])?;
    let (cfg, _) = load_config(&args)?;
    let distance: f64 = args.get("distance").unwrap_or("0.3").parse().map_err(|_| "--distance: expected a number")?;
    let duration: f64 = args.get("duration").unwrap_or("2.0").parse().map_err(|_| "--duration: expected a number")?;
    if !(duration.is_finite() && duration > 0.0 && duration <= MAX_SIM_DURATION) {
        return Err(format!("--duration {duration}: must be finite, > 0 and ≤ {MAX_SIM_DURATION} s"));
    }
    if !(distance.is_finite() && distance > 0.0) {
        return Err(format!("--distance {distance}: must be finite and > 0 (a reach along +y) [m]"));
    }
    let model = panda();
    let mut ctrl = TaskController::new(&model, cfg).map_err(|e| e.to_string())?;
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).map_err(|e| e.to_string())?;
    let (r, p) = sim.tip();
    let (p0, q0) = (*p, quaternion_from_matrix(r));
    let goal = p0 + Vector3::new(0.0, distance, 0.0);
    let (lo, hi) = (ctrl.config().safety.workspace_min, ctrl.config().safety.workspace_max);
    if (0..3).any(|i| goal[i] < lo[i] || goal[i] > hi[i]) {
        return Err(format!(
            "--distance {distance}: the reach would end at [{:.3}, {:.3}, {:.3}] m, outside the safety workspace box [{:?}, {:?}]",
            goal.x, goal.y, goal.z, lo, hi
        ));
    }
    let mut input = ControlInput::at_rest(&Q_READY, p0, q0);
    let mut acted = 0u32;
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
        acted |= out.safety_flags;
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
               "max_compute_ns": out.health.max_compute_ns, "rate_limited": out.safety_counters.rate_limited,
               "limits_acted": teleskill_control::safety::flags::names(acted).collect::<Vec<_>>()})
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
