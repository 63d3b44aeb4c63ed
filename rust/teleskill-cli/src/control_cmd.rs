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
//! # `teleskill control sim [--config CFG.json] [--scenario reach|figure8] [--distance M] [--rotation DEG] [--duration S] [--plant ideal|realistic] [--seed N] [--delay CYCLES]`
//! A min-jerk reach along +y (optionally rotating about base z) or a figure-eight in the
//! built-in simulator — the ideal one, or the realistic plant of `teleskill_control::plant`
//! (model mismatch, friction, sensing noise, delay); prints one JSON summary line.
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
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, PlantConfig, RealisticPlant, SimConfig, Simulator, TaskController, Vector6, Vector7};

const HELP: &str = "teleskill control — controllers over the built-in Panda

usage:
  teleskill control serve [--config CFG.json]   lock-step JSON-lines controller on stdin/stdout
  teleskill control sim [--config CFG.json] [--scenario reach|figure8] [--distance M] [--rotation DEG]
                        [--duration S] [--plant ideal|realistic] [--seed N] [--delay CYCLES]
                                                a reach or figure-eight in the built-in simulator,
                                                ideal or realistic plant (friction, mismatch, noise, delay)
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

/// The arm `control sim` drives: the ideal built-in simulator or the realistic plant.
enum SimArm {
    Ideal(Simulator),
    Realistic(Box<RealisticPlant>),
}

impl SimArm {
    fn time(&self) -> f64 {
        match self {
            SimArm::Ideal(s) => s.time,
            SimArm::Realistic(p) => p.time(),
        }
    }
    /// What the controller reads: q, q̇, wrench (measured on the realistic plant).
    fn sensed(&self) -> (Vector7, Vector7, Vector6) {
        match self {
            SimArm::Ideal(s) => (s.q, s.dq, s.measured_wrench()),
            SimArm::Realistic(p) => (*p.measured_q(), *p.measured_dq(), *p.measured_wrench()),
        }
    }
    /// The true tip pose.
    fn tip(&self) -> (nalgebra::Matrix3<f64>, Vector3<f64>) {
        let (r, p) = match self {
            SimArm::Ideal(s) => s.tip(),
            SimArm::Realistic(p) => p.truth().tip(),
        };
        (*r, *p)
    }
    fn step(&mut self, tau: &Vector7) -> Result<(), String> {
        match self {
            SimArm::Ideal(s) => s.step(tau),
            SimArm::Realistic(p) => p.step(tau),
        }
        .map_err(|e| e.to_string())
    }
}

/// Reference of a `control sim` scenario at time t: position offset, rotation angle about base
/// z, and their first two derivatives.
struct Reference {
    p: Vector3<f64>,
    v: Vector3<f64>,
    a: Vector3<f64>,
    angle: f64,
    rate: f64,
    angular_acc: f64,
}

/// Figure-eight: p = (A sin φ, (A/2) sin 2φ, 0), 2A wide, period `period`; the phase rate rises
/// from 0 to 2π/period with a min-jerk profile over the first `ramp` seconds.
fn figure_eight(t: f64, width: f64, period: f64, ramp: f64) -> Reference {
    let w = 2.0 * std::f64::consts::PI / period;
    let a = 0.5 * width;
    let (phi, dphi, ddphi) = if t < ramp {
        let x = t / ramp;
        let (s, ds, _) = min_jerk(t, ramp);
        (w * ramp * (2.5 * x.powi(4) - 3.0 * x.powi(5) + x.powi(6)), w * s, w * ds)
    } else {
        (w * ramp * 0.5 + w * (t - ramp), w, 0.0)
    };
    let p = Vector3::new(a * phi.sin(), 0.5 * a * (2.0 * phi).sin(), 0.0);
    let dp = Vector3::new(a * phi.cos(), a * (2.0 * phi).cos(), 0.0); // dp/dφ
    let ddp = Vector3::new(-a * phi.sin(), -2.0 * a * (2.0 * phi).sin(), 0.0);
    Reference { p, v: dp * dphi, a: dp * ddphi + ddp * dphi * dphi, angle: 0.0, rate: 0.0, angular_acc: 0.0 }
}

const SIM_USAGE: &str = "usage: teleskill control sim [--config CFG.json] [--scenario reach|figure8] [--distance M]
       [--rotation DEG] [--duration S] [--plant ideal|realistic] [--seed N] [--delay CYCLES]

Runs the controller against the built-in simulator and prints one JSON summary line (true tip
pose against the reference: max and RMS position error, max orientation error).
  --scenario reach    min-jerk reach of --distance (0.3 m) along +y in --duration (2 s), rotating
                      by --rotation (0°) about base z at the same time; then 0.5 s of settling
  --scenario figure8  figure-eight --distance wide (0.1 m) in the xy plane, period --duration
                      (4 s), phase rate ramped in over 1 s, two loops
  --plant ideal       the ideal simulator (controller model = plant, exact state)
  --plant realistic   link masses ±10 %, CoMs ±5 mm, Coulomb 0.3-0.8 + viscous 0.1 friction,
                      2e-5 rad encoders, 200 Hz filtered-difference velocity, 0.3 N F/T noise
                      through the wrench pipeline, 1 cycle actuation delay, drawn from --seed (1)
  --delay CYCLES      actuation delay of the realistic plant (0-8)
The robot adds gravity (nominal model, like a Franka) unless the config sets gravity_compensation.";

fn sim(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["config", "distance", "duration", "scenario", "rotation", "plant", "seed", "delay"], SIM_USAGE)?;
    let (cfg, _) = load_config(&args)?;
    let scenario = args.get("scenario").unwrap_or("reach");
    if scenario != "reach" && scenario != "figure8" {
        return Err(format!("--scenario {scenario}: expected reach or figure8"));
    }
    let figure8 = scenario == "figure8";
    let distance: f64 = args.get("distance").unwrap_or(if figure8 { "0.1" } else { "0.3" }).parse().map_err(|_| "--distance: expected a number")?;
    let duration: f64 = args.get("duration").unwrap_or(if figure8 { "4.0" } else { "2.0" }).parse().map_err(|_| "--duration: expected a number")?;
    let rotation_deg: f64 = args.get("rotation").unwrap_or("0").parse().map_err(|_| "--rotation: expected a number [deg]")?;
    if !(duration.is_finite() && duration > 0.0 && duration <= MAX_SIM_DURATION) {
        return Err(format!("--duration {duration}: must be finite, > 0 and ≤ {MAX_SIM_DURATION} s"));
    }
    if !(distance.is_finite() && distance > 0.0) {
        return Err(format!("--distance {distance}: must be finite and > 0 (a reach along +y, or the figure-eight width) [m]"));
    }
    if !(rotation_deg.is_finite() && rotation_deg.abs() <= 180.0) {
        return Err(format!("--rotation {rotation_deg}: must be finite and within ±180 [deg]"));
    }
    if figure8 && rotation_deg != 0.0 {
        return Err("--rotation: only the reach scenario rotates".into());
    }
    let plant_kind = args.get("plant").unwrap_or("ideal");
    let seed: u64 = args.get("seed").unwrap_or("1").parse().map_err(|_| "--seed: expected a non-negative integer")?;
    let model = panda();
    let arm = match plant_kind {
        "ideal" => {
            if args.get("seed").is_some() || args.get("delay").is_some() {
                return Err("--seed and --delay apply to --plant realistic only".into());
            }
            let sim_cfg = SimConfig { robot_adds_gravity: !cfg.gravity_compensation, ..SimConfig::default() };
            SimArm::Ideal(Simulator::new(&model, sim_cfg, &Q_READY).map_err(|e| e.to_string())?)
        }
        "realistic" => {
            let mut pc = PlantConfig::realistic(seed);
            if let Some(d) = args.get("delay") {
                pc.delay_cycles = d.parse().map_err(|_| format!("--delay {d}: expected an integer number of cycles"))?;
            }
            pc.firmware_gravity = !cfg.gravity_compensation;
            let sim_cfg = SimConfig { joint_damping: 0.0, ..SimConfig::default() };
            SimArm::Realistic(Box::new(RealisticPlant::new(&model, sim_cfg, pc, &Q_READY).map_err(|e| format!("--plant realistic: {e}"))?))
        }
        other => return Err(format!("--plant {other}: expected ideal or realistic")),
    };
    let mut arm = arm;
    let mut ctrl = TaskController::new(&model, cfg).map_err(|e| e.to_string())?;
    // the target starts at the nominal tip pose of the start configuration (the controller's
    // model), which is also the true one there
    let mut fk = teleskill::dynamics::DynamicsData7::new(&model).map_err(|e| e.to_string())?;
    teleskill::dynamics::forward_kinematics(&model, &mut fk, &Q_READY).map_err(|e| e.to_string())?;
    let (p0, q0) = (fk.o_t_tip.p, quaternion_from_matrix(&fk.o_t_tip.r));
    let dir = Vector3::new(0.0, distance, 0.0);
    let (lo, hi) = (ctrl.config().safety.workspace_min, ctrl.config().safety.workspace_max);
    let extreme = if figure8 { [p0 + Vector3::new(0.5 * distance, 0.25 * distance, 0.0), p0 - Vector3::new(0.5 * distance, 0.25 * distance, 0.0)] } else { [p0 + dir, p0] };
    for goal in extreme {
        if (0..3).any(|i| goal[i] < lo[i] || goal[i] > hi[i]) {
            return Err(format!(
                "--distance {distance}: the {scenario} would reach [{:.3}, {:.3}, {:.3}] m, outside the safety workspace box [{:?}, {:?}]",
                goal.x, goal.y, goal.z, lo, hi
            ));
        }
    }
    let theta = rotation_deg.to_radians();
    let reference = |t: f64| -> Reference {
        if figure8 {
            figure_eight(t, distance, duration, 1.0)
        } else {
            let (s, ds, dds) = min_jerk(t, duration);
            Reference { p: dir * s, v: dir * ds, a: dir * dds, angle: theta * s, rate: theta * ds, angular_acc: theta * dds }
        }
    };
    let orientation = |angle: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle) * q0;
    let mut input = ControlInput::at_rest(&Q_READY, p0, q0);
    let mut acted = 0u32;
    let mut out = ControlOutput::default();
    let (mut max_e, mut max_o, mut sum_sq, mut n_err) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    let mut last_status = teleskill_control::Status::Working;
    let total = if figure8 { 1.0 + 2.0 * duration } else { duration + 0.5 };
    let steps = (total / 1e-3) as usize;
    for _ in 0..steps {
        let t = arm.time();
        let r = reference(t);
        let (q, dq, w) = arm.sensed();
        input.time = t;
        input.q = q;
        input.dq = dq;
        input.wrench_ext = w;
        input.target_position = p0 + r.p;
        input.target_orientation = orientation(r.angle);
        input.target_velocity = Vector6::new(r.v.x, r.v.y, r.v.z, 0.0, 0.0, r.rate);
        input.target_acceleration = Vector6::new(r.a.x, r.a.y, r.a.z, 0.0, 0.0, r.angular_acc);
        input.target_time = t;
        last_status = ctrl.step(&input, &mut out);
        acted |= out.safety_flags;
        arm.step(&out.tau)?;
        let r = reference(arm.time());
        let (rm, pm) = arm.tip();
        let e = (pm - (p0 + r.p)).norm();
        max_e = max_e.max(e);
        sum_sq += e * e;
        n_err += 1;
        max_o = max_o.max(quaternion_from_matrix(&rm).angle_to(&orientation(r.angle)));
    }
    println!(
        "{}",
        json!({"scenario": scenario, "distance_m": distance, "duration_s": duration, "rotation_deg": rotation_deg,
               "plant": plant_kind, "seed": if plant_kind == "realistic" { json!(seed) } else { Value::Null },
               "delay_cycles": match &arm { SimArm::Realistic(p) => json!(p.config().delay_cycles), SimArm::Ideal(_) => json!(0) },
               "max_position_error_m": max_e, "rms_position_error_m": (sum_sq / n_err.max(1) as f64).sqrt(),
               "max_orientation_error_rad": max_o,
               "max_compute_ns": out.health.max_compute_ns, "rate_limited": out.safety_counters.rate_limited,
               "status": status_name(last_status as i32),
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
