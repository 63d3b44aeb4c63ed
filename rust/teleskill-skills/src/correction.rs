//! Human-in-the-loop correction (thesis §5.3, eqs. 5.10–5.11 and 5.21–5.22).
//!
//! * [`CorrectionDynamics`]: the operator's input `u` (haptic device) drives the modification
//!   `δÿ + b_c δẏ + k_c δy = u` (eq. 5.22, Hagenow et al. 2021); the commanded state is
//!   `x = x_n + δy` (eq. 5.21).
//! * [`CorrectionTerm`]: the interaction term `H(·)` added to the DMP forcing term (eq. 5.10),
//!   active only in correction mode (eq. 5.11). It has the forcing term's form
//!   `H(x) = x Σψ_i h_i / Σψ_i` over the skill's basis and is learned online, per DoF, by one
//!   recursive-least-squares model per basis function weighted by its activation (a receptive-field
//!   scheme like LWPR's), from the forcing that would reproduce the observed correction:
//!   with e = g − y, `H_target = −(τ² δÿ + α_z τ δẏ + α_z β_z δy)`.
//! * [`CorrectionTerm::fold_into`] adds the learned term to a model's weights, giving the corrected
//!   skill (to be stored under a new name).
//!
//! `update`, `eval` and `CorrectionDynamics::step` are allocation-free.

use crate::basis::Basis;
use crate::cartesian::CartesianModel;
use crate::error::Error;
use nalgebra::{Matrix3, Vector6};

/// Correction input dynamics `δÿ + b_c δẏ + k_c δy = u` per DoF (eq. 5.22).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectionDynamics {
    /// Stiffness k_c \[1/s²\] (> 0).
    pub stiffness: f64,
    /// Damping b_c \[1/s\] (≥ 0).
    pub damping: f64,
    /// δy (position DoFs \[m\], orientation DoFs \[rad\]).
    pub offset: Vector6<f64>,
    /// δẏ.
    pub rate: Vector6<f64>,
    /// δÿ of the last step.
    pub accel: Vector6<f64>,
}

impl CorrectionDynamics {
    /// At rest, with gains k_c, b_c.
    pub fn new(stiffness: f64, damping: f64) -> Result<CorrectionDynamics, Error> {
        if !(stiffness.is_finite() && stiffness > 0.0) {
            return Err(Error::InvalidConfig { field: "stiffness", reason: format!("must be > 0, got {stiffness}") });
        }
        if !(damping.is_finite() && damping >= 0.0) {
            return Err(Error::InvalidConfig { field: "damping", reason: format!("must be ≥ 0, got {damping}") });
        }
        Ok(CorrectionDynamics { stiffness, damping, offset: Vector6::zeros(), rate: Vector6::zeros(), accel: Vector6::zeros() })
    }

    /// One semi-implicit Euler step with operator input `u`; non-finite input is ignored (treated as 0).
    pub fn step(&mut self, u: &Vector6<f64>, dt: f64) {
        let u = if u.iter().all(|v| v.is_finite()) { *u } else { Vector6::zeros() };
        self.accel = u - self.rate * self.damping - self.offset * self.stiffness;
        self.rate += self.accel * dt;
        self.offset += self.rate * dt;
    }
}

/// Autonomous (γ = 0) or human-correction (γ = 1) mode of eq. 5.11.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// H = 0.
    Autonomous,
    /// H = h(s), updated from the operator's corrections.
    Correction,
}

/// The learned interaction term H(·) over a skill's basis.
#[derive(Debug, Clone)]
pub struct CorrectionTerm {
    /// Current mode.
    pub mode: Mode,
    /// Which DoFs (x, y, z, rx, ry, rz) are corrected; others keep H = 0.
    pub mask: [bool; 6],
    forgetting: f64,
    weights: Vec<Vector6<f64>>,
    covariance: Vec<Vector6<f64>>,
    activations: Vec<f64>,
}

impl CorrectionTerm {
    /// A zero term for a basis of `basis.len()` functions, forgetting factor λ ∈ (0, 1] and
    /// initial covariance `p0` (> 0; larger learns faster).
    pub fn new(basis: &Basis, mask: [bool; 6], forgetting: f64, p0: f64) -> Result<CorrectionTerm, Error> {
        if !(forgetting > 0.0 && forgetting <= 1.0) {
            return Err(Error::InvalidConfig { field: "forgetting", reason: format!("must be in (0, 1], got {forgetting}") });
        }
        if !(p0.is_finite() && p0 > 0.0) {
            return Err(Error::InvalidConfig { field: "p0", reason: format!("must be > 0, got {p0}") });
        }
        let n = basis.len();
        Ok(CorrectionTerm {
            mode: Mode::Autonomous,
            mask,
            forgetting,
            weights: vec![Vector6::zeros(); n],
            covariance: vec![Vector6::repeat(p0); n],
            activations: vec![0.0; n],
        })
    }

    /// The forcing target that reproduces a correction (δ, δ̇, δ̈) under gains α_z and τ:
    /// `−(τ² δ̈ + α_z τ δ̇ + α_z β_z δ)` (e = g − y, so a positive δy needs a negative H).
    pub fn target(offset: &Vector6<f64>, rate: &Vector6<f64>, accel: &Vector6<f64>, tau: f64, alpha_z: f64) -> Vector6<f64> {
        -(accel * (tau * tau) + rate * (alpha_z * tau) + offset * (alpha_z * alpha_z * 0.25))
    }

    /// H(x) (eq. 5.11): zero in autonomous mode and on masked-out DoFs.
    pub fn eval(&self, basis: &Basis, x: f64) -> Vector6<f64> {
        if self.mode == Mode::Autonomous {
            return Vector6::zeros();
        }
        let mut h = basis.forcing(x, &self.weights);
        for c in 0..6 {
            if !self.mask[c] {
                h[c] = 0.0;
            }
        }
        h
    }

    /// One RLS update per active basis function and corrected DoF at phase `x` towards `target`
    /// (only in correction mode). Local model i predicts `h ≈ w_i x`, weighted by its normalised
    /// activation: `k = a P x/(λ + a x² P)`, `w ← w + k (t − w x)`, `P ← (P − k x P)/λ`.
    pub fn update(&mut self, basis: &Basis, x: f64, target: &Vector6<f64>) {
        if self.mode == Mode::Autonomous || !target.iter().all(|v| v.is_finite()) {
            return;
        }
        let (lo, hi) = basis.normalized_into(x, &mut self.activations);
        for i in lo..hi {
            let a = self.activations[i];
            if a < 1e-6 {
                continue;
            }
            for c in 0..6 {
                if !self.mask[c] {
                    continue;
                }
                let p = self.covariance[i][c];
                let k = a * p * x / (self.forgetting + a * x * x * p);
                self.weights[i][c] += k * (target[c] - self.weights[i][c] * x);
                self.covariance[i][c] = ((p - k * x * p) / self.forgetting).min(1e12);
            }
        }
    }

    /// Learned weights (N × 6), in the execution frame.
    pub fn weights(&self) -> &[Vector6<f64>] {
        &self.weights
    }

    /// The corrected skill: `w ← w + S⁻¹ h` per basis, with S_p, S_o the spatial scalings the
    /// correction was recorded under (`CartesianDmp::position_scaling` / `orientation_scaling`).
    pub fn fold_into(&self, model: &CartesianModel, scale_p: &Matrix3<f64>, scale_o: &Matrix3<f64>) -> Result<CartesianModel, Error> {
        fold_weights(model, &self.weights, self.mask[3..].iter().any(|m| *m), scale_p, scale_o)
    }
}

/// `w ← w + S⁻¹ h` per basis function: adds correction weights `h` (execution frame, the
/// skill's basis) to `model`'s, undoing the spatial scalings S_p, S_o the correction was recorded
/// under. `orientation` says whether any orientation DoF was corrected (S_o is inverted only then).
pub fn fold_weights(
    model: &CartesianModel,
    h: &[Vector6<f64>],
    orientation: bool,
    scale_p: &Matrix3<f64>,
    scale_o: &Matrix3<f64>,
) -> Result<CartesianModel, Error> {
    if h.len() != model.weights.len() {
        return Err(Error::SizeMismatch { field: "correction weights", expected: model.weights.len(), got: h.len() });
    }
    let inv_p = scale_p.try_inverse().ok_or(Error::InvalidConfig { field: "scale_p", reason: "singular spatial scaling (goal == start)".into() })?;
    let inv_o = if orientation {
        scale_o.try_inverse().ok_or(Error::InvalidConfig { field: "scale_o", reason: "singular spatial scaling".into() })?
    } else {
        Matrix3::identity()
    };
    let mut out = model.clone();
    for (w, h) in out.weights.iter_mut().zip(h) {
        let hp = inv_p * h.fixed_rows::<3>(0);
        let ho = inv_o * h.fixed_rows::<3>(3);
        // Masked-out DoFs have h = 0 in the execution frame; S⁻¹ may mix axes, so add all.
        for c in 0..3 {
            w[c] += hp[c];
            w[c + 3] += ho[c];
        }
    }
    Ok(out)
}
