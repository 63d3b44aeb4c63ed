//! A force skill driving the hybrid force/position controller: one call per control period
//! steps the force DMP and writes its output into the controller's desired wrench S_d(t)
//! (thesis §5.3.2, eqs. 5.15–5.19: `Δf = S_ee − S_d`, the PI force law acts on the axes the
//! selection M_f = I − M_p gives to force).
//!
//! The wrench is the 6-vector `teleskill_control::ControlInput::desired_wrench` (base axes, linear
//! then angular, what the robot applies to the environment \[N, N·m\]); this crate does not depend
//! on the controller, it writes into that field (a sketch, not compiled here: the controller types
//! live in teleskill-control):
//! ```text
//! let mut drive = WrenchDrive::new(&force_model, [2], &cfg.hybrid.position_axes, 1e-3, None)?;
//! loop {
//!     drive.drive(&force_model, &mut input.desired_wrench); // the one call
//!     controller.step(&input, &mut output);
//! }
//! ```

use crate::error::Error;
use crate::force::{ForceDmp, ForceModel};
use nalgebra::{SVector, Vector6};

/// A force DMP whose D components drive D axes of a desired wrench.
#[derive(Debug, Clone)]
pub struct WrenchDrive<const D: usize> {
    dmp: ForceDmp<D>,
    axes: [usize; D],
    /// Components driven: the first `used` (D for [`WrenchDrive::new`]).
    used: usize,
    last: SVector<f64, D>,
}

impl<const D: usize> WrenchDrive<D> {
    /// A drive for `model` whose component i goes to wrench axis `axes[i]` (0–2 force x, y, z;
    /// 3–5 torque x, y, z; distinct). `position_axes` is the hybrid controller's selection
    /// (`HybridConfig::position_axes`, true = position): every driven axis must be a force axis
    /// there, or the controller would ignore it (an error names the axis). Period `dt` \[s\],
    /// duration `duration` (None = the demonstration's).
    pub fn new(model: &ForceModel<D>, axes: [usize; D], position_axes: &[bool; 6], dt: f64, duration: Option<f64>) -> Result<WrenchDrive<D>, Error> {
        WrenchDrive::with_components(model, &axes, position_axes, dt, duration)
    }

    /// [`WrenchDrive::new`] driving only the first `axes.len()` (1 … D) components of the model
    /// (for a profile held in a larger fixed size, as the C ABI keeps every profile in 6).
    pub fn with_components(model: &ForceModel<D>, axes: &[usize], position_axes: &[bool; 6], dt: f64, duration: Option<f64>) -> Result<WrenchDrive<D>, Error> {
        if axes.is_empty() || axes.len() > D {
            return Err(Error::SizeMismatch { field: "axes", expected: D, got: axes.len() });
        }
        for (i, &a) in axes.iter().enumerate() {
            if a >= 6 {
                return Err(Error::InvalidConfig { field: "axes", reason: format!("axis {a} is not a wrench axis (0 … 5)") });
            }
            if axes[..i].contains(&a) {
                return Err(Error::InvalidConfig { field: "axes", reason: format!("axis {a} is driven twice") });
            }
            if position_axes[a] {
                return Err(Error::InvalidConfig {
                    field: "axes",
                    reason: format!("axis {a} is position-controlled in the hybrid selection (position_axes[{a}] = true): its desired wrench would be ignored"),
                });
            }
        }
        let dmp = ForceDmp::new(model, dt, duration)?;
        let mut fixed = [0; D];
        fixed[..axes.len()].copy_from_slice(axes);
        Ok(WrenchDrive { dmp, axes: fixed, used: axes.len(), last: model.demo_start })
    }

    /// Restarts the profile from `start` (at rest) towards the level `goal`.
    pub fn reset(&mut self, model: &ForceModel<D>, start: &SVector<f64, D>, goal: &SVector<f64, D>) -> Result<(), Error> {
        self.dmp.reset(model, start, goal)?;
        self.last = *start;
        Ok(())
    }

    /// **The call**: one period of the force DMP, its components written into the driven axes
    /// of `desired_wrench` (the hybrid controller's `ControlInput::desired_wrench`, base axes
    /// \[N, N·m\]); the other axes are left as they are. Returns the normalised canonical time
    /// s = t/τ (1 at the demonstrated end; the profile then holds its goal level). Allocation-free.
    pub fn drive(&mut self, model: &ForceModel<D>, desired_wrench: &mut Vector6<f64>) -> f64 {
        let v = self.dmp.step(model);
        // A profile cannot turn non-finite from finite weights, but a controller must never see NaN.
        if v.iter().all(|c| c.is_finite()) {
            self.last = v;
        }
        for (i, &a) in self.axes[..self.used].iter().enumerate() {
            desired_wrench[a] = self.last[i];
        }
        self.dmp.canonical_time()
    }

    /// The components written by the last `drive` (the demonstrated start before the first).
    pub fn last(&self) -> &SVector<f64, D> {
        &self.last
    }

    /// The driven wrench axes.
    pub fn axes(&self) -> &[usize] {
        &self.axes[..self.used]
    }
}
