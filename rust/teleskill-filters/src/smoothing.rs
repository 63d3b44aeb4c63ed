//! Reference smoothing between a learned policy and the controller (thesis Ch. 8, the
//! "trajectory smooth process" that raised the phantom success rate from 75 % to 90 %):
//! online, a critically-damped second-order reference filter with velocity/acceleration
//! limits and a jerk-limited third-order one; offline, a Savitzky–Golay smoother.

use crate::error::{check_positive, Error, Result, Status};
use nalgebra::{DMatrix, SVector};

/// Configuration of [`CriticallyDampedFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticallyDampedConfig {
    /// Sample time \[s\].
    pub dt: f64,
    /// Natural frequency ω \[rad/s\]; the step response reaches 95 % after ≈ 4.74/ω.
    pub natural_frequency: f64,
    /// Per-axis speed limit \[unit/s\]; `f64::INFINITY` for none.
    pub max_velocity: f64,
    /// Per-axis acceleration limit \[unit/s²\]; `f64::INFINITY` for none.
    pub max_acceleration: f64,
}

impl CriticallyDampedConfig {
    pub fn validate(&self) -> Result<()> {
        check_positive(self.dt, "dt")?;
        check_positive(self.natural_frequency, "natural_frequency")?;
        for (v, field) in [(self.max_velocity, "max_velocity"), (self.max_acceleration, "max_acceleration")] {
            if v.is_nan() || v <= 0.0 {
                return Err(Error::OutOfRange { field, reason: "must be > 0 (or infinite for no limit)" });
            }
        }
        Ok(())
    }
}

/// Online reference filter `ẍ = ω²(r − x) − 2ω ẋ` on `N` axes (critical damping ζ = 1: the
/// fastest response without overshoot to a step in `r`).
///
/// Discretised exactly (zero-order hold on `r`): with `e = x − r`, the solution over one step is
/// `e⁺ = (e + (v + ωe)·dt)·e^{−ω dt}`, `v⁺ = (v − ω(v + ωe)·dt)·e^{−ω dt}`. When the implied
/// acceleration `(v⁺ − v)/dt` or the speed `v⁺` exceeds its limit on an axis, that axis is
/// instead advanced with the clamped acceleration/velocity (trapezoidal position update).
#[derive(Debug, Clone)]
pub struct CriticallyDampedFilter<const N: usize> {
    config: CriticallyDampedConfig,
    decay: f64,
    position: SVector<f64, N>,
    velocity: SVector<f64, N>,
}

impl<const N: usize> CriticallyDampedFilter<N> {
    /// Starts at rest at `initial`.
    pub fn new(config: CriticallyDampedConfig, initial: SVector<f64, N>) -> Result<Self> {
        config.validate()?;
        if initial.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "initial" });
        }
        Ok(Self { decay: (-config.natural_frequency * config.dt).exp(), config, position: initial, velocity: SVector::zeros() })
    }

    pub fn position(&self) -> &SVector<f64, N> {
        &self.position
    }
    pub fn velocity(&self) -> &SVector<f64, N> {
        &self.velocity
    }

    /// Advances one sample towards `target`; a non-finite target is rejected and the state kept.
    pub fn step(&mut self, target: &SVector<f64, N>) -> Status {
        if target.iter().any(|v| !v.is_finite()) {
            return Status::RejectedNonFinite;
        }
        let (w, dt) = (self.config.natural_frequency, self.config.dt);
        let (vmax, amax) = (self.config.max_velocity, self.config.max_acceleration);
        for i in 0..N {
            let e = self.position[i] - target[i];
            let v = self.velocity[i];
            let c = v + w * e;
            let e_next = (e + c * dt) * self.decay;
            let v_next = (v - w * c * dt) * self.decay;
            let a = (v_next - v) / dt;
            if a.abs() <= amax && v_next.abs() <= vmax {
                self.position[i] = target[i] + e_next;
                self.velocity[i] = v_next;
            } else {
                let v_limited = (v + a.clamp(-amax, amax) * dt).clamp(-vmax, vmax);
                self.position[i] += 0.5 * (v + v_limited) * dt;
                self.velocity[i] = v_limited;
            }
        }
        Status::Updated
    }
}

/// Configuration of [`JerkLimitedFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JerkLimitedConfig {
    /// Sample time \[s\].
    pub dt: f64,
    /// Triple-pole frequency ω \[rad/s\] of the unconstrained response.
    pub natural_frequency: f64,
    /// Per-axis limits \[unit/s, unit/s², unit/s³\]; `f64::INFINITY` for none (jerk must be finite).
    pub max_velocity: f64,
    pub max_acceleration: f64,
    pub max_jerk: f64,
}

impl JerkLimitedConfig {
    pub fn validate(&self) -> Result<()> {
        check_positive(self.dt, "dt")?;
        check_positive(self.natural_frequency, "natural_frequency")?;
        check_positive(self.max_jerk, "max_jerk")?;
        for (v, field) in [(self.max_velocity, "max_velocity"), (self.max_acceleration, "max_acceleration")] {
            if v.is_nan() || v <= 0.0 {
                return Err(Error::OutOfRange { field, reason: "must be > 0 (or infinite for no limit)" });
            }
        }
        Ok(())
    }
}

/// Online jerk-limited reference filter on `N` axes: a third-order tracker with a triple pole
/// at −ω, `j = −ω³(x − r) − 3ω² ẋ − 3ω ẍ`, whose jerk is saturated to ±`max_jerk` and further
/// bounded so that the acceleration stays within ±`max_acceleration` and within the braking
/// envelope `|ẍ| ≤ √(2·j_max·(v_max ∓ ẋ))` — the acceleration from which full jerk brings ẍ
/// to zero exactly at the speed limit (the time-optimal braking curve of third-order
/// trajectory generators, e.g. Kröger & Wahl 2010, Reflexxes). Each sample integrates the
/// constant jerk exactly: `x += v dt + a dt²/2 + j dt³/6`, `v += a dt + j dt²/2`, `a += j dt`.
#[derive(Debug, Clone)]
pub struct JerkLimitedFilter<const N: usize> {
    config: JerkLimitedConfig,
    position: SVector<f64, N>,
    velocity: SVector<f64, N>,
    acceleration: SVector<f64, N>,
}

impl<const N: usize> JerkLimitedFilter<N> {
    /// Starts at rest at `initial`.
    pub fn new(config: JerkLimitedConfig, initial: SVector<f64, N>) -> Result<Self> {
        config.validate()?;
        if initial.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "initial" });
        }
        Ok(Self { config, position: initial, velocity: SVector::zeros(), acceleration: SVector::zeros() })
    }

    pub fn position(&self) -> &SVector<f64, N> {
        &self.position
    }
    pub fn velocity(&self) -> &SVector<f64, N> {
        &self.velocity
    }
    pub fn acceleration(&self) -> &SVector<f64, N> {
        &self.acceleration
    }

    /// Advances one sample towards `target`; a non-finite target is rejected and the state kept.
    pub fn step(&mut self, target: &SVector<f64, N>) -> Status {
        if target.iter().any(|v| !v.is_finite()) {
            return Status::RejectedNonFinite;
        }
        let c = &self.config;
        let (w, dt, jmax) = (c.natural_frequency, c.dt, c.max_jerk);
        for i in 0..N {
            let (x, v, a) = (self.position[i], self.velocity[i], self.acceleration[i]);
            let j_des = -w * w * w * (x - target[i]) - 3.0 * w * w * v - 3.0 * w * a;
            let a_hi = c.max_acceleration.min((2.0 * jmax * (c.max_velocity - v).max(0.0)).sqrt());
            let a_lo = -c.max_acceleration.min((2.0 * jmax * (c.max_velocity + v).max(0.0)).sqrt());
            // Jerk that keeps the next acceleration inside [a_lo, a_hi], within ±j_max.
            let j_hi = ((a_hi - a) / dt).min(jmax).max(-jmax);
            let j_lo = ((a_lo - a) / dt).max(-jmax).min(jmax);
            let j = j_des.clamp(j_lo.min(j_hi), j_hi.max(j_lo));
            self.position[i] = x + v * dt + a * dt * dt / 2.0 + j * dt * dt * dt / 6.0;
            self.velocity[i] = v + a * dt + j * dt * dt / 2.0;
            self.acceleration[i] = a + j * dt;
        }
        Status::Updated
    }
}

/// Savitzky–Golay weights for evaluating the `deriv`-th derivative, at abscissa `eval_at`
/// (window index, 0…window−1), of the least-squares polynomial of degree `polyorder` fitted to
/// a window of equally spaced samples `delta` apart (Savitzky & Golay 1964).
///
/// `weights[j]` multiplies sample `j` of the window. Abscissae are centred and scaled before the
/// fit so the normal equations stay well conditioned.
pub fn savgol_weights(window: usize, polyorder: usize, deriv: usize, delta: f64, eval_at: f64) -> Result<Vec<f64>> {
    validate_savgol(window, polyorder, delta)?;
    let centre = (window as f64 - 1.0) / 2.0;
    let scale = centre.max(1.0);
    let cols = polyorder + 1;
    let a = DMatrix::from_fn(window, cols, |j, k| ((j as f64 - centre) / scale).powi(k as i32));
    // Pseudo-inverse through the SVD: W = (AᵀA)⁻¹Aᵀ, (p+1)×window.
    let pinv = a.svd(true, true).pseudo_inverse(0.0).map_err(|_| Error::Degenerate { what: "Savitzky–Golay fit", reason: "SVD failed" })?;
    let u = (eval_at - centre) / scale;
    let mut weights = vec![0.0; window];
    if deriv > polyorder {
        return Ok(weights);
    }
    for k in deriv..cols {
        // d^deriv/du^deriv u^k = k!/(k−deriv)! u^(k−deriv)
        let falling: f64 = ((k - deriv + 1)..=k).map(|m| m as f64).product();
        let basis = falling * u.powi((k - deriv) as i32);
        for (j, w) in weights.iter_mut().enumerate() {
            *w += basis * pinv[(k, j)];
        }
    }
    let chain = (scale * delta).powi(deriv as i32);
    weights.iter_mut().for_each(|w| *w /= chain);
    Ok(weights)
}

/// Largest Savitzky–Golay window and polynomial order accepted: the weights need a
/// window × (order + 1) least-squares solve, so caller-chosen sizes are bounded (far beyond
/// any smoothing use) instead of growing without limit.
pub const SAVGOL_MAX_WINDOW: usize = 10_001;
pub const SAVGOL_MAX_POLYORDER: usize = 32;

fn validate_savgol(window: usize, polyorder: usize, delta: f64) -> Result<()> {
    if window % 2 == 0 || window == 0 {
        return Err(Error::OutOfRange { field: "window", reason: "must be odd" });
    }
    if window > SAVGOL_MAX_WINDOW {
        return Err(Error::OutOfRange { field: "window", reason: "must be at most SAVGOL_MAX_WINDOW (10001)" });
    }
    if polyorder > SAVGOL_MAX_POLYORDER {
        return Err(Error::OutOfRange { field: "polyorder", reason: "must be at most SAVGOL_MAX_POLYORDER (32)" });
    }
    if polyorder >= window {
        return Err(Error::OutOfRange { field: "polyorder", reason: "must be less than the window length" });
    }
    check_positive(delta, "delta")?;
    Ok(())
}

/// Offline Savitzky–Golay smoothing (or differentiation) of a uniformly sampled signal with
/// scipy's `mode='interp'` edge handling: the central `window/2` samples at each end are taken
/// from the polynomial fitted to the first/last full window. `x.len() ≥ window` is required.
pub fn savgol_filter(x: &[f64], window: usize, polyorder: usize, deriv: usize, delta: f64) -> Result<Vec<f64>> {
    validate_savgol(window, polyorder, delta)?;
    if x.len() < window {
        return Err(Error::TooFew { field: "samples (≥ window)", needed: window, got: x.len() });
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { field: "savgol input" });
    }
    let n = x.len();
    let half = window / 2;
    let centre = savgol_weights(window, polyorder, deriv, delta, half as f64)?;
    let mut y = vec![0.0; n];
    for i in half..n - half {
        y[i] = centre.iter().zip(&x[i - half..=i + half]).map(|(w, v)| w * v).sum();
    }
    for t in 0..half {
        let w = savgol_weights(window, polyorder, deriv, delta, t as f64)?;
        y[t] = w.iter().zip(&x[..window]).map(|(w, v)| w * v).sum();
        let w_end = savgol_weights(window, polyorder, deriv, delta, (window - half + t) as f64)?;
        y[n - half + t] = w_end.iter().zip(&x[n - window..]).map(|(w, v)| w * v).sum();
    }
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(limits: (f64, f64)) -> CriticallyDampedConfig {
        CriticallyDampedConfig { dt: 0.001, natural_frequency: 20.0, max_velocity: limits.0, max_acceleration: limits.1 }
    }

    #[test]
    fn step_response_is_exact_and_does_not_overshoot() {
        let mut f = CriticallyDampedFilter::<1>::new(cfg((f64::INFINITY, f64::INFINITY)), SVector::zeros()).unwrap();
        let r = SVector::from_element(0.3);
        let mut last = 0.0;
        for k in 1..=1000 {
            f.step(&r);
            let t = k as f64 * 0.001;
            let expect = 0.3 * (1.0 - (1.0 + 20.0 * t) * (-20.0 * t).exp());
            assert!((f.position()[0] - expect).abs() < 1e-12, "k={k}");
            assert!(f.position()[0] >= last && f.position()[0] <= 0.3);
            last = f.position()[0];
        }
    }

    #[test]
    fn limits_hold_and_nan_is_rejected() {
        let mut f = CriticallyDampedFilter::<2>::new(cfg((0.5, 2.0)), SVector::zeros()).unwrap();
        let r = SVector::from([1.0, -1.0]);
        for _ in 0..5000 {
            let v0 = *f.velocity();
            f.step(&r);
            for i in 0..2 {
                assert!(f.velocity()[i].abs() <= 0.5 + 1e-12);
                assert!(((f.velocity()[i] - v0[i]) / 0.001).abs() <= 2.0 + 1e-9);
            }
        }
        assert!((f.position() - r).amax() < 1e-3);
        let (p, v) = (*f.position(), *f.velocity());
        assert_eq!(f.step(&SVector::from([f64::NAN, 0.0])), Status::RejectedNonFinite);
        assert_eq!((*f.position(), *f.velocity()), (p, v));
        assert!(CriticallyDampedFilter::<1>::new(cfg((0.0, 1.0)), SVector::zeros()).is_err());
    }

    fn jerk_cfg(v: f64, a: f64, j: f64) -> JerkLimitedConfig {
        JerkLimitedConfig { dt: 0.001, natural_frequency: 10.0, max_velocity: v, max_acceleration: a, max_jerk: j }
    }

    #[test]
    fn jerk_filter_unconstrained_follows_the_triple_pole() {
        let mut f = JerkLimitedFilter::<1>::new(jerk_cfg(f64::INFINITY, f64::INFINITY, 1e9), SVector::zeros()).unwrap();
        let r = SVector::from_element(1.0);
        let mut worst = 0.0f64;
        let mut last = 0.0;
        for k in 1..=3000 {
            f.step(&r);
            let wt = 10.0 * k as f64 * 0.001;
            let exact = 1.0 - (-wt).exp() * (1.0 + wt + wt * wt / 2.0);
            worst = worst.max((f.position()[0] - exact).abs());
            assert!(f.position()[0] >= last - 1e-15 && f.position()[0] <= 1.0 + 1e-9, "k={k} {} {last}", f.position()[0]);
            last = f.position()[0];
        }
        // Forward (constant-jerk) discretisation at ω·dt = 0.01: first-order error ~ ω·dt, and
        // its poles are not exactly real, hence the 1e-9 overshoot allowance above.
        assert!(worst < 2e-3, "{worst}");
        assert!((f.position()[0] - 1.0).abs() < 1e-4);
    }

    #[test]
    fn jerk_filter_respects_limits() {
        let (vmax, amax, jmax) = (0.4, 1.5, 20.0);
        let mut f = JerkLimitedFilter::<2>::new(jerk_cfg(vmax, amax, jmax), SVector::zeros()).unwrap();
        let r = SVector::from([1.0, -0.3]);
        let (mut peak_v, mut peak_a) = (0.0f64, 0.0f64);
        for _ in 0..8000 {
            let a0 = *f.acceleration();
            f.step(&r);
            for i in 0..2 {
                assert!(((f.acceleration()[i] - a0[i]) / 0.001).abs() <= jmax * (1.0 + 1e-12));
                assert!(f.acceleration()[i].abs() <= amax + 1e-12);
                assert!(f.velocity()[i].abs() <= vmax + 0.02 * vmax, "{}", f.velocity()[i]);
                peak_v = peak_v.max(f.velocity()[i].abs());
                peak_a = peak_a.max(f.acceleration()[i].abs());
            }
        }
        assert!((f.position() - r).amax() < 1e-3, "{}", f.position());
        // The limits were active, not vacuous.
        assert!(peak_v > 0.9 * vmax && peak_a > 0.9 * amax, "{peak_v} {peak_a}");
        let (p, v) = (*f.position(), *f.velocity());
        assert_eq!(f.step(&SVector::from([0.0, f64::INFINITY])), Status::RejectedNonFinite);
        assert_eq!((*f.position(), *f.velocity()), (p, v));
        assert!(JerkLimitedFilter::<1>::new(jerk_cfg(1.0, 1.0, f64::INFINITY), SVector::zeros()).is_err());
    }

    #[test]
    fn savgol_reproduces_polynomials_of_its_order() {
        let x: Vec<f64> = (0..40).map(|i| { let t = i as f64 * 0.1; 1.0 - 2.0 * t + 0.5 * t * t * t }).collect();
        let y = savgol_filter(&x, 9, 3, 0, 0.1).unwrap();
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-10);
        }
        let dy = savgol_filter(&x, 9, 3, 1, 0.1).unwrap();
        for (i, d) in dy.iter().enumerate() {
            let t = i as f64 * 0.1;
            assert!((d - (-2.0 + 1.5 * t * t)).abs() < 1e-9, "{i}: {d}");
        }
        // Classic 5-point quadratic smoothing weights (−3, 12, 17, 12, −3)/35.
        let w = savgol_weights(5, 2, 0, 1.0, 2.0).unwrap();
        for (a, b) in w.iter().zip([-3.0, 12.0, 17.0, 12.0, -3.0]) {
            assert!((a - b / 35.0).abs() < 1e-14);
        }
        assert!(savgol_filter(&x, 8, 3, 0, 1.0).is_err());
        assert!(savgol_filter(&x, 5, 5, 0, 1.0).is_err());
        assert!(savgol_filter(&x[..3], 5, 2, 0, 1.0).is_err());
        assert!(savgol_filter(&[], 5, 2, 0, 1.0).is_err());
    }
}
