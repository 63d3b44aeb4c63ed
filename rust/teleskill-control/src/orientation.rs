//! Orientation error from unit quaternions, and the small rotation helpers the controllers use.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Unit quaternion of a rotation matrix (closed form, no allocation). The matrix is assumed
/// orthonormal (as produced by forward kinematics).
#[inline]
pub fn quaternion_from_matrix(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r))
}

/// Unit quaternion from (w, x, y, z); normalised. Returns `None` when the norm is zero or
/// the input is not finite.
pub fn quaternion_wxyz(q: [f64; 4]) -> Option<UnitQuaternion<f64>> {
    let raw = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = raw.norm();
    if !(n.is_finite() && n > 1e-12) {
        return None;
    }
    Some(UnitQuaternion::new_unchecked(raw / n))
}

/// Orientation error e_o [rad-like, base frame] of the current orientation `current`
/// relative to the desired `desired`, in the form of the libfranka/franka_ros impedance
/// examples: flip `current` to the desired one's hemisphere (q_d·q < 0 → q := −q), then
/// q_e = q⁻¹ ⊗ q_d and e_o = −R·vec(q_e).
///
/// The error is the rotation-vector direction scaled by sin(θ/2), θ the relative angle,
/// so it is the same for q_d and −q_d (the hemisphere flip), it is continuous when the
/// target's *absolute* angle passes 180° (where a canonicalised quaternion changes sign),
/// and its magnitude sin(θ/2) is continuous through a *relative* angle of 180°; there only
/// the direction of the shortest rotation is undefined (any continuous error on SO(3) has
/// such a point).
///
/// Stiffness K acting on it gives the torque −K·e_o, i.e. the thesis' −K_o·Δo (eq 7.30).
#[inline]
pub fn orientation_error(current: &UnitQuaternion<f64>, desired: &UnitQuaternion<f64>) -> Vector3<f64> {
    let mut q = *current.quaternion();
    let qd = desired.quaternion();
    if q.coords.dot(&qd.coords) < 0.0 {
        q = -q;
    }
    // q⁻¹ ⊗ q_d for unit q: conjugate.
    let qe = q.conjugate() * qd;
    let v = Vector3::new(qe.i, qe.j, qe.k);
    -(current.to_rotation_matrix() * v)
}

/// The quaternion among ±`q` closest to `previous` (sign continuity for a target stream).
#[inline]
pub fn sign_continuous(q: &UnitQuaternion<f64>, previous: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    if q.coords.dot(&previous.coords) < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        *q
    }
}

/// Exponential map: rotation by the rotation vector `w` [rad], as a unit quaternion.
#[inline]
pub fn exp_rotation(w: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*w)
}

/// Logarithm map of the relative rotation from `from` to `to`, in base axes:
/// the rotation vector ω with exp(ω) ⊗ from = to (shortest way, |ω| ≤ π).
#[inline]
pub fn log_relative(from: &UnitQuaternion<f64>, to: &UnitQuaternion<f64>) -> Vector3<f64> {
    let rel = to * from.inverse();
    let rel = if rel.w < 0.0 { UnitQuaternion::new_unchecked(-rel.into_inner()) } else { rel };
    rel.scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_for_equal_and_for_negated_target() {
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        assert!(orientation_error(&q, &q).norm() < 1e-15);
        let neg = UnitQuaternion::new_unchecked(-q.into_inner());
        assert!(orientation_error(&q, &neg).norm() < 1e-15);
    }

    #[test]
    fn small_error_is_half_rotation_vector_towards_target() {
        // −K·e must rotate current towards desired: e = −(axis·sin(θ/2)) in base axes.
        let q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        let w = Vector3::new(0.01, -0.02, 0.005);
        let qd = exp_rotation(&w) * q;
        let e = orientation_error(&q, &qd);
        assert!((e + w * 0.5).norm() < 1e-6, "{e} vs {}", -w * 0.5);
    }

    #[test]
    fn log_relative_inverts_exp() {
        let q = UnitQuaternion::from_euler_angles(-0.4, 0.9, 2.0);
        let w = Vector3::new(0.5, -1.0, 0.7);
        let to = exp_rotation(&w) * q;
        assert!((log_relative(&q, &to) - w).norm() < 1e-12);
    }
}
