//! Sequencing primitives into one motion (thesis §5.3.1, eqs. 5.12–5.13; Saveriano, Franzel &
//! Lee 2019, first merging method): the next primitive starts at the previous one's position,
//! velocity, orientation and angular velocity. A primitive learned with a non-zero end velocity
//! ([`crate::learn::EndVelocity`]) arrives at its goal moving, so the sequence flows through the
//! junction instead of stopping.

use crate::cartesian::{CartesianDmp, CartesianInput, CartesianModel, CartesianOutput, DmpConfig, Pose, Status};
use crate::error::Error;

/// One element of a sequence: which model (index into the slice passed to `step`) and its goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequenceItem {
    /// Index of the model in the `models` slice.
    pub model: usize,
    /// Goal pose of this primitive.
    pub goal: Pose,
}

/// Result of a sequence step (stable numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum SequenceStatus {
    /// Running primitive `index` (see [`Sequence::current`]).
    Working = 0,
    /// The last primitive has reached its demonstrated end.
    Finished = 1,
    /// Non-finite input or state; nothing advanced.
    NonFinite = -1,
}

/// Runs primitives one after the other with continuity at the junctions; one rollout state per
/// item is created at construction, so stepping (including switching) does not allocate.
#[derive(Debug, Clone)]
pub struct Sequence {
    items: Vec<SequenceItem>,
    states: Vec<CartesianDmp>,
    current: usize,
    finished: bool,
}

impl Sequence {
    /// A sequence over `items`, starting at `start` (at rest). `models` must outlive the calls.
    pub fn new(models: &[CartesianModel], items: &[SequenceItem], start: &Pose, config: &DmpConfig) -> Result<Sequence, Error> {
        if items.is_empty() {
            return Err(Error::InvalidConfig { field: "items", reason: "a sequence needs at least one primitive".into() });
        }
        let mut states = Vec::with_capacity(items.len());
        for it in items {
            let m = models.get(it.model).ok_or(Error::SizeMismatch { field: "model index", expected: models.len(), got: it.model })?;
            states.push(CartesianDmp::new(m, config)?);
        }
        let zero = nalgebra::Vector3::zeros();
        states[0].reset(&models[items[0].model], start, &zero, &zero, &items[0].goal)?;
        Ok(Sequence { items: items.to_vec(), states, current: 0, finished: false })
    }

    /// Index of the running primitive.
    pub fn current(&self) -> usize {
        self.current
    }

    /// Advances the running primitive one period; on its end, hands its pose, velocity and angular
    /// velocity to the next one (eqs. 5.12–5.13). The last primitive keeps converging after it
    /// reports `Finished`.
    pub fn step(&mut self, models: &[CartesianModel], out: &mut CartesianOutput) -> SequenceStatus {
        let item = self.items[self.current];
        let model = &models[item.model];
        let input = CartesianInput::fixed(&item.goal);
        match self.states[self.current].step(model, &input, out) {
            Status::NonFinite => SequenceStatus::NonFinite,
            Status::Working => SequenceStatus::Working,
            Status::Finished => {
                if self.current + 1 < self.items.len() {
                    let next = self.items[self.current + 1];
                    let pose = Pose { position: out.position, orientation: out.orientation };
                    if self.states[self.current + 1]
                        .reset(&models[next.model], &pose, &out.velocity, &out.angular_velocity, &next.goal)
                        .is_err()
                    {
                        return SequenceStatus::NonFinite;
                    }
                    self.current += 1;
                    SequenceStatus::Working
                } else {
                    self.finished = true;
                    SequenceStatus::Finished
                }
            }
        }
    }
}
