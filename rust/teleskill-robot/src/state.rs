//! The robot state the loop core consumes, in libfranka's field conventions
//! (`franka::RobotState`, `include/franka/robot_state.h`), and the conversions it needs.

use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion, Vector3};
use teleskill::spatial::Pose;

/// Number of arm joints of the loop core.
pub const DOF: usize = 7;

/// One sample of the robot state, named and laid out as libfranka's `RobotState` fields.
///
/// A driver only copies fields into this struct (no conversion): matrices stay column-major,
/// wrenches stay in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Robot clock [s] (libfranka `time`, a `Duration` in ms: divide by 1000).
    pub time: f64,
    /// Measured joint positions [rad] (`q`).
    pub q: [f64; DOF],
    /// Measured joint velocities [rad/s] (`dq`).
    pub dq: [f64; DOF],
    /// Measured link-side joint torques [N·m] (`tau_J`; on a Franka it contains gravity).
    pub tau_j: [f64; DOF],
    /// The last commanded joint torques [N·m] (`tau_J_d`; on a Franka without gravity, which
    /// the robot adds itself). The start-up seeds the torque-rate limiter from this field.
    pub tau_j_d: [f64; DOF],
    /// Measured end-effector pose in the base frame, 4×4 column-major (`O_T_EE`): element
    /// (row r, column c) is at index `4·c + r`; the translation is at 12, 13, 14.
    pub o_t_ee: [f64; 16],
    /// Estimated external wrench on the stiffness frame K, base axes [N, N·m] (`O_F_ext_hat_K`):
    /// the wrench the environment applies to the robot.
    pub o_f_ext_hat_k: [f64; 6],
}

impl RobotState {
    /// A state at rest at `q` with identity pose and zero torques, at time `time`.
    pub fn at_rest(time: f64, q: [f64; DOF]) -> Self {
        RobotState {
            time,
            q,
            dq: [0.0; DOF],
            tau_j: [0.0; DOF],
            tau_j_d: [0.0; DOF],
            o_t_ee: pose_to_column_major(&Pose::identity()),
            o_f_ext_hat_k: [0.0; 6],
        }
    }

    /// True when every field the loop uses for control (time, q, dq, tau_J_d) is finite.
    /// `O_F_ext_hat_K` is checked by the controller itself (a non-finite wrench is ignored).
    pub fn is_finite(&self) -> bool {
        self.time.is_finite()
            && self.q.iter().chain(self.dq.iter()).chain(self.tau_j_d.iter()).all(|v| v.is_finite())
    }
}

/// Tolerance of the rotation-matrix checks of [`pose_from_column_major`] (libfranka sends
/// single-precision-rounded matrices through the protocol, so 1e-6 is too strict).
pub const TRANSFORM_TOLERANCE: f64 = 1e-4;

/// Why a 4×4 matrix is not a homogeneous transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransformError {
    /// An element is NaN or infinite.
    NonFinite,
    /// The last row is not (0, 0, 0, 1) — typically a row-major matrix given as column-major.
    LastRow,
    /// The rotation block is not orthonormal with determinant +1.
    NotARotation,
}

/// Reads a 4×4 column-major homogeneous transform (libfranka layout) into a [`Pose`]. The
/// rotation is re-orthonormalised (through a unit quaternion) after the checks.
pub fn pose_from_column_major(m: &[f64; 16]) -> Result<Pose, TransformError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(TransformError::NonFinite);
    }
    let t = Matrix4::from_column_slice(m);
    if t[(3, 0)].abs() > TRANSFORM_TOLERANCE
        || t[(3, 1)].abs() > TRANSFORM_TOLERANCE
        || t[(3, 2)].abs() > TRANSFORM_TOLERANCE
        || (t[(3, 3)] - 1.0).abs() > TRANSFORM_TOLERANCE
    {
        return Err(TransformError::LastRow);
    }
    let r: Matrix3<f64> = t.fixed_view::<3, 3>(0, 0).into_owned();
    if (r.transpose() * r - Matrix3::identity()).amax() > TRANSFORM_TOLERANCE || (r.determinant() - 1.0).abs() > TRANSFORM_TOLERANCE {
        return Err(TransformError::NotARotation);
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Pose::new(q.to_rotation_matrix().into_inner(), Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)])))
}

/// Writes a [`Pose`] as a 4×4 column-major homogeneous transform (libfranka layout).
pub fn pose_to_column_major(p: &Pose) -> [f64; 16] {
    let mut out = [0.0; 16];
    for c in 0..3 {
        for r in 0..3 {
            out[4 * c + r] = p.r[(r, c)];
        }
    }
    out[12] = p.p.x;
    out[13] = p.p.y;
    out[14] = p.p.z;
    out[15] = 1.0;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_major_layout_matches_libfranka() {
        // a pose rotated 90° about z, translated (0.3, -0.2, 0.5): in libfranka's O_T_EE the
        // translation sits at indices 12..14 and the first column is the image of x.
        let m = [0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.3, -0.2, 0.5, 1.0];
        let p = pose_from_column_major(&m).unwrap();
        assert_eq!(p.p, Vector3::new(0.3, -0.2, 0.5));
        // x axis of the frame maps to base y
        assert!((p.r * Vector3::x() - Vector3::y()).norm() < 1e-12);
        let back = pose_to_column_major(&p);
        for i in 0..16 {
            assert!((back[i] - m[i]).abs() < 1e-12, "{i}");
        }
    }

    #[test]
    fn row_major_and_broken_matrices_are_refused() {
        let m = [0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.3, -0.2, 0.5, 1.0];
        // the same matrix read row-major: translation lands in the last row
        let mut row_major = [0.0; 16];
        for r in 0..4 {
            for c in 0..4 {
                row_major[4 * r + c] = m[4 * c + r];
            }
        }
        assert_eq!(pose_from_column_major(&row_major), Err(TransformError::LastRow));
        let mut nan = m;
        nan[5] = f64::NAN;
        assert_eq!(pose_from_column_major(&nan), Err(TransformError::NonFinite));
        let mut scaled = m;
        scaled[0] = 2.0;
        assert_eq!(pose_from_column_major(&scaled), Err(TransformError::NotARotation));
        let mut mirrored = m;
        mirrored[10] = -1.0;
        assert_eq!(pose_from_column_major(&mirrored), Err(TransformError::NotARotation));
    }

    #[test]
    fn finite_check_names_the_control_fields() {
        let mut s = RobotState::at_rest(0.0, [0.1; DOF]);
        assert!(s.is_finite());
        s.tau_j_d[2] = f64::INFINITY;
        assert!(!s.is_finite());
        s.tau_j_d[2] = 0.0;
        s.tau_j[2] = f64::NAN; // measured torque is not used for control
        assert!(s.is_finite());
        s.time = f64::NAN;
        assert!(!s.is_finite());
    }
}
