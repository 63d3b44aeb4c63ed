//! The control crate over the C ABI, one file per handle: `tsk_controller` (controller.rs),
//! `tsk_simulator` (simulator.rs), the controller's counters (counters.rs) and the full
//! configuration mirror (config.rs).

mod controller;
mod simulator;
mod counters;
mod config;

pub use config::*;
pub use controller::*;
pub use counters::*;
pub use simulator::*;
