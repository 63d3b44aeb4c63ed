//! Joint friction: a smooth Stribeck model, its identification from a slow sweep, and a
//! feed-forward compensator.
//!
//! # Model
//! Per joint, the friction torque that opposes the joint velocity `v` [rad/s] is
//!
//! τ_f(v) = (F_c + (F_s − F_c)·exp(−(v/v_s)²)) · tanh(v/v_ε) + F_v·v
//!
//! — the static Stribeck curve of Olsson, Åström, Canudas de Wit, Gäfvert and Lischinsky,
//! "Friction models and friction compensation", Eur. J. Control 4(3), 1998, eq. (5) with
//! δ = 2, plus viscous friction, with the discontinuous sign(v) replaced by tanh(v/v_ε) (the
//! continuously differentiable regularisation of Makkar, Dixon, Sawyer and Hu, "A new
//! continuously differentiable friction model for control systems design", IEEE/ASME AIM
//! 2005, eq. (2)). F_c is the Coulomb level [N·m], F_s ≥ F_c the breakaway (static) level,
//! v_s the Stribeck velocity, F_v the viscous coefficient [N·m·s/rad] and v_ε the
//! regularisation velocity: below ≈ v_ε the model behaves as a stiff viscous damper of slope
//! F_s/v_ε instead of sticking. The plant ([`crate::sim`]) integrates it linearly implicitly,
//! so a small v_ε is stable at 1 kHz.
//!
//! The Franka Panda's identified friction (Gaz, Cognetti, Oliva, Robuffo Giordano, De Luca,
//! "Dynamic identification of the Franka Emika Panda robot with retrieval of feasible
//! parameters using penalty-based optimization", IEEE RA-L 4(4), 2019, Table III) is of this
//! size: a few tenths of a newton-metre of Coulomb friction per joint.
//!
//! # Identification ([`identify_sweep`])
//! At constant joint velocity the arm does not accelerate, so the motor torque minus the
//! modelled gravity (and Coriolis) torque equals τ_f(v) plus the gravity-model error. With v_ε
//! and F_s = F_c known or assumed, τ_f is linear in (F_c, F_v): τ_f = F_c·tanh(v/v_ε) + F_v·v;
//! the gravity error on a joint that moves alone is a·sin q + b·cos q, also linear. A
//! least-squares fit over the samples of a slow back-and-forth sweep at several speeds gives
//! all four (the constant-velocity friction experiment: Olsson et al. 1998 §7; the same
//! regression idea for the Panda: Gaz et al. 2019 §IV).
//!
//! # Compensation ([`FrictionCompensator`])
//! Feed-forward τ_ff = τ̂_f(v_ref) on a reference (desired) joint velocity, optionally blended
//! with the measured one; using the desired velocity avoids the chatter of compensating on a
//! noisy measured velocity near zero (Olsson et al. 1998 §6). The compensator is
//! allocation-free; the controller adds its output to the commanded torque.

/// Friction parameters of one joint (see the module doc for the model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointFriction {
    /// Coulomb level F_c [N·m].
    pub coulomb: f64,
    /// Breakaway (static) level F_s ≥ F_c [N·m]; equal to `coulomb` for no Stribeck hump.
    pub static_level: f64,
    /// Stribeck velocity v_s [rad/s] (> 0).
    pub stribeck_velocity: f64,
    /// Viscous coefficient F_v [N·m·s/rad].
    pub viscous: f64,
    /// Regularisation velocity v_ε of tanh(v/v_ε) [rad/s] (> 0).
    pub smoothing_velocity: f64,
}

/// Default regularisation velocity v_ε [rad/s]: friction reaches 76 % of F_c at 0.01 rad/s.
pub const DEFAULT_SMOOTHING_VELOCITY: f64 = 0.01;
/// Default Stribeck velocity v_s [rad/s] (only matters when F_s > F_c).
pub const DEFAULT_STRIBECK_VELOCITY: f64 = 0.05;

impl JointFriction {
    /// No friction.
    pub const NONE: JointFriction = JointFriction {
        coulomb: 0.0,
        static_level: 0.0,
        stribeck_velocity: DEFAULT_STRIBECK_VELOCITY,
        viscous: 0.0,
        smoothing_velocity: DEFAULT_SMOOTHING_VELOCITY,
    };

    /// Coulomb level `coulomb` [N·m] plus viscous `viscous` [N·m·s/rad], no Stribeck hump,
    /// default regularisation.
    pub fn coulomb_viscous(coulomb: f64, viscous: f64) -> Self {
        JointFriction { coulomb, static_level: coulomb, viscous, ..Self::NONE }
    }

    /// Checks: all finite, F_c, F_v ≥ 0, F_s ≥ F_c, v_s, v_ε > 0.
    pub fn validate(&self) -> Result<(), &'static str> {
        let all = [self.coulomb, self.static_level, self.stribeck_velocity, self.viscous, self.smoothing_velocity];
        if !all.iter().all(|v| v.is_finite()) {
            return Err("friction parameters must be finite");
        }
        if self.coulomb < 0.0 || self.viscous < 0.0 {
            return Err("coulomb and viscous friction must be ≥ 0");
        }
        if self.static_level < self.coulomb {
            return Err("static_level must be ≥ coulomb");
        }
        if !(self.stribeck_velocity > 0.0 && self.smoothing_velocity > 0.0) {
            return Err("stribeck_velocity and smoothing_velocity must be > 0");
        }
        Ok(())
    }

    /// True when the model produces no torque at any velocity.
    pub fn is_zero(&self) -> bool {
        self.coulomb == 0.0 && self.static_level == 0.0 && self.viscous == 0.0
    }

    /// Friction torque τ_f(v) [N·m] (it opposes the motion: the equation of motion has −τ_f).
    #[inline]
    pub fn torque(&self, v: f64) -> f64 {
        let x = v / self.stribeck_velocity;
        let level = self.coulomb + (self.static_level - self.coulomb) * (-x * x).exp();
        level * (v / self.smoothing_velocity).tanh() + self.viscous * v
    }

    /// dτ_f/dv [N·m·s/rad] (≥ 0 near v = 0; used by the plant's implicit integration).
    #[inline]
    pub fn slope(&self, v: f64) -> f64 {
        let x = v / self.stribeck_velocity;
        let e = (-x * x).exp();
        let level = self.coulomb + (self.static_level - self.coulomb) * e;
        let dlevel = (self.static_level - self.coulomb) * e * (-2.0 * v / (self.stribeck_velocity * self.stribeck_velocity));
        let t = (v / self.smoothing_velocity).tanh();
        dlevel * t + level * (1.0 - t * t) / self.smoothing_velocity + self.viscous
    }
}

/// One sample of a friction sweep of one joint: its position [rad], velocity [rad/s] and the
/// torque that went into friction and unmodelled gravity [N·m] (the motor torque minus the
/// modelled gravity and Coriolis torque, at ≈ zero acceleration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepSample {
    pub position: f64,
    pub velocity: f64,
    pub torque: f64,
}

/// Result of [`identify_sweep`] for one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionFit {
    /// The fitted model (F_s = F_c, the given v_ε).
    pub friction: JointFriction,
    /// The gravity-model error on the swept joint, a·sin q + b·cos q [N·m]: (a, b).
    pub gravity_error: [f64; 2],
    /// Root-mean-square residual of the fit [N·m].
    pub rms_residual: f64,
    /// Samples used.
    pub samples: usize,
}

/// Least-squares fit of τ = F_c·tanh(v/v_ε) + F_v·v + a·sin q + b·cos q to the samples of a
/// sweep of one joint while the others stand still (module doc). The sinusoid absorbs the
/// error of the gravity model: when only joint i moves, the gravity torque on joint i is
/// exactly of that form (the potential energy of the bodies it carries is a first-harmonic
/// function of q_i), so a model-mismatched arm identifies its friction without knowing its
/// true masses; it needs forward and backward passes over the same positions. Samples with
/// |v| < `min_speed` (reversals) and non-finite samples are ignored. Fails when the samples do
/// not determine the four parameters or the friction comes out negative.
pub fn identify_sweep(samples: &[SweepSample], smoothing_velocity: f64, min_speed: f64) -> Result<FrictionFit, &'static str> {
    if !(smoothing_velocity.is_finite() && smoothing_velocity > 0.0) {
        return Err("smoothing_velocity must be finite and > 0");
    }
    let used = |s: &&SweepSample| s.position.is_finite() && s.velocity.is_finite() && s.torque.is_finite() && s.velocity.abs() >= min_speed;
    let regressor = |s: &SweepSample| nalgebra::Vector4::new((s.velocity / smoothing_velocity).tanh(), s.velocity, s.position.sin(), s.position.cos());
    let mut a = nalgebra::Matrix4::<f64>::zeros();
    let mut b = nalgebra::Vector4::<f64>::zeros();
    let mut n = 0usize;
    for s in samples.iter().filter(used) {
        let x = regressor(s);
        a += x * x.transpose();
        b += x * s.torque;
        n += 1;
    }
    // scale-free conditioning check on the normalised normal matrix
    let d = a.diagonal().map(|v| if v > 0.0 { 1.0 / v.sqrt() } else { 0.0 });
    let an = nalgebra::Matrix4::from_diagonal(&d) * a * nalgebra::Matrix4::from_diagonal(&d);
    let eig = an.symmetric_eigenvalues();
    if n < 4 || d.iter().any(|v| *v == 0.0) || !(eig.min() > 1e-9 * eig.max()) {
        return Err("sweep samples do not determine the friction (need several speeds, both directions, a range of positions)");
    }
    let theta = match a.cholesky() {
        Some(c) => c.solve(&b),
        None => return Err("sweep samples do not determine the friction"),
    };
    if theta[0] < 0.0 || theta[1] < 0.0 {
        return Err("fitted friction is negative: the samples are not friction (check the gravity model)");
    }
    let friction = JointFriction { coulomb: theta[0], static_level: theta[0], viscous: theta[1], smoothing_velocity, ..JointFriction::NONE };
    let mut ss = 0.0;
    for s in samples.iter().filter(used) {
        let r = s.torque - regressor(s).dot(&theta);
        ss += r * r;
    }
    Ok(FrictionFit { friction, gravity_error: [theta[2], theta[3]], rms_residual: (ss / n as f64).sqrt(), samples: n })
}

/// Feed-forward friction compensation for 7 joints: τ_ff = τ̂_f(v), with
/// v = (1 − w)·v_desired + w·v_measured (`measured_weight` w ∈ [0, 1]; 0 by default: the
/// desired velocity only). Allocation-free; a non-finite velocity gives 0 on that joint.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionCompensator {
    pub joints: [JointFriction; 7],
    pub measured_weight: f64,
    /// Scale applied to the output (e.g. 0.8 to under-compensate and keep some damping) [-].
    pub gain: f64,
}

impl FrictionCompensator {
    /// Validates every joint's parameters and the weights.
    pub fn new(joints: [JointFriction; 7]) -> Result<Self, &'static str> {
        for j in &joints {
            j.validate()?;
        }
        Ok(FrictionCompensator { joints, measured_weight: 0.0, gain: 1.0 })
    }

    /// The compensation torque for desired joint velocity `desired` and measured `measured`,
    /// stored in `out` [N·m].
    pub fn torque_to(&self, desired: &crate::Vector7, measured: &crate::Vector7, out: &mut crate::Vector7) {
        let w = self.measured_weight.clamp(0.0, 1.0);
        for i in 0..7 {
            let v = (1.0 - w) * desired[i] + w * measured[i];
            let t = self.gain * self.joints[i].torque(v);
            out[i] = if t.is_finite() { t } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_is_the_derivative_of_the_torque() {
        let f = JointFriction { coulomb: 0.5, static_level: 0.7, stribeck_velocity: 0.05, viscous: 0.1, smoothing_velocity: 0.01 };
        for &v in &[-0.3, -0.04, -0.005, 0.0, 0.002, 0.01, 0.05, 0.2, 1.5] {
            let h = 1e-7;
            let fd = (f.torque(v + h) - f.torque(v - h)) / (2.0 * h);
            assert!((fd - f.slope(v)).abs() < 1e-5 * (1.0 + fd.abs()), "v {v}: {fd} vs {}", f.slope(v));
        }
        // odd, and at speed: Coulomb + viscous (the Stribeck hump has decayed)
        assert!((f.torque(0.3) + f.torque(-0.3)).abs() < 1e-15);
        assert!((f.torque(1.0) - (0.5 + 0.1)).abs() < 1e-9);
        // breakaway peak above the Coulomb level
        assert!(f.torque(0.02) > 0.6);
        assert!(JointFriction::coulomb_viscous(-0.1, 0.0).validate().is_err());
        assert!(JointFriction { static_level: 0.1, ..JointFriction::coulomb_viscous(0.2, 0.0) }.validate().is_err());
    }

    #[test]
    fn fit_recovers_generating_parameters() {
        let truth = JointFriction::coulomb_viscous(0.63, 0.1);
        // a sinusoidal sweep with a gravity-model error 0.7·sin q − 0.2·cos q
        let samples: Vec<SweepSample> = (0..400)
            .map(|k| {
                let t = k as f64 * 0.05;
                let (q, v) = (0.5 * t.sin(), 0.5 * t.cos());
                SweepSample { position: q, velocity: v, torque: truth.torque(v) + 0.7 * q.sin() - 0.2 * q.cos() }
            })
            .collect();
        let fit = identify_sweep(&samples, DEFAULT_SMOOTHING_VELOCITY, 0.02).unwrap();
        assert!((fit.friction.coulomb - 0.63).abs() < 1e-9 && (fit.friction.viscous - 0.1).abs() < 1e-9, "{fit:?}");
        assert!((fit.gravity_error[0] - 0.7).abs() < 1e-9 && (fit.gravity_error[1] + 0.2).abs() < 1e-9, "{fit:?}");
        assert!(fit.rms_residual < 1e-9);
        // one speed and position only: underdetermined
        let one = [SweepSample { position: 0.2, velocity: 0.1, torque: 1.0 }; 10];
        assert!(identify_sweep(&one, 0.01, 0.02).is_err());
    }
}
