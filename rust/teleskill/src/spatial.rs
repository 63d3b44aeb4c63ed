//! Rigid-body inertia and the small spatial-algebra helpers the dynamics use.
//!
//! Spatial vectors are stored as pairs of 3-vectors `(angular, linear)` referenced at a stated
//! point (the base-frame origin in the dynamics algorithms), following Featherstone,
//! *Rigid Body Dynamics Algorithms* (2008), ch. 2.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// Inertia of a rigid body: mass [kg], centre of mass [m] and rotational inertia about the
/// centre of mass [kg·m²], all expressed in the frame the inertia is attached to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia_com: Matrix3<f64>,
}

impl Inertia {
    /// The zero inertia (a massless frame).
    pub fn zero() -> Self {
        Inertia { mass: 0.0, com: Vector3::zeros(), inertia_com: Matrix3::zeros() }
    }

    /// Builds an inertia from its parts, unchecked.
    pub fn new(mass: f64, com: Vector3<f64>, inertia_com: Matrix3<f64>) -> Self {
        Inertia { mass, com, inertia_com }
    }

    /// True when mass ≥ 0, all entries are finite, the rotational inertia is symmetric and
    /// positive semi-definite, and (for a positive mass) satisfies the triangle inequalities
    /// of principal moments. A zero inertia is valid (massless link).
    pub fn validate(&self) -> Result<(), &'static str> {
        let finite = self.mass.is_finite()
            && self.com.iter().all(|v| v.is_finite())
            && self.inertia_com.iter().all(|v| v.is_finite());
        if !finite {
            return Err("non-finite value");
        }
        if self.mass < 0.0 {
            return Err("negative mass");
        }
        let i = &self.inertia_com;
        let asym = (i - i.transpose()).abs().max();
        if asym > 1e-12 * (1.0 + i.abs().max()) {
            return Err("inertia tensor is not symmetric");
        }
        let scale = i.abs().max();
        if scale == 0.0 {
            return Ok(());
        }
        let eig = i.symmetric_eigenvalues();
        let tol = 1e-12 * scale;
        if eig.iter().any(|&e| e < -tol) {
            return Err("inertia tensor is not positive semi-definite");
        }
        let (a, b, c) = (eig[0], eig[1], eig[2]);
        if a + b < c - tol || a + c < b - tol || b + c < a - tol {
            return Err("principal moments violate the triangle inequality");
        }
        Ok(())
    }

    /// The same body expressed in a parent frame in which this frame sits at `placement`
    /// (`placement` maps this frame's coordinates to the parent's).
    pub fn transformed(&self, placement: &Pose) -> Self {
        Inertia {
            mass: self.mass,
            com: placement.r * self.com + placement.p,
            inertia_com: placement.r * self.inertia_com * placement.r.transpose(),
        }
    }

    /// Two bodies rigidly joined, expressed in the same frame (parallel-axis theorem).
    /// Adding a zero inertia returns `self` bit for bit, so setting and clearing a payload
    /// restores the baseline exactly.
    pub fn combined(&self, other: &Inertia) -> Inertia {
        if other.mass == 0.0 && other.inertia_com == Matrix3::zeros() {
            return *self;
        }
        if self.mass == 0.0 && self.inertia_com == Matrix3::zeros() {
            return *other;
        }
        let m = self.mass + other.mass;
        let com = if m > 0.0 { (self.com * self.mass + other.com * other.mass) / m } else { Vector3::zeros() };
        let shift = |body: &Inertia| {
            let d = body.com - com;
            body.inertia_com + body.mass * (Matrix3::identity() * d.dot(&d) - d * d.transpose())
        };
        Inertia { mass: m, com, inertia_com: shift(self) + shift(other) }
    }
}

/// Inertia of a body in the "origin" form used by the algorithms: mass `m`, first moment
/// `h = m·c` and rotational inertia about the frame origin `I_o = I_c + m[c]ₓᵀ[c]ₓ`.
/// Composite bodies are plain sums in this form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OriginInertia {
    pub mass: f64,
    pub first_moment: Vector3<f64>,
    pub rot: Matrix3<f64>,
}

impl OriginInertia {
    #[inline]
    pub fn zero() -> Self {
        OriginInertia { mass: 0.0, first_moment: Vector3::zeros(), rot: Matrix3::zeros() }
    }

    /// `body` (given in a frame whose placement in the base is `(r, p)`) in base coordinates,
    /// referenced at the base origin.
    #[inline]
    pub fn from_body_in_base(body: &Inertia, r: &Matrix3<f64>, p: &Vector3<f64>) -> Self {
        let c = r * body.com + p;
        let m = body.mass;
        let rot = r * body.inertia_com * r.transpose() + skew_sq_sym(&c) * m;
        OriginInertia { mass: m, first_moment: c * m, rot }
    }

    #[inline]
    pub fn add_assign(&mut self, other: &OriginInertia) {
        self.mass += other.mass;
        self.first_moment += other.first_moment;
        self.rot += other.rot;
    }

    /// Spatial force `I·v` for a spatial motion `v = (ω, v_o)` at the same reference point:
    /// linear momentum `m v_o + ω × h`... expressed as `(n, f)` = (moment about origin, force).
    #[inline]
    pub fn apply(&self, w: &Vector3<f64>, v: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let f = v * self.mass - self.first_moment.cross(w);
        let n = self.rot * w + self.first_moment.cross(v);
        (n, f)
    }
}

/// `[c]ₓᵀ[c]ₓ = (cᵀc)I − ccᵀ`.
#[inline]
pub fn skew_sq_sym(c: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * c.dot(c) - c * c.transpose()
}

/// Rotation matrix from URDF roll-pitch-yaw (fixed axes X, then Y, then Z: R = Rz(y)·Ry(p)·Rx(r)).
pub fn rotation_from_rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Rotation by `angle` about the unit `axis` (Rodrigues' formula).
#[inline]
pub fn rotation_about_axis(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// A rigid transform as a rotation matrix and a translation: `x_parent = r·x_child + p`.
/// Kept as a plain matrix pair (not a quaternion) because the 1 kHz path composes and applies
/// them many times and matrix form is the cheaper one there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub r: Matrix3<f64>,
    pub p: Vector3<f64>,
}

impl Pose {
    #[inline]
    pub fn identity() -> Self {
        Pose { r: Matrix3::identity(), p: Vector3::zeros() }
    }
    #[inline]
    pub fn new(r: Matrix3<f64>, p: Vector3<f64>) -> Self {
        Pose { r, p }
    }
    /// `self ∘ other`.
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose { r: self.r * other.r, p: self.r * other.p + self.p }
    }
    #[inline]
    pub fn inverse(&self) -> Pose {
        let rt = self.r.transpose();
        Pose { r: rt, p: -(rt * self.p) }
    }
    /// As a nalgebra isometry (re-orthonormalises through a quaternion).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(self.r);
        Isometry3::from_parts(self.p.into(), nalgebra::UnitQuaternion::from_rotation_matrix(&rot))
    }
    /// Row-major 4×4 homogeneous matrix.
    pub fn to_homogeneous(&self) -> nalgebra::Matrix4<f64> {
        let mut m = nalgebra::Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.p);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn combining_with_zero_is_exact() {
        let a = Inertia::new(0.7, Vector3::new(0.1, -0.2, 0.03), Matrix3::new(1e-3, 1e-5, 0.0, 1e-5, 2e-3, 0.0, 0.0, 0.0, 1.5e-3));
        assert_eq!(a.combined(&Inertia::zero()), a);
    }

    #[test]
    fn combining_point_masses_matches_parallel_axis() {
        let a = Inertia::new(1.0, Vector3::new(1.0, 0.0, 0.0), Matrix3::zeros());
        let b = Inertia::new(1.0, Vector3::new(-1.0, 0.0, 0.0), Matrix3::zeros());
        let c = a.combined(&b);
        assert_eq!(c.mass, 2.0);
        assert!(c.com.norm() < 1e-15);
        assert!((c.inertia_com - Matrix3::from_diagonal(&Vector3::new(0.0, 2.0, 2.0))).abs().max() < 1e-15);
    }

    #[test]
    fn rpy_matches_nalgebra_euler() {
        let r = rotation_from_rpy(0.3, -0.7, 1.1);
        let n = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1);
        assert!((r - n.matrix()).abs().max() < 1e-15);
    }

    #[test]
    fn validate_rejects_bad_inertia() {
        let mut a = Inertia::new(1.0, Vector3::zeros(), Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0)));
        assert!(a.validate().is_err()); // triangle inequality
        a.inertia_com = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        assert!(a.validate().is_err());
        a.inertia_com = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0));
        a.mass = -1.0;
        assert!(a.validate().is_err());
    }
}
