//! Canonical system and Gaussian radial basis functions shared by every DMP in the crate.

use crate::error::Error;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// Arguments `h(x−c)²` beyond this (relative to the nearest basis) contribute < e⁻³⁰ (1e-13) and are skipped.
const NEGLIGIBLE_EXPONENT: f64 = 30.0;

/// The canonical system `τ ẋ = −α_x x / (1 + α_e ε²)` (thesis eq. 4.8 with the phase-stopping
/// coupling of Ijspeert et al. 2013, §3.1, where ε is the tracking error).
///
/// It is *integrated* step by step (not evaluated in closed form) so that τ may change online
/// (temporal coupling, eq. 4.20) and the phase may be slowed by tracking error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CanonicalSystem {
    /// Decay gain α_x (> 0): the phase reaches `exp(−α_x)` at t = τ when nothing slows it.
    pub alpha_x: f64,
    /// Phase-stopping gain α_e \[1/m²\] (≥ 0; 0 disables phase stopping).
    pub phase_stop_gain: f64,
}

impl Default for CanonicalSystem {
    fn default() -> Self {
        // x(τ) = 1 % : the forcing term has faded when the demonstrated duration has elapsed.
        CanonicalSystem { alpha_x: 100f64.ln(), phase_stop_gain: 0.0 }
    }
}

impl CanonicalSystem {
    /// Checks the gains.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.alpha_x.is_finite() && self.alpha_x > 0.0) {
            return Err(Error::InvalidConfig { field: "alpha_x", reason: format!("must be > 0, got {}", self.alpha_x) });
        }
        if !(self.phase_stop_gain.is_finite() && self.phase_stop_gain >= 0.0) {
            return Err(Error::InvalidConfig {
                field: "phase_stop_gain",
                reason: format!("must be ≥ 0, got {}", self.phase_stop_gain),
            });
        }
        Ok(())
    }

    /// Phase x at normalised canonical time s = t/τ: `exp(−α_x s)`.
    pub fn phase_at(&self, s: f64) -> f64 {
        (-self.alpha_x * s).exp()
    }

    /// Advance of normalised canonical time s over `dt` at temporal scale `tau` with tracking error
    /// `tracking_error` \[m\]: `Δs = dt / (τ (1 + α_e ε²))`.
    pub fn advance(&self, dt: f64, tau: f64, tracking_error: f64) -> f64 {
        dt / (tau * (1.0 + self.phase_stop_gain * tracking_error * tracking_error))
    }
}

/// Gaussian basis `ψ_i(x) = exp(−h_i (x − c_i)²)` (thesis eq. 4.7 / 4.25), centres spaced evenly in
/// time (`c_i = exp(−α_x i/(N−1))`), width `h_i = 1/(c_i − c_{i+1})²`.
#[derive(Debug, Clone, PartialEq)]
pub struct Basis {
    centres: Vec<f64>,
    widths: Vec<f64>,
    /// (N−1)/α_x: maps −ln x to the (fractional) index of the nearest centre.
    index_per_log: f64,
}

/// Basis functions further than this many indices from the nearest centre are never evaluated
/// (their exponent exceeds the cut-off by construction: neighbours k apart have h(x−c)² ≳ k²/1.3).
const WINDOW: usize = 8;
/// Most basis functions [`Basis::active_into`] can return (the window's width).
pub const MAX_ACTIVE: usize = 2 * WINDOW + 1;

impl Basis {
    /// `n` basis functions (n ≥ 2) for a canonical system with gain `alpha_x`.
    pub fn new(n: usize, alpha_x: f64) -> Result<Basis, Error> {
        if n < 2 {
            return Err(Error::InvalidConfig { field: "basis", reason: format!("need at least 2 basis functions, got {n}") });
        }
        if n > 10_000 {
            return Err(Error::InvalidConfig { field: "basis", reason: format!("at most 10000 basis functions, got {n}") });
        }
        let centres: Vec<f64> = (0..n).map(|i| (-alpha_x * i as f64 / (n - 1) as f64).exp()).collect();
        let mut widths = Vec::with_capacity(n);
        for i in 0..n - 1 {
            let d = centres[i] - centres[i + 1];
            widths.push(1.0 / (d * d));
        }
        widths.push(widths[n - 2]);
        Ok(Basis { centres, widths, index_per_log: (n - 1) as f64 / alpha_x })
    }

    /// Number of basis functions N.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Always false (N ≥ 2).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Index range around the nearest centre that can contribute, and the smallest exponent
    /// h_i(x−c_i)² in it (used to rescale so the normalised activations never underflow to 0/0
    /// far beyond the last centre). Centres are evenly spaced in ln x, so the nearest index is
    /// found with one logarithm instead of a scan.
    #[inline]
    fn window(&self, x: f64) -> (usize, usize, f64) {
        let n = self.centres.len();
        let k = if x > 0.0 { (-x.ln() * self.index_per_log).round().clamp(0.0, (n - 1) as f64) as usize } else { n - 1 };
        let lo = k.saturating_sub(WINDOW);
        let hi = (k + WINDOW + 1).min(n);
        let mut m = f64::INFINITY;
        for i in lo..hi {
            let d = x - self.centres[i];
            m = m.min(self.widths[i] * d * d);
        }
        (lo, hi, m)
    }

    /// Forcing term `x · Σψ_i w_i / Σψ_i` (thesis eq. 4.6 without the goal scaling, which the
    /// caller applies). Allocation-free; `weights.len()` must equal `len()`.
    #[inline]
    pub fn forcing<const D: usize>(&self, x: f64, weights: &[SVector<f64, D>]) -> SVector<f64, D> {
        self.normalised_sum(x, weights, SVector::<f64, D>::zeros())
    }

    /// Scalar-weight variant of [`Basis::forcing`] for one DoF.
    #[inline]
    pub fn forcing_scalar(&self, x: f64, weights: &[f64]) -> f64 {
        self.normalised_sum(x, weights, 0.0)
    }

    /// `x · Σψ_i w_i / Σψ_i` over the window of non-negligible activations, for any weight type.
    #[inline]
    fn normalised_sum<T>(&self, x: f64, weights: &[T], zero: T) -> T
    where
        T: Copy + std::ops::AddAssign + std::ops::Mul<f64, Output = T>,
    {
        let (lo, hi, m) = self.window(x);
        let mut num = zero;
        let mut den = 0.0;
        for ((c, h), w) in self.centres[lo..hi].iter().zip(&self.widths[lo..hi]).zip(&weights[lo..hi]) {
            let d = x - c;
            let a = h * d * d - m;
            if a < NEGLIGIBLE_EXPONENT {
                let psi = (-a).exp();
                num += *w * psi;
                den += psi;
            }
        }
        num * (x / den)
    }

    /// Normalised activations `ψ_i(x)/Σψ` of the non-negligible window only: `out[k]` is basis
    /// function `lo + k` for k < `hi − lo`; returns `(lo, hi)`. The batch regression's inner
    /// loop: unlike [`Basis::normalized_into`] it touches no more than [`MAX_ACTIVE`] entries.
    #[inline]
    pub fn active_into(&self, x: f64, out: &mut [f64; MAX_ACTIVE]) -> (usize, usize) {
        let (wlo, whi, m) = self.window(x);
        let (mut lo, mut hi) = (whi, wlo);
        let mut den = 0.0;
        for i in wlo..whi {
            let d = x - self.centres[i];
            let a = self.widths[i] * d * d - m;
            if a < NEGLIGIBLE_EXPONENT {
                let psi = (-a).exp();
                out[i - wlo] = psi;
                den += psi;
                lo = lo.min(i);
                hi = i + 1;
            } else {
                out[i - wlo] = 0.0;
            }
        }
        let inv = 1.0 / den;
        // Shift the kept range to the front: index k is read at k + (lo − wlo) ≥ k, before any
        // write reaches it.
        let shift = lo - wlo;
        for k in 0..hi - lo {
            out[k] = out[k + shift] * inv;
        }
        (lo, hi)
    }

    /// Normalised activations `ψ_i(x)/Σψ` into `out` (len N); returns the index range `[lo, hi)`
    /// outside which they are negligible (< e⁻³⁰). Allocation-free.
    pub fn normalized_into(&self, x: f64, out: &mut [f64]) -> (usize, usize) {
        let (wlo, whi, m) = self.window(x);
        let mut den = 0.0;
        let (mut lo, mut hi) = (usize::MAX, 0);
        out.iter_mut().for_each(|v| *v = 0.0);
        for i in wlo..whi {
            let (c, h) = (self.centres[i], self.widths[i]);
            let d = x - c;
            let a = h * d * d - m;
            if a < NEGLIGIBLE_EXPONENT {
                let psi = (-a).exp();
                out[i] = psi;
                den += psi;
                lo = lo.min(i);
                hi = hi.max(i + 1);
            } else {
                out[i] = 0.0;
            }
        }
        for v in &mut out[lo..hi] {
            *v /= den;
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    #[test]
    fn forcing_is_finite_far_past_the_last_centre() {
        let b = Basis::new(400, 100f64.ln()).unwrap();
        let w: Vec<Vector1<f64>> = (0..400).map(|i| Vector1::new(i as f64)).collect();
        for &x in &[1.0, 0.5, 0.01, 1e-6, 1e-30, 0.0] {
            let f = b.forcing(x, &w);
            assert!(f[0].is_finite(), "x = {x}");
        }
        // Constant weights give x · w exactly (partition of unity).
        let w1: Vec<Vector1<f64>> = vec![Vector1::new(2.0); 400];
        assert!((b.forcing(0.3, &w1)[0] - 0.6).abs() < 1e-12);
    }

    #[test]
    fn window_matches_a_full_scan() {
        for &n in &[2usize, 5, 50, 300] {
            let b = Basis::new(n, 100f64.ln()).unwrap();
            let w: Vec<Vector1<f64>> = (0..n).map(|i| Vector1::new((i as f64 * 0.7).sin())).collect();
            for k in 0..=200 {
                let x = (-(k as f64) * 0.03).exp();
                // Full scan reference.
                let (mut num, mut den) = (0.0, 0.0);
                let m = (0..n).map(|i| b.widths[i] * (x - b.centres[i]).powi(2)).fold(f64::INFINITY, f64::min);
                for i in 0..n {
                    let p = (-(b.widths[i] * (x - b.centres[i]).powi(2) - m)).exp();
                    num += p * w[i][0];
                    den += p;
                }
                let reference = x * num / den;
                assert!((b.forcing(x, &w)[0] - reference).abs() < 1e-9, "n {n} x {x}");
            }
        }
    }

    #[test]
    fn active_window_equals_the_full_activations() {
        for &n in &[2usize, 7, 50, 300] {
            let b = Basis::new(n, 100f64.ln()).unwrap();
            let mut full = vec![0.0; n];
            let mut win = [0.0; MAX_ACTIVE];
            for k in 0..=300 {
                let x = (-(k as f64) * 0.02).exp();
                let (lo, hi) = b.normalized_into(x, &mut full);
                let (wlo, whi) = b.active_into(x, &mut win);
                assert_eq!((lo, hi), (wlo, whi), "n {n} x {x}");
                for i in lo..hi {
                    assert!((full[i] - win[i - lo]).abs() < 1e-15, "n {n} x {x} i {i}");
                }
            }
        }
    }

    #[test]
    fn rejects_bad_sizes() {
        assert!(Basis::new(1, 1.0).is_err());
        assert!(CanonicalSystem { alpha_x: -1.0, phase_stop_gain: 0.0 }.validate().is_err());
    }
}
