//! `teleskill dynamics`, `teleskill bench dynamics` and the default main job.

use crate::args::{time_per_call, Args};
use nalgebra::{Dim, Dyn, Matrix, RawStorage};
use serde_json::{json, Value};
use std::hint::black_box;
use teleskill::dynamics::{self, DynamicsData, DynamicsData7};
use teleskill::panda;
use teleskill::urdf::{load_chain_file_with_warnings, ChainOptions};
use teleskill::RobotModel;

const USAGE: &str = "usage: teleskill dynamics (--urdf FILE --tip FRAME [--lock JOINT=VALUE]... | --builtin panda)
                          --cases CASES.json --out OUT.json

Evaluates the dynamics of a model at every case and writes one JSON report.
  --urdf FILE          URDF robot description (the chain from its root to --tip is used)
  --tip FRAME          tip link or frame name of the chain
  --lock JOINT=VALUE   lock a joint at VALUE [rad or m] (repeatable)
  --builtin panda      the built-in Franka Panda instead of a URDF
  --cases CASES.json   [{\"q\": [nq], \"dq\": [nq]}, ...]; dq defaults to zeros; other keys are errors
  --out OUT.json       {\"model\", \"tip\", \"nq\", \"cases\": [{...}]} with, per case, the C ABI's tsk_quantity
                       names: mass_matrix, gravity_torque, coriolis_torque, jacobian_base, jacobian_ee,
                       jdot_qdot, task_inertia, jbar, nullspace_t, task_coriolis, task_gravity, o_t_tip
                       (matrices as row-major nested lists), plus damped, damping,
                       min_eigenvalue_estimate, sigma_min_jacobian, manipulability, condition_task_inverse";

/// Row-major nested list of any nalgebra matrix.
fn rows<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(m: &Matrix<f64, R, C, S>) -> Value {
    Value::Array((0..m.nrows()).map(|r| Value::Array((0..m.ncols()).map(|c| json!(m[(r, c)])).collect())).collect())
}

fn vector<R: Dim, S: RawStorage<f64, R>>(v: &Matrix<f64, R, nalgebra::U1, S>) -> Value {
    Value::Array(v.iter().map(|x| json!(x)).collect())
}

fn load_model(args: &Args) -> Result<RobotModel, String> {
    match (args.get("builtin"), args.get("urdf")) {
        (Some("panda"), None) => Ok(panda::panda()),
        (Some(other), None) => Err(format!("unknown built-in model '{other}' (available: panda)")),
        (None, Some(path)) => {
            let tip = args.require("tip")?.to_string();
            let mut locks = Vec::new();
            for spec in args.all("lock") {
                let (name, value) = spec.split_once('=').ok_or_else(|| format!("--lock '{spec}': expected JOINT=VALUE"))?;
                let value: f64 = value.trim().parse().map_err(|_| format!("--lock '{spec}': value is not a number"))?;
                locks.push((name.trim().to_string(), value));
            }
            let (model, warnings) = load_chain_file_with_warnings(std::path::Path::new(path), &ChainOptions { tip, locks, gravity: None })
                .map_err(|e| e.to_string())?;
            for w in warnings {
                eprintln!("teleskill: warning: {w}");
            }
            Ok(model)
        }
        (Some(_), Some(_)) => Err("give either --urdf or --builtin, not both".into()),
        (None, None) => Err("one of --urdf FILE or --builtin panda is required".into()),
    }
}

/// One case: (q, q̇).
type Case = (Vec<f64>, Vec<f64>);

/// Keys a case object may hold; any other key is an error (a typo such as "qd" must not
/// silently mean zero velocity).
const CASE_KEYS: &[&str] = &["q", "dq"];

/// Rejects keys of a JSON object outside `accepted`, naming the key and the accepted ones.
pub fn reject_unknown_keys(obj: &serde_json::Map<String, Value>, accepted: &[&str], what: &str) -> Result<(), String> {
    match obj.keys().find(|k| !accepted.contains(&k.as_str())) {
        Some(k) => Err(format!("{what}: unknown key \"{k}\" (accepted: {})", accepted.join(", "))),
        None => Ok(()),
    }
}

/// At most this many cases per file (each case's report is a few kB of JSON).
pub const MAX_CASES: usize = 1_000_000;

fn read_cases(path: &str, nq: usize) -> Result<Vec<Case>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    let value: Value = serde_json::from_str(&text).map_err(|e| format!("{path}: not valid JSON: {e}"))?;
    let list = value.as_array().ok_or_else(|| format!("{path}: expected a JSON array of cases"))?;
    if list.len() > MAX_CASES {
        return Err(format!("{path}: {} cases, at most {MAX_CASES} per file", list.len()));
    }
    let number_list = |case: &Value, key: &str, i: usize| -> Result<Vec<f64>, String> {
        let arr = match case.get(key) {
            None if key == "dq" => return Ok(vec![0.0; nq]),
            None => return Err(format!("{path}: case {i} has no \"{key}\"")),
            Some(v) => v.as_array().ok_or_else(|| format!("{path}: case {i} \"{key}\" is not an array"))?,
        };
        let out: Result<Vec<f64>, String> = arr
            .iter()
            .map(|x| x.as_f64().ok_or_else(|| format!("{path}: case {i} \"{key}\" has a non-numeric entry")))
            .collect();
        let out = out?;
        if out.len() != nq {
            return Err(format!("{path}: case {i} \"{key}\" has {} entries, the model has {nq} coordinates", out.len()));
        }
        Ok(out)
    };
    list.iter()
        .enumerate()
        .map(|(i, case)| {
            let obj = case.as_object().ok_or_else(|| format!("{path}: case {i} is not an object"))?;
            reject_unknown_keys(obj, CASE_KEYS, &format!("{path}: case {i}"))?;
            Ok((number_list(case, "q", i)?, number_list(case, "dq", i)?))
        })
        .collect()
}

/// `teleskill dynamics …`: evaluates every case and writes the JSON report.
pub fn run(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["urdf", "tip", "lock", "builtin", "cases", "out"], USAGE)?;
    let model = load_model(&args)?;
    let cases = read_cases(args.require("cases")?, model.nq())?;
    let out_path = args.require("out")?;
    let mut data = DynamicsData::<Dyn>::new(&model).map_err(|e| e.to_string())?;
    let mut jee = data.new_jacobian_end_effector();
    let mut results = Vec::with_capacity(cases.len());
    for (i, (q, dq)) in cases.iter().enumerate() {
        dynamics::pipeline(&model, &mut data, q, dq).map_err(|e| format!("case {i}: {e}"))?;
        data.jacobian_end_effector(&mut jee);
        let metrics = dynamics::singularity_metrics(&data);
        // keys are the C ABI's tsk_quantity names in lower case (TSK_MASS_MATRIX → "mass_matrix"),
        // the same names Python's Dynamics uses
        results.push(json!({
            "mass_matrix": rows(&data.mass_matrix),
            "gravity_torque": vector(&data.gravity_torque),
            "coriolis_torque": vector(&data.coriolis_torque),
            "jacobian_base": rows(&data.jacobian.matrix),
            "jacobian_ee": rows(&jee.matrix),
            "jdot_qdot": vector(&data.jdot_qdot),
            "task_inertia": rows(&data.task_inertia),
            "jbar": rows(&data.jbar),
            "nullspace_t": rows(&data.nullspace_t),
            "task_coriolis": vector(&data.task_coriolis),
            "task_gravity": vector(&data.task_gravity),
            "o_t_tip": rows(&data.o_t_tip.to_homogeneous()),
            "damped": data.conditioning.damped,
            "damping": data.conditioning.damping,
            "min_eigenvalue_estimate": data.conditioning.min_eigenvalue_estimate,
            "sigma_min_jacobian": metrics.sigma_min_jacobian,
            "manipulability": metrics.manipulability,
            "condition_task_inverse": if metrics.condition_task_inverse.is_finite() { json!(metrics.condition_task_inverse) } else { Value::Null },
        }));
    }
    let report = json!({ "model": model.name, "tip": model.tip_frame().name, "nq": model.nq(), "cases": results });
    let text = serde_json::to_string(&report).map_err(|e| e.to_string())?;
    std::fs::write(out_path, text).map_err(|e| format!("cannot write {out_path}: {e}"))?;
    Ok(())
}

/// `teleskill bench dynamics`: median ns per call on the built-in Panda (7-DoF fast path).
pub fn bench() -> Result<(), String> {
    let model = panda::panda();
    let mut data = DynamicsData7::new(&model).map_err(|e| e.to_string())?;
    let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.6, 0.7];
    let dq = [0.2, -0.3, 0.1, 0.4, -0.2, 0.5, -0.1];
    let (rounds, batch) = (200, 2000);
    let mass = time_per_call(|| { dynamics::mass_matrix(&model, &mut data, black_box(&q)).unwrap(); black_box(&data.mass_matrix); }, rounds, batch);
    let nle = time_per_call(|| { dynamics::nonlinear_effects(&model, &mut data, black_box(&q), black_box(&dq)).unwrap(); black_box(&data.tau); }, rounds, batch);
    let jac = time_per_call(|| { dynamics::jacobian(&model, &mut data, black_box(&q)).unwrap(); black_box(&data.jacobian); }, rounds, batch);
    let pipe = time_per_call(|| { dynamics::pipeline(&model, &mut data, black_box(&q), black_box(&dq)).unwrap(); black_box(&data.nullspace_t); }, rounds, batch);
    let report = json!({
        "mass_matrix": mass,
        "nonlinear_effects": nle,
        "jacobian": jac,
        "pipeline": pipe,
        "unit": "ns",
        "model": "panda (built-in, 7-DoF fixed-size path)",
    });
    println!("{report}");
    Ok(())
}
