//! Force/wrench DMP: a D-dimensional (1–6) force or wrench profile as a skill (the thesis' rolling
//! force along z, §5.4, and the layup contact force, §7.5). Same error dynamics as the motion
//! DMPs (eqs. 4.11–4.12 on y = force), its own canonical system; the output is the desired wrench
//! `S_d(t)` of the hybrid force/position controller (eqs. 5.15–5.19) on the force-controlled DoFs.
//!
//! Forces often start and end at zero, so the default scaling is [`ScalingMode::Identity`]
//! (the learned profile is kept, the goal moves the end level); `Diagonal` rescales per component.

use crate::basis::{Basis, CanonicalSystem};
use crate::error::{check_finite, Error};
use crate::learn::{ridge_fit, smooth_differentiate, DEFAULT_CUTOFF_PER_BASIS_RATE};
use crate::transform::{critically_damped_step, spatial_scaling_diag, validate_alpha_z, ScalingMode};
use nalgebra::SVector;

/// A learned force profile of D components (N for forces, N·m for torques).
#[derive(Debug, Clone, PartialEq)]
pub struct ForceModel<const D: usize> {
    /// α_z (β_z = α_z/4).
    pub alpha_z: f64,
    /// Canonical gain α_x.
    pub alpha_x: f64,
    /// Scaling mode for new start/goal levels.
    pub scaling: ScalingMode,
    /// Basis.
    pub basis: Basis,
    /// Weights, N rows of D.
    pub weights: Vec<SVector<f64, D>>,
    /// Demonstrated initial value.
    pub demo_start: SVector<f64, D>,
    /// Demonstrated final value.
    pub demo_goal: SVector<f64, D>,
    /// Demonstrated duration \[s\].
    pub demo_duration: f64,
}

/// Learns a force profile sampled uniformly (`dt` \[s\]) with `n_basis` basis functions; the profile
/// is smoothed (cutoff `0.5·N/T` Hz, as for motion) before differentiation.
pub fn fit_force<const D: usize>(samples: &[SVector<f64, D>], dt: f64, n_basis: usize, scaling: ScalingMode) -> Result<ForceModel<D>, Error> {
    if samples.len() < 5 {
        return Err(Error::InvalidDemo { reason: format!("need at least 5 samples, got {}", samples.len()) });
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::InvalidConfig { field: "dt", reason: format!("must be > 0, got {dt}") });
    }
    for s in samples {
        check_finite("force sample", s.as_slice())?;
    }
    let alpha_z = 60.0;
    let alpha_x = CanonicalSystem::default().alpha_x;
    let basis = Basis::new(n_basis, alpha_x)?;
    let duration = dt * (samples.len() - 1) as f64;
    let (y, yd, ydd) = smooth_differentiate(samples, dt, DEFAULT_CUTOFF_PER_BASIS_RATE * n_basis as f64 / duration);
    let (start, goal) = (y[0], y[y.len() - 1]);
    let demo = goal - start;
    let beta = alpha_z / 4.0;
    let mut divisor = SVector::<f64, D>::repeat(1.0);
    if scaling == ScalingMode::Diagonal {
        for c in 0..D {
            if demo[c].abs() > crate::transform::MIN_DISPLACEMENT {
                divisor[c] = demo[c];
            }
        }
    }
    let targets: Vec<SVector<f64, D>> = (0..y.len())
        .map(|i| {
            let e = goal - y[i];
            let (ed, edd) = (-yd[i], -ydd[i]);
            (edd * (duration * duration) + (e * beta + ed * duration) * alpha_z).component_div(&divisor)
        })
        .collect();
    let weights = ridge_fit(&basis, alpha_x, &targets, 1e-9)?;
    Ok(ForceModel { alpha_z, alpha_x, scaling, basis, weights, demo_start: start, demo_goal: goal, demo_duration: duration })
}

/// Rollout state of a force DMP.
#[derive(Debug, Clone)]
pub struct ForceDmp<const D: usize> {
    dt: f64,
    tau: f64,
    s: f64,
    x: f64,
    value: SVector<f64, D>,
    rate: SVector<f64, D>,
    goal: SVector<f64, D>,
    scale: SVector<f64, D>,
}

impl<const D: usize> ForceDmp<D> {
    /// A rollout from the demonstrated start to `goal` over `duration` \[s\] (None = demo's), period `dt`.
    pub fn new(model: &ForceModel<D>, dt: f64, duration: Option<f64>) -> Result<ForceDmp<D>, Error> {
        validate_alpha_z(model.alpha_z)?;
        let tau = duration.unwrap_or(model.demo_duration);
        if !(dt.is_finite() && dt > 0.0 && tau.is_finite() && tau > 0.0) {
            return Err(Error::InvalidConfig { field: "dt/duration", reason: "must be > 0".into() });
        }
        let mut d = ForceDmp { dt, tau, s: 0.0, x: 1.0, value: model.demo_start, rate: SVector::zeros(), goal: model.demo_goal, scale: SVector::repeat(1.0) };
        d.reset(model, &model.demo_start, &model.demo_goal)?;
        Ok(d)
    }

    /// Restarts from `start` (at rest) towards `goal`.
    pub fn reset(&mut self, model: &ForceModel<D>, start: &SVector<f64, D>, goal: &SVector<f64, D>) -> Result<(), Error> {
        check_finite("start", start.as_slice())?;
        check_finite("goal", goal.as_slice())?;
        self.value = *start;
        self.rate = SVector::zeros();
        self.goal = *goal;
        self.scale = spatial_scaling_diag(model.scaling, &(model.demo_goal - model.demo_start), &(goal - start));
        self.s = 0.0;
        self.x = 1.0;
        Ok(())
    }

    /// One period; returns the desired wrench components. Allocation-free.
    pub fn step(&mut self, model: &ForceModel<D>) -> SVector<f64, D> {
        let ds = self.dt / self.tau;
        let x_mid = self.x * (-0.5 * model.alpha_x * ds).exp();
        let f = model.basis.forcing(x_mid, &model.weights).component_mul(&self.scale);
        let e = self.goal - self.value;
        let z = -self.rate * self.tau;
        let (e1, z1) = critically_damped_step(&e, &z, &f, model.alpha_z, ds);
        self.value = self.goal - e1;
        self.rate = -z1 / self.tau;
        self.s += ds;
        self.x *= (-model.alpha_x * ds).exp();
        self.value
    }

    /// Normalised canonical time (1 at the demonstrated end).
    pub fn canonical_time(&self) -> f64 {
        self.s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    #[test]
    fn reproduces_a_pressing_profile_and_rescales_its_level() {
        // Rolling force along z: ramp to −15 N, hold with a ripple, release to −2 N.
        let dt = 1e-3;
        let n = 3001;
        let prof: Vec<Vector1<f64>> = (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                let ramp = 1.0 / (1.0 + (-(t - 0.5) * 12.0).exp());
                let release = 1.0 / (1.0 + (-(t - 2.2) * 12.0).exp());
                Vector1::new(-15.0 * ramp * (1.0 - release) - 2.0 * release + 0.8 * (6.0 * t).sin() * ramp * (1.0 - release))
            })
            .collect();
        let m = fit_force(&prof, dt, 60, ScalingMode::Identity).unwrap();
        let mut d = ForceDmp::new(&m, dt, None).unwrap();
        let mut max_err: f64 = 0.0;
        for (i, p) in prof.iter().enumerate().skip(1) {
            let v = d.step(&m);
            max_err = max_err.max((v - p).abs()[0]);
            assert!(i > 0);
        }
        assert!(max_err < 0.05, "force reproduction error {max_err} N");
        // New end level: reached at the end.
        d.reset(&m, &m.demo_start, &Vector1::new(-5.0)).unwrap();
        let mut last = 0.0;
        for _ in 1..n + 1500 {
            last = d.step(&m)[0];
        }
        d.reset(&m, &m.demo_start, &m.demo_goal).unwrap();
        let mut last2 = 0.0;
        for _ in 1..n + 1500 {
            last2 = d.step(&m)[0];
        }
        assert!((last + 5.0).abs() < 1e-3, "new level {last}");
        assert!((last2 - m.demo_goal[0]).abs() < 1e-3, "demo level {last2}");
    }
}
