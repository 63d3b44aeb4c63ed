//! The built-in Franka Emika Panda.
//!
//! Parameters are the published `franka_description` values (the `panda.urdf` generated from
//! `franka_ros/franka_description/robots/panda/panda.urdf.xacro`, also shipped by
//! `example-robot-data`): kinematics, link inertias and joint limits. The variant is:
//! 7 arm joints, flange frame `panda_link8` (0.107 m along link-7 z), with the Franka Hand
//! mounted as the end-effector payload and both fingers locked closed (finger joints at 0).
//! It equals that URDF loaded with `tip = panda_link8` and the finger joints locked at 0.
//!
//! The hand enters as the libfranka-style end-effector payload (`m_ee`, `F_x_Cee`, `I_ee`), so
//! [`RobotModel::set_end_effector`] replaces it (e.g. `Inertia::zero()` for a bare flange) and
//! [`RobotModel::set_load`] adds a grasped object on top.

use crate::model::{Coordinate, Frame, Joint, JointKind, JointLimits, RobotModel, STANDARD_GRAVITY};
use crate::spatial::{rotation_from_rpy, Inertia, Pose};
use nalgebra::{Matrix3, Vector3};

/// Number of arm joints.
pub const DOF: usize = 7;

/// libfranka's "ready" pose [rad] (as in the franka_ros `move_to_start` launch file).
pub const Q_READY: [f64; DOF] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// Joint torque limits [N·m] (Franka datasheet; also the URDF efforts).
pub const TAU_MAX: [f64; DOF] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

const HALF_PI: f64 = std::f64::consts::FRAC_PI_2;

struct LinkParams {
    joint_xyz: [f64; 3],
    joint_rpy: [f64; 3],
    lower: f64,
    upper: f64,
    velocity: f64,
    effort: f64,
    mass: f64,
    com: [f64; 3],
    // ixx, ixy, ixz, iyy, iyz, izz about the centre of mass, link axes
    inertia: [f64; 6],
}

const ARM: [LinkParams; DOF] = [
    LinkParams { joint_xyz: [0.0, 0.0, 0.333], joint_rpy: [0.0, 0.0, 0.0], lower: -2.8973, upper: 2.8973, velocity: 2.175, effort: 87.0,
        mass: 4.970684, com: [0.003875, 0.002081, -0.04762], inertia: [0.70337, -0.000139, 0.006772, 0.70661, 0.019169, 0.009117] },
    LinkParams { joint_xyz: [0.0, 0.0, 0.0], joint_rpy: [-HALF_PI, 0.0, 0.0], lower: -1.7628, upper: 1.7628, velocity: 2.175, effort: 87.0,
        mass: 0.646926, com: [-0.003141, -0.02872, 0.003495], inertia: [0.007962, -0.003925, 0.010254, 0.02811, 0.000704, 0.025995] },
    LinkParams { joint_xyz: [0.0, -0.316, 0.0], joint_rpy: [HALF_PI, 0.0, 0.0], lower: -2.8973, upper: 2.8973, velocity: 2.175, effort: 87.0,
        mass: 3.228604, com: [2.7518e-02, 3.9252e-02, -6.6502e-02], inertia: [0.037242, -0.004761, -0.011396, 0.036155, -0.012805, 0.01083] },
    LinkParams { joint_xyz: [0.0825, 0.0, 0.0], joint_rpy: [HALF_PI, 0.0, 0.0], lower: -3.0718, upper: -0.0698, velocity: 2.175, effort: 87.0,
        mass: 3.587895, com: [-5.317e-02, 1.04419e-01, 2.7454e-02], inertia: [0.025853, 0.007796, -0.001332, 0.019552, 0.008641, 0.028323] },
    LinkParams { joint_xyz: [-0.0825, 0.384, 0.0], joint_rpy: [-HALF_PI, 0.0, 0.0], lower: -2.8973, upper: 2.8973, velocity: 2.61, effort: 12.0,
        mass: 1.225946, com: [-1.1953e-02, 4.1065e-02, -3.8437e-02], inertia: [0.035549, -0.002117, -0.004037, 0.029474, 0.000229, 0.008627] },
    LinkParams { joint_xyz: [0.0, 0.0, 0.0], joint_rpy: [HALF_PI, 0.0, 0.0], lower: -0.0175, upper: 3.7525, velocity: 2.61, effort: 12.0,
        mass: 1.666555, com: [6.0149e-02, -1.4117e-02, -1.0517e-02], inertia: [0.001964, 0.000109, -0.001158, 0.004354, 0.000341, 0.005433] },
    LinkParams { joint_xyz: [0.088, 0.0, 0.0], joint_rpy: [HALF_PI, 0.0, 0.0], lower: -2.8973, upper: 2.8973, velocity: 2.61, effort: 12.0,
        mass: 0.735522, com: [1.0517e-02, -4.252e-03, 6.1597e-02], inertia: [0.012516, -0.000428, -0.001196, 0.010027, -0.000741, 0.004815] },
];

/// Flange (`panda_link8`) in link 7 [m].
const FLANGE_Z: f64 = 0.107;
/// Hand frame rotation about the flange z axis [rad].
const HAND_YAW: f64 = -std::f64::consts::FRAC_PI_4;
/// Hand TCP (`panda_hand_tcp`) along hand z [m].
const HAND_TCP_Z: f64 = 0.1034;
/// Finger joints' origin along hand z [m].
const FINGER_Z: f64 = 0.0584;
const HAND_MASS: f64 = 0.73;
const HAND_COM: [f64; 3] = [-0.01, 0.0, 0.03];
const HAND_INERTIA: [f64; 6] = [0.001, 0.0, 0.0, 0.0025, 0.0, 0.0017];
const FINGER_MASS: f64 = 0.015;
const FINGER_INERTIA: [f64; 6] = [2.3749999999999997e-06, 0.0, 0.0, 2.3749999999999997e-06, 0.0, 7.5e-07];

fn sym(i: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(i[0], i[1], i[2], i[1], i[3], i[4], i[2], i[4], i[5])
}

fn pose_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    Pose::new(rotation_from_rpy(rpy[0], rpy[1], rpy[2]), Vector3::new(xyz[0], xyz[1], xyz[2]))
}

/// Pose of the hand frame in the flange frame.
fn hand_in_flange() -> Pose {
    pose_xyz_rpy([0.0; 3], [0.0, 0.0, HAND_YAW])
}

/// Pose of a finger frame in the hand frame for finger opening `opening` [m] (left: +y, right: −y
/// with the right finger's axis (0, −1, 0), as in the URDF).
fn finger_in_hand(left: bool, opening: f64) -> Pose {
    let sign = if left { 1.0 } else { -1.0 };
    Pose::new(Matrix3::identity(), Vector3::new(0.0, sign * opening, FINGER_Z))
}

/// The Franka Hand with both fingers at `opening` [m], as a payload in the flange frame.
pub fn franka_hand_payload(opening: f64) -> Inertia {
    let hand = hand_in_flange();
    let body = Inertia::new(HAND_MASS, Vector3::from(HAND_COM), sym(&HAND_INERTIA));
    let finger = Inertia::new(FINGER_MASS, Vector3::zeros(), sym(&FINGER_INERTIA));
    let in_hand = body
        .combined(&finger.transformed(&finger_in_hand(true, opening)))
        .combined(&finger.transformed(&finger_in_hand(false, opening)));
    in_hand.transformed(&hand)
}

/// The built-in Panda (see the module docs for the exact variant), tip = `panda_link8`.
pub fn panda() -> RobotModel {
    let mut joints = Vec::with_capacity(DOF);
    let mut coordinates = Vec::with_capacity(DOF);
    let mut frames = vec![Frame { name: "panda_link0".into(), body: None, placement: Pose::identity() }];
    for (i, p) in ARM.iter().enumerate() {
        let name = format!("panda_joint{}", i + 1);
        let limits = JointLimits { lower: p.lower, upper: p.upper, velocity: p.velocity, effort: p.effort };
        joints.push(Joint {
            name: name.clone(),
            kind: JointKind::Revolute,
            placement: pose_xyz_rpy(p.joint_xyz, p.joint_rpy),
            axis: Vector3::z(),
            coordinate: i,
            multiplier: 1.0,
            offset: 0.0,
            inertia: Inertia::new(p.mass, Vector3::from(p.com), sym(&p.inertia)),
        });
        coordinates.push(Coordinate { name, limits });
        frames.push(Frame { name: format!("panda_link{}", i + 1), body: Some(i), placement: Pose::identity() });
    }
    let flange = Pose::new(Matrix3::identity(), Vector3::new(0.0, 0.0, FLANGE_Z));
    let hand = flange.compose(&hand_in_flange());
    let last = Some(DOF - 1);
    frames.push(Frame { name: "panda_link8".into(), body: last, placement: flange });
    frames.push(Frame { name: "panda_hand".into(), body: last, placement: hand });
    frames.push(Frame {
        name: "panda_hand_tcp".into(),
        body: last,
        placement: hand.compose(&Pose::new(Matrix3::identity(), Vector3::new(0.0, 0.0, HAND_TCP_Z))),
    });
    frames.push(Frame { name: "panda_leftfinger".into(), body: last, placement: hand.compose(&finger_in_hand(true, 0.0)) });
    frames.push(Frame { name: "panda_rightfinger".into(), body: last, placement: hand.compose(&finger_in_hand(false, 0.0)) });
    let mut model = RobotModel::new(
        "panda".into(),
        joints,
        coordinates,
        frames,
        "panda_link8",
        Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
    )
    .expect("built-in Panda parameters are valid");
    model.set_end_effector(franka_hand_payload(0.0)).expect("hand payload is valid");
    model
}
