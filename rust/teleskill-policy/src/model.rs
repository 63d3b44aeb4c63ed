//! ONNX inference with tract (pure Rust: nothing is downloaded at build or run time), checked
//! against a [`PolicySpec`] once at load time.
//!
//! Load-time checks: the model's inputs are exactly the spec's inputs, by name and in order,
//! with the declared shapes (a dimension the model leaves symbolic is fixed to the spec's);
//! its outputs are exactly the action output plus the spec's `outputs`, by name (any order),
//! each with the spec's shape after shape inference. Any mismatch is an error naming the
//! tensor. Inference runs in the policy thread, never in the 1 kHz loop (tract allocates).

use crate::spec::{expand, Modality, PolicySpec, Representation};
use crate::{ActionChunk, Observation, Policy, PolicyError};
use nalgebra::{UnitQuaternion, Vector3};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

type Plan = SimplePlan<TypedFact, Box<dyn TypedOp>, Graph<TypedFact, Box<dyn TypedOp>>>;

/// Fills an image input `[C, H, W]` (pixels in [0, 1]) for an observation; false = no frame.
pub type ImageSource = Box<dyn FnMut(&Observation, &mut [f32]) -> bool + Send>;

/// A loaded, checked, optimised ONNX policy.
pub struct OnnxPolicy {
    spec: PolicySpec,
    plan: Plan,
    output_names: Vec<String>,
    action_output: usize,
    /// Per input: mean and 1/std expanded to the feature (vector) or channel (image) length.
    stats: Vec<(Vec<f32>, Vec<f32>)>,
    action_mean: Vec<f32>,
    action_std: Vec<f32>,
    image_source: Option<ImageSource>,
    scratch: Vec<Vec<f32>>,
}

fn load_error(e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Model(format!("{e:#}"))
}

impl OnnxPolicy {
    /// Loads `path` and checks it against `spec`.
    pub fn load(path: impl AsRef<std::path::Path>, spec: PolicySpec) -> Result<Self, PolicyError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| PolicyError::Model(format!("{}: {e}", path.display())))?;
        Self::from_bytes(&bytes, spec)
    }

    /// Loads a model from its serialised bytes and checks it against `spec`.
    pub fn from_bytes(bytes: &[u8], spec: PolicySpec) -> Result<Self, PolicyError> {
        spec.validate().map_err(|e| PolicyError::Spec(e.0))?;
        let mut model = tract_onnx::onnx().model_for_read(&mut &bytes[..]).map_err(load_error)?;
        let inputs = model.input_outlets().map_err(load_error)?.to_vec();
        let model_inputs: Vec<String> = inputs.iter().map(|o| model.node(o.node).name.clone()).collect();
        let spec_inputs: Vec<String> = spec.inputs.iter().map(|i| i.name.clone()).collect();
        if model_inputs != spec_inputs {
            return Err(PolicyError::Mismatch(format!("model inputs {model_inputs:?}, spec inputs {spec_inputs:?}")));
        }
        for (i, inp) in spec.inputs.iter().enumerate() {
            let fact = model.input_fact(i).map_err(load_error)?;
            if let Some(rank) = fact.shape.rank().concretize() {
                if rank as usize != inp.shape.len() {
                    return Err(PolicyError::Mismatch(format!("input {}: model rank {rank}, spec shape {:?}", inp.name, inp.shape)));
                }
            }
            for (k, d) in fact.shape.dims().enumerate() {
                if let Some(v) = d.concretize().and_then(|t| t.to_i64().ok()) {
                    if inp.shape.get(k).map(|&s| s as i64) != Some(v) {
                        return Err(PolicyError::Mismatch(format!(
                            "input {}: model dimension {k} is {v}, spec shape {:?}",
                            inp.name, inp.shape
                        )));
                    }
                }
            }
            if let Some(dt) = fact.datum_type.concretize() {
                if dt != f32::datum_type() {
                    return Err(PolicyError::Mismatch(format!("input {}: model type {dt:?}, teleskill feeds f32", inp.name)));
                }
            }
            model.set_input_fact(i, f32::fact(&inp.shape).into()).map_err(load_error)?;
        }
        let outputs = model.output_outlets().map_err(load_error)?.to_vec();
        let output_names: Vec<String> =
            outputs.iter().map(|o| model.outlet_label(*o).map(str::to_string).unwrap_or_else(|| model.node(o.node).name.clone())).collect();
        let mut wanted: Vec<(&str, &[usize])> = vec![(&spec.action.output, &spec.action.shape)];
        wanted.extend(spec.outputs.iter().map(|o| (o.name.as_str(), o.shape.as_slice())));
        let mut sorted_model = output_names.clone();
        sorted_model.sort();
        let mut sorted_spec: Vec<String> = wanted.iter().map(|w| w.0.to_string()).collect();
        sorted_spec.sort();
        if sorted_model != sorted_spec {
            return Err(PolicyError::Mismatch(format!("model outputs {output_names:?}, spec lists {sorted_spec:?}")));
        }
        let typed = model.into_optimized().map_err(load_error)?;
        for (ix, name) in output_names.iter().enumerate() {
            let fact = typed.output_fact(ix).map_err(load_error)?;
            let want = wanted.iter().find(|w| w.0 == name).map(|w| w.1).unwrap_or(&[]);
            match fact.shape.as_concrete() {
                Some(s) if s == want => {}
                other => {
                    return Err(PolicyError::Mismatch(format!("output {name}: model shape {other:?}, spec shape {want:?}")));
                }
            }
            if fact.datum_type != f32::datum_type() {
                return Err(PolicyError::Mismatch(format!("output {name}: model type {:?}, expected f32", fact.datum_type)));
            }
        }
        let plan = typed.into_runnable().map_err(load_error)?;
        let action_output = output_names.iter().position(|n| *n == spec.action.output).unwrap_or(0);
        let stats = spec
            .inputs
            .iter()
            .map(|i| {
                let len = i.modality.feature_len().unwrap_or(i.shape[1]);
                let mean = expand(&i.mean, len, 0.0);
                let inv = expand(&i.std, len, 1.0).iter().map(|s| 1.0 / s).collect();
                (mean, inv)
            })
            .collect();
        let dim = spec.action.representation.dim();
        let scratch = spec.inputs.iter().map(|i| vec![0.0f32; i.shape.iter().product()]).collect();
        Ok(OnnxPolicy {
            action_mean: expand(&spec.action.mean, dim, 0.0),
            action_std: expand(&spec.action.std, dim, 1.0),
            spec,
            plan,
            output_names,
            action_output,
            stats,
            image_source: None,
            scratch,
        })
    }

    pub fn spec(&self) -> &PolicySpec {
        &self.spec
    }

    /// Output names in the model's order.
    pub fn output_names(&self) -> &[String] {
        &self.output_names
    }

    /// Where image inputs come from (a camera adapter, a renderer of the simulator).
    pub fn set_image_source(&mut self, source: ImageSource) {
        self.image_source = Some(source);
    }

    /// Removes the image source (image inputs then need frames passed to `infer_with_images`).
    pub fn clear_image_source(&mut self) {
        self.image_source = None;
    }

    /// Runs the model on raw (already normalised) input tensors, one flat slice per input in
    /// spec order; returns every output (shape, data) in the model's order.
    pub fn run_raw(&self, inputs: &[&[f32]]) -> Result<Vec<(Vec<usize>, Vec<f32>)>, PolicyError> {
        if inputs.len() != self.spec.inputs.len() {
            return Err(PolicyError::Input(format!("{} inputs given, the model takes {}", inputs.len(), self.spec.inputs.len())));
        }
        let mut tv = TVec::new();
        for (inp, data) in self.spec.inputs.iter().zip(inputs) {
            let n: usize = inp.shape.iter().product();
            if data.len() != n {
                return Err(PolicyError::Input(format!("input {}: {} values given, shape {:?} needs {n}", inp.name, data.len(), inp.shape)));
            }
            let t = Tensor::from_shape::<f32>(&inp.shape, data).map_err(load_error)?;
            tv.push(t.into());
        }
        let out = self.plan.run(tv).map_err(|e| PolicyError::Inference(format!("{e:#}")))?;
        out.iter()
            .map(|t| Ok((t.shape().to_vec(), t.as_slice::<f32>().map_err(|e| PolicyError::Inference(format!("{e:#}")))?.to_vec())))
            .collect()
    }

    /// Pixels all image inputs take together (their `C·H·W` summed, in input order).
    pub fn image_len(&self) -> usize {
        self.spec.inputs.iter().filter(|i| i.modality == Modality::Image).map(|i| i.shape.iter().product::<usize>()).sum()
    }

    /// Builds the normalised inputs for an observation: images from `images` (every image
    /// input's `C·H·W` pixels in [0, 1], concatenated in input order) or else the image source.
    fn fill_inputs(&mut self, obs: &Observation, images: Option<&[f32]>) -> Result<(), PolicyError> {
        if let Some(img) = images {
            if img.len() != self.image_len() {
                return Err(PolicyError::Input(format!("images: {} pixels given, the image inputs take {}", img.len(), self.image_len())));
            }
        }
        let mut offset = 0;
        for (k, inp) in self.spec.inputs.iter().enumerate() {
            let buf = &mut self.scratch[k];
            let (mean, inv) = &self.stats[k];
            match inp.modality {
                Modality::Image => {
                    if let Some(img) = images {
                        let n = buf.len();
                        buf.copy_from_slice(&img[offset..offset + n]);
                        offset += n;
                    } else {
                        let src =
                            self.image_source.as_mut().ok_or_else(|| PolicyError::Input(format!("input {}: no image source set", inp.name)))?;
                        if !src(obs, buf) {
                            return Err(PolicyError::Input(format!("input {}: no frame", inp.name)));
                        }
                    }
                    let plane = inp.shape[2] * inp.shape[3];
                    for (i, v) in buf.iter_mut().enumerate() {
                        let c = i / plane;
                        *v = (*v - mean[c]) * inv[c];
                    }
                }
                m => {
                    let feature = obs.feature(m);
                    for (i, v) in buf.iter_mut().enumerate() {
                        *v = (feature[i] as f32 - mean[i]) * inv[i];
                    }
                }
            }
            if let Some(i) = buf.iter().position(|v| !v.is_finite()) {
                return Err(PolicyError::Input(format!("input {}[{i}] is not finite", inp.name)));
            }
        }
        Ok(())
    }

    /// One inference: observation → de-normalised absolute waypoints in `out`.
    pub fn infer(&mut self, obs: &Observation, out: &mut ActionChunk) -> Result<(), PolicyError> {
        self.infer_with_images(obs, None, out)
    }

    /// [`Self::infer`] with the frames given (see `fill_inputs`) instead of the image source.
    pub fn infer_with_images(&mut self, obs: &Observation, images: Option<&[f32]>, out: &mut ActionChunk) -> Result<(), PolicyError> {
        self.fill_inputs(obs, images)?;
        let refs: Vec<&[f32]> = self.scratch.iter().map(|v| v.as_slice()).collect();
        let outputs = self.run_raw(&refs)?;
        let (_, action) = &outputs[self.action_output];
        let dim = self.spec.action.representation.dim();
        let steps = self.spec.action.steps;
        let p_obs = Vector3::from(obs.position);
        let q_obs = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            obs.orientation[0],
            obs.orientation[1],
            obs.orientation[2],
            obs.orientation[3],
        ));
        out.observation_time = obs.time;
        out.period = self.spec.period();
        out.len = steps;
        for s in 0..steps {
            let a: Vec<f64> = (0..dim).map(|j| (action[s * dim + j] * self.action_std[j] + self.action_mean[j]) as f64).collect();
            let wp = &mut out.waypoints[s];
            match self.spec.action.representation {
                Representation::Absolute => {
                    wp.position = [a[0], a[1], a[2]];
                    let n = (a[3] * a[3] + a[4] * a[4] + a[5] * a[5] + a[6] * a[6]).sqrt();
                    // a zero or non-finite quaternion stays non-finite so the bounds refuse it
                    let inv = if n > 1e-6 { 1.0 / n } else { f64::NAN };
                    wp.orientation = [a[3] * inv, a[4] * inv, a[5] * inv, a[6] * inv];
                }
                Representation::Delta => {
                    let p = p_obs + Vector3::new(a[0], a[1], a[2]);
                    let q = teleskill_control::orientation::exp_rotation(&Vector3::new(a[3], a[4], a[5])) * q_obs;
                    wp.position = [p.x, p.y, p.z];
                    let c = q.quaternion().coords; // (x, y, z, w)
                    wp.orientation = [c[3], c[0], c[1], c[2]];
                }
            }
        }
        Ok(())
    }
}

impl Policy for OnnxPolicy {
    fn period(&self) -> f64 {
        self.spec.period()
    }

    fn act(&mut self, obs: &Observation, out: &mut ActionChunk) -> Result<bool, PolicyError> {
        self.infer(obs, out).map(|_| true)
    }
}
