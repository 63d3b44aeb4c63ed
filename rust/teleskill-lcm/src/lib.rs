//! teleskill's LCM messages.
//!
//! - [`types::teleskill`]: one Rust type per `lcm_types/*.lcm` file, generated at build time by
//!   `teleskill-lcm-gen` (no hand-kept duplicate). Wire format and fingerprints are LCM's, checked byte for
//!   byte against lcm-gen's C and Python code by this crate's tests.
//! - [`codec`]: encode into a caller's buffer without allocating, decode with errors naming type and field.

pub mod codec;
pub mod sys;
pub mod transport;
pub mod publisher;
pub mod convert;
pub mod slots;
pub mod observer;
pub mod affinity;

include!(concat!(env!("OUT_DIR"), "/lcm_types.rs"));

pub use transport::{Lcm, LcmError, Log, LogEvent};
pub use publisher::{Publisher, PublisherStats};
pub use slots::{ComputeTimes, SlotPublisher, SlotStats};
pub use observer::{FragmentObserver, ObserverStats};
pub use codec::{DecodeError, DecodeErrorKind, EncodeError, FieldValue, FieldVisitor, LcmMessage, LcmStruct};
pub use types::teleskill::*;

/// `package.name` of the generated type with this fingerprint, if any.
pub fn type_name_for_fingerprint(fingerprint: u64) -> Option<&'static str> {
    ALL_TYPES.iter().find(|(_, fp)| *fp == fingerprint).map(|(name, _)| *name)
}
