//! Bilateral teleoperation: a leader device (haptic stylus) drives the follower robot's
//! impedance target, the follower's contact wrench is fed back to the leader as force, and a
//! time-domain passivity layer keeps the loop passive whatever the communication delay,
//! jitter and loss (thesis §3.3.2, eqs 3.16–3.19; Fig. 3.9).
//!
//! ```text
//!  stylus pose ──► LeaderSide ── TargetPacket (send time, clutch, leader energy) ──► network ─┐
//!     ▲                                                                                      ▼
//!  device force ◄─ LeaderSide ◄── FeedbackPacket (f_ext, environment energy) ◄── FollowerSide ◄─ robot state
//!                  scale, device frame,                                          mapping (scale, clutch,
//!                  passivity controller, clamp                                   frame), silence hold,
//!                                                                                passivity controller → ControlInput
//! ```
//!
//! - [`passivity`]: the energy ledgers and the two passivity controllers;
//! - [`packet`]: what crosses the network, stamped by the sender's clock;
//! - [`leader`], [`follower`]: the two ends of the loop, each stepped by its own 1 kHz loop;
//! - [`network`]: a simulated link (delay, jitter, loss) for tests and the simulator app;
//! - [`rig`]: the simulated rig of the thesis' Chapter 3 in software (stylus, scripted
//!   operator hand, the built-in Panda on a wall, the default impedance controller);
//! - [`recorder`]: demonstrations at 1 kHz to CSV that `teleskill dmp fit` reads, and to
//!   LCM logs (`demonstration_sample_t`);
//! - [`spacemouse`]: the SpaceMouse filter, the §7.4.2 mode machine and a rate-controlled
//!   follower on the built-in Panda;
//! - [`devices`]: real leaders loaded at run time (an OpenHaptics `libHD` — the SDK's or the
//!   project's simulator — and libspnav).
//!
//! Conventions: SI units; `f_ext` is the wrench the *environment applies to the follower*
//! (what a wrist F/T sensor reads); the feedback is restoring, `+k_f·f_ext` in device axes
//! (see `teleskill_control::teleop`). Every per-cycle call allocates nothing.

// `!(x > 0.0)` is written on purpose: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod devices;
pub mod follower;
pub mod leader;
pub mod network;
pub mod packet;
pub mod passivity;
pub mod recorder;
pub mod rig;
pub mod spacemouse;

pub use follower::{FollowerConfig, FollowerSide, FollowerStatus};
pub use leader::{LeaderConfig, LeaderSide};
pub use packet::{FeedbackPacket, TargetPacket};
pub use passivity::{PassivityConfig, PortLedger};

/// A configuration value that failed validation.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub field: &'static str,
    pub reason: &'static str,
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "invalid teleop config {}: {}", self.field, self.reason)
    }
}

impl std::error::Error for ConfigError {}

pub(crate) fn check(field: &'static str, v: f64, min: f64, strict: bool) -> Result<(), ConfigError> {
    let ok = v.is_finite() && if strict { v > min } else { v >= min };
    if ok {
        Ok(())
    } else {
        Err(ConfigError { field, reason: if strict { "must be finite and > its minimum" } else { "must be finite and ≥ its minimum" } })
    }
}
