//! Coverage planner for composite layup (thesis §7.5.4–7.5.5): from the four vertices of a planar
//! part (possibly inclined) and the roller width, the strips to roll — each a primitive with a
//! start and goal pose, tool normal to the plane — and the transitions between strips.
//!
//! Strips run along edge P1→P2 (and P4→P3); they are stacked from edge P1P2 towards P4P3, their
//! number is ⌈width of the part / roller width⌉ so the roller covers the whole part (§7.5.4), at
//! most [`MAX_STRIPS`].
//! Consecutive strips alternate direction (boustrophedon) so each transition is short; a
//! transition lifts by `clearance` along the normal, moves, and lowers.

use crate::cartesian::Pose;
use crate::error::{check_finite, Error};
use crate::transform::rotation_between;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// One rolling primitive: start and goal pose on the part surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strip {
    /// Start pose (tool z axis along −normal, tool x along the rolling direction).
    pub start: Pose,
    /// Goal pose.
    pub goal: Pose,
}

/// A lifted move from the end of one strip to the start of the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// Waypoints: lift above the previous goal, above the next start, lowered to the next start.
    pub waypoints: [Pose; 3],
}

/// The plan: strips in execution order and the transitions between them (`strips.len() − 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct CoveragePlan {
    /// Strips.
    pub strips: Vec<Strip>,
    /// Transitions.
    pub transitions: Vec<Transition>,
    /// Unit normal of the part's plane (pointing to the side the tool comes from, +z-ish).
    pub normal: Vector3<f64>,
}

/// Most strips a plan may have: a roller width far below the part's width would otherwise ask
/// for an unbounded number of strips (and an allocation that cannot succeed).
pub const MAX_STRIPS: usize = 100_000;

/// The part's plane, projected corners and strip count, validated as [`plan`] documents.
struct Layout {
    normal: Vector3<f64>,
    corners: [Vector3<f64>; 4],
    n: usize,
}

fn layout(vertices: &[Vector3<f64>; 4], roller_width: f64, clearance: f64, planarity_tolerance: f64) -> Result<Layout, Error> {
    for v in vertices {
        check_finite("vertex", v.as_slice())?;
    }
    for (field, v) in [("roller_width", roller_width), ("clearance", clearance), ("planarity_tolerance", planarity_tolerance)] {
        if !(v.is_finite() && v >= 0.0) || (field == "roller_width" && v <= 0.0) {
            return Err(Error::InvalidConfig { field, reason: format!("must be positive, got {v}") });
        }
    }
    let [p1, p2, p3, p4] = *vertices;
    // Plane normal from the two diagonals (robust for slightly non-planar quads).
    let mut normal = (p3 - p1).cross(&(p4 - p2));
    let area2 = normal.norm();
    if area2 < 1e-9 {
        return Err(Error::Geometry { reason: "vertices are collinear or coincide (zero area)".into() });
    }
    normal /= area2;
    if normal.z < 0.0 {
        normal = -normal;
    }
    let centroid = (p1 + p2 + p3 + p4) / 4.0;
    for (i, v) in vertices.iter().enumerate() {
        let d = (v - centroid).dot(&normal).abs();
        if d > planarity_tolerance {
            return Err(Error::Geometry { reason: format!("vertex P{} is {:.4} m off the part's plane (tolerance {planarity_tolerance} m)", i + 1, d) });
        }
    }
    let project = |v: Vector3<f64>| v - normal * (v - centroid).dot(&normal);
    let (q1, q2, q3, q4) = (project(p1), project(p2), project(p3), project(p4));
    // The wider end decides the count, so the roller covers the part everywhere.
    let width = (q4 - q1).norm().max((q3 - q2).norm());
    if width < 1e-9 || (q2 - q1).norm() < 1e-9 {
        return Err(Error::Geometry { reason: "degenerate quadrilateral".into() });
    }
    let strips = ((width / roller_width) - 1e-9).ceil().max(1.0);
    // (an infinite quotient, from a subnormal roller width, is caught too; NaN cannot occur:
    // the width is finite and the roller width positive and finite)
    if strips > MAX_STRIPS as f64 {
        let count = if strips < 1e12 { format!("{strips:.0}") } else { format!("{strips:.3e}") };
        return Err(Error::InvalidConfig {
            field: "roller_width",
            reason: format!("{roller_width:e} m over a part {width:.4} m wide needs {count} strips, more than the {MAX_STRIPS} allowed"),
        });
    }
    Ok(Layout { normal, corners: [q1, q2, q3, q4], n: strips as usize })
}

/// The number of strips [`plan`] returns for these arguments and the plane normal, without
/// building the plan; the same validation and errors.
pub fn strip_count(vertices: &[Vector3<f64>; 4], roller_width: f64, clearance: f64, planarity_tolerance: f64) -> Result<(usize, Vector3<f64>), Error> {
    layout(vertices, roller_width, clearance, planarity_tolerance).map(|l| (l.n, l.normal))
}

/// Plans strips over the quadrilateral `vertices` = \[P1, P2, P3, P4\] (in order around the part)
/// for a roller of width `roller_width` \[m\]. Vertices may deviate from the least-squares plane by
/// at most `planarity_tolerance` \[m\]. `clearance` \[m\] is the lift height of transitions.
/// A roller width that would need more than [`MAX_STRIPS`] strips is an
/// [`Error::InvalidConfig`] of `roller_width`.
pub fn plan(vertices: &[Vector3<f64>; 4], roller_width: f64, clearance: f64, planarity_tolerance: f64) -> Result<CoveragePlan, Error> {
    let Layout { normal, corners: [q1, q2, q3, q4], n } = layout(vertices, roller_width, clearance, planarity_tolerance)?;
    let mut strips = Vec::with_capacity(n);
    for k in 0..n {
        let t = (k as f64 + 0.5) / n as f64;
        let a = q1 + (q4 - q1) * t;
        let b = q2 + (q3 - q2) * t;
        let (s, g) = if k % 2 == 0 { (a, b) } else { (b, a) };
        let orientation = tool_orientation(&normal, &(g - s));
        strips.push(Strip { start: Pose { position: s, orientation }, goal: Pose { position: g, orientation } });
    }
    let transitions = strips
        .windows(2)
        .map(|w| {
            let lift = normal * clearance;
            Transition {
                waypoints: [
                    Pose { position: w[0].goal.position + lift, orientation: w[0].goal.orientation },
                    Pose { position: w[1].start.position + lift, orientation: w[1].start.orientation },
                    w[1].start,
                ],
            }
        })
        .collect();
    Ok(CoveragePlan { strips, transitions, normal })
}

/// Tool frame: z along −normal (pressing into the part), x along the rolling direction
/// projected on the plane, y = z × x.
fn tool_orientation(normal: &Vector3<f64>, direction: &Vector3<f64>) -> nalgebra::Quaternion<f64> {
    let z = -normal;
    let mut x = direction - normal * direction.dot(normal);
    if x.norm() < 1e-12 {
        x = rotation_between(&Vector3::z(), &z) * Vector3::x();
    }
    let x = x.normalize();
    let y = z.cross(&x);
    let r = Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_matrix(&r).into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat;

    #[test]
    fn thesis_sloping_plane_gives_eight_strips_normal_to_the_plane() {
        // §7.5.5 key points (the board is rotated; the points are planar to ~7 mm).
        let v = [
            Vector3::new(0.36, -0.14, 0.38),
            Vector3::new(0.37, 0.01, 0.42),
            Vector3::new(0.50, 0.0, 0.42),
            Vector3::new(0.50, -0.18, 0.38),
        ];
        let plan = plan(&v, 0.02, 0.03, 0.01).unwrap();
        assert_eq!(plan.strips.len(), 8);
        assert_eq!(plan.transitions.len(), 7);
        for s in &plan.strips {
            let r = UnitQuaternion::from_quaternion(s.start.orientation);
            let z = r * Vector3::z();
            assert!((z + plan.normal).norm() < 1e-9);
            let dir = (s.goal.position - s.start.position).normalize();
            assert!((r * Vector3::x() - dir).norm() < 1e-9);
            assert!(quat::angle_between(&s.start.orientation, &s.goal.orientation) < 1e-12);
        }
        // Strips are spaced by at most the roller width and cover the part.
        for w in plan.strips.windows(2) {
            let d = (w[1].start.position - w[0].goal.position).norm();
            assert!(d <= 0.02 + 1e-9, "{d}");
        }
    }

    #[test]
    fn rejects_degenerate_and_non_planar_parts() {
        let flat = [Vector3::zeros(), Vector3::x(), Vector3::x() * 2.0, Vector3::x() * 3.0];
        assert!(plan(&flat, 0.1, 0.0, 0.01).is_err());
        let warped = [Vector3::zeros(), Vector3::x(), Vector3::new(1.0, 1.0, 0.2), Vector3::y()];
        let e = plan(&warped, 0.1, 0.0, 0.01).unwrap_err();
        assert!(e.to_string().contains("off the part's plane"), "{e}");
    }

    #[test]
    fn strip_count_is_capped() {
        let square = [Vector3::zeros(), Vector3::x(), Vector3::new(1.0, 1.0, 0.0), Vector3::y()];
        // at the cap: counted (without building the plan)
        let (n, normal) = strip_count(&square, 1.0 / (MAX_STRIPS as f64 - 0.5), 0.0, 0.01).unwrap();
        assert_eq!((n, normal), (MAX_STRIPS, Vector3::z()));
        // beyond it, and for widths so small the quotient overflows: a config error, no allocation
        for w in [1.0 / (MAX_STRIPS as f64 + 10.0), 1e-12, 1e-300, f64::MIN_POSITIVE / 4.0] {
            let e = plan(&square, w, 0.0, 0.01).unwrap_err();
            assert!(matches!(e, Error::InvalidConfig { field: "roller_width", .. }), "{e}");
            assert!(e.to_string().contains("strips"), "{e}");
            assert_eq!(strip_count(&square, w, 0.0, 0.01).unwrap_err(), e);
        }
        assert_eq!(plan(&square, 0.1, 0.0, 0.01).unwrap().strips.len(), strip_count(&square, 0.1, 0.0, 0.01).unwrap().0);
    }
}
