//! The policy spec: a small JSON file that says what a learned policy's ONNX model takes and
//! returns, so a model is checked against it once, at load time, instead of misbehaving on the
//! robot.
//!
//! ```json
//! {
//!   "format": "teleskill-policy-spec/1",
//!   "rate_hz": 20.0,
//!   "inputs": [
//!     {"name": "image", "modality": "image", "shape": [1, 1, 64, 64], "mean": [0.5], "std": [0.25]},
//!     {"name": "force", "modality": "wrench", "shape": [1, 6], "mean": [0, 0, 0, 0, 0, 0], "std": [1, 1, 1, 1, 1, 1]},
//!     {"name": "pose",  "modality": "pose",   "shape": [1, 7], "mean": [...7], "std": [...7]}
//!   ],
//!   "action": {"output": "n_step", "representation": "delta", "steps": 10,
//!              "shape": [1, 10, 6], "mean": [...6], "std": [...6]},
//!   "outputs": [{"name": "next_step", "shape": [1, 6]}]
//! }
//! ```
//!
//! - `inputs` are the model's inputs in order; each names its `modality` (what the runtime
//!   feeds it, see [`Modality`]) and its shape (batch 1 first). The runtime normalises what
//!   it feeds: x̂ = (x − mean) / std, with `mean`/`std` either one value per element of the
//!   feature (vectors), one per channel (images), or a single value for all.
//! - `action` names the output that carries the action chunk: `steps` = N waypoints (1 =
//!   single-step), one per policy period, each of `dim` numbers: absolute → position [m] +
//!   quaternion (w, x, y, z) (dim 7), delta → Δposition [m] + rotation vector [rad] (dim 6),
//!   both in the base frame and both relative to the pose observed when the model ran
//!   (waypoint i = p_obs + Δp_i, R_i = exp(ω_i)·R_obs). Its shape is `[1, steps, dim]`
//!   (or `[1, dim]` when `steps` is 1). The model's output is de-normalised: a = â·std + mean.
//! - `outputs` optionally lists the model's other outputs (e.g. the next-step head), checked
//!   by name and shape but not used for control.
//!
//! Unknown keys anywhere are errors (a misspelt `"std"` must not silently become "no
//! normalisation"); sizes are bounded before anything is allocated from them.

use serde::Deserialize;

/// Format tag every spec carries.
pub const SPEC_FORMAT: &str = "teleskill-policy-spec/1";
/// Most waypoints an action chunk may carry.
pub const MAX_STEPS: usize = 64;
/// Largest number of elements one input may have (a 4×512×512 image).
pub const MAX_INPUT_ELEMENTS: usize = 4 * 512 * 512;
/// Most inputs or extra outputs a spec may list.
pub const MAX_TENSORS: usize = 16;

/// What the runtime feeds an input with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Modality {
    /// Camera (RGB, ultrasound, …) frame `[1, C, H, W]`, pixels in [0, 1] before normalisation.
    Image,
    /// Filtered wrench at the tip, base axes [N, N·m] (6).
    Wrench,
    /// Tip pose: position [m] + quaternion (w, x, y, z) (7).
    Pose,
    /// Tip position only [m] (3).
    Position,
    /// Tip twist [m/s, rad/s, base] (6).
    Twist,
    /// Joint positions [rad] (7).
    JointPosition,
    /// Joint velocities [rad/s] (7).
    JointVelocity,
}

impl Modality {
    /// Feature length of a vector modality (`None` for images).
    pub fn feature_len(self) -> Option<usize> {
        match self {
            Modality::Image => None,
            Modality::Wrench | Modality::Twist => Some(6),
            Modality::Pose | Modality::JointPosition | Modality::JointVelocity => Some(7),
            Modality::Position => Some(3),
        }
    }
}

/// How the action waypoints are expressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Representation {
    /// Position + quaternion (w, x, y, z), base frame (dim 7).
    Absolute,
    /// Δposition + rotation vector relative to the observed pose, base frame (dim 6).
    Delta,
}

impl Representation {
    /// Numbers per waypoint.
    pub fn dim(self) -> usize {
        match self {
            Representation::Absolute => 7,
            Representation::Delta => 6,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    pub name: String,
    pub modality: Modality,
    pub shape: Vec<usize>,
    #[serde(default)]
    pub mean: Option<Vec<f32>>,
    #[serde(default)]
    pub std: Option<Vec<f32>>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSpec {
    /// Name of the model output carrying the chunk.
    pub output: String,
    pub representation: Representation,
    /// Waypoints N (1 = single-step).
    pub steps: usize,
    pub shape: Vec<usize>,
    #[serde(default)]
    pub mean: Option<Vec<f32>>,
    #[serde(default)]
    pub std: Option<Vec<f32>>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    pub name: String,
    pub shape: Vec<usize>,
}

/// A parsed and validated policy spec.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicySpec {
    pub format: String,
    /// Policy rate [Hz]: one inference, and one waypoint, per period.
    pub rate_hz: f64,
    pub inputs: Vec<InputSpec>,
    pub action: ActionSpec,
    #[serde(default)]
    pub outputs: Vec<OutputSpec>,
}

/// A spec that failed to parse or validate.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError(pub String);

impl std::fmt::Display for SpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "policy spec: {}", self.0)
    }
}

impl std::error::Error for SpecError {}

fn err<T>(msg: String) -> Result<T, SpecError> {
    Err(SpecError(msg))
}

/// Checks a normalisation vector: absent, one value, or `len` values; finite; std > 0.
fn check_stats(what: &str, mean: &Option<Vec<f32>>, std: &Option<Vec<f32>>, len: usize) -> Result<(), SpecError> {
    for (kind, v) in [("mean", mean), ("std", std)] {
        if let Some(v) = v {
            if v.len() != 1 && v.len() != len {
                return err(format!("{what}.{kind}: expected 1 or {len} values, got {}", v.len()));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return err(format!("{what}.{kind}[{i}]: must be finite"));
            }
            if kind == "std" {
                if let Some(i) = v.iter().position(|x| !(*x > 0.0)) {
                    return err(format!("{what}.std[{i}]: must be > 0"));
                }
            }
        }
    }
    Ok(())
}

fn check_shape(what: &str, shape: &[usize]) -> Result<usize, SpecError> {
    if shape.is_empty() || shape.len() > 6 {
        return err(format!("{what}.shape: rank must be 1..6, got {}", shape.len()));
    }
    if shape[0] != 1 {
        return err(format!("{what}.shape: batch (first) dimension must be 1, got {}", shape[0]));
    }
    let mut n: usize = 1;
    for &d in shape {
        if d == 0 {
            return err(format!("{what}.shape: zero dimension in {shape:?}"));
        }
        n = n.saturating_mul(d);
    }
    if n > MAX_INPUT_ELEMENTS {
        return err(format!("{what}.shape: {n} elements exceed the limit {MAX_INPUT_ELEMENTS}"));
    }
    Ok(n)
}

impl PolicySpec {
    /// Parses and validates a spec from JSON text.
    pub fn from_json(text: &str) -> Result<Self, SpecError> {
        let spec: PolicySpec = serde_json::from_str(text).map_err(|e| SpecError(e.to_string()))?;
        spec.validate()?;
        Ok(spec)
    }

    /// Reads, parses and validates a spec file.
    pub fn from_path(path: impl AsRef<std::path::Path>) -> Result<Self, SpecError> {
        let path = path.as_ref();
        let meta = std::fs::metadata(path).map_err(|e| SpecError(format!("{}: {e}", path.display())))?;
        if meta.len() > 16 << 20 {
            return err(format!("{}: {} bytes is too large for a spec", path.display(), meta.len()));
        }
        let text = std::fs::read_to_string(path).map_err(|e| SpecError(format!("{}: {e}", path.display())))?;
        Self::from_json(&text)
    }

    /// Policy period [s].
    pub fn period(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Checks every rule of the module doc.
    pub fn validate(&self) -> Result<(), SpecError> {
        if self.format != SPEC_FORMAT {
            return err(format!("format: expected \"{SPEC_FORMAT}\", got \"{}\"", self.format));
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return err(format!("rate_hz: must be in (0, 1000], got {}", self.rate_hz));
        }
        if self.inputs.is_empty() || self.inputs.len() > MAX_TENSORS {
            return err(format!("inputs: need 1..{MAX_TENSORS} inputs, got {}", self.inputs.len()));
        }
        if self.outputs.len() > MAX_TENSORS {
            return err(format!("outputs: at most {MAX_TENSORS}, got {}", self.outputs.len()));
        }
        let mut names: Vec<&str> = Vec::new();
        for (i, inp) in self.inputs.iter().enumerate() {
            let what = format!("inputs[{i}] ({})", inp.name);
            if inp.name.is_empty() || names.contains(&inp.name.as_str()) {
                return err(format!("{what}: name empty or repeated"));
            }
            names.push(&inp.name);
            let n = check_shape(&what, &inp.shape)?;
            let stats_len = match inp.modality.feature_len() {
                Some(f) => {
                    if n != f {
                        return err(format!("{what}: modality {:?} has {f} elements, shape {:?} has {n}", inp.modality, inp.shape));
                    }
                    f
                }
                None => {
                    if inp.shape.len() != 4 || inp.shape[1] > 4 {
                        return err(format!("{what}: an image input must be [1, C≤4, H, W], got {:?}", inp.shape));
                    }
                    inp.shape[1]
                }
            };
            check_stats(&what, &inp.mean, &inp.std, stats_len)?;
        }
        let a = &self.action;
        if a.steps == 0 || a.steps > MAX_STEPS {
            return err(format!("action.steps: must be 1..{MAX_STEPS}, got {}", a.steps));
        }
        let dim = a.representation.dim();
        let ok_shape = a.shape == [1, a.steps, dim] || (a.steps == 1 && a.shape == [1, dim]);
        if !ok_shape {
            return err(format!(
                "action.shape: a {:?} action of {} steps must be [1, {}, {dim}]{}, got {:?}",
                a.representation,
                a.steps,
                a.steps,
                if a.steps == 1 { format!(" or [1, {dim}]") } else { String::new() },
                a.shape
            ));
        }
        check_stats("action", &a.mean, &a.std, dim)?;
        let mut outs: Vec<&str> = vec![&a.output];
        for (i, o) in self.outputs.iter().enumerate() {
            let what = format!("outputs[{i}] ({})", o.name);
            if o.name.is_empty() || outs.contains(&o.name.as_str()) {
                return err(format!("{what}: name empty or repeated (the action output is listed under \"action\")"));
            }
            outs.push(&o.name);
            check_shape(&what, &o.shape)?;
        }
        Ok(())
    }
}

/// Expands a normalisation vector (1 or `len` values, or absent → `default`) to `len` values.
pub(crate) fn expand(v: &Option<Vec<f32>>, len: usize, default: f32) -> Vec<f32> {
    match v {
        None => vec![default; len],
        Some(v) if v.len() == 1 => vec![v[0]; len],
        Some(v) => v.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> serde_json::Value {
        serde_json::json!({
            "format": SPEC_FORMAT,
            "rate_hz": 20.0,
            "inputs": [
                {"name": "image", "modality": "image", "shape": [1, 1, 64, 64], "mean": [0.5], "std": [0.25]},
                {"name": "pose", "modality": "pose", "shape": [1, 7]}
            ],
            "action": {"output": "n_step", "representation": "delta", "steps": 10, "shape": [1, 10, 6]}
        })
    }

    #[test]
    fn a_good_spec_parses() {
        let s = PolicySpec::from_json(&base().to_string()).unwrap();
        assert_eq!(s.inputs[0].modality, Modality::Image);
        assert_eq!(s.action.representation.dim(), 6);
        assert!((s.period() - 0.05).abs() < 1e-15);
    }

    #[test]
    fn bad_specs_are_refused_with_the_field_named() {
        let cases: Vec<(&str, Box<dyn Fn(&mut serde_json::Value)>)> = vec![
            ("unknown field", Box::new(|v| v["inputs"][1]["sdt"] = serde_json::json!([1.0]))),
            ("unknown field", Box::new(|v| v["extra"] = serde_json::json!(1))),
            ("unknown field", Box::new(|v| v["action"]["horizon"] = serde_json::json!(3))),
            ("format", Box::new(|v| v["format"] = serde_json::json!("x"))),
            ("rate_hz", Box::new(|v| v["rate_hz"] = serde_json::json!(0.0))),
            ("batch", Box::new(|v| v["inputs"][1]["shape"] = serde_json::json!([2, 7]))),
            ("has 7 elements", Box::new(|v| v["inputs"][1]["shape"] = serde_json::json!([1, 6]))),
            ("std[0]", Box::new(|v| v["inputs"][1]["std"] = serde_json::json!([0.0]))),
            ("expected 1 or 7", Box::new(|v| v["inputs"][1]["mean"] = serde_json::json!([0.0, 1.0]))),
            ("action.shape", Box::new(|v| v["action"]["shape"] = serde_json::json!([1, 10, 7]))),
            ("action.steps", Box::new(|v| v["action"]["steps"] = serde_json::json!(100000))),
            ("repeated", Box::new(|v| v["inputs"][1]["name"] = serde_json::json!("image"))),
            ("exceed", Box::new(|v| v["inputs"][0]["shape"] = serde_json::json!([1, 3, 100000, 100000]))),
            ("unknown variant", Box::new(|v| v["inputs"][0]["modality"] = serde_json::json!("smell"))),
            ("image input", Box::new(|v| v["inputs"][0]["shape"] = serde_json::json!([1, 64, 64]))),
        ];
        for (needle, edit) in cases {
            let mut v = base();
            edit(&mut v);
            let e = PolicySpec::from_json(&v.to_string()).expect_err(needle);
            assert!(e.0.contains(needle), "expected '{needle}' in '{}'", e.0);
        }
        // a single-step action may drop the step axis
        let mut v = base();
        v["action"] = serde_json::json!({"output": "a", "representation": "absolute", "steps": 1, "shape": [1, 7]});
        PolicySpec::from_json(&v.to_string()).unwrap();
    }
}
