//! Learned multimodal policies in the loop (thesis Ch. 8): the runtime side a lab links.
//!
//! ```text
//!  policy thread (20 Hz)                                  1 kHz loop (never blocks, never allocates)
//!  ┌───────────────────────────────┐   ActionSlot     ┌──────────────────────────────────────────────┐
//!  │ Observation ─► OnnxPolicy ────┼──(lock-free)────►│ bounds ─► ActionBuffer ─► watchdog ─► bridge │─► controller ─► safety ─► τ
//!  │  (tract, spec-checked)        │                  │ (finite,   (N-step,        (k periods   (jerk-   │
//!  └──────────────▲────────────────┘                  │ workspace, ensembling)     → hold)      limited) │
//!                 └────── ObservationSlot (lock-free) ◄┴──────────────────────────────────────────────┘
//! ```
//!
//! - [`spec`]: the policy spec (modalities, normalisation, action representation, steps);
//! - [`model`]: ONNX loading and inference with tract, checked against the spec;
//! - [`slot`]: the lock-free single-writer/single-reader slot (a triple buffer);
//! - [`buffer`]: the N-step action buffer (temporal ensembling, or replacement);
//! - [`executor`]: the 1 kHz side: bounds, buffer, watchdog, target bridge;
//! - [`runner`]: the policy thread;
//! - [`simloop`]: closed loop in the built-in simulator, and scripted demonstrations;
//! - [`recorder`]: the synchronised dataset recorder (one directory per episode).
//!
//! Conventions: SI units, base frame, quaternions (w, x, y, z).

#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod buffer;
pub mod executor;
pub mod model;
pub mod recorder;
pub mod runner;
pub mod simloop;
pub mod slot;
pub mod spec;

pub use buffer::{ActionBuffer, BufferMode};
pub use executor::{ActionExecutor, ExecutorConfig, ExecutorCounters, ExecutorStatus};
pub use model::OnnxPolicy;
pub use spec::{PolicySpec, SpecError, MAX_STEPS};

/// What the policy sees at one instant (filled by the loop, read by the policy thread).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observation {
    /// Robot clock [s].
    pub time: f64,
    /// Tip position [m, base] and orientation (w, x, y, z).
    pub position: [f64; 3],
    pub orientation: [f64; 4],
    /// Tip twist [m/s, rad/s, base].
    pub twist: [f64; 6],
    /// Filtered external wrench at the tip [N, N·m, base].
    pub wrench: [f64; 6],
    /// Joint positions [rad] and velocities [rad/s].
    pub q: [f64; 7],
    pub dq: [f64; 7],
}

impl Observation {
    /// The feature vector of a vector modality (up to 7 values; images have none).
    pub fn feature(&self, m: spec::Modality) -> [f64; 7] {
        let mut f = [0.0; 7];
        match m {
            spec::Modality::Pose => {
                f[..3].copy_from_slice(&self.position);
                f[3..].copy_from_slice(&self.orientation);
            }
            spec::Modality::Position => f[..3].copy_from_slice(&self.position),
            spec::Modality::Wrench => f[..6].copy_from_slice(&self.wrench),
            spec::Modality::Twist => f[..6].copy_from_slice(&self.twist),
            spec::Modality::JointPosition => f = self.q,
            spec::Modality::JointVelocity => f = self.dq,
            spec::Modality::Image => {}
        }
        f
    }
}

/// One absolute target pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Waypoint {
    /// [m, base]
    pub position: [f64; 3],
    /// (w, x, y, z)
    pub orientation: [f64; 4],
}

/// N absolute waypoints from one inference: waypoint i is the target for
/// `observation_time + (i + 1)·period`. Fixed size (no heap), so it crosses the slot by copy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionChunk {
    pub observation_time: f64,
    pub period: f64,
    pub len: usize,
    pub waypoints: [Waypoint; MAX_STEPS],
}

impl Default for ActionChunk {
    fn default() -> Self {
        ActionChunk { observation_time: 0.0, period: 0.0, len: 0, waypoints: [Waypoint::default(); MAX_STEPS] }
    }
}

/// Errors of the policy runtime.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicyError {
    /// The spec is invalid.
    Spec(String),
    /// The model file could not be read or parsed, or tract refused it.
    Model(String),
    /// Model and spec disagree (names, shapes, types).
    Mismatch(String),
    /// An input had the wrong size or was not finite.
    Input(String),
    /// Inference failed.
    Inference(String),
    /// A configuration value is invalid.
    Config(String),
    /// File I/O (recorder).
    Io(String),
}

impl std::fmt::Display for PolicyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PolicyError::Spec(m) => write!(f, "policy spec: {m}"),
            PolicyError::Model(m) => write!(f, "policy model: {m}"),
            PolicyError::Mismatch(m) => write!(f, "model does not match spec: {m}"),
            PolicyError::Input(m) => write!(f, "policy input: {m}"),
            PolicyError::Inference(m) => write!(f, "inference: {m}"),
            PolicyError::Config(m) => write!(f, "policy config: {m}"),
            PolicyError::Io(m) => write!(f, "i/o: {m}"),
        }
    }
}

impl std::error::Error for PolicyError {}

/// Anything that maps an observation to an action chunk at its rate (an ONNX model, a test
/// policy). Runs in the policy thread; may allocate. `Ok(false)` = no answer this time.
pub trait Policy: Send {
    /// Period between inferences [s].
    fn period(&self) -> f64;
    fn act(&mut self, obs: &Observation, out: &mut ActionChunk) -> Result<bool, PolicyError>;
}
