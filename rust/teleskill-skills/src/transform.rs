//! The transformation system shared by position, orientation and force DMPs, written on the
//! error `e = g − y` as in the thesis' composite DMP (eqs. 4.11–4.14):
//! `τ ż = −α_z(β_z e + z) + f`, `τ ė = z`, with critical damping `α_z = 4 β_z`.

use crate::error::Error;
use nalgebra::{Matrix3, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// Below this norm \[m or rad\] a displacement is treated as zero for spatial scaling.
pub const MIN_DISPLACEMENT: f64 = 1e-6;

/// Largest factor by which [`ScalingMode::RotationScale`] enlarges the demonstrated *shape* (the
/// deviation of the demo from its minimum-jerk start→goal transport, see [`min_jerk`]). The
/// transport itself always goes exactly to the new goal; only the deviation is capped, so a demo
/// whose start–goal distance is tiny compared with the new one does not blow its wiggles (or its
/// noise) up by the distance ratio. With the cap at 1.5 the new peak acceleration is bounded by
/// `1.5·a_demo + 5.77·Δ/T²` (Δ = change of the start→goal displacement, T the duration).
pub const MAX_SHAPE_GAIN: f64 = 1.5;

/// A demonstration whose start→goal displacement is shorter than this fraction of its largest
/// excursion from the start (a loop, an out-and-back wipe, a constant orientation with noise) gives
/// no meaningful direction to rotate about: its shape is used unscaled (S = I), and the new
/// displacement is carried by the minimum-jerk transport alone.
pub const DEGENERATE_DISPLACEMENT_RATIO: f64 = 0.1;

/// Absolute floor of the degenerate test above \[m or rad\] (1 mm / 1 mrad): below it the
/// displacement is at the level of operator noise.
pub const DEGENERATE_DISPLACEMENT_FLOOR: f64 = 1e-3;

/// Minimum-jerk profile of normalised time s (Flash & Hogan 1985): `m(s) = 10s³ − 15s⁴ + 6s⁵`
/// for s ∈ \[0, 1\] (0 before, 1 after), with its first and second derivatives in s. m, m′, m″
/// vanish at s = 0 and m′, m″ at s = 1, so an attractor moved along it starts and ends without a
/// velocity or acceleration step; its peak second derivative is 10/√3 ≈ 5.77.
#[inline]
pub fn min_jerk(s: f64) -> (f64, f64, f64) {
    if s <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if s >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let s2 = s * s;
    (s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - s) * (1.0 - s), 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s))
}

/// Whether a demonstrated displacement `displacement` can serve as the reference direction of
/// spatial scaling, given the demo's largest excursion from its start `excursion` (same units).
pub fn displacement_is_scalable(displacement: f64, excursion: f64) -> bool {
    displacement >= DEGENERATE_DISPLACEMENT_FLOOR && displacement >= DEGENERATE_DISPLACEMENT_RATIO * excursion
}

/// Exact zero-order-hold step of the critically damped error dynamics over normalised time
/// `h = dt/τ` with the forcing `f` held constant:
/// with ω = α_z/2 and E = exp(−ωh),
/// `e₁ = E[(1+ωh)e₀ + h z₀] + f/ω² (1 − E(1+ωh))`, `z₁ = E[−ω²h e₀ + (1−ωh) z₀] + f h E`.
/// Exact for any step size (no stiffness limit), so gains and τ can change online.
#[inline]
pub fn critically_damped_step<const D: usize>(
    e: &SVector<f64, D>,
    z: &SVector<f64, D>,
    f: &SVector<f64, D>,
    alpha_z: f64,
    h: f64,
) -> (SVector<f64, D>, SVector<f64, D>) {
    let omega = 0.5 * alpha_z;
    let wh = omega * h;
    let big_e = (-wh).exp();
    let e1 = (e * (1.0 + wh) + z * h) * big_e + f * ((1.0 - big_e * (1.0 + wh)) / (omega * omega));
    let z1 = (e * (-omega * omega * h) + z * (1.0 - wh)) * big_e + f * (h * big_e);
    (e1, z1)
}

/// How the learned forcing term is mapped to a new start/goal (spatial generalisation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScalingMode {
    /// Ijspeert et al. 2013 / thesis eqs. 4.6, 4.11, 4.27: per-axis factor (g−y₀)ᵢ/(g_d−y₀_d)ᵢ.
    /// Ill-posed when a demonstrated displacement component is ≈ 0 (the factor explodes); kept for
    /// comparison with the classical formulation.
    Diagonal,
    /// Koutras & Doulgeri 2020 ("A novel DMP formulation for global and frame independent spatial
    /// scaling in the task space", RO-MAN): `S = (‖b‖/‖a‖)·R(a→b)`, the rotation taking the
    /// demonstrated displacement a onto the new one b, times the length ratio. Well-posed for every
    /// new goal (g = y₀ gives S = 0: the skill stays put), falls back to S = I when the demo's own
    /// displacement is zero. The default: a new goal reproduces the demo shape exactly, rotated and
    /// uniformly scaled, so accelerations scale by ‖b‖/‖a‖. teleskill applies S to the shape only
    /// (the deviation from the minimum-jerk transport) and caps its length ratio at
    /// [`MAX_SHAPE_GAIN`]; a degenerate demo (see [`displacement_is_scalable`]) uses S = I.
    #[default]
    RotationScale,
    /// Pastor et al. 2009 / Hoffmann et al. 2009 style: the forcing term is used as learned (S = I),
    /// never dividing by g − y₀.
    Identity,
}


/// Rotation taking unit vector `a` onto unit vector `b` (Rodrigues); for antiparallel vectors a
/// half turn about an axis perpendicular to `a`.
pub fn rotation_between(a: &Vector3<f64>, b: &Vector3<f64>) -> Matrix3<f64> {
    let k = a.cross(b);
    let c = a.dot(b);
    if c > -1.0 + 1e-12 {
        let kx = k.cross_matrix();
        Matrix3::identity() + kx + kx * kx / (1.0 + c)
    } else {
        let helper = if a.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let n = a.cross(&helper).normalize();
        n * n.transpose() * 2.0 - Matrix3::identity()
    }
}

/// Spatial scaling matrix S (3-D) of the demonstrated shape for a new displacement `new`, the
/// demonstrated one being `demo`; `scalable = false` (a degenerate demo) gives S = I.
pub fn spatial_scaling3(mode: ScalingMode, demo: &Vector3<f64>, new: &Vector3<f64>, scalable: bool) -> Matrix3<f64> {
    if !scalable && mode != ScalingMode::Diagonal {
        return Matrix3::identity();
    }
    match mode {
        ScalingMode::Identity => Matrix3::identity(),
        ScalingMode::Diagonal => {
            let mut s = Matrix3::identity();
            for i in 0..3 {
                if demo[i].abs() > MIN_DISPLACEMENT {
                    s[(i, i)] = new[i] / demo[i];
                }
            }
            s
        }
        ScalingMode::RotationScale => {
            let na = demo.norm();
            if na < MIN_DISPLACEMENT {
                return Matrix3::identity();
            }
            let nb = new.norm();
            if nb < MIN_DISPLACEMENT {
                return Matrix3::zeros();
            }
            rotation_between(&(demo / na), &(new / nb)) * (nb / na).min(MAX_SHAPE_GAIN)
        }
    }
}

/// Per-component scaling for D-dimensional DMPs (force): Diagonal divides per axis, everything else
/// (rotation has no meaning for wrench components) is the identity.
pub fn spatial_scaling_diag<const D: usize>(mode: ScalingMode, demo: &SVector<f64, D>, new: &SVector<f64, D>) -> SVector<f64, D> {
    let mut s = SVector::<f64, D>::repeat(1.0);
    if mode == ScalingMode::Diagonal {
        for i in 0..D {
            if demo[i].abs() > MIN_DISPLACEMENT {
                s[i] = new[i] / demo[i];
            }
        }
    }
    s
}

/// Validates α_z (β_z = α_z/4 is implied: critical damping).
pub fn validate_alpha_z(alpha_z: f64) -> Result<(), Error> {
    if alpha_z.is_finite() && alpha_z > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidConfig { field: "alpha_z", reason: format!("must be > 0, got {alpha_z}") })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn zoh_step_matches_fine_euler() {
        let (alpha, h) = (60.0, 0.01);
        let (e0, z0, f) = (Vector2::new(0.3, -0.2), Vector2::new(0.5, 1.0), Vector2::new(4.0, -2.0));
        let (e1, z1) = critically_damped_step(&e0, &z0, &f, alpha, h);
        let (mut e, mut z) = (e0, z0);
        let n = 200_000;
        let dh = h / n as f64;
        for _ in 0..n {
            let zd = -alpha * (alpha / 4.0 * e + z) + f;
            e += z * dh;
            z += zd * dh;
        }
        assert!((e - e1).norm() < 1e-5 && (z - z1).norm() < 1e-3, "{e} {e1} {z} {z1}");
    }

    #[test]
    fn rotation_scale_maps_demo_onto_new() {
        let a = Vector3::new(0.3, 0.0, -0.1);
        for b in [Vector3::new(0.0, 0.2, 0.05), -a * 1.4, a * 0.5, Vector3::zeros()] {
            let s = spatial_scaling3(ScalingMode::RotationScale, &a, &b, true);
            assert!((s * a - b).norm() < 1e-12);
        }
        // Beyond the cap the direction still maps onto the new one, the length ratio is capped.
        let b = Vector3::new(0.0, 3.0, 0.0);
        let s = spatial_scaling3(ScalingMode::RotationScale, &a, &b, true);
        assert!((s * a - b.normalize() * a.norm() * MAX_SHAPE_GAIN).norm() < 1e-12);
        let s = spatial_scaling3(ScalingMode::RotationScale, &Vector3::zeros(), &a, true);
        assert_eq!(s, Matrix3::identity());
        assert_eq!(spatial_scaling3(ScalingMode::RotationScale, &a, &b, false), Matrix3::identity());
    }

    #[test]
    fn min_jerk_derivatives_match_finite_differences() {
        let h = 1e-6;
        for k in 1..100 {
            let s = k as f64 / 100.0;
            let (m, d1, d2) = min_jerk(s);
            let (mp, d1p, _) = min_jerk(s + h);
            let (mm, d1m, _) = min_jerk(s - h);
            assert!(((mp - mm) / (2.0 * h) - d1).abs() < 1e-6 && ((d1p - d1m) / (2.0 * h) - d2).abs() < 1e-5, "s {s}");
            assert!((0.0..=1.0).contains(&m));
            assert!(d2.abs() <= 10.0 / 3f64.sqrt() + 1e-9);
        }
    }
}
