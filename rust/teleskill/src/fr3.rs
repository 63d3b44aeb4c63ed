//! The built-in Franka Research 3 (FR3).
//!
//! The FR3 shares the Panda's kinematics (the same Denavit–Hartenberg offsets: 0.333, 0.316,
//! 0.0825, 0.384, 0.088 m and the 0.107 m flange), but not its dynamics or its joint limits:
//! its link masses and inertias differ (the joint-space inertia M(q) by up to ~13 %), and so do
//! the ranges of joints 1, 4, 6 (q₁ ±2.7437, q₄ ≤ −0.1518, q₆ ∈ [0.5445, 4.5169] rad).
//!
//! Parameters are franka_description's FR3 values (`robots/fr3/inertials.yaml`,
//! `joint_limits.yaml`), in the form MuJoCo Menagerie's `franka_fr3` model states them (the
//! model the franky-sim and franka-sim protocol simulators ship as `assets/fr3.xml`): a mass,
//! a centre of mass and a principal inertia with its orientation per link. The full inertia
//! tensors below are I = R·diag(I₁, I₂, I₃)·Rᵀ of those principal values, in link axes about the
//! centre of mass. The velocity limits are franka_description's (2.62 ×4, 5.26, 4.18, 5.26 rad/s).
//!
//! Variant: 7 arm joints, tip = flange `fr3_link8`, Franka Hand as the end-effector payload with
//! both fingers closed (as [`crate::panda::panda`]); `fr3_hand` and `fr3_hand_tcp` are frames.

use crate::model::{Coordinate, Frame, Joint, JointKind, JointLimits, RobotModel, STANDARD_GRAVITY};
use crate::panda::franka_hand_payload;
use crate::spatial::{rotation_from_rpy, Inertia, Pose};
use nalgebra::{Matrix3, Vector3};

/// Number of arm joints.
pub const DOF: usize = 7;

/// Joint torque limits [N·m] (the same as the Panda's).
pub const TAU_MAX: [f64; DOF] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// Joint position limits [rad] (franka_description `fr3/joint_limits.yaml`).
pub const Q_LOWER: [f64; DOF] = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];
pub const Q_UPPER: [f64; DOF] = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];
/// Joint velocity limits [rad/s].
pub const DQ_MAX: [f64; DOF] = [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26];

const HALF_PI: f64 = std::f64::consts::FRAC_PI_2;

struct LinkParams {
    joint_xyz: [f64; 3],
    joint_rpy: [f64; 3],
    mass: f64,
    com: [f64; 3],
    /// ixx, ixy, ixz, iyy, iyz, izz about the centre of mass, link axes [kg·m²]
    inertia: [f64; 6],
}

const ARM: [LinkParams; DOF] = [
    LinkParams { joint_xyz: [0.0, 0.0, 0.333], joint_rpy: [0.0, 0.0, 0.0], mass: 2.92747, com: [4.128e-07, -0.0181251, -0.0386036],
        inertia: [0.0239272947, 1.33173298e-05, -0.000114051322, 0.0224821459, -0.00199502919, 0.0063500994] },
    LinkParams { joint_xyz: [0.0, 0.0, 0.0], joint_rpy: [-HALF_PI, 0.0, 0.0], mass: 2.93554, com: [0.00318289, -0.0743222, 0.00881461],
        inertia: [0.0419388899, 0.000202601033, 0.00407778019, 0.0251451893, -0.00422523179, 0.0617021208] },
    LinkParams { joint_xyz: [0.0, -0.316, 0.0], joint_rpy: [HALF_PI, 0.0, 0.0], mass: 2.2449, com: [0.0407016, -0.00482006, -0.0289731],
        inertia: [0.0241014421, 0.00240468426, -0.00285626889, 0.0197405476, -0.00210421367, 0.0190445104] },
    LinkParams { joint_xyz: [0.0825, 0.0, 0.0], joint_rpy: [HALF_PI, 0.0, 0.0], mass: 2.6156, com: [-0.0459101, 0.0630493, -0.00851879],
        inertia: [0.0345300186, 0.0132255091, 0.0101514292, 0.0288816569, -0.000976306869, 0.0412547245] },
    LinkParams { joint_xyz: [-0.0825, 0.384, 0.0], joint_rpy: [-HALF_PI, 0.0, 0.0], mass: 2.32712, com: [-0.00160396, 0.0292536, -0.0972966],
        inertia: [0.0516103145, -0.00571518242, -0.00356731638, 0.0478773349, 0.010673987, 0.0164236506] },
    LinkParams { joint_xyz: [0.0, 0.0, 0.0], joint_rpy: [HALF_PI, 0.0, 0.0], mass: 1.81704, com: [0.0597131, -0.0410295, -0.0101693],
        inertia: [0.00541232187, 0.00619344834, 0.00142192452, 0.0140583464, -0.00131407223, 0.0160808217] },
    LinkParams { joint_xyz: [0.088, 0.0, 0.0], joint_rpy: [HALF_PI, 0.0, 0.0], mass: 0.627143, com: [0.00452258, 0.00862619, -0.0161633],
        inertia: [0.000210924394, -2.43330289e-05, 4.56447739e-05, 0.000177185736, 8.74408483e-05, 5.99320015e-05] },
];

/// Flange (`fr3_link8`) along link-7 z [m].
const FLANGE_Z: f64 = 0.107;
/// Hand frame rotation about the flange z axis [rad].
const HAND_YAW: f64 = -std::f64::consts::FRAC_PI_4;
/// Hand TCP along hand z [m].
const HAND_TCP_Z: f64 = 0.1034;

fn sym(i: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(i[0], i[1], i[2], i[1], i[3], i[4], i[2], i[4], i[5])
}

/// The built-in FR3 (see the module docs for the exact variant), tip = `fr3_link8`.
pub fn fr3() -> RobotModel {
    let mut joints = Vec::with_capacity(DOF);
    let mut coordinates = Vec::with_capacity(DOF);
    let mut frames = vec![Frame { name: "fr3_link0".into(), body: None, placement: Pose::identity() }];
    for (i, p) in ARM.iter().enumerate() {
        let name = format!("fr3_joint{}", i + 1);
        let limits = JointLimits { lower: Q_LOWER[i], upper: Q_UPPER[i], velocity: DQ_MAX[i], effort: TAU_MAX[i] };
        joints.push(Joint {
            name: name.clone(),
            kind: JointKind::Revolute,
            placement: Pose::new(rotation_from_rpy(p.joint_rpy[0], p.joint_rpy[1], p.joint_rpy[2]), Vector3::from(p.joint_xyz)),
            axis: Vector3::z(),
            coordinate: i,
            multiplier: 1.0,
            offset: 0.0,
            inertia: Inertia::new(p.mass, Vector3::from(p.com), sym(&p.inertia)),
        });
        coordinates.push(Coordinate { name, limits });
        frames.push(Frame { name: format!("fr3_link{}", i + 1), body: Some(i), placement: Pose::identity() });
    }
    let flange = Pose::new(Matrix3::identity(), Vector3::new(0.0, 0.0, FLANGE_Z));
    let hand = flange.compose(&Pose::new(rotation_from_rpy(0.0, 0.0, HAND_YAW), Vector3::zeros()));
    let last = Some(DOF - 1);
    frames.push(Frame { name: "fr3_link8".into(), body: last, placement: flange });
    frames.push(Frame { name: "fr3_hand".into(), body: last, placement: hand });
    frames.push(Frame {
        name: "fr3_hand_tcp".into(),
        body: last,
        placement: hand.compose(&Pose::new(Matrix3::identity(), Vector3::new(0.0, 0.0, HAND_TCP_Z))),
    });
    let mut model =
        RobotModel::new("fr3".into(), joints, coordinates, frames, "fr3_link8", Vector3::new(0.0, 0.0, -STANDARD_GRAVITY))
            .expect("built-in FR3 parameters are valid");
    model.set_end_effector(franka_hand_payload(0.0)).expect("hand payload is valid");
    model
}

/// A Franka arm type: selects the built-in model (and through it the joint limits that the
/// safety layer and the null-space task use).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum FrankaArm {
    /// Franka Emika Panda ([`crate::panda::panda`]).
    Panda = 0,
    /// Franka Research 3 ([`fr3`]).
    Fr3 = 1,
}

impl FrankaArm {
    /// Parses "panda" / "fr3" (case-insensitive).
    pub fn from_name(name: &str) -> Option<FrankaArm> {
        match name.to_ascii_lowercase().as_str() {
            "panda" | "fer" => Some(FrankaArm::Panda),
            "fr3" => Some(FrankaArm::Fr3),
            _ => None,
        }
    }

    /// The built-in model of this arm.
    pub fn model(self) -> RobotModel {
        match self {
            FrankaArm::Panda => crate::panda::panda(),
            FrankaArm::Fr3 => fr3(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{forward_kinematics, frame_pose, mass_matrix, DynamicsData};
    use nalgebra::Dyn;

    #[test]
    fn kinematics_equal_the_pandas_dynamics_do_not() {
        let fr3 = fr3();
        let panda = crate::panda::panda();
        let mut a = DynamicsData::<Dyn>::new(&fr3).unwrap();
        let mut b = DynamicsData::<Dyn>::new(&panda).unwrap();
        let mut max_rel: f64 = 0.0;
        for k in 0..20 {
            let q: Vec<f64> = (0..DOF)
                .map(|i| {
                    let s = ((k * 7 + i) as f64 * 0.618_033_988_7).fract();
                    let lo = Q_LOWER[i].max(panda.coordinates[i].limits.lower);
                    let hi = Q_UPPER[i].min(panda.coordinates[i].limits.upper);
                    lo + s * (hi - lo)
                })
                .collect();
            let pa = *forward_kinematics(&fr3, &mut a, &q).unwrap();
            let pb = *forward_kinematics(&panda, &mut b, &q).unwrap();
            assert!((pa.p - pb.p).norm() < 1e-12 && (pa.r - pb.r).amax() < 1e-12);
            let ta = frame_pose(&fr3, &a, fr3.frame_index("fr3_hand_tcp").unwrap()).unwrap();
            let tb = frame_pose(&panda, &b, panda.frame_index("panda_hand_tcp").unwrap()).unwrap();
            assert!((ta.p - tb.p).norm() < 1e-12);
            mass_matrix(&fr3, &mut a, &q).unwrap();
            mass_matrix(&panda, &mut b, &q).unwrap();
            max_rel = max_rel.max((&a.mass_matrix - &b.mass_matrix).amax() / b.mass_matrix.amax());
        }
        assert!(max_rel > 0.02, "FR3 and Panda mass matrices should differ, max rel {max_rel}");
    }

    #[test]
    fn limits_are_the_fr3s() {
        let m = fr3();
        let limits: Vec<(f64, f64)> = m.position_limits().collect();
        assert_eq!(limits[3].1, -0.1518);
        assert_eq!(limits[5], (0.5445, 4.5169));
        assert_eq!(limits[0], (-2.7437, 2.7437));
        assert_eq!(FrankaArm::from_name("FR3"), Some(FrankaArm::Fr3));
        assert_eq!(FrankaArm::Fr3.model().name, "fr3");
        assert_eq!(FrankaArm::from_name("ur5"), None);
    }
}
