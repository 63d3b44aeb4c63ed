//! Incremental locally weighted regression of the human correction term H(s) (thesis §5.3.1,
//! eq. 5.10: "the LWPR technique is used to calculate the weights of this term"), applied online
//! over the thesis' iterative multi-pass procedure (§5.3.3, eqs. 5.21–5.22).
//!
//! [`LocalRegression`] is a receptive-field weighted regression in the sense of Schaal & Atkeson
//! 1998 ("Constructive incremental learning from only local information", Neural Computation 10,
//! the one-dimensional case of LWPR: Vijayakumar & Schaal 2000, "Locally weighted projection
//! regression", ICML; Vijayakumar, D'Souza & Schaal 2005, Neural Computation 17): the input is the
//! canonical time s (one dimension, so LWPR's PLS projection is the input itself). Each receptive
//! field k has a centre c_k, a Gaussian weight `w_k = exp(−½ D (s − c_k)²)` and a local linear model
//! `ŷ_k = β₀ + β₁ (s − c_k)` per output, fitted by weighted recursive least squares with forgetting
//! λ (Schaal & Atkeson 1998, eqs. 3–4):
//! `P ← (P − P x̃ x̃ᵀ P / (λ/w + x̃ᵀ P x̃)) / λ`, `β ← β + w P x̃ (y − βᵀ x̃)ᵀ`, `x̃ = (1, s − c_k)`.
//! The prediction is the normalised blend `ŷ = Σ w_k ŷ_k / (Σ w_k + ε)` (ε = [`BLEND_FLOOR`] lets H
//! fade smoothly to 0 where no field has seen data). A new field is allocated at s when no
//! existing one is activated above `w_gen` (LWPR's allocation rule): fields appear only where
//! corrections arrive, as densely as the metric D asks.
//!
//! What this is not (yet): LWPR's distance-metric adaptation (the gradient descent on D of the
//! leave-one-out cost) and pruning; D is fixed per learner. Capacity is bounded: at most
//! `max_fields` receptive fields, all allocated at construction; `update` and `eval` do not
//! allocate (a field that would exceed the capacity is not created and is counted in
//! [`LocalRegression::refused`]).

use crate::cartesian::CartesianModel;
use crate::correction::{fold_weights, CorrectionDynamics, CorrectionTerm, Mode};
use crate::error::Error;
use crate::learn::ridge_fit;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector6};

/// ε of the normalised blend (see the module doc): 1e-4 biases H by ≤ 0.01 % at a field centre.
pub const BLEND_FLOOR: f64 = 1e-4;
/// Fields weighted below this are neither updated nor evaluated (LWPR's cut-off, e⁻⁹ ≈ 1.2e-4).
const CUTOFF: f64 = 1.2e-4;
/// Largest number of receptive fields a learner may be built with.
pub const MAX_FIELDS: usize = 4096;

/// Settings of a [`LocalRegression`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalRegressionConfig {
    /// Maximum number of receptive fields (1 … [`MAX_FIELDS`]).
    pub max_fields: usize,
    /// Distance metric D \[1/s²\] of every field: `w = exp(−½ D (s − c)²)` (> 0). With the
    /// default 2000 a field's weight halves 0.026 canonical-time units from its centre.
    pub metric: f64,
    /// Allocation threshold w_gen ∈ (0, 1): a new field is added where no field is above it.
    pub w_gen: f64,
    /// Forgetting factor λ ∈ (0, 1] of the local recursive least squares.
    pub forgetting: f64,
    /// Initial covariance P₀ (> 0) of a new field's local model.
    pub initial_covariance: f64,
    /// Which outputs (x, y, z, rx, ry, rz) are learned; the others stay 0.
    pub mask: [bool; 6],
}

impl Default for LocalRegressionConfig {
    fn default() -> Self {
        LocalRegressionConfig { max_fields: 64, metric: 2000.0, w_gen: 0.2, forgetting: 0.999, initial_covariance: 1e4, mask: [true; 6] }
    }
}

impl LocalRegressionConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field: &'static str, reason: String| Err(Error::InvalidConfig { field, reason });
        if self.max_fields == 0 || self.max_fields > MAX_FIELDS {
            return bad("max_fields", format!("must be in 1 … {MAX_FIELDS}, got {}", self.max_fields));
        }
        if !(self.metric.is_finite() && self.metric > 0.0) {
            return bad("metric", format!("must be > 0, got {}", self.metric));
        }
        if !(self.w_gen > 0.0 && self.w_gen < 1.0) {
            return bad("w_gen", format!("must be in (0, 1), got {}", self.w_gen));
        }
        if !(self.forgetting > 0.0 && self.forgetting <= 1.0) {
            return bad("forgetting", format!("must be in (0, 1], got {}", self.forgetting));
        }
        if !(self.initial_covariance.is_finite() && self.initial_covariance > 0.0) {
            return bad("initial_covariance", format!("must be > 0, got {}", self.initial_covariance));
        }
        Ok(())
    }
}

/// One receptive field: centre, local model (2 × 6: offset and slope per output), covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Field {
    centre: f64,
    beta: [Vector6<f64>; 2],
    covariance: Matrix2<f64>,
}

/// The incremental locally weighted regression of H(s) (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct LocalRegression {
    config: LocalRegressionConfig,
    fields: Vec<Field>,
    refused: u64,
}

impl LocalRegression {
    /// An empty learner; reserves `config.max_fields` fields (the only allocation).
    pub fn new(config: &LocalRegressionConfig) -> Result<LocalRegression, Error> {
        config.validate()?;
        Ok(LocalRegression { config: *config, fields: Vec::with_capacity(config.max_fields), refused: 0 })
    }

    /// The settings.
    pub fn config(&self) -> &LocalRegressionConfig {
        &self.config
    }

    /// Number of receptive fields allocated so far.
    pub fn len(&self) -> usize {
        self.fields.len()
    }

    /// Whether no field has been allocated yet.
    pub fn is_empty(&self) -> bool {
        self.fields.is_empty()
    }

    /// Centres of the allocated fields (canonical time).
    pub fn centres(&self) -> impl Iterator<Item = f64> + '_ {
        self.fields.iter().map(|f| f.centre)
    }

    /// How many fields were not created because `max_fields` was reached.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Forgets everything (keeps the capacity). Allocation-free.
    pub fn clear(&mut self) {
        self.fields.clear();
        self.refused = 0;
    }

    /// Copies `other`'s fields into `self` without allocating (same `max_fields`), e.g. to
    /// freeze the H applied during the next pass. Returns false (and copies nothing) when the
    /// capacities differ.
    pub fn copy_from(&mut self, other: &LocalRegression) -> bool {
        if other.fields.len() > self.fields.capacity() {
            return false;
        }
        self.fields.clear();
        self.fields.extend_from_slice(&other.fields);
        self.config = other.config;
        self.refused = other.refused;
        true
    }

    #[inline]
    fn activation(&self, centre: f64, s: f64) -> f64 {
        let d = s - centre;
        (-0.5 * self.config.metric * d * d).exp()
    }

    /// H(s): the normalised blend of the local models (0 on masked-out outputs and where no
    /// field has data). Allocation-free.
    pub fn eval(&self, s: f64) -> Vector6<f64> {
        let mut num = Vector6::zeros();
        let mut den = BLEND_FLOOR;
        for f in &self.fields {
            let w = self.activation(f.centre, s);
            if w < CUTOFF {
                continue;
            }
            num += (f.beta[0] + f.beta[1] * (s - f.centre)) * w;
            den += w;
        }
        num / den
    }

    /// One sample (s, y): updates every field activated above the cut-off, allocating a new
    /// field at s first when none is above `w_gen`. Non-finite samples are ignored (returns
    /// false). Allocation-free (the capacity is reserved at construction).
    pub fn update(&mut self, s: f64, target: &Vector6<f64>) -> bool {
        if !(s.is_finite() && target.iter().all(|v| v.is_finite())) {
            return false;
        }
        let mut y = *target;
        for c in 0..6 {
            if !self.config.mask[c] {
                y[c] = 0.0;
            }
        }
        let best = self.fields.iter().map(|f| self.activation(f.centre, s)).fold(0.0, f64::max);
        if best < self.config.w_gen {
            if self.fields.len() < self.config.max_fields {
                self.fields.push(Field {
                    centre: s,
                    beta: [Vector6::zeros(), Vector6::zeros()],
                    covariance: Matrix2::identity() * self.config.initial_covariance,
                });
            } else {
                self.refused += 1;
            }
        }
        let (metric, lambda) = (self.config.metric, self.config.forgetting);
        for f in &mut self.fields {
            let d = s - f.centre;
            let w = (-0.5 * metric * d * d).exp();
            if w < CUTOFF {
                continue;
            }
            let x = Vector2::new(1.0, d);
            let px = f.covariance * x;
            let denom = lambda / w + x.dot(&px);
            f.covariance = (f.covariance - px * px.transpose() / denom) / lambda;
            // Keep P symmetric and bounded (forgetting on rarely excited directions grows it).
            f.covariance = (f.covariance + f.covariance.transpose()) * 0.5;
            if f.covariance.iter().any(|v| v.abs() > 1e12) {
                f.covariance = Matrix2::identity() * self.config.initial_covariance;
            }
            let gain = f.covariance * x * w;
            let residual = y - (f.beta[0] + f.beta[1] * d);
            f.beta[0] += residual * gain[0];
            f.beta[1] += residual * gain[1];
        }
        true
    }
}

/// The thesis' iterative multi-pass correction with H applied online (§5.3.1 eqs. 5.10–5.11,
/// §5.3.3 eqs. 5.21–5.22), over a [`LocalRegression`] of H(s).
///
/// During a pass the DMP runs with `coupling(s)` = H(s) (the term learned in the passes before,
/// frozen for the pass), and the operator corrects on top of it: `step` turns the haptic input u
/// into δy (eq. 5.22, [`CorrectionDynamics`]), and the commanded state is the DMP's reference
/// plus δy (eq. 5.21). The forcing that would have produced the commanded state is
/// `H(s) + H_δ`, `H_δ = −(τ² δÿ + α_z τ δẏ + α_z β_z δy)` (the DMP's error dynamics are linear in
/// the forcing), and is what the live learner is fitted to. `end_pass` makes the live learner the
/// applied H of the next pass, so the operator's correction shrinks pass by pass as H converges
/// to the full correction (an iterative-learning-control step per pass). Allocation-free except
/// `new` and `fold_into`.
#[derive(Debug, Clone)]
pub struct OnlineCorrection {
    /// Autonomous (H = 0, eq. 5.11 γ = 0) or correction (γ = 1) mode.
    pub mode: Mode,
    /// The operator's correction dynamics (eq. 5.22).
    pub dynamics: CorrectionDynamics,
    live: LocalRegression,
    applied: LocalRegression,
    passes: u32,
}

impl OnlineCorrection {
    /// A zero correction with learner settings `config` and correction dynamics k_c, b_c.
    pub fn new(config: &LocalRegressionConfig, stiffness: f64, damping: f64) -> Result<OnlineCorrection, Error> {
        Ok(OnlineCorrection {
            mode: Mode::Correction,
            dynamics: CorrectionDynamics::new(stiffness, damping)?,
            live: LocalRegression::new(config)?,
            // Built, not cloned: a clone would not keep the reserved capacity.
            applied: LocalRegression::new(config)?,
            passes: 0,
        })
    }

    /// H(s) to pass as `CartesianInput::coupling` at canonical time s: the term learned up to
    /// the last `end_pass` (zero before the first and in autonomous mode). Allocation-free.
    pub fn coupling(&self, s: f64) -> Vector6<f64> {
        if self.mode == Mode::Autonomous {
            return Vector6::zeros();
        }
        self.applied.eval(s)
    }

    /// One control period of a correction pass at canonical time `s` with the rollout's τ
    /// (`CartesianDmp::tau`) and α_z: operator input `u` (haptic device; non-finite counts as 0)
    /// drives δy (eq. 5.22), the live learner takes the sample `H(s) + H_δ`. Returns δy, to be
    /// added to the DMP's reference (eq. 5.21). In autonomous mode nothing is learned and δy
    /// still follows u. Allocation-free.
    pub fn step(&mut self, u: &Vector6<f64>, s: f64, tau: f64, alpha_z: f64, dt: f64) -> Vector6<f64> {
        self.dynamics.step(u, dt);
        if self.mode == Mode::Correction {
            let d = &self.dynamics;
            let target = self.applied.eval(s) + CorrectionTerm::target(&d.offset, &d.rate, &d.accel, tau, alpha_z);
            self.live.update(s, &target);
        }
        self.dynamics.offset
    }

    /// Ends a pass: what was learned becomes the applied H of the next pass, and the correction
    /// dynamics restart at rest. Allocation-free.
    pub fn end_pass(&mut self) {
        self.applied.copy_from(&self.live);
        self.dynamics.offset = Vector6::zeros();
        self.dynamics.rate = Vector6::zeros();
        self.dynamics.accel = Vector6::zeros();
        self.passes += 1;
    }

    /// Completed passes.
    pub fn passes(&self) -> u32 {
        self.passes
    }

    /// The applied H(s) learner (fields, centres).
    pub fn applied(&self) -> &LocalRegression {
        &self.applied
    }

    /// The live learner (updated during the current pass).
    pub fn live(&self) -> &LocalRegression {
        &self.live
    }

    /// The corrected skill: H(s) projected onto the skill's forcing basis (ridge regression over
    /// 1001 samples of s ∈ \[0, 1\]) and added as `w ← w + S⁻¹ h` with the spatial scalings the
    /// corrections were made under (see [`CorrectionTerm::fold_into`]).
    pub fn fold_into(&self, model: &CartesianModel, scale_p: &Matrix3<f64>, scale_o: &Matrix3<f64>) -> Result<CartesianModel, Error> {
        let n = 1001;
        let targets: Vec<Vector6<f64>> = (0..n).map(|i| self.applied.eval(i as f64 / (n - 1) as f64)).collect();
        let h = ridge_fit(&model.basis, model.gains.alpha_x, &targets, 1e-9)?;
        let orientation = self.applied.config().mask[3..].iter().any(|m| *m);
        fold_weights(model, &h, orientation, scale_p, scale_o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_a_local_bump_and_allocates_only_where_data_arrive() {
        let cfg = LocalRegressionConfig { mask: [false, false, true, false, false, false], ..LocalRegressionConfig::default() };
        let mut l = LocalRegression::new(&cfg).unwrap();
        let truth = |s: f64| if (0.3..0.7).contains(&s) { 5.0 * (std::f64::consts::PI * (s - 0.3) / 0.4).sin().powi(2) } else { 0.0 };
        for _ in 0..3 {
            for k in 0..=1000 {
                let s = 0.25 + 0.5 * k as f64 / 1000.0;
                l.update(s, &Vector6::new(9.0, 0.0, truth(s), 0.0, 0.0, 0.0));
            }
        }
        let err = (0..=100).map(|k| 0.3 + 0.4 * k as f64 / 100.0).map(|s| (l.eval(s)[2] - truth(s)).abs()).fold(0.0, f64::max);
        assert!(err < 0.1, "max error {err} (peak 5)");
        assert_eq!(l.eval(0.5)[0], 0.0, "masked-out output");
        assert!(l.centres().all(|c| (0.25..=0.75).contains(&c)), "fields only where data arrived");
        assert!(l.eval(0.05).norm() < 1e-6, "no data, no correction");
        assert!(l.len() < cfg.max_fields && l.refused() == 0);
    }

    #[test]
    fn capacity_is_bounded_and_bad_settings_are_refused() {
        let mut l = LocalRegression::new(&LocalRegressionConfig { max_fields: 3, ..LocalRegressionConfig::default() }).unwrap();
        for k in 0..=100 {
            l.update(k as f64 / 100.0, &Vector6::repeat(1.0));
        }
        assert_eq!(l.len(), 3);
        assert!(l.refused() > 0);
        assert!(!l.update(f64::NAN, &Vector6::zeros()));
        assert!(LocalRegression::new(&LocalRegressionConfig { max_fields: 0, ..LocalRegressionConfig::default() }).is_err());
        assert!(LocalRegression::new(&LocalRegressionConfig { w_gen: 1.0, ..LocalRegressionConfig::default() }).is_err());
        assert!(LocalRegression::new(&LocalRegressionConfig { metric: f64::NAN, ..LocalRegressionConfig::default() }).is_err());
    }
}
