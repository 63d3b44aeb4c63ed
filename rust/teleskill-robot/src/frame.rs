//! The controlled frame: which frame of the arm the Cartesian targets, the measured pose and
//! the task-space dynamics refer to.

use crate::state::{pose_from_column_major, TransformError};
use teleskill::model::Frame;
use teleskill::spatial::Pose;
use teleskill::RobotModel;

/// Name given to the frame added by [`ControlledFrame::FlangeToEe`].
pub const TCP_FRAME_NAME: &str = "teleskill_tcp";

/// Which frame is controlled.
#[derive(Debug, Clone, PartialEq)]
pub enum ControlledFrame {
    /// The model's tip frame (the flange of the built-in Panda / FR3).
    Flange,
    /// A tool centre point given as libfranka's `F_T_EE` (= `F_T_NE · NE_T_EE`): the pose of
    /// the end-effector frame in the flange frame, 4×4 column-major. With it, targets mean what
    /// `O_T_EE` means on the robot.
    FlangeToEe([f64; 16]),
    /// A frame of the model by name (e.g. a URDF frame such as `panda_hand_tcp`); it must move
    /// with the last joint.
    Named(String),
}

/// Why a controlled frame cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameError {
    /// `F_T_EE` is not a homogeneous transform.
    Transform(TransformError),
    /// No frame of that name.
    Unknown(String),
    /// The frame does not move with the last joint (the task Jacobian needs it to).
    NotOnLastBody(String),
    /// The model refused the change (payload re-expression failed).
    Model(String),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Transform(e) => write!(f, "F_T_EE is not a homogeneous transform ({e:?})"),
            FrameError::Unknown(n) => write!(f, "unknown frame {n}"),
            FrameError::NotOnLastBody(n) => write!(f, "frame {n} does not move with the last joint"),
            FrameError::Model(r) => write!(f, "model: {r}"),
        }
    }
}

/// A copy of `model` whose tip (the frame Jacobians and task-space quantities use) is the
/// controlled frame. The end-effector and load payloads keep their physical placement: they
/// are given in the flange frame (libfranka's `F_x_Cee`, `F_x_Cload`), so they are re-expressed
/// in the new tip frame; M(q) and g(q) are therefore unchanged by the choice of frame.
pub fn model_with_controlled_frame(model: &RobotModel, frame: &ControlledFrame) -> Result<RobotModel, FrameError> {
    let flange = model.tip_frame().clone();
    let (placement_in_body, name) = match frame {
        ControlledFrame::Flange => return Ok(model.clone()),
        ControlledFrame::FlangeToEe(f_t_ee) => {
            let f_t_ee = pose_from_column_major(f_t_ee).map_err(FrameError::Transform)?;
            (flange.placement.compose(&f_t_ee), TCP_FRAME_NAME.to_string())
        }
        ControlledFrame::Named(name) => {
            let i = model.frame_index(name).ok_or_else(|| FrameError::Unknown(name.clone()))?;
            let f = &model.frames[i];
            if f.body != flange.body {
                return Err(FrameError::NotOnLastBody(name.clone()));
            }
            (f.placement, name.clone())
        }
    };
    // tip-frame pose relative to the flange, to move the payloads into the new tip frame
    let flange_in_tip: Pose = placement_in_body.inverse().compose(&flange.placement);
    let mut out = model.clone();
    let index = match out.frame_index(&name) {
        Some(i) => {
            out.frames[i].placement = placement_in_body; // unchanged for a named frame
            i
        }
        None => {
            out.frames.push(Frame { name, body: flange.body, placement: placement_in_body });
            out.frames.len() - 1
        }
    };
    let ee = model.end_effector().transformed(&flange_in_tip);
    let load = model.load().transformed(&flange_in_tip);
    out.tip = index;
    out.set_end_effector(ee).map_err(|e| FrameError::Model(e.to_string()))?;
    out.set_load(load).map_err(|e| FrameError::Model(e.to_string()))?;
    Ok(out)
}
