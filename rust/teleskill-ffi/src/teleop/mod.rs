//! Teleoperation over the C ABI, one file per handle: the target bridge (bridge.rs), the
//! bilateral laws (laws.rs), the leader → robot mapping (mapping.rs), SpaceMouse integration
//! (spacemouse.rs), frame conversions (frames.rs) and the simulated rig (rig.rs); the shared
//! input readers are in inputs.rs. Poses cross as position (3 doubles, x y z [m]) and unit
//! quaternion (4 doubles, w x y z); rotations as 3×3 column-major; 6-vectors linear then angular.

mod inputs;
mod bridge;
mod laws;
mod mapping;
mod spacemouse;
mod frames;
mod rig;

#[allow(unused_imports)]
pub(crate) use inputs::{position_in, quaternion_in, vector6_in};

pub use bridge::*;
pub use frames::*;
pub use laws::*;
pub use mapping::*;
pub use rig::*;
pub use spacemouse::*;
