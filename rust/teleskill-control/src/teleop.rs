//! Teleoperation laws (thesis §3.3.2–3.3.3, §7.4.2): follower impedance towards the scaled
//! leader pose (eq 3.18), leader force feedback (eq 3.19), leader-base → robot-base mapping with
//! workspace scaling, a clutch that re-indexes so the robot never jumps when the operator
//! re-grips, and SpaceMouse twist → pose-increment integration with a dead-band (eq 7.32).

use crate::orientation::exp_rotation;
use crate::Vector6;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Follower command f_r = K_r·(s·x_m − x_r) − D_r·ẋ_r (eq 3.18), per axis (diagonal gains),
/// with s the workspace scale applied to the leader coordinates.
pub fn follower_force(k_r: &Vector6, d_r: &Vector6, scale: f64, x_m: &Vector6, x_r: &Vector6, xdot_r: &Vector6) -> Vector6 {
    (x_m * scale - x_r).component_mul(k_r) - xdot_r.component_mul(d_r)
}

/// Leader force feedback u_m = −K_m·f_e − D_m·ẋ_m (eq 3.19); `k_m` scales the follower's
/// contact wrench `f_e` (environment on follower), `d_m` damps the leader.
pub fn leader_feedback(k_m: &Vector6, d_m: &Vector6, f_e: &Vector6, xdot_m: &Vector6) -> Vector6 {
    -(f_e.component_mul(k_m)) - xdot_m.component_mul(d_m)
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
        let u = leader_feedback(&Vector6::repeat(0.1), &Vector6::repeat(2.0), &Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0), &Vector6::new(0.0, 0.0, 0.5, 0.0, 0.0, 0.0));
        assert!((u[2] + 2.0).abs() < 1e-12);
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
