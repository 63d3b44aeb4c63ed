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
//! - `policy record --log LOG --out DIR …` — the dataset recorder fed from an LCM log (lcm-logger's
//!   or a demo's `run.lcmlog`): see [`record`].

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
        Some("record") => record(&argv[1..]),
        Some("-h") | Some("--help") | Some("help") => Err(crate::args::help(USAGE)),
        _ => Err(format!("policy needs one of: check, infer, demo, run, record\n\n{USAGE}")),
    }
}

const USAGE: &str = "usage: teleskill policy (check | infer | demo | run | record) ...

  policy check --model M.onnx --spec S.json
        load the model, validate it against the spec, print its inputs and outputs
  policy infer --model M.onnx --spec S.json --inputs IN.json [--out OUT.json]
        run the model once on raw inputs {\"name\": [floats...]}; print every output
  policy demo --out DIR [--episodes K] [--horizon N] [--rate HZ]
        record scripted demonstrations of the built-in task as a dataset (teleskill-dataset/1)
  policy run --model M.onnx --spec S.json [--duration S] [--mode ensemble|replace] [--m M]
             [--stale-periods K] [--max-step M] [--trace OUT.csv]
        the closed loop in the built-in simulator; prints a JSON summary
  policy record --log LOG --out DIR [--state-channel C] [--wrench-channel C] [--target-channel C]
             [--rate HZ] [--horizon N] [--gap S] [--from S] [--to S] [--max-episode S]
        a recorded LCM stream (robot_state_t, optional wrench_t and cartesian_target_t) as a
        dataset (teleskill-dataset/1); a pause longer than --gap starts a new episode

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

/// Largest gap between recorded states that still belongs to one episode, by default [s].
const DEFAULT_EPISODE_GAP: f64 = 0.5;

/// Rotation vector of q_b ⊗ q_a⁻¹ (w, x, y, z), the shorter way round.
fn rotation_between(qa: &[f64; 4], qb: &[f64; 4]) -> [f64; 3] {
    let (aw, ax, ay, az) = (qa[0], -qa[1], -qa[2], -qa[3]);
    let (bw, bx, by, bz) = (qb[0], qb[1], qb[2], qb[3]);
    let mut w = bw * aw - bx * ax - by * ay - bz * az;
    let mut v = [bw * ax + bx * aw + by * az - bz * ay, bw * ay - bx * az + by * aw + bz * ax, bw * az + bx * ay - by * ax + bz * aw];
    if w < 0.0 {
        w = -w;
        v = [-v[0], -v[1], -v[2]];
    }
    let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let k = if s > 1e-12 { 2.0 * s.atan2(w) / s } else { 2.0 };
    [v[0] * k, v[1] * k, v[2] * k]
}

/// `policy record`: the synchronised dataset (thesis Ch. 8, `teleskill-dataset/1`) from a recorded
/// LCM stream. Every `robot_state_t` on the state channel is one candidate sample (pose from
/// `o_t_ee`, joint state, the external wrench `o_f_ext_hat_k` or, when a wrench channel is given,
/// the newest `wrench_t.filtered` logged at or before the state); the twist is the backward difference of consecutive states'
/// poses; the commanded pose is the newest `cartesian_target_t` on the target channel (the
/// measured pose when none is given or none has arrived yet). The recorder keeps one row per
/// period of `--rate` and labels each with the next N commanded poses. Time is the state's `utime`
/// relative to the episode's first state; a pause longer than `--gap` s (a stopped recording)
/// ends the episode and starts the next. Images are not part of an LCM stream: the image columns
/// stay empty.
fn record(argv: &[String]) -> Result<(), String> {
    use teleskill_lcm::{CartesianTarget, LcmMessage, Log, RobotState, Wrench};
    use teleskill_policy::recorder::{Recorder, Sample};
    let args = Args::parse(
        argv,
        &["log", "out", "state-channel", "wrench-channel", "target-channel", "rate", "horizon", "gap", "from", "to", "max-episode"],
    )?;
    let path = args.require("log")?;
    let out = args.require("out")?;
    let state_ch = args.get("state-channel").unwrap_or("TELESKILL_ROBOT_STATE");
    let wrench_ch = args.get("wrench-channel");
    let target_ch = args.get("target-channel");
    let rate: f64 = parse_num(&args, "rate", 20.0)?;
    let horizon: usize = parse_num(&args, "horizon", 10)?;
    let gap: f64 = parse_num(&args, "gap", DEFAULT_EPISODE_GAP)?;
    let from: f64 = parse_num(&args, "from", f64::NEG_INFINITY)?;
    let to: f64 = parse_num(&args, "to", f64::INFINITY)?;
    let max_episode: f64 = parse_num(&args, "max-episode", 3600.0)?;
    if !(gap.is_finite() && gap > 0.0) {
        return Err(format!("--gap must be finite and > 0, got {gap}"));
    }
    if from.is_nan() || to.is_nan() || from > to {
        return Err(format!("--from {from} / --to {to}: need from ≤ to"));
    }
    if !std::path::Path::new(path).is_file() {
        return Err(format!("{path}: no such log file"));
    }
    let mut log = Log::open_read(path).map_err(|e| e.to_string())?;
    let mut rec = Recorder::new(out, rate, horizon, max_episode).map_err(|e| e.to_string())?;
    let mut first_utime: Option<i64> = None;
    let mut episode_t0 = 0.0;
    let mut last: Option<(f64, [f64; 3], [f64; 4])> = None;
    let mut wrench: Option<[f64; 6]> = None;
    let mut target: Option<[f64; 7]> = None;
    let (mut states, mut rows, mut episodes, mut non_monotonic) = (0u64, 0u64, Vec::new(), 0u64);
    let mut channels = std::collections::BTreeSet::new();
    let mut recording = false;
    // a state is taken once every event stamped at or before it has been read (the wrench and
    // target of the same instant are logged after it), so it is held until a later event comes
    let mut pending: Option<(i64, RobotState)> = None;
    loop {
        let next = log.read_next();
        let flush = match (&pending, &next) {
            (Some((ts, _)), Some(e)) => e.timestamp > *ts || e.channel == state_ch,
            (Some(_), None) => true,
            _ => false,
        };
        if flush {
            let (_, s) = pending.take().unwrap_or_else(|| unreachable!());
            'state: {
                let t_abs = (s.utime - *first_utime.get_or_insert(s.utime)) as f64 * 1e-6;
                if t_abs < from || t_abs > to {
                    break 'state;
                }
                states += 1;
                if let Some((lt, _, _)) = last {
                    if t_abs <= lt {
                        non_monotonic += 1;
                        break 'state;
                    }
                    if t_abs - lt > gap && recording {
                        episodes.push(rec.stop().map_err(|e| e.to_string())?);
                        recording = false;
                        last = None;
                    }
                }
                if !recording {
                    episode_t0 = t_abs;
                    rec.start(0.0).map_err(|e| e.to_string())?;
                    recording = true;
                }
                let (p, q) = teleskill_lcm::convert::robot_state_pose(&s);
                let mut obs = teleskill_policy::Observation {
                    time: t_abs - episode_t0,
                    position: p,
                    orientation: q,
                    wrench: wrench.unwrap_or(s.o_f_ext_hat_k),
                    q: s.q,
                    dq: s.dq,
                    ..Default::default()
                };
                if let Some((lt, lp, lq)) = last {
                    let dt = t_abs - lt;
                    let w = rotation_between(&lq, &q);
                    for k in 0..3 {
                        obs.twist[k] = (p[k] - lp[k]) / dt;
                        obs.twist[3 + k] = w[k] / dt;
                    }
                }
                last = Some((t_abs, p, q));
                let command = target.unwrap_or([p[0], p[1], p[2], q[0], q[1], q[2], q[3]]);
                if rec.push(&Sample { observation: obs, command, frame: None }) {
                    rows += 1;
                }
            }
        }
        let Some(e) = next else { break };
        if wrench_ch == Some(e.channel.as_str()) {
            let w = Wrench::decode(&e.data).map_err(|err| format!("{path}: {} event {}: {err}", e.channel, e.event_number))?;
            wrench = Some(w.filtered);
            continue;
        }
        if target_ch == Some(e.channel.as_str()) {
            let c = CartesianTarget::decode(&e.data).map_err(|err| format!("{path}: {} event {}: {err}", e.channel, e.event_number))?;
            let mut t = [0.0; 7];
            t[..3].copy_from_slice(&c.position);
            t[3..].copy_from_slice(&c.orientation);
            target = Some(t);
            continue;
        }
        if e.channel != state_ch {
            channels.insert(e.channel);
            continue;
        }
        pending = Some((e.timestamp, RobotState::decode(&e.data).map_err(|err| format!("{path}: {} event {}: {err}", e.channel, e.event_number))?));
    }
    if recording {
        episodes.push(rec.stop().map_err(|e| e.to_string())?);
    }
    if states == 0 {
        let seen: Vec<_> = channels.into_iter().collect();
        return Err(format!("{path}: no robot_state_t on channel {state_ch} in the window (channels seen: {})", seen.join(", ")));
    }
    println!("{}", json!({"episodes": episodes.len(), "rows": rows, "states": states, "non_monotonic": non_monotonic, "rate_hz": rate, "horizon": horizon}));
    Ok(())
}
