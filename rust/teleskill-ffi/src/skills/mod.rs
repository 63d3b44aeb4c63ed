//! The skills crate over the C ABI, one file per handle: `tsk_skill` (skill.rs), `tsk_dmp`
//! (dmp.rs), `tsk_bt` (bt.rs), `tsk_correction` (correction.rs), coverage planning
//! (coverage.rs), force profiles (force.rs), `tsk_library` (library.rs) and `tsk_sequence`
//! (sequence.rs).

mod skill;
mod dmp;
mod bt;
mod correction;
mod coverage;
mod force;
mod library;
mod sequence;

#[allow(unused_imports)]
pub(crate) use crate::{boundary::copy_str, errors::fail, errors::skill_error};

pub use bt::*;
pub use correction::*;
pub use coverage::*;
pub use dmp::*;
pub use force::*;
pub use library::*;
pub use sequence::*;
pub use skill::*;
