//! `teleskill policy …`: learned policies (thesis Ch. 8) in the built-in simulator.
//!
//! - `policy check --model M.onnx --spec S.json` — load, validate, print the inputs/outputs;
//! - `policy infer --model M.onnx --spec S.json --inputs IN.json [--out OUT.json]` — run the
//!   model once on raw (already normalised) inputs `{"name": [floats…]}`; prints every output
//!   `{"name": {"shape": […], "data": […]}}`;
//! - `policy demo --out DIR [--episodes K] [--horizon N] [--rate HZ]` — scripted, teleoperator-
//!   like demonstrations of the built-in task, recorded as a dataset (`teleskill-dataset/1`,
//!   see the recorder's layout) with 64×64 simulated camera frames;
//! - `policy run --model M.onnx --spec S.json [--duration S] [--mode ensemble|replace]
//!   [--m M] [--stale-periods K] [--max-step M] [--trace OUT.csv]` — the closed loop: the
//!   policy thread at the spec's rate, the N-step buffer, bounds and watchdog, the target
//!   bridge, the impedance controller and its safety layer, the simulator; prints a JSON
//!   summary (counters, timing) and optionally the tip trace (100 Hz).

use crate::args::Args;
use serde_json::{json, Value};
use teleskill_policy::simloop::{record_demonstrations, run_policy, sim_camera, DemoConfig, RunConfig};
use teleskill_policy::spec::Modality;
use teleskill_policy::{BufferMode, OnnxPolicy, PolicySpec};

pub fn run(argv: &[String]) -> Result<(), String> {
    match argv.first().map(String::as_str) {
        Some("check") => check(&argv[1..]),
        Some("infer") => infer(&argv[1..]),
        Some("demo") => demo(&argv[1..]),
        Some("run") => run_loop(&argv[1..]),
        Some("-h") | Some("--help") | Some("help") => Err(crate::args::help(USAGE)),
        _ => Err(format!("policy needs one of: check, infer, demo, run\n\n{USAGE}")),
    }
}

const USAGE: &str = "usage: teleskill policy (check | infer | demo | run) ...

  policy check --model M.onnx --spec S.json
        load the model, validate it against the spec, print its inputs and outputs
  policy infer --model M.onnx --spec S.json --inputs IN.json [--out OUT.json]
        run the model once on raw inputs {\"name\": [floats...]}; print every output
  policy demo --out DIR [--episodes K] [--horizon N] [--rate HZ]
        record scripted demonstrations of the built-in task as a dataset (teleskill-dataset/1)
  policy run --model M.onnx --spec S.json [--duration S] [--mode ensemble|replace] [--m M]
             [--stale-periods K] [--max-step M] [--trace OUT.csv]
        the closed loop in the built-in simulator; prints a JSON summary

Every subcommand answers --help with its options.";

fn load(args: &Args) -> Result<OnnxPolicy, String> {
    let spec = PolicySpec::from_path(args.require("spec")?).map_err(|e| e.to_string())?;
    OnnxPolicy::load(args.require("model")?, spec).map_err(|e| e.to_string())
}

fn check(argv: &[String]) -> Result<(), String> {
    let args = Args::parse(argv, &["model", "spec"])?;
    let p = load(&args)?;
    let s = p.spec();
    let out = json!({
        "inputs": s.inputs.iter().map(|i| json!({"name": i.name, "shape": i.shape})).collect::<Vec<_>>(),
        "outputs": p.output_names(),
        "action": {"output": s.action.output, "steps": s.action.steps, "rate_hz": s.rate_hz},
    });
    println!("{out}");
    Ok(())
}

fn infer(argv: &[String]) -> Result<(), String> {
    let args = Args::parse(argv, &["model", "spec", "inputs", "out"])?;
    let p = load(&args)?;
    let path = args.require("inputs")?;
    let meta = std::fs::metadata(path).map_err(|e| format!("{path}: {e}"))?;
    if meta.len() > 256 << 20 {
        return Err(format!("{path}: {} bytes is too large", meta.len()));
    }
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?).map_err(|e| format!("{path}: {e}"))?;
    let obj = v.as_object().ok_or("inputs: expected an object {name: [numbers]}")?;
    for k in obj.keys() {
        if !p.spec().inputs.iter().any(|i| &i.name == k) {
            return Err(format!("inputs: unknown input '{k}'"));
        }
    }
    let mut data = Vec::new();
    for inp in &p.spec().inputs {
        let arr = obj.get(&inp.name).and_then(Value::as_array).ok_or_else(|| format!("inputs: '{}' missing or not an array", inp.name))?;
        let vals: Option<Vec<f32>> = arr.iter().map(|x| x.as_f64().map(|f| f as f32)).collect();
        data.push(vals.ok_or_else(|| format!("inputs: '{}' must hold numbers only", inp.name))?);
    }
    let refs: Vec<&[f32]> = data.iter().map(|d| d.as_slice()).collect();
    let outs = p.run_raw(&refs).map_err(|e| e.to_string())?;
    let mut res = serde_json::Map::new();
    for (name, (shape, d)) in p.output_names().iter().zip(outs) {
        let vals: Vec<Value> = d.iter().map(|x| if x.is_finite() { json!(x) } else { Value::Null }).collect();
        res.insert(name.clone(), json!({"shape": shape, "data": vals}));
    }
    let text = Value::Object(res).to_string();
    match args.get("out") {
        Some(o) => std::fs::write(o, text).map_err(|e| format!("{o}: {e}")),
        None => {
            println!("{text}");
            Ok(())
        }
    }
}

fn parse_num<T: std::str::FromStr>(args: &Args, name: &str, default: T) -> Result<T, String> {
    match args.get(name) {
        None => Ok(default),
        Some(s) => s.parse().map_err(|_| format!("--{name}: cannot parse '{s}'")),
    }
}

fn demo(argv: &[String]) -> Result<(), String> {
    let args = Args::parse(argv, &["out", "episodes", "horizon", "rate"])?;
    let mut cfg = DemoConfig::default();
    cfg.episodes = parse_num(&args, "episodes", cfg.episodes)?;
    cfg.horizon = parse_num(&args, "horizon", cfg.horizon)?;
    cfg.rate_hz = parse_num(&args, "rate", cfg.rate_hz)?;
    if cfg.episodes == 0 || cfg.episodes > 1000 {
        return Err(format!("--episodes must be 1..1000, got {}", cfg.episodes));
    }
    let dirs = record_demonstrations(std::path::Path::new(args.require("out")?), &cfg).map_err(|e| e.to_string())?;
    println!("{}", json!({"episodes": dirs.len(), "rate_hz": cfg.rate_hz, "horizon": cfg.horizon}));
    Ok(())
}

fn run_loop(argv: &[String]) -> Result<(), String> {
    let args = Args::parse(argv, &["model", "spec", "duration", "mode", "m", "stale-periods", "max-step", "trace"])?;
    let mut policy = load(&args)?;
    let spec = policy.spec().clone();
    if let Some(img) = spec.inputs.iter().find(|i| i.modality == Modality::Image) {
        if img.shape[1] != 1 {
            return Err(format!("input {}: the simulated camera is single-channel, the spec asks for {}", img.name, img.shape[1]));
        }
        policy.set_image_source(sim_camera(img.shape[3], img.shape[2]));
    }
    let duration: f64 = parse_num(&args, "duration", 6.0)?;
    if !(duration.is_finite() && duration > 0.0 && duration <= 600.0) {
        return Err(format!("--duration must be in (0, 600] s, got {duration}"));
    }
    let mut cfg = RunConfig::new(spec.period(), spec.action.steps, duration);
    let m: f64 = parse_num(&args, "m", 0.01)?;
    cfg.executor.mode = match args.get("mode").unwrap_or("ensemble") {
        "ensemble" => BufferMode::TemporalEnsemble { m },
        "replace" => BufferMode::Replace,
        other => return Err(format!("--mode must be ensemble or replace, got '{other}'")),
    };
    cfg.executor.stale_periods = parse_num(&args, "stale-periods", cfg.executor.stale_periods)?;
    cfg.executor.max_step = parse_num(&args, "max-step", cfg.executor.max_step)?;
    let r = run_policy(Box::new(policy), &cfg, &|| 0).map_err(|e| e.to_string())?;
    if let Some(path) = args.get("trace") {
        let mut s = String::from("t,px,py,pz,gx,gy,gz,status,safety_flags\n");
        for row in &r.trace {
            s.push_str(&format!(
                "{:.3},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{},{}\n",
                row.time, row.position[0], row.position[1], row.position[2], row.goal[0], row.goal[1], row.goal[2], row.status as i32, row.safety_flags
            ));
        }
        std::fs::write(path, s).map_err(|e| format!("{path}: {e}"))?;
    }
    let e = &r.executor;
    let out = json!({
        "accepted": e.accepted, "rejected_non_finite": e.rejected_non_finite, "rejected_workspace": e.rejected_workspace,
        "rejected_step": e.rejected_step, "holds": e.holds, "hold_ticks": e.hold_ticks, "goal_clamped": e.goal_clamped,
        "rate_limited": r.safety.rate_limited, "saturated": r.safety.saturated, "non_finite": r.safety.non_finite,
        "answered": r.answered, "published": r.published, "policy_errors": r.policy_errors,
        "last_policy_error": r.last_policy_error, "timeouts": r.timeouts,
        "inference_mean_s": r.inference_mean, "inference_max_s": r.inference_max,
        "executor_mean_s": r.executor_mean, "executor_max_s": r.executor_max,
        "final_status": r.trace.last().map(|t| t.status as i32),
    });
    println!("{out}");
    Ok(())
}
