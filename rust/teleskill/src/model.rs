//! The robot model: an immutable serial chain built once (from URDF or built-in parameters)
//! and shared read-only by every algorithm. See [`crate::dynamics::DynamicsData`] for the
//! per-cycle workspace that goes with it (the model/data split of Pinocchio).

use crate::error::{Error, Result};
use crate::spatial::{rotation_about_axis, Inertia, Pose};
use nalgebra::{Matrix3, Vector3};

/// Standard gravity [m/s²] used by the built-in models (same value as Pinocchio and libfranka).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// Kind of a moving joint of the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis` [rad] (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along `axis` [m].
    Prismatic,
}

/// Position, velocity and effort limits of one joint [rad or m, rad/s or m/s, N·m or N].
/// A continuous joint has infinite position limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
    pub effort: f64,
}

impl JointLimits {
    pub const UNLIMITED: JointLimits =
        JointLimits { lower: f64::NEG_INFINITY, upper: f64::INFINITY, velocity: f64::INFINITY, effort: f64::INFINITY };
}

/// One moving joint of the reduced chain, together with the rigid body it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    pub kind: JointKind,
    /// Pose of this joint's frame in the previous body's frame (base frame for the first joint)
    /// at zero joint value; fixed and locked joints in between are folded into it.
    pub placement: Pose,
    /// Unit axis in this joint's frame.
    pub axis: Vector3<f64>,
    /// Index of the generalised coordinate driving this joint.
    pub coordinate: usize,
    /// Joint value = `multiplier · q[coordinate] + offset` (URDF `mimic`; 1 and 0 otherwise).
    pub multiplier: f64,
    pub offset: f64,
    /// Inertia of everything rigidly carried by this joint up to the next moving joint,
    /// in this joint's frame (after its motion). Excludes the payload, see [`RobotModel::body_inertia`].
    pub inertia: Inertia,
}

impl Joint {
    /// Motion of the joint for joint value `x` (rotation or translation along the axis).
    #[inline]
    pub fn motion(&self, x: f64) -> Pose {
        joint_motion(self.kind, &self.axis, x)
    }
}

/// Motion of a joint of `kind` about/along the unit `axis` by value `x` [rad or m].
#[inline]
pub fn joint_motion(kind: JointKind, axis: &Vector3<f64>, x: f64) -> Pose {
    match kind {
        JointKind::Revolute => Pose::new(rotation_about_axis(axis, x), Vector3::zeros()),
        JointKind::Prismatic => Pose::new(Matrix3::identity(), axis * x),
    }
}

/// A generalised coordinate: one independent degree of freedom.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinate {
    /// Name of the (non-mimic) joint that defines it.
    pub name: String,
    pub limits: JointLimits,
}

/// A named frame rigidly attached to a body of the chain (or to the base when `body` is `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub name: String,
    /// Index into [`RobotModel::joints`] of the body the frame moves with; `None` = base.
    pub body: Option<usize>,
    /// Pose of the frame in that body's frame.
    pub placement: Pose,
}

/// A rigid payload attached to the tip frame, in libfranka's convention: mass [kg], centre of
/// mass in the tip (flange) frame [m] (`F_x_Cee` / `F_x_Cload`) and inertia about the centre of
/// mass in the tip frame axes [kg·m²] (`I_ee` / `I_load`).
pub type Payload = Inertia;

/// Immutable description of a serial manipulator with `nq` generalised coordinates.
///
/// Built by [`crate::urdf::load_chain`] or [`crate::panda::panda`]. The only runtime-mutable
/// parts are the end-effector and load payloads ([`RobotModel::set_end_effector`],
/// [`RobotModel::set_load`]): change them between control cycles, never during one.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    pub name: String,
    pub joints: Vec<Joint>,
    pub coordinates: Vec<Coordinate>,
    pub frames: Vec<Frame>,
    /// Index into `frames` of the tip (flange) frame that Jacobians and task-space quantities use.
    pub tip: usize,
    /// Gravity in the base frame [m/s²].
    pub gravity: Vector3<f64>,
    end_effector: Payload,
    load: Payload,
    /// Inertia of the last body including the payloads, in the last joint's frame; recomputed
    /// from scratch whenever a payload changes so clearing a payload restores it exactly.
    last_body_inertia: Inertia,
}

impl RobotModel {
    /// Assembles a model and checks it. `tip` names a frame in `frames`.
    pub fn new(
        name: String,
        joints: Vec<Joint>,
        coordinates: Vec<Coordinate>,
        frames: Vec<Frame>,
        tip: &str,
        gravity: Vector3<f64>,
    ) -> Result<Self> {
        if joints.is_empty() {
            return Err(Error::Model { reason: "the chain has no moving joint".into() });
        }
        if coordinates.is_empty() {
            return Err(Error::Model { reason: "the chain has no generalised coordinate".into() });
        }
        if !gravity.iter().all(|g| g.is_finite()) {
            return Err(Error::Model { reason: "gravity is not finite".into() });
        }
        for j in &joints {
            if j.coordinate >= coordinates.len() {
                return Err(Error::Model { reason: format!("joint {} refers to a missing coordinate", j.name) });
            }
            if let Err(why) = j.inertia.validate() {
                return Err(Error::Model { reason: format!("inertia of the body moved by {}: {why}", j.name) });
            }
        }
        let tip_index = frames
            .iter()
            .position(|f| f.name == tip)
            .ok_or_else(|| Error::Model { reason: format!("unknown tip frame {tip}") })?;
        let tip_body = frames[tip_index].body;
        if tip_body != Some(joints.len() - 1) {
            return Err(Error::Model {
                reason: format!("tip frame {tip} must move with the last joint of the chain"),
            });
        }
        let last = joints[joints.len() - 1].inertia;
        let mut model = RobotModel {
            name,
            joints,
            coordinates,
            frames,
            tip: tip_index,
            gravity,
            end_effector: Inertia::zero(),
            load: Inertia::zero(),
            last_body_inertia: last,
        };
        model.refresh_last_body();
        Ok(model)
    }

    /// Number of generalised coordinates (length of q, q̇, τ).
    #[inline]
    pub fn nq(&self) -> usize {
        self.coordinates.len()
    }

    /// Number of moving joints (bodies); larger than [`Self::nq`] when mimic joints are present.
    #[inline]
    pub fn n_bodies(&self) -> usize {
        self.joints.len()
    }

    /// The tip frame.
    #[inline]
    pub fn tip_frame(&self) -> &Frame {
        &self.frames[self.tip]
    }

    /// Looks a frame up by name.
    pub fn frame_index(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// Lower and upper position limits per coordinate.
    pub fn position_limits(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.coordinates.iter().map(|c| (c.limits.lower, c.limits.upper))
    }

    /// Inertia of body `i` as the algorithms use it: the chain's own inertia, plus the
    /// end-effector and load payloads for the last body.
    #[inline]
    pub fn body_inertia(&self, i: usize) -> &Inertia {
        if i + 1 == self.joints.len() {
            &self.last_body_inertia
        } else {
            &self.joints[i].inertia
        }
    }

    /// The end-effector payload (libfranka `m_ee`, `F_x_Cee`, `I_ee`), in the tip frame.
    pub fn end_effector(&self) -> &Payload {
        &self.end_effector
    }

    /// The load payload (libfranka `m_load`, `F_x_Cload`, `I_load`), in the tip frame.
    pub fn load(&self) -> &Payload {
        &self.load
    }

    /// Sets the end-effector payload (mass, centre of mass and inertia in the tip frame).
    /// The model's own last-body inertia is kept apart, so `set_end_effector(Inertia::zero())`
    /// restores the bare chain exactly.
    pub fn set_end_effector(&mut self, payload: Payload) -> Result<()> {
        validate_payload(&payload)?;
        self.end_effector = payload;
        self.refresh_last_body();
        Ok(())
    }

    /// Sets the load payload (e.g. a grasped object); `Inertia::zero()` clears it.
    pub fn set_load(&mut self, payload: Payload) -> Result<()> {
        validate_payload(&payload)?;
        self.load = payload;
        self.refresh_last_body();
        Ok(())
    }

    fn refresh_last_body(&mut self) {
        let last = self.joints.len() - 1;
        let tip = &self.frames[self.tip].placement;
        let base = self.joints[last].inertia;
        self.last_body_inertia =
            base.combined(&self.end_effector.transformed(tip)).combined(&self.load.transformed(tip));
    }
}

fn validate_payload(p: &Payload) -> Result<()> {
    p.validate().map_err(|why| Error::Model { reason: format!("payload: {why}") })
}
