//! A 7-channel joint velocity estimator for users who only have quantised joint positions.
//!
//! Each joint runs a steady-state Kalman filter on the white-noise-jerk (constant acceleration)
//! model x = (q, q̇, q̈), F = [[1, T, T²/2], [0, 1, T], [0, 0, 1]],
//! Q = σ_j²·[[T⁵/20, T⁴/8, T³/6], [T⁴/8, T³/3, T²/2], [T³/6, T²/2, T]] (Bar-Shalom, Li,
//! Kirubarajan, *Estimation with Applications to Tracking and Navigation*, 2001, §6.2.3),
//! measurement H = [1 0 0] with the variance of uniform quantisation R = Δ²/12 (Widrow &
//! Kollár, *Quantization Noise*, 2008, ch. 4). The gain K is the steady-state solution of the
//! Riccati recursion, computed once at construction, so a step is the α-β-γ filter
//! x ← F·x; x ← x + K·(q_meas − x₀): no allocation, no matrix inverse at run time.
//!
//! The jerk spectral density is set from a bandwidth: σ_j² = R·(2π f)⁶ makes the filter's
//! characteristic frequency ≈ f (the ratio (σ_j²/R)^(1/6) is the corner of the steady-state
//! transfer function). The model is type 3: a constant-acceleration motion is tracked without
//! lag; lag grows with jerk / bandwidth³. Quantisation noise on q̇ falls with lower bandwidth.

use crate::Vector7;

/// Default bandwidth [Hz].
pub const DEFAULT_BANDWIDTH_HZ: f64 = 50.0;
/// Position noise assumed when the encoder resolution is 0 (an exact encoder) [rad].
const MIN_NOISE_STD: f64 = 1e-7;

/// The estimator (see the module doc).
#[derive(Debug, Clone)]
pub struct VelocityEstimator {
    dt: f64,
    gain: [f64; 3],
    q: Vector7,
    dq: Vector7,
    ddq: Vector7,
    started: bool,
    rejected: u64,
}

impl VelocityEstimator {
    /// An estimator for period `dt` [s], encoder resolution `resolution` [rad] (0: exact) and
    /// bandwidth `bandwidth_hz` (finite, > 0, below the Nyquist rate 1/(2 dt)).
    pub fn new(dt: f64, resolution: f64, bandwidth_hz: f64) -> Result<Self, crate::ConfigError> {
        crate::check_pos("estimator.dt", dt)?;
        if !(resolution.is_finite() && resolution >= 0.0) {
            return Err(crate::ConfigError { field: "estimator.resolution".into(), reason: "must be finite and ≥ 0" });
        }
        if !(bandwidth_hz.is_finite() && bandwidth_hz > 0.0 && bandwidth_hz < 0.5 / dt) {
            return Err(crate::ConfigError { field: "estimator.bandwidth_hz".into(), reason: "must be finite, > 0 and < 1/(2·dt)" });
        }
        let r = (resolution * resolution / 12.0).max(MIN_NOISE_STD * MIN_NOISE_STD);
        let w = 2.0 * std::f64::consts::PI * bandwidth_hz;
        let qj = r * w.powi(6);
        Ok(VelocityEstimator {
            dt,
            gain: steady_state_gain(dt, qj, r),
            q: Vector7::zeros(),
            dq: Vector7::zeros(),
            ddq: Vector7::zeros(),
            started: false,
            rejected: 0,
        })
    }

    /// The steady-state Kalman gain (position, velocity, acceleration rows).
    pub fn gain(&self) -> [f64; 3] {
        self.gain
    }

    /// Starts from rest at the next measurement.
    pub fn reset(&mut self) {
        self.started = false;
    }

    /// One cycle with measured positions `q` [rad]; returns the velocity estimate [rad/s].
    /// A non-finite entry only predicts that joint (counted in [`Self::rejected`]).
    pub fn step(&mut self, q: &Vector7) -> &Vector7 {
        if !self.started {
            if q.iter().all(|v| v.is_finite()) {
                self.q = *q;
                self.dq.fill(0.0);
                self.ddq.fill(0.0);
                self.started = true;
            } else {
                self.rejected += 1;
            }
            return &self.dq;
        }
        let t = self.dt;
        let mut bad = false;
        for i in 0..7 {
            // predict
            let qp = self.q[i] + t * self.dq[i] + 0.5 * t * t * self.ddq[i];
            let vp = self.dq[i] + t * self.ddq[i];
            let ap = self.ddq[i];
            if q[i].is_finite() {
                let e = q[i] - qp;
                self.q[i] = qp + self.gain[0] * e;
                self.dq[i] = vp + self.gain[1] * e;
                self.ddq[i] = ap + self.gain[2] * e;
            } else {
                bad = true;
                self.q[i] = qp;
                self.dq[i] = vp;
            }
        }
        if bad {
            self.rejected += 1;
        }
        &self.dq
    }

    /// Last velocity estimate [rad/s].
    pub fn velocity(&self) -> &Vector7 {
        &self.dq
    }
    /// Last acceleration estimate [rad/s²].
    pub fn acceleration(&self) -> &Vector7 {
        &self.ddq
    }
    /// Last filtered position [rad].
    pub fn position(&self) -> &Vector7 {
        &self.q
    }
    /// Steps with a non-finite measurement.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

/// Steady-state Kalman gain of the white-noise-jerk model (module doc), by iterating the
/// Riccati recursion to convergence.
fn steady_state_gain(t: f64, qj: f64, r: f64) -> [f64; 3] {
    type M3 = nalgebra::Matrix3<f64>;
    let f = M3::new(1.0, t, 0.5 * t * t, 0.0, 1.0, t, 0.0, 0.0, 1.0);
    let (t2, t3, t4, t5) = (t * t, t * t * t, t.powi(4), t.powi(5));
    let q = M3::new(t5 / 20.0, t4 / 8.0, t3 / 6.0, t4 / 8.0, t3 / 3.0, t2 / 2.0, t3 / 6.0, t2 / 2.0, t) * qj;
    let mut p = M3::identity() * r;
    let mut k = nalgebra::Vector3::zeros();
    for _ in 0..100_000 {
        let pp = f * p * f.transpose() + q;
        let s = pp[(0, 0)] + r;
        let k_new = pp.column(0) / s;
        let mut pn = pp - k_new * pp.row(0);
        pn = (pn + pn.transpose()) * 0.5;
        let done = (k_new - k).amax() <= 1e-15 * k_new.amax().max(1e-300);
        p = pn;
        k = k_new;
        if done {
            break;
        }
    }
    [k[0], k[1], k[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_acceleration_is_tracked_without_lag() {
        let mut e = VelocityEstimator::new(1e-3, 0.0, 50.0).unwrap();
        let a = 2.0;
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            e.step(&Vector7::repeat(0.1 + 0.5 * a * t * t));
        }
        let t = 2999.0 * 1e-3;
        assert!((e.velocity()[0] - a * t).abs() < 1e-6, "{} vs {}", e.velocity()[0], a * t);
        assert!((e.acceleration()[3] - a).abs() < 1e-4);
        let [k0, k1, k2] = e.gain();
        assert!(k0 > 0.0 && k0 < 1.0 && k1 > 0.0 && k2 > 0.0);
        assert!(VelocityEstimator::new(1e-3, 2e-5, 600.0).is_err());
        assert!(VelocityEstimator::new(1e-3, f64::NAN, 50.0).is_err());
    }
}
