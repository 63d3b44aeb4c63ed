//! Unit-quaternion maps used by the orientation DMP (Ude et al. 2014; Koutras & Doulgeri 2020a).
//!
//! Quaternions are nalgebra `Quaternion<f64>` (Hamilton, `w` scalar). The *half-angle* log/exp pair
//! maps a unit quaternion `q = (cos θ, sin θ·u)` to `v = θ·u ∈ R³` (|v| ≤ π/2 on the `w ≥ 0`
//! hemisphere), so a rotation by angle φ has |v| = φ/2 and `2·log` is the rotation vector.
//! Every function is branch-safe at 0 and 180° (series expansions near 0, hemisphere choice at 180°):
//! none of them returns NaN for a finite unit input.

use nalgebra::{Matrix3, Quaternion, Vector3};

/// Below this |v| (or |vec(q)|) the series expansions are used.
const SMALL: f64 = 1e-5;

/// Half-angle exponential `exp(v) = (cos|v|, sin|v|·v/|v|)`.
pub fn exp_half(v: &Vector3<f64>) -> Quaternion<f64> {
    let theta = v.norm();
    let sinc = if theta < SMALL { 1.0 - theta * theta / 6.0 } else { theta.sin() / theta };
    Quaternion::new(theta.cos(), sinc * v.x, sinc * v.y, sinc * v.z)
}

/// Half-angle logarithm on the shortest path: `q` and `−q` give the same result (the `w ≥ 0`
/// representative is used), so the rotation angle `2|v|` is in \[0, π\].
pub fn log_half(q: &Quaternion<f64>) -> Vector3<f64> {
    let (w, u) = hemisphere(q);
    let n = u.norm();
    let k = if n < SMALL { (1.0 + n * n / 6.0) / w.max(SMALL) } else { n.atan2(w) / n };
    u * k
}

fn hemisphere(q: &Quaternion<f64>) -> (f64, Vector3<f64>) {
    let u = Vector3::new(q.i, q.j, q.k);
    if q.w < 0.0 {
        (-q.w, -u)
    } else {
        (q.w, u)
    }
}

/// Orientation error `e_o = 2·log(q_g * q̄)` (thesis eq. 4.15; Koutras & Doulgeri 2020a).
pub fn orientation_error(q_goal: &Quaternion<f64>, q: &Quaternion<f64>) -> Vector3<f64> {
    log_half(&(q_goal * q.conjugate())) * 2.0
}

/// Inverse of [`orientation_error`]: `q = conj(exp(e_o/2)) * q_g` (thesis eq. 4.16).
pub fn orientation_from_error(e: &Vector3<f64>, q_goal: &Quaternion<f64>) -> Quaternion<f64> {
    exp_half(&(e * 0.5)).conjugate() * q_goal
}

/// Time derivative of `exp_half(v)` given `v̇`.
pub fn dexp_half(v: &Vector3<f64>, v_dot: &Vector3<f64>) -> Quaternion<f64> {
    let theta = v.norm();
    let vv = v.dot(v_dot);
    let (sinc, dsinc) = if theta < SMALL {
        (1.0 - theta * theta / 6.0, -1.0 / 3.0 + theta * theta / 30.0)
    } else {
        let (s, c) = theta.sin_cos();
        (s / theta, (theta * c - s) / (theta * theta * theta))
    };
    let vec = v_dot * sinc + v * (dsinc * vv);
    Quaternion::new(-sinc * vv, vec.x, vec.y, vec.z)
}

/// Time derivative of `log_half(q)` given `q̇` (same hemisphere choice as [`log_half`]).
pub fn dlog_half(q: &Quaternion<f64>, q_dot: &Quaternion<f64>) -> Vector3<f64> {
    let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
    let w = sign * q.w;
    let u = Vector3::new(q.i, q.j, q.k) * sign;
    let w_dot = sign * q_dot.w;
    let u_dot = Vector3::new(q_dot.i, q_dot.j, q_dot.k) * sign;
    let n = u.norm();
    let uu = u.dot(&u_dot);
    // k = θ/n, k̇ = (w − k)(u·u̇)/n² − ẇ ; (w − k)/n² → −2/3 as n → 0.
    let (k, w_minus_k_over_n2) = if n < SMALL {
        (1.0 + n * n / 6.0, -2.0 / 3.0)
    } else {
        let k = n.atan2(w) / n;
        (k, (w - k) / (n * n))
    };
    let k_dot = w_minus_k_over_n2 * uu - w_dot;
    u * k_dot + u_dot * k
}

/// Angular velocity (base frame) of `q = orientation_from_error(e, q_g)` for a fixed goal, from the
/// error rate `ė_o`: `ω = −2·vec(q̄_e * q̇_e)` with `q_e = exp(e/2)` (thesis eqs. 4.17–4.18).
pub fn angular_velocity_from_error_rate(e: &Vector3<f64>, e_dot: &Vector3<f64>) -> Vector3<f64> {
    let half = e * 0.5;
    let q_e = exp_half(&half);
    let q_e_dot = dexp_half(&half, &(e_dot * 0.5));
    let p = q_e.conjugate() * q_e_dot;
    Vector3::new(p.i, p.j, p.k) * -2.0
}

/// Error rate `ė_o` for angular velocity `ω` (base frame) at error `e`, fixed goal (thesis eq. 4.19).
pub fn error_rate_from_angular_velocity(e: &Vector3<f64>, omega: &Vector3<f64>) -> Vector3<f64> {
    let q_e = exp_half(&(e * 0.5));
    let w = Quaternion::new(0.0, omega.x, omega.y, omega.z);
    let q_e_dot = q_e * w * -0.5;
    dlog_half(&q_e, &q_e_dot) * 2.0
}

/// Left Jacobian of SO(3) at the rotation vector `phi` (angle θ = |φ|):
/// `J_l(φ) = I + (1 − cos θ)/θ² [φ]× + (θ − sin θ)/θ³ [φ]×²`. For `R(t) = exp(φ(t)) R₀` the
/// angular velocity in the base frame is `ω = J_l(φ) φ̇` (Chirikjian 2012, vol. 2, §10.6.2; Solà
/// et al. 2018, "A micro Lie theory", eq. 145). `J_l(φ) φ = φ`, so a rotation about a fixed axis
/// needs no Jacobian.
pub fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = phi.norm_squared();
    let k = phi.cross_matrix();
    let (a, b) = if theta2 < 1e-8 {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        let theta = theta2.sqrt();
        ((1.0 - theta.cos()) / theta2, (theta - theta.sin()) / (theta2 * theta))
    };
    Matrix3::identity() + k * a + k * k * b
}

/// Inverse of [`left_jacobian`]: `J_l⁻¹(φ) = I − ½[φ]× + (1/θ² − (1 + cos θ)/(2θ sin θ)) [φ]×²`
/// (same sources), so `φ̇ = J_l⁻¹(φ) ω`. Singular at θ = 2π; callers keep θ < 2π (a rotation
/// vector on a demonstration's branch is below 2π by construction).
pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = phi.norm_squared();
    let k = phi.cross_matrix();
    let c = if theta2 < 1e-8 {
        1.0 / 12.0 + theta2 / 720.0
    } else {
        let theta = theta2.sqrt();
        1.0 / theta2 - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

/// `2 log(q_goal q̄_start)` on the branch closest to `reference`: at (or beyond) 180° the
/// shortest path is ambiguous, and a rotation that grows continuously (a demonstration's, a
/// moving goal's) must keep its branch instead of jumping by 2π.
pub fn rotation_near(q_goal: &Quaternion<f64>, q_start: &Quaternion<f64>, reference: &Vector3<f64>) -> Vector3<f64> {
    let e = orientation_error(q_goal, q_start);
    let theta = e.norm();
    if theta < 1e-9 {
        return e;
    }
    let alt = e * ((theta - 2.0 * std::f64::consts::PI) / theta);
    if (alt - reference).norm() < (e - reference).norm() {
        alt
    } else {
        e
    }
}

/// Rotation angle between two orientations \[rad\], sign-invariant: `2·acos|q₁·q₂|`.
pub fn angle_between(a: &Quaternion<f64>, b: &Quaternion<f64>) -> f64 {
    let d = (a.w * b.w + a.i * b.i + a.j * b.j + a.k * b.k).abs().min(1.0);
    // 2·atan2(|vec(a* b̄)|, |w|) is better conditioned than acos near 0.
    let r = a * b.conjugate();
    let n = Vector3::new(r.i, r.j, r.k).norm();
    2.0 * n.atan2(d)
}

/// Quaternion from a `[w, x, y, z]` slice (not normalised).
pub fn from_wxyz(q: &[f64]) -> Quaternion<f64> {
    Quaternion::new(q[0], q[1], q[2], q[3])
}

/// `[w, x, y, z]` of a quaternion.
pub fn to_wxyz(q: &Quaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(axis: Vector3<f64>, angle: f64) -> Quaternion<f64> {
        exp_half(&(axis.normalize() * (angle * 0.5)))
    }

    #[test]
    fn log_exp_roundtrip_including_0_and_180() {
        for &angle in &[0.0, 1e-9, 1e-6, 0.3, 2.0, 3.0, std::f64::consts::PI - 1e-9, std::f64::consts::PI] {
            let q = rot(Vector3::new(0.3, -0.5, 0.8), angle);
            let v = log_half(&q);
            assert!(v.iter().all(|c| c.is_finite()));
            assert!((2.0 * v.norm() - angle).abs() < 1e-9, "angle {angle}");
            assert!(angle_between(&exp_half(&v), &q) < 1e-9);
            // Sign invariance.
            assert!((log_half(&(-q)) - v).norm() < 1e-9 || angle > std::f64::consts::PI - 2e-3);
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-6;
        for &angle in &[0.0, 1e-7, 0.5, 2.5] {
            let v = Vector3::new(0.2, 0.7, -0.4).normalize() * (angle * 0.5);
            let vd = Vector3::new(0.3, -0.1, 0.6);
            let num = (exp_half(&(v + vd * h)) - exp_half(&(v - vd * h))) / (2.0 * h);
            assert!((dexp_half(&v, &vd) - num).norm() < 1e-6, "dexp at {angle}");
            let q = exp_half(&v);
            let qd = dexp_half(&v, &vd);
            assert!((dlog_half(&q, &qd) - vd).norm() < 1e-6, "dlog at {angle}");
        }
    }

    #[test]
    fn angular_velocity_maps_are_inverse() {
        let e = Vector3::new(0.4, -1.0, 0.9);
        let omega = Vector3::new(0.5, 0.2, -0.7);
        let ed = error_rate_from_angular_velocity(&e, &omega);
        assert!((angular_velocity_from_error_rate(&e, &ed) - omega).norm() < 1e-10);
        // Against a finite difference of q(t) = exp(ω t/2)·q0 with a fixed goal.
        let qg = rot(Vector3::new(1.0, 2.0, 0.5), 1.2);
        let q0 = orientation_from_error(&e, &qg);
        let h = 1e-6;
        let q1 = exp_half(&(omega * (h * 0.5))) * q0;
        let num = (orientation_error(&qg, &q1) - orientation_error(&qg, &q0)) / h;
        assert!((num - ed).norm() < 1e-5);
    }
    #[test]
    fn left_jacobian_maps_rotation_vector_rates_to_angular_velocity() {
        // ω from a finite difference of q(t) = exp(φ(t)/2) q₀ equals J_l(φ) φ̇; J_l⁻¹ inverts it.
        let q0 = rot(Vector3::new(0.1, 0.9, -0.3), 0.8);
        let h = 1e-6;
        for &angle in &[0.0, 1e-5, 0.7, 2.0, 3.5, 5.5] {
            let phi = Vector3::new(0.4, -0.2, 0.9).normalize() * angle;
            let phi_dot = Vector3::new(-0.3, 0.5, 0.2);
            let q1 = exp_half(&((phi + phi_dot * h) * 0.5)) * q0;
            let qm = exp_half(&((phi - phi_dot * h) * 0.5)) * q0;
            let omega = log_half(&(q1 * qm.conjugate())) * (2.0 / (2.0 * h));
            assert!((left_jacobian(&phi) * phi_dot - omega).norm() < 1e-6, "J_l at {angle}");
            assert!((left_jacobian_inverse(&phi) * left_jacobian(&phi) - Matrix3::identity()).norm() < 1e-9, "J_l⁻¹ at {angle}");
        }
    }
}
