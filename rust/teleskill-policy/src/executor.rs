//! The 1 kHz side of a policy: chunks from the lock-free slot → bounds → N-step buffer →
//! stale-policy watchdog → jerk-limited target bridge → the controller's target.
//!
//! Per tick ([`ActionExecutor::step`]):
//! 1. a new chunk, if one arrived, is **checked before it can reach the bridge**: every
//!    waypoint finite with a unit quaternion, inside the workspace box, consecutive waypoints
//!    at most `max_step` [m] / `max_rotation_step` [rad] apart (one policy period), and the
//!    first at most twice that from the current goal. A chunk failing any check is refused
//!    whole (counted by reason) — a policy that jumps 20 cm or outputs NaN never moves the arm;
//! 2. the goal for now is read from the [`ActionBuffer`] (ensembled or replaced) and moves
//!    at most `2·max_step·dt/T` per tick (a second bound, on what the buffer produces);
//! 3. **watchdog**: no chunk accepted for `stale_periods` policy periods, or no chunk covering
//!    now, → *hold*: the goal is latched at the bridge's current reference and the buffer is
//!    cleared; the next accepted chunk resumes;
//! 4. the [`TargetBridge`] turns the goal into a 1 kHz reference with bounded velocity,
//!    acceleration and jerk; the controller and its one safety layer follow as everywhere.
//!
//! Nothing in `step` blocks or allocates.

use crate::buffer::{ActionBuffer, BufferMode};
use crate::slot::SlotReader;
use crate::{ActionChunk, PolicyError, Waypoint};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use teleskill_control::bridge::{stopping_pose, BridgeConfig, Reference, TargetBridge};

/// Limits and timing of the executor.
#[derive(Debug, Clone, PartialEq)]
pub struct ExecutorConfig {
    pub bridge: BridgeConfig,
    pub mode: BufferMode,
    /// Policy period T (waypoint spacing) [s].
    pub period: f64,
    /// Waypoints per chunk N (buffer capacity).
    pub steps: usize,
    /// Watchdog: hold after this many policy periods without an accepted chunk.
    pub stale_periods: u32,
    /// Workspace box every waypoint must lie in [m, base].
    pub workspace_min: [f64; 3],
    pub workspace_max: [f64; 3],
    /// Largest translation [m] and rotation [rad] between consecutive waypoints (one period).
    pub max_step: f64,
    pub max_rotation_step: f64,
}

impl ExecutorConfig {
    /// Defaults for a Panda-sized workspace: ensembling m = 0.01 (ACT), hold after 3 periods,
    /// 2 cm and 0.1 rad per period.
    pub fn new(period: f64, steps: usize) -> Self {
        ExecutorConfig {
            bridge: BridgeConfig::default(),
            mode: BufferMode::TemporalEnsemble { m: 0.01 },
            period,
            steps,
            stale_periods: 3,
            workspace_min: [-0.9, -0.9, 0.0],
            workspace_max: [0.9, 0.9, 1.2],
            max_step: 0.02,
            max_rotation_step: 0.1,
        }
    }

    pub fn validate(&self) -> Result<(), PolicyError> {
        self.bridge.validate().map_err(|e| PolicyError::Config(e.to_string()))?;
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(PolicyError::Config(format!("{name} must be finite and > 0, got {v}")))
            }
        };
        pos("period", self.period)?;
        pos("max_step", self.max_step)?;
        pos("max_rotation_step", self.max_rotation_step)?;
        if self.steps == 0 || self.steps > crate::MAX_STEPS {
            return Err(PolicyError::Config(format!("steps must be 1..{}, got {}", crate::MAX_STEPS, self.steps)));
        }
        if self.stale_periods == 0 {
            return Err(PolicyError::Config("stale_periods must be ≥ 1".into()));
        }
        for k in 0..3 {
            if !(self.workspace_min[k].is_finite() && self.workspace_max[k].is_finite() && self.workspace_min[k] < self.workspace_max[k]) {
                return Err(PolicyError::Config(format!("workspace axis {k}: need finite min < max")));
            }
        }
        Ok(())
    }
}

/// What the executor is doing; stable numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum ExecutorStatus {
    /// No chunk accepted yet: holding the start pose.
    Waiting = 0,
    /// Following the buffer.
    Following = 1,
    /// Watchdog fired (stale policy or buffer ran out): holding the latched pose.
    Holding = 2,
}

/// Cumulative counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExecutorCounters {
    pub accepted: u64,
    pub rejected_non_finite: u64,
    pub rejected_workspace: u64,
    pub rejected_step: u64,
    /// Times the watchdog started a hold.
    pub holds: u64,
    /// Ticks spent holding.
    pub hold_ticks: u64,
    /// Ticks whose goal motion was clipped by the per-tick bound.
    pub goal_clamped: u64,
}

/// Why a chunk was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    NonFinite,
    Workspace,
    Step,
}

fn quat(w: &Waypoint) -> UnitQuaternion<f64> {
    let o = w.orientation;
    UnitQuaternion::new_unchecked(Quaternion::new(o[0], o[1], o[2], o[3]))
}

/// The executor: owns the slot's reading end, the buffer and the bridge.
pub struct ActionExecutor {
    cfg: ExecutorConfig,
    reader: SlotReader<ActionChunk>,
    buffer: ActionBuffer,
    bridge: TargetBridge,
    goal: Waypoint,
    status: ExecutorStatus,
    last_accept: f64,
    counters: ExecutorCounters,
    reference: Reference,
}

impl ActionExecutor {
    /// Starts holding `start` (normally the robot's current pose) at robot time `t0`.
    pub fn new(cfg: ExecutorConfig, reader: SlotReader<ActionChunk>, start: Waypoint, t0: f64) -> Result<Self, PolicyError> {
        cfg.validate()?;
        let buffer = ActionBuffer::new(cfg.mode, cfg.steps + 1)?;
        let bridge = TargetBridge::new(cfg.bridge.clone(), Vector3::from(start.position), quat(&start))
            .map_err(|e| PolicyError::Config(e.to_string()))?;
        let mut b = bridge.clone();
        let reference = b.step(0.0);
        Ok(ActionExecutor {
            cfg,
            reader,
            buffer,
            bridge,
            goal: start,
            status: ExecutorStatus::Waiting,
            last_accept: t0,
            counters: ExecutorCounters::default(),
            reference,
        })
    }

    /// Waypoints per chunk N this executor was configured for.
    pub fn steps(&self) -> usize {
        self.cfg.steps
    }

    pub fn counters(&self) -> &ExecutorCounters {
        &self.counters
    }

    pub fn status(&self) -> ExecutorStatus {
        self.status
    }

    /// The goal given to the bridge in the last step.
    pub fn goal(&self) -> &Waypoint {
        &self.goal
    }

    /// The bounds of the module doc, against the current goal.
    pub fn check(&self, c: &ActionChunk) -> Result<(), Refusal> {
        if c.len == 0 || c.len > crate::MAX_STEPS || !(c.period > 0.0) || !c.observation_time.is_finite() {
            return Err(Refusal::NonFinite);
        }
        for w in &c.waypoints[..c.len] {
            if !w.position.iter().chain(&w.orientation).all(|v| v.is_finite()) {
                return Err(Refusal::NonFinite);
            }
            let n = w.orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (n - 1.0).abs() > 1e-3 {
                return Err(Refusal::NonFinite);
            }
        }
        for w in &c.waypoints[..c.len] {
            for k in 0..3 {
                if w.position[k] < self.cfg.workspace_min[k] || w.position[k] > self.cfg.workspace_max[k] {
                    return Err(Refusal::Workspace);
                }
            }
        }
        let mut prev = self.goal;
        let mut scale = 2.0;
        for w in &c.waypoints[..c.len] {
            let dp = (Vector3::from(w.position) - Vector3::from(prev.position)).norm();
            let da = quat(w).angle_to(&quat(&prev));
            if dp > scale * self.cfg.max_step || da > scale * self.cfg.max_rotation_step {
                return Err(Refusal::Step);
            }
            prev = *w;
            scale = 1.0;
        }
        Ok(())
    }

    /// Latches the goal at the reference's stopping point ([`stopping_pose`], as the bridge does
    /// when its input goes stale): the reference comes to rest without turning back. (Latching
    /// at the reference itself would leave the bridge's position loop pulling back a moving
    /// reference: an overshoot and a return.)
    fn hold_here(&mut self) {
        let r = &self.reference;
        let v = Vector3::new(r.velocity[0], r.velocity[1], r.velocity[2]);
        let w = Vector3::new(r.velocity[3], r.velocity[4], r.velocity[5]);
        let (p, q) = stopping_pose(&self.cfg.bridge, &r.position, &r.orientation, &v, &w);
        let c = q.quaternion().coords;
        self.goal = Waypoint { position: [p.x, p.y, p.z], orientation: [c[3], c[0], c[1], c[2]] };
        self.buffer.clear();
    }

    /// One 1 kHz tick at robot time `t` [s], advancing the bridge by `dt` [s]; returns the
    /// reference for the controller (also kept in [`Self::reference`]).
    pub fn step(&mut self, t: f64, dt: f64) -> &Reference {
        if let Some(chunk) = self.reader.read() {
            let chunk = *chunk;
            match self.check(&chunk) {
                Ok(()) => {
                    self.buffer.push(&chunk);
                    self.counters.accepted += 1;
                    self.last_accept = t;
                    self.status = ExecutorStatus::Following;
                }
                Err(Refusal::NonFinite) => self.counters.rejected_non_finite += 1,
                Err(Refusal::Workspace) => self.counters.rejected_workspace += 1,
                Err(Refusal::Step) => self.counters.rejected_step += 1,
            }
        }
        self.buffer.prune(t);
        if self.status == ExecutorStatus::Following {
            let stale = t - self.last_accept > self.cfg.stale_periods as f64 * self.cfg.period;
            match self.buffer.target_at(t) {
                Some(target) if !stale => {
                    // second bound: the goal itself moves at most 2·max_step per period
                    let limit = 2.0 * self.cfg.max_step * dt / self.cfg.period;
                    let from = Vector3::from(self.goal.position);
                    let d = Vector3::from(target.position) - from;
                    let n = d.norm();
                    let p = if n > limit {
                        self.counters.goal_clamped += 1;
                        from + d * (limit / n)
                    } else {
                        Vector3::from(target.position)
                    };
                    self.goal = Waypoint { position: [p.x, p.y, p.z], orientation: target.orientation };
                }
                _ => {
                    self.counters.holds += 1;
                    self.status = ExecutorStatus::Holding;
                    self.hold_here();
                }
            }
        }
        if self.status == ExecutorStatus::Holding {
            self.counters.hold_ticks += 1;
        }
        self.bridge.set_target(Vector3::from(self.goal.position), quat(&self.goal));
        self.reference = self.bridge.step(dt);
        &self.reference
    }

    /// The last reference.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }
}
