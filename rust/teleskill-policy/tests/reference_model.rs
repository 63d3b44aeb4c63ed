//! The Chapter 8 reference model (toy size: conv encoder for a 64×64 image, MLP encoders for
//! force and pose, product-of-experts fusion, next-step and N-step decoders) is built by the
//! pip `onnx` package (tests/python/policy_models.py) and run by pip `onnxruntime`; teleskill's
//! tract inference must equal onnxruntime's outputs to 1e-5. The same model, with edited
//! specs, checks that every name/shape mismatch is refused at load time.

use serde_json::Value;
use std::path::{Path, PathBuf};
use teleskill_policy::model::OnnxPolicy;
use teleskill_policy::{ActionChunk, Observation, PolicyError, PolicySpec};

fn reference_dir(tag: &str) -> Option<PathBuf> {
    let dir = std::env::temp_dir().join(format!("teleskill-policy-ref-{}-{tag}", std::process::id()));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/policy_models.py");
    let status = std::process::Command::new("python3").arg(&script).arg("reference").arg(&dir).status();
    match status {
        Ok(s) if s.success() => Some(dir),
        other => {
            let msg = format!("building the reference model needs python3 with pip onnx + onnxruntime (tests/requirements.txt): {other:?}");
            if std::env::var("CI").is_ok() {
                panic!("{msg}");
            }
            eprintln!("NOT RUN (outside CI): {msg}");
            None
        }
    }
}

fn spec_json(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("spec.json")).unwrap()).unwrap()
}

fn load(dir: &Path, spec: &Value) -> Result<OnnxPolicy, PolicyError> {
    let spec = PolicySpec::from_json(&spec.to_string()).map_err(|e| PolicyError::Spec(e.0))?;
    OnnxPolicy::load(dir.join("model.onnx"), spec)
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect()
}

#[test]
fn reference_model_matches_onnxruntime_and_mismatches_are_refused() {
    let Some(dir) = reference_dir("match") else { return };
    let spec = spec_json(&dir);
    let policy = load(&dir, &spec).unwrap();
    let cases: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("cases.json")).unwrap()).unwrap();
    let mut worst = 0.0f32;
    for case in cases.as_array().unwrap() {
        let inputs: Vec<Vec<f32>> = ["image", "force", "pose"].iter().map(|k| floats(&case["inputs"][k])).collect();
        let refs: Vec<&[f32]> = inputs.iter().map(|v| v.as_slice()).collect();
        let outs = policy.run_raw(&refs).unwrap();
        for (name, (shape, data)) in policy.output_names().iter().zip(&outs) {
            let want = &case["outputs"][name.as_str()];
            let want_shape: Vec<usize> = want["shape"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as usize).collect();
            assert_eq!(shape, &want_shape, "{name}");
            let want_data = floats(&want["data"]);
            assert_eq!(data.len(), want_data.len());
            for (a, b) in data.iter().zip(&want_data) {
                worst = worst.max((a - b).abs());
            }
        }
    }
    println!("largest |tract − onnxruntime| = {worst:e}");
    assert!(worst <= 1e-5, "tract differs from onnxruntime by {worst}");
    // outputs are not trivially zero (so the comparison means something)
    let some = floats(&cases[0]["outputs"]["n_step"]["data"]);
    assert!(some.iter().map(|v| v.abs()).fold(0.0, f32::max) > 0.1);

    // wrong sizes at run time
    assert!(matches!(policy.run_raw(&[&[0.0; 3]]), Err(PolicyError::Input(_))));

    // every mismatch is refused, naming the tensor
    type Edit = Box<dyn Fn(&mut Value)>;
    let edits: Vec<(&str, Edit)> = vec![
        ("model inputs", Box::new(|s| s["inputs"][0]["name"] = "camera".into())),
        ("model inputs", Box::new(|s| s["inputs"].as_array_mut().unwrap().swap(1, 2))),
        ("model inputs", Box::new(|s| {
            s["inputs"].as_array_mut().unwrap().pop();
        })),
        ("input image", Box::new(|s| s["inputs"][0]["shape"] = serde_json::json!([1, 1, 32, 32]))),
        ("input image", Box::new(|s| s["inputs"][0]["shape"] = serde_json::json!([1, 3, 64, 64]))),
        ("model outputs", Box::new(|s| s["action"]["output"] = "actions".into())),
        ("model outputs", Box::new(|s| s["outputs"] = serde_json::json!([]))),
        ("model outputs", Box::new(|s| s["outputs"].as_array_mut().unwrap().push(serde_json::json!({"name": "extra", "shape": [1, 2]})))),
        ("output n_step", Box::new(|s| {
            s["action"]["steps"] = 5.into();
            s["action"]["shape"] = serde_json::json!([1, 5, 6]);
        })),
        ("output next_step", Box::new(|s| s["outputs"][0]["shape"] = serde_json::json!([1, 7]))),
    ];
    for (needle, edit) in edits {
        let mut s = spec.clone();
        edit(&mut s);
        match load(&dir, &s) {
            Err(PolicyError::Mismatch(m)) | Err(PolicyError::Spec(m)) => assert!(m.contains(needle), "'{needle}' not in '{m}'"),
            Err(e) => panic!("{needle}: unexpected error {e}"),
            Ok(_) => panic!("{needle}: mismatching spec was accepted"),
        }
    }
    // garbage and truncated model files
    let spec_v = PolicySpec::from_json(&spec.to_string()).unwrap();
    assert!(matches!(OnnxPolicy::from_bytes(b"not an onnx model", spec_v.clone()), Err(PolicyError::Model(_))));
    let bytes = std::fs::read(dir.join("model.onnx")).unwrap();
    assert!(OnnxPolicy::from_bytes(&bytes[..bytes.len() / 2], spec_v.clone()).is_err());
    assert!(matches!(OnnxPolicy::load(dir.join("missing.onnx"), spec_v), Err(PolicyError::Model(_))));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inference_normalises_inputs_and_turns_deltas_into_absolute_waypoints() {
    let Some(dir) = reference_dir("norm") else { return };
    let mut spec = spec_json(&dir);
    // normalisation statistics: per element for vectors, per channel for the image
    spec["inputs"][0]["mean"] = serde_json::json!([0.4]);
    spec["inputs"][0]["std"] = serde_json::json!([0.2]);
    spec["inputs"][1]["mean"] = serde_json::json!([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]);
    spec["inputs"][1]["std"] = serde_json::json!([2.0]);
    spec["inputs"][2]["mean"] = serde_json::json!([0.3, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0]);
    spec["inputs"][2]["std"] = serde_json::json!([0.1, 0.1, 0.1, 0.5, 0.5, 0.5, 0.5]);
    spec["action"]["mean"] = serde_json::json!([0.001, -0.002, 0.003, 0.0, 0.0, 0.0]);
    spec["action"]["std"] = serde_json::json!([0.01, 0.02, 0.03, 0.01, 0.01, 0.01]);
    let mut policy = load(&dir, &spec).unwrap();
    let image: Vec<f32> = (0..64 * 64).map(|i| ((i * 37) % 101) as f32 / 100.0).collect();
    let img = image.clone();
    policy.set_image_source(Box::new(move |_, out: &mut [f32]| {
        out.copy_from_slice(&img);
        true
    }));
    let (h, s) = (0.5f64.sqrt(), 0.5f64.sqrt());
    let obs = Observation {
        time: 2.0,
        position: [0.35, -0.05, 0.45],
        orientation: [0.0, h, s, 0.0],
        wrench: [1.5, 2.5, -3.0, 0.1, 0.0, 0.2],
        ..Default::default()
    };
    let mut chunk = ActionChunk::default();
    policy.infer(&obs, &mut chunk).unwrap();
    // the same by hand: normalise, run raw, de-normalise, compose
    let img_n: Vec<f32> = image.iter().map(|v| (v - 0.4) / 0.2).collect();
    let fm = [1.0, 2.0, 3.0, 0.1, 0.2, 0.3];
    let force_n: Vec<f32> = (0..6).map(|i| ((obs.wrench[i] as f32) - fm[i]) / 2.0).collect();
    let pm = [0.3, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0];
    let ps = [0.1, 0.1, 0.1, 0.5, 0.5, 0.5, 0.5];
    let pose = [obs.position[0], obs.position[1], obs.position[2], obs.orientation[0], obs.orientation[1], obs.orientation[2], obs.orientation[3]];
    let pose_n: Vec<f32> = (0..7).map(|i| (pose[i] as f32 - pm[i]) / ps[i]).collect();
    let outs = policy.run_raw(&[&img_n, &force_n, &pose_n]).unwrap();
    let ix = policy.output_names().iter().position(|n| n == "n_step").unwrap();
    let raw = &outs[ix].1;
    let am = [0.001, -0.002, 0.003, 0.0, 0.0, 0.0];
    let asd = [0.01, 0.02, 0.03, 0.01, 0.01, 0.01];
    assert_eq!(chunk.len, 10);
    assert_eq!(chunk.observation_time, 2.0);
    assert!((chunk.period - 0.05).abs() < 1e-12);
    let q_obs = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.0, h, s, 0.0));
    for i in 0..10 {
        let a: Vec<f64> = (0..6).map(|j| (raw[i * 6 + j] * asd[j] as f32 + am[j] as f32) as f64).collect();
        for k in 0..3 {
            assert!((chunk.waypoints[i].position[k] - (obs.position[k] + a[k])).abs() < 1e-6);
        }
        // rotation vector ω composes on the left: R_i = exp(ω)·R_obs (base frame)
        let rot = nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(a[3], a[4], a[5])) * q_obs;
        let w = chunk.waypoints[i].orientation;
        let got = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w[0], w[1], w[2], w[3]));
        assert!(got.angle_to(&rot) < 1e-6, "waypoint {i}: {}", got.angle_to(&rot));
    }
    // a non-finite observation is refused before inference
    let bad = Observation { wrench: [f64::NAN; 6], ..obs };
    assert!(matches!(policy.infer(&bad, &mut chunk), Err(PolicyError::Input(_))));
    let _ = std::fs::remove_dir_all(&dir);
}
