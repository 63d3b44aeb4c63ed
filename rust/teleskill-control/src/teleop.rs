//! Teleoperation laws (thesis §3.3.2–3.3.3, §7.4.2): follower impedance towards the scaled
//! leader pose (eq 3.18), leader force feedback (eq 3.19), leader-base → robot-base mapping with
//! workspace scaling of poses, twists and (back to the device) wrenches, a clutch that
//! re-indexes so the robot never jumps when the operator re-grips, SpaceMouse twist →
//! pose-increment integration with a dead-band (eq 7.32), and the 4×4 pose ↔ position +
//! quaternion (w, x, y, z) conversion device drivers need (OpenHaptics and libfranka hand out
//! column-major 4×4 transforms).
//!
//! **Sign convention of the feedback.** Everything here names the wrench the *environment
//! applies to the follower* `f_ext` (what a wrist F/T sensor reads, `ControlInput::wrench_ext`).
//! Pressing down on a table gives an upward `f_ext`; the operator must feel the stylus pushed
//! up, away from the table: the feedback is `+K_m·f_ext`. The thesis writes eq 3.19 as
//! `u_m = −K_m·f_e − D_m·ẋ_m` with `f_e` the force the follower exerts *on* the environment
//! (the reaction, `f_e = −f_ext`); both read the same. An earlier version of this module took
//! `f_ext` but applied `−K_m·f_ext`, i.e. positive feedback that drives the stylus into the wall.

use crate::orientation::exp_rotation;
use crate::Vector6;
use nalgebra::{Matrix3, Matrix4, Rotation3, SVector, UnitQuaternion, Vector3};

/// Follower command f_r = K_r·(s·x_m − x_r) − D_r·ẋ_r (eq 3.18), per axis (diagonal gains),
/// with s the workspace scale applied to the leader coordinates.
pub fn follower_force(k_r: &Vector6, d_r: &Vector6, scale: f64, x_m: &Vector6, x_r: &Vector6, xdot_r: &Vector6) -> Vector6 {
    (x_m * scale - x_r).component_mul(k_r) - xdot_r.component_mul(d_r)
}

/// Leader force feedback u_m = K_m·f_ext − D_m·ẋ_m (eq 3.19 with f_e = −f_ext, see the module
/// doc): `f_ext` is the wrench the environment applies to the follower, already expressed in
/// the leader device frame (see [`TeleopMapping::wrench_to_device`]); `k_m` scales it
/// (diagonal, ≥ 0 for restoring feedback), `d_m` damps the leader velocity `xdot_m`.
///
/// `N` is the number of actuated device axes: 3 for a Touch / Touch X (force only, the
/// linear part of the wrench), 6 for a device that renders torques too. Restoring: with
/// `xdot_m = 0`, `u_m·f_ext ≥ 0`, i.e. the stylus is pushed the way the environment pushes
/// the follower (out of the wall).
pub fn leader_feedback<const N: usize>(k_m: &SVector<f64, N>, d_m: &SVector<f64, N>, f_ext: &SVector<f64, N>, xdot_m: &SVector<f64, N>) -> SVector<f64, N> {
    f_ext.component_mul(k_m) - xdot_m.component_mul(d_m)
}

/// The force part of a wrench (first three entries) [N].
#[inline]
pub fn force_of(w: &Vector6) -> Vector3<f64> {
    Vector3::new(w[0], w[1], w[2])
}

/// Position and unit quaternion (w, x, y, z) of a homogeneous 4×4 pose given as 16 doubles in
/// column-major order (Eigen, libfranka `O_T_EE`, OpenHaptics `HD_CURRENT_TRANSFORM`).
/// `None` if an entry is not finite, the last row is not (0 0 0 1), or the rotation block is
/// not orthonormal with determinant +1 to 1e-6. The quaternion has w ≥ 0.
pub fn pose_to_wxyz(t: &[f64; 16]) -> Option<(Vector3<f64>, [f64; 4])> {
    if !t.iter().all(|v| v.is_finite()) {
        return None;
    }
    let m = Matrix4::from_column_slice(t);
    if (m[(3, 0)].abs() + m[(3, 1)].abs() + m[(3, 2)].abs() + (m[(3, 3)] - 1.0).abs()) > 1e-9 {
        return None;
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    if (r.transpose() * r - Matrix3::identity()).amax() > 1e-6 || (r.determinant() - 1.0).abs() > 1e-6 {
        return None;
    }
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    Some((Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]), [s * q.w, s * q.i, s * q.j, s * q.k]))
}

/// The homogeneous 4×4 pose (16 doubles, column-major) of position `p` and orientation `q`.
pub fn pose_from_wxyz(p: &Vector3<f64>, q: &UnitQuaternion<f64>) -> [f64; 16] {
    let r = q.to_rotation_matrix().into_inner();
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    m[(0, 3)] = p.x;
    m[(1, 3)] = p.y;
    m[(2, 3)] = p.z;
    let mut out = [0.0; 16];
    out.copy_from_slice(m.as_slice());
    out
}

/// Leader-base → robot-base mapping with scaling (§3.3.3), plus a clutch.
///
/// While engaged the robot target is T₀ + s_p·R·(p_L − p_L0) in position and
/// (R·q_L·q_L0⁻¹·Rᵀ)^(s_o) ⊗ q_T0 in orientation, where (p_L0, q_L0) is the leader pose and
/// (T₀, q_T0) the robot target at the moment of engagement. Disengaging freezes the target;
/// engaging again re-indexes, so re-gripping never moves the robot.
#[derive(Debug, Clone)]
pub struct TeleopMapping {
    /// Rotation of the leader base in the robot base.
    pub base_rotation: Matrix3<f64>,
    /// Position scale s_p and orientation scale s_o (fraction of the leader rotation).
    pub position_scale: f64,
    pub orientation_scale: f64,
    engaged: bool,
    leader_p0: Vector3<f64>,
    leader_q0: UnitQuaternion<f64>,
    target_p0: Vector3<f64>,
    target_q0: UnitQuaternion<f64>,
    target_p: Vector3<f64>,
    target_q: UnitQuaternion<f64>,
}

impl TeleopMapping {
    /// Disengaged, holding the robot pose (`robot_p`, `robot_q`).
    pub fn new(base_rotation: Matrix3<f64>, position_scale: f64, orientation_scale: f64, robot_p: Vector3<f64>, robot_q: UnitQuaternion<f64>) -> Self {
        TeleopMapping {
            base_rotation,
            position_scale,
            orientation_scale,
            engaged: false,
            leader_p0: Vector3::zeros(),
            leader_q0: UnitQuaternion::identity(),
            target_p0: robot_p,
            target_q0: robot_q,
            target_p: robot_p,
            target_q: robot_q,
        }
    }

    /// Feeds one leader sample (pose in the leader base) with the clutch state; returns the
    /// robot target (position, orientation) in the robot base.
    pub fn update(&mut self, leader_p: &Vector3<f64>, leader_q: &UnitQuaternion<f64>, clutch_engaged: bool) -> (Vector3<f64>, UnitQuaternion<f64>) {
        if clutch_engaged && !self.engaged {
            self.leader_p0 = *leader_p;
            self.leader_q0 = *leader_q;
            self.target_p0 = self.target_p;
            self.target_q0 = self.target_q;
        }
        self.engaged = clutch_engaged;
        if self.engaged {
            let r = self.base_rotation;
            self.target_p = self.target_p0 + r * (leader_p - self.leader_p0) * self.position_scale;
            let rel = leader_q * self.leader_q0.inverse(); // leader base axes
            let w = r * rel.scaled_axis() * self.orientation_scale;
            self.target_q = exp_rotation(&w) * self.target_q0;
        }
        (self.target_p, self.target_q)
    }

    pub fn engaged(&self) -> bool {
        self.engaged
    }

    /// Disengages and sets the held robot target to (`robot_p`, `robot_q`) — e.g. the pose the
    /// follower held while its leader was silent. The next engaged update re-indexes from
    /// there, so resuming never moves the robot by the gap's worth of leader motion.
    pub fn disengage_at(&mut self, robot_p: Vector3<f64>, robot_q: UnitQuaternion<f64>) {
        self.engaged = false;
        self.target_p = robot_p;
        self.target_q = robot_q;
    }

    /// The current robot target (position, orientation), robot base.
    pub fn target(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        (self.target_p, self.target_q)
    }

    /// Leader twist (linear then angular, leader base axes) → robot target twist (robot base
    /// axes): (s_p·R·v, s_o·R·ω); zero while disengaged (the target is frozen then).
    pub fn twist_to_robot(&self, leader_twist: &Vector6) -> Vector6 {
        if !self.engaged {
            return Vector6::zeros();
        }
        let v = self.base_rotation * Vector3::new(leader_twist[0], leader_twist[1], leader_twist[2]) * self.position_scale;
        let w = self.base_rotation * Vector3::new(leader_twist[3], leader_twist[4], leader_twist[5]) * self.orientation_scale;
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    }

    /// A robot-base wrench (e.g. `f_ext`, environment on follower) → the same wrench in leader
    /// base axes: (Rᵀ·f, Rᵀ·m). Scaling is the feedback law's `k_m`
    /// ([`leader_feedback`]). Unlike the target, this does not depend on the clutch: what the
    /// follower touches is felt whether or not the operator is driving it.
    pub fn wrench_to_device(&self, wrench_robot: &Vector6) -> Vector6 {
        let f = self.base_rotation.tr_mul(&Vector3::new(wrench_robot[0], wrench_robot[1], wrench_robot[2]));
        let m = self.base_rotation.tr_mul(&Vector3::new(wrench_robot[3], wrench_robot[4], wrench_robot[5]));
        Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
    }

    /// The force part of [`Self::wrench_to_device`], for a 3-axis device [N].
    pub fn force_to_device(&self, wrench_robot: &Vector6) -> Vector3<f64> {
        self.base_rotation.tr_mul(&force_of(wrench_robot))
    }
}

/// SpaceMouse twist integration (eq 7.32): ΔZ = [ΔP ΔR] = [s_v·db(v), s_w·db(ω)]·dt applied to the
/// target in the robot base frame; db is a continuous dead-band x ↦ sign(x)·max(|x| − b, 0).
#[derive(Debug, Clone)]
pub struct SpaceMouseIntegrator {
    /// Dead-band on each normalised axis reading.
    pub dead_band: f64,
    /// Scales from normalised readings to m/s and rad/s.
    pub linear_scale: f64,
    pub angular_scale: f64,
    /// Rotation of the device frame in the robot base.
    pub device_rotation: Matrix3<f64>,
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
}

#[inline]
fn dead_band(x: f64, b: f64) -> f64 {
    if !x.is_finite() {
        return 0.0;
    }
    x.signum() * (x.abs() - b).max(0.0)
}

impl SpaceMouseIntegrator {
    pub fn new(position: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Self {
        SpaceMouseIntegrator {
            dead_band: 0.05,
            linear_scale: 0.1,
            angular_scale: 0.5,
            device_rotation: Matrix3::identity(),
            position,
            orientation,
        }
    }

    /// Integrates one reading `twist` (normalised device axes, linear then angular) over `dt`.
    pub fn update(&mut self, twist: &Vector6, dt: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let v = Vector3::new(dead_band(twist[0], self.dead_band), dead_band(twist[1], self.dead_band), dead_band(twist[2], self.dead_band));
        let w = Vector3::new(dead_band(twist[3], self.dead_band), dead_band(twist[4], self.dead_band), dead_band(twist[5], self.dead_band));
        let dp = self.device_rotation * v * (self.linear_scale * dt);
        let dr = self.device_rotation * w * (self.angular_scale * dt);
        self.position += dp;
        self.orientation = exp_rotation(&dr) * self.orientation;
        (self.position, self.orientation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follower_and_leader_laws() {
        let k = Vector6::repeat(100.0);
        let d = Vector6::repeat(10.0);
        let xm = Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
        let f = follower_force(&k, &d, 2.0, &xm, &Vector6::zeros(), &Vector6::new(0.0, 1.0, 0.0, 0.0, 0.0, 0.0));
        assert!((f[0] - 20.0).abs() < 1e-12 && (f[1] + 10.0).abs() < 1e-12);
        // environment pushes the follower up (+z, 10 N): the stylus is pushed up by 0.1·10,
        // minus the damping 2·0.5
        let u = leader_feedback(&Vector6::repeat(0.1), &Vector6::repeat(2.0), &Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0), &Vector6::new(0.0, 0.0, 0.5, 0.0, 0.0, 0.0));
        assert!((u[2] - 0.0).abs() < 1e-12 && u[0] == 0.0, "{u}");
        let u3 = leader_feedback(&Vector3::repeat(0.2), &Vector3::zeros(), &Vector3::new(0.0, 0.0, 12.0), &Vector3::zeros());
        assert!((u3 - Vector3::new(0.0, 0.0, 2.4)).norm() < 1e-12, "{u3}");
    }

    #[test]
    fn feedback_through_the_mapping_restores_in_every_base_orientation() {
        // whatever the leader base orientation, an environment force on the follower maps to a
        // device force whose robot-base image is along the environment force (restoring)
        let mut rng = 0x2545F4914F6CDD1Du64;
        let mut uni = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..200 {
            let axis = Vector3::new(uni(), uni(), uni());
            let r = Rotation3::from_scaled_axis(axis * 3.0).into_inner();
            let m = TeleopMapping::new(r, 0.5 + uni().abs(), 1.0, Vector3::zeros(), UnitQuaternion::identity());
            let f_ext = Vector6::new(uni() * 20.0, uni() * 20.0, uni() * 20.0, uni(), uni(), uni());
            let u = leader_feedback(&Vector3::repeat(0.2), &Vector3::zeros(), &m.force_to_device(&f_ext), &Vector3::zeros());
            let u_robot = r * u;
            assert!((u_robot - force_of(&f_ext) * 0.2).norm() < 1e-12);
            assert!(u_robot.dot(&force_of(&f_ext)) >= 0.0);
            let w = m.wrench_to_device(&f_ext);
            assert!((r * Vector3::new(w[3], w[4], w[5]) - Vector3::new(f_ext[3], f_ext[4], f_ext[5])).norm() < 1e-12);
        }
    }

    #[test]
    fn twist_mapping_is_the_derivative_of_the_pose_mapping() {
        let r = Rotation3::from_euler_angles(0.3, -0.7, 1.9).into_inner();
        let mut m = TeleopMapping::new(r, 0.7, 0.5, Vector3::new(0.4, 0.0, 0.5), UnitQuaternion::identity());
        let lp = Vector3::new(0.01, 0.02, -0.03);
        let lq = UnitQuaternion::from_euler_angles(0.1, 0.2, -0.1);
        m.update(&lp, &lq, true);
        assert_eq!(m.twist_to_robot(&Vector6::repeat(1.0)).norm() > 0.0, true);
        let v = Vector3::new(0.05, -0.02, 0.03);
        let w = Vector3::new(0.2, 0.1, -0.3);
        let h = 1e-6;
        let (p0, q0) = m.update(&lp, &lq, true);
        let (p1, q1) = m.update(&(lp + v * h), &(exp_rotation(&(w * h)) * lq), true);
        let tw = m.twist_to_robot(&Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z));
        let fd_v = (p1 - p0) / h;
        let fd_w = crate::orientation::log_relative(&q0, &q1) / h;
        assert!((fd_v - Vector3::new(tw[0], tw[1], tw[2])).norm() < 1e-6, "{fd_v} {tw}");
        assert!((fd_w - Vector3::new(tw[3], tw[4], tw[5])).norm() < 1e-5, "{fd_w} {tw}");
        m.update(&lp, &lq, false);
        assert_eq!(m.twist_to_robot(&Vector6::repeat(1.0)), Vector6::zeros());
    }

    #[test]
    fn pose_wxyz_round_trip_and_rejections() {
        let q = UnitQuaternion::from_euler_angles(2.9, -1.2, 0.4);
        let p = Vector3::new(0.1, -0.2, 0.3);
        let t = pose_from_wxyz(&p, &q);
        // column-major: translation in entries 12..15, last row 0 0 0 1
        assert_eq!([t[12], t[13], t[14], t[15]], [0.1, -0.2, 0.3, 1.0]);
        assert_eq!([t[3], t[7], t[11]], [0.0, 0.0, 0.0]);
        let (p2, w) = pose_to_wxyz(&t).unwrap();
        assert!((p2 - p).norm() < 1e-15);
        let q2 = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w[0], w[1], w[2], w[3]));
        assert!(q2.angle_to(&q) < 1e-12 && w[0] >= 0.0);
        // an independent truth: rotation by 90° about z, column-major → (cos 45°, 0, 0, sin 45°)
        let rz = [0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 2.0, 3.0, 1.0];
        let (pz, wz) = pose_to_wxyz(&rz).unwrap();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((wz[0] - h).abs() < 1e-15 && (wz[3] - h).abs() < 1e-15 && wz[1] == 0.0 && pz == Vector3::new(1.0, 2.0, 3.0));
        let mut bad = rz;
        bad[0] = 2.0;
        assert!(pose_to_wxyz(&bad).is_none());
        let mut bad = rz;
        bad[3] = 0.5;
        assert!(pose_to_wxyz(&bad).is_none());
        let mut bad = rz;
        bad[14] = f64::NAN;
        assert!(pose_to_wxyz(&bad).is_none());
        let mut mirror = rz;
        mirror[10] = -1.0; // det −1
        assert!(pose_to_wxyz(&mirror).is_none());
    }

    #[test]
    fn clutch_regrip_does_not_move_the_robot() {
        let r = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0); // leader x → robot y
        let p0 = Vector3::new(0.4, 0.0, 0.5);
        let mut m = TeleopMapping::new(r, 0.5, 1.0, p0, UnitQuaternion::identity());
        let (p, _) = m.update(&Vector3::new(0.0, 0.0, 0.0), &UnitQuaternion::identity(), true);
        assert!((p - p0).norm() < 1e-15);
        let (p, _) = m.update(&Vector3::new(0.1, 0.0, 0.0), &UnitQuaternion::identity(), true);
        assert!((p - (p0 + Vector3::new(0.0, 0.05, 0.0))).norm() < 1e-12, "{p}");
        // release, move the hand back, re-grip: no jump
        let (p1, _) = m.update(&Vector3::new(-0.2, 0.0, 0.0), &UnitQuaternion::identity(), false);
        let (p2, _) = m.update(&Vector3::new(-0.2, 0.0, 0.0), &UnitQuaternion::identity(), true);
        assert!((p1 - p).norm() < 1e-15 && (p2 - p).norm() < 1e-15);
        let (p3, _) = m.update(&Vector3::new(-0.1, 0.0, 0.0), &UnitQuaternion::identity(), true);
        assert!((p3 - (p + Vector3::new(0.0, 0.05, 0.0))).norm() < 1e-12);
    }

    #[test]
    fn spacemouse_dead_band_and_integration() {
        let mut s = SpaceMouseIntegrator::new(Vector3::zeros(), UnitQuaternion::identity());
        for _ in 0..1000 {
            s.update(&Vector6::new(0.04, 0.0, -0.04, 0.03, 0.0, 0.0), 1e-3);
        }
        assert_eq!(s.position, Vector3::zeros());
        assert_eq!(s.orientation, UnitQuaternion::identity());
        for _ in 0..1000 {
            s.update(&Vector6::new(1.05, 0.0, 0.0, 0.0, 0.0, 0.55), 1e-3);
        }
        // 1 s at (1.05−0.05)·0.1 m/s and (0.55−0.05)·0.5 rad/s
        assert!((s.position.x - 0.1).abs() < 1e-9);
        assert!((s.orientation.angle() - 0.25).abs() < 1e-9);
    }
}
