//! Linear Kalman filter with a fixed-size model/state split, Joseph-form covariance update
//! and innovation gating, plus the two 6-axis force/torque models (constant and constant-rate).
//!
//! Predict: `x⁻ = F x`, `P⁻ = F P Fᵀ + Q`.
//! Update:  `ν = z − H x⁻`, `S = H P⁻ Hᵀ + R`, `K = P⁻ Hᵀ S⁻¹`, `x = x⁻ + K ν`,
//! `P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ` (Joseph form: symmetric and positive semi-definite
//! for any gain; Bucy & Joseph 1968, Bar-Shalom, Li & Kirubarajan 2001 eq. 5.2.3-18).
//! Gate: the sample is rejected when `d² = νᵀ S⁻¹ ν` exceeds the χ² threshold (ibid. §2.5.3).

use crate::error::{Error, Result, Status};
use nalgebra::{Cholesky, SMatrix, SVector};

/// 0.999 quantiles of the χ² distribution for 1…12 degrees of freedom (scipy `chi2.ppf(0.999, k)`):
/// a correct sample fails the gate once in a thousand.
pub const CHI2_999: [f64; 12] =
    [10.827566, 13.815511, 16.266236, 18.466827, 20.515006, 22.457744, 24.321886, 26.124482, 27.877165, 29.588298, 31.264134, 32.909490];

/// The immutable part: dynamics `F`, measurement `H`, process noise `Q`, measurement noise `R`.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanModel<const NX: usize, const NZ: usize> {
    pub f: SMatrix<f64, NX, NX>,
    pub h: SMatrix<f64, NZ, NX>,
    pub q: SMatrix<f64, NX, NX>,
    pub r: SMatrix<f64, NZ, NZ>,
}

fn check_matrix_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>, field: &'static str) -> Result<()> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite { field })
    }
}

fn check_symmetric<const N: usize>(m: &SMatrix<f64, N, N>, field: &'static str) -> Result<()> {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    if (m - m.transpose()).amax() > SYMMETRY_TOLERANCE * scale {
        return Err(Error::OutOfRange { field, reason: "must be symmetric" });
    }
    Ok(())
}

/// Relative asymmetry accepted in Q, R, P₀ (rounding from user-side products).
const SYMMETRY_TOLERANCE: f64 = 1e-12;

fn check_psd<const N: usize>(m: &SMatrix<f64, N, N>, field: &'static str) -> Result<()> {
    check_matrix_finite(m, field)?;
    check_symmetric(m, field)?;
    // Construction time only: a dynamic copy keeps the eigen-solver bounds simple.
    let min_eig = nalgebra::DMatrix::from_column_slice(N, N, m.as_slice()).symmetric_eigenvalues().min();
    if min_eig < -SYMMETRY_TOLERANCE * m.amax().max(f64::MIN_POSITIVE) {
        return Err(Error::OutOfRange { field, reason: "must be positive semi-definite" });
    }
    Ok(())
}

impl<const NX: usize, const NZ: usize> KalmanModel<NX, NZ> {
    /// Checks finiteness, symmetry, Q ⪰ 0 and R ≻ 0 (run once, at construction).
    pub fn validate(&self) -> Result<()> {
        check_matrix_finite(&self.f, "F")?;
        check_matrix_finite(&self.h, "H")?;
        check_psd(&self.q, "Q")?;
        check_matrix_finite(&self.r, "R")?;
        check_symmetric(&self.r, "R")?;
        if Cholesky::new(self.r).is_none() {
            return Err(Error::NotPositiveDefinite { field: "R" });
        }
        Ok(())
    }
}

/// The mutable part: estimate `x` and its covariance `P`.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanState<const NX: usize> {
    pub x: SVector<f64, NX>,
    pub p: SMatrix<f64, NX, NX>,
}

/// Innovation gating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gate {
    /// Fuse every finite sample.
    Off,
    /// Reject when the squared Mahalanobis distance `νᵀS⁻¹ν` exceeds this threshold.
    Mahalanobis(f64),
}

/// Counts of what happened to the samples offered to [`KalmanFilter::step`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct KalmanCounters {
    pub updated: u64,
    pub rejected_non_finite: u64,
    pub rejected_outlier: u64,
}

/// Model + state + gate + the last innovation diagnostics.
#[derive(Debug, Clone)]
pub struct KalmanFilter<const NX: usize, const NZ: usize> {
    model: KalmanModel<NX, NZ>,
    state: KalmanState<NX>,
    gate: Gate,
    counters: KalmanCounters,
    /// Squared Mahalanobis distance of the last finite sample.
    last_mahalanobis_sq: f64,
}

impl<const NX: usize, const NZ: usize> KalmanFilter<NX, NZ> {
    /// Validates the model, the initial state (`P₀` symmetric PSD) and the gate.
    pub fn new(model: KalmanModel<NX, NZ>, initial: KalmanState<NX>, gate: Gate) -> Result<Self> {
        model.validate()?;
        if initial.x.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "x0" });
        }
        check_psd(&initial.p, "P0")?;
        if let Gate::Mahalanobis(t) = gate {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::OutOfRange { field: "gate", reason: "threshold must be finite and > 0" });
            }
        }
        Ok(Self { model, state: initial, gate, counters: KalmanCounters::default(), last_mahalanobis_sq: f64::NAN })
    }

    pub fn model(&self) -> &KalmanModel<NX, NZ> {
        &self.model
    }
    pub fn state(&self) -> &KalmanState<NX> {
        &self.state
    }
    pub fn counters(&self) -> KalmanCounters {
        self.counters
    }
    /// `νᵀS⁻¹ν` of the last finite sample (NaN before the first one).
    pub fn last_mahalanobis_sq(&self) -> f64 {
        self.last_mahalanobis_sq
    }

    /// Replaces the state (e.g. after taring); `P` must stay symmetric PSD.
    pub fn set_state(&mut self, state: KalmanState<NX>) -> Result<()> {
        if state.x.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "x" });
        }
        check_psd(&state.p, "P")?;
        self.state = state;
        Ok(())
    }

    /// Time update, see [`predict`].
    pub fn predict(&mut self) {
        predict(&self.model, &mut self.state);
    }

    /// Measurement update with Joseph-form covariance, see [`update`]; rejections are counted.
    pub fn update(&mut self, z: &SVector<f64, NZ>) -> Status {
        let outcome = update(&self.model, &mut self.state, z, self.gate);
        if outcome.mahalanobis_sq.is_finite() {
            self.last_mahalanobis_sq = outcome.mahalanobis_sq;
        }
        match outcome.status {
            Status::Updated => self.counters.updated += 1,
            Status::RejectedNonFinite => self.counters.rejected_non_finite += 1,
            Status::RejectedOutlier => self.counters.rejected_outlier += 1,
        }
        outcome.status
    }

    /// One cycle: [`Self::predict`] then [`Self::update`]. A rejected sample is treated as a
    /// missing measurement: the time update has run (so `P` grows and a constant-rate model
    /// extrapolates), the measurement update has not.
    pub fn step(&mut self, z: &SVector<f64, NZ>) -> Status {
        self.predict();
        self.update(z)
    }
}

/// Time update on a state of `model`: `x = F x`, `P = F P Fᵀ + Q` (result in `state`).
/// The free functions let one validated model drive many states (e.g. one per finger sensor).
pub fn predict<const NX: usize, const NZ: usize>(model: &KalmanModel<NX, NZ>, state: &mut KalmanState<NX>) {
    state.x = model.f * state.x;
    state.p = model.f * state.p * model.f.transpose() + model.q;
}

/// What [`update`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateOutcome {
    pub status: Status,
    /// `νᵀS⁻¹ν` (NaN when the sample was non-finite).
    pub mahalanobis_sq: f64,
}

/// Measurement update with the Joseph form (module docs); the result is stored in `state`.
/// A non-finite `z`, a non-SPD innovation covariance, or a sample failing `gate` leaves
/// `state` untouched.
pub fn update<const NX: usize, const NZ: usize>(model: &KalmanModel<NX, NZ>, state: &mut KalmanState<NX>, z: &SVector<f64, NZ>, gate: Gate) -> UpdateOutcome {
    let rejected = |status, mahalanobis_sq| UpdateOutcome { status, mahalanobis_sq };
    if z.iter().any(|v| !v.is_finite()) {
        return rejected(Status::RejectedNonFinite, f64::NAN);
    }
    let innovation = z - model.h * state.x;
    let ph_t = state.p * model.h.transpose();
    let s = model.h * ph_t + model.r;
    // S = H P Hᵀ + R is SPD because R is; a failure means P lost definiteness numerically.
    let Some(chol) = Cholesky::new(s) else {
        return rejected(Status::RejectedNonFinite, f64::NAN);
    };
    let d2 = innovation.dot(&chol.solve(&innovation));
    if let Gate::Mahalanobis(threshold) = gate {
        if d2 > threshold {
            return rejected(Status::RejectedOutlier, d2);
        }
    }
    // K = P Hᵀ S⁻¹  ⇔  S Kᵀ = H P (S and P symmetric).
    let gain: SMatrix<f64, NX, NZ> = chol.solve(&ph_t.transpose()).transpose();
    state.x += gain * innovation;
    let i_kh = SMatrix::<f64, NX, NX>::identity() - gain * model.h;
    let p = i_kh * state.p * i_kh.transpose() + gain * model.r * gain.transpose();
    state.p = (p + p.transpose()) * 0.5;
    UpdateOutcome { status: Status::Updated, mahalanobis_sq: d2 }
}

/// Constant-wrench model of a 6-axis F/T sensor: `x = w` (N, N·m), `F = H = I`,
/// `Q = diag(q)·dt` (random walk, `q` in unit²/s), `R = diag(r)` (unit²).
pub fn ft_constant_model(dt: f64, q: &[f64; 6], r: &[f64; 6]) -> Result<KalmanModel<6, 6>> {
    crate::error::check_positive(dt, "dt")?;
    let model = KalmanModel {
        f: SMatrix::identity(),
        h: SMatrix::identity(),
        q: SMatrix::from_diagonal(&SVector::from_column_slice(q)) * dt,
        r: SMatrix::from_diagonal(&SVector::from_column_slice(r)),
    };
    model.validate()?;
    Ok(model)
}

/// Constant-rate model of a 6-axis F/T sensor: `x = (w, ẇ)` (12), `F = [[I, dt·I], [0, I]]`,
/// `H = [I 0]`, continuous white-noise rate-change with per-axis spectral density `q`:
/// `Q_axis = q·[[dt³/3, dt²/2], [dt²/2, dt]]` (Bar-Shalom et al. 2001 eq. 6.2.2-12); `R = diag(r)`.
pub fn ft_constant_rate_model(dt: f64, q: &[f64; 6], r: &[f64; 6]) -> Result<KalmanModel<12, 6>> {
    crate::error::check_positive(dt, "dt")?;
    let mut f = SMatrix::<f64, 12, 12>::identity();
    let mut h = SMatrix::<f64, 6, 12>::zeros();
    let mut qm = SMatrix::<f64, 12, 12>::zeros();
    for i in 0..6 {
        f[(i, i + 6)] = dt;
        h[(i, i)] = 1.0;
        qm[(i, i)] = q[i] * dt.powi(3) / 3.0;
        qm[(i, i + 6)] = q[i] * dt * dt / 2.0;
        qm[(i + 6, i)] = q[i] * dt * dt / 2.0;
        qm[(i + 6, i + 6)] = q[i] * dt;
    }
    let model = KalmanModel { f, h, q: qm, r: SMatrix::from_diagonal(&SVector::from_column_slice(r)) };
    model.validate()?;
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar_model() -> KalmanModel<1, 1> {
        KalmanModel { f: SMatrix::identity(), h: SMatrix::identity(), q: SMatrix::from_element(0.01), r: SMatrix::from_element(0.25) }
    }

    #[test]
    fn scalar_update_matches_closed_form() {
        let mut kf = KalmanFilter::new(scalar_model(), KalmanState { x: SVector::from_element(0.0), p: SMatrix::from_element(1.0) }, Gate::Off).unwrap();
        assert_eq!(kf.step(&SVector::from_element(2.0)), Status::Updated);
        // P⁻ = 1.01, K = 1.01/1.26, x = 2K, P = (1−K)·1.01
        let k = 1.01 / 1.26;
        assert!((kf.state().x[0] - 2.0 * k).abs() < 1e-14);
        assert!((kf.state().p[(0, 0)] - (1.0 - k) * 1.01).abs() < 1e-14);
    }

    #[test]
    fn nan_is_missing_measurement_and_outlier_is_gated() {
        let model = ft_constant_model(0.001, &[1e-2; 6], &[0.04; 6]).unwrap();
        let init = KalmanState { x: SVector::zeros(), p: SMatrix::identity() * 10.0 };
        let mut kf = KalmanFilter::new(model, init, Gate::Mahalanobis(CHI2_999[5])).unwrap();
        for _ in 0..200 {
            assert_eq!(kf.step(&SVector::from_element(1.0)), Status::Updated);
        }
        let before = kf.state().clone();
        let mut z = SVector::from_element(1.0);
        z[3] = f64::NAN;
        assert_eq!(kf.step(&z), Status::RejectedNonFinite);
        assert_eq!(kf.state().x, before.x);
        assert!(kf.state().p[(0, 0)] > before.p[(0, 0)]); // time update ran
        let mut spike = SVector::from_element(1.0);
        spike[2] = 50.0;
        assert_eq!(kf.step(&spike), Status::RejectedOutlier);
        assert_eq!(kf.state().x, before.x);
        assert!(kf.last_mahalanobis_sq() > CHI2_999[5]);
        assert_eq!(kf.counters(), KalmanCounters { updated: 200, rejected_non_finite: 1, rejected_outlier: 1 });
    }

    #[test]
    fn constant_rate_tracks_a_ramp_without_lag() {
        let dt = 0.001;
        let model = ft_constant_rate_model(dt, &[10.0; 6], &[0.01; 6]).unwrap();
        let init = KalmanState { x: SVector::zeros(), p: SMatrix::identity() };
        let mut kf = KalmanFilter::new(model, init, Gate::Off).unwrap();
        let slope = 5.0; // N/s
        for k in 1..=3000 {
            kf.step(&SVector::from_element(slope * k as f64 * dt));
        }
        let x = &kf.state().x;
        assert!((x[0] - slope * 3.0).abs() < 1e-6, "{}", x[0]);
        assert!((x[6] - slope).abs() < 1e-4, "{}", x[6]);
    }

    #[test]
    fn free_functions_share_one_model_across_states() {
        let model = ft_constant_model(0.001, &[1e-2; 6], &[0.04; 6]).unwrap();
        let mut a = KalmanState { x: SVector::zeros(), p: SMatrix::identity() };
        let mut b = a.clone();
        let mut kf = KalmanFilter::new(model.clone(), a.clone(), Gate::Off).unwrap();
        for k in 0..100 {
            let z = SVector::from_element(k as f64 * 0.01);
            predict(&model, &mut a);
            assert_eq!(update(&model, &mut a, &z, Gate::Off).status, Status::Updated);
            predict(&model, &mut b);
            update(&model, &mut b, &(z * 2.0), Gate::Off);
            kf.step(&z);
        }
        assert_eq!(&a, kf.state());
        assert!((b.x - a.x * 2.0).amax() < 1e-12);
    }

    #[test]
    fn invalid_models_are_rejected() {
        let mut m = scalar_model();
        m.r[(0, 0)] = 0.0;
        assert_eq!(m.validate(), Err(Error::NotPositiveDefinite { field: "R" }));
        let mut m = scalar_model();
        m.q[(0, 0)] = -1.0;
        assert!(m.validate().is_err());
        let mut m = scalar_model();
        m.f[(0, 0)] = f64::NAN;
        assert_eq!(m.validate(), Err(Error::NonFinite { field: "F" }));
        assert!(ft_constant_model(0.0, &[1.0; 6], &[1.0; 6]).is_err());
        let init = KalmanState { x: SVector::from_element(f64::NAN), p: SMatrix::identity() };
        assert!(KalmanFilter::new(scalar_model(), init, Gate::Off).is_err());
    }
}
