//! The readers every teleoperation export shares: positions, quaternions (w x y z), 6- and
//! 3-vectors and rotations from caller arrays, checked finite; poses written back.

use crate::boundary::{fail_with, finite, AbiResult, Out};
use crate::tsk_status;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use teleskill_control::Vector6;

/// A finite position (3 doubles).
pub(crate) unsafe fn position_in(p: *const f64) -> AbiResult<Vector3<f64>> {
    Ok(Vector3::from(try_finite!(p; 3)))
}

/// A finite, non-zero quaternion w, x, y, z (4 doubles), normalised.
pub(crate) unsafe fn quaternion_in(q: *const f64) -> AbiResult<UnitQuaternion<f64>> {
    let s: [f64; 4] = try_finite!(q);
    let quat = Quaternion::new(s[0], s[1], s[2], s[3]);
    ensure!(quat.norm() >= 1e-9, TSK_ERR_INVALID_PARAMETER);
    Ok(UnitQuaternion::from_quaternion(quat))
}

/// A finite 3-vector (3 doubles).
pub(super) unsafe fn vector3_in(p: *const f64) -> AbiResult<Vector3<f64>> {
    Ok(Vector3::from(try_finite!(p; 3)))
}

/// A finite 6-vector.
pub(crate) unsafe fn vector6_in(v: *const f64) -> AbiResult<Vector6> {
    Ok(Vector6::from(try_finite!(v; 6)))
}

/// A proper rotation (9 doubles, column-major, orthonormal with det +1 to 1e-6).
pub(super) fn rotation_in(r: [f64; 9]) -> AbiResult<Matrix3<f64>> {
    let m = Matrix3::from_column_slice(&finite(r)?);
    if (m.transpose() * m - Matrix3::identity()).amax() > 1e-6 || (m.determinant() - 1.0).abs() > 1e-6 {
        return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, "rotation matrix is not orthonormal with determinant +1");
    }
    Ok(m)
}

/// Writes a pose to the caller's position (3 doubles) and orientation (4 doubles w x y z).
pub(super) fn pose_out(p: &Vector3<f64>, q: &UnitQuaternion<f64>, position: Out<[f64; 3]>, orientation: Out<[f64; 4]>) {
    position.write((*p).into());
    orientation.write([q.w, q.i, q.j, q.k]);
}
