//! The loop core's per-cycle LCM messages (`lcm_types/`): after every [`RobotLoop::step`] a
//! configured [`LcmOutput`] queues `robot_state_t`, `controller_status_t` and `wrench_t` on
//! `<prefix>ROBOT_STATE`, `<prefix>CONTROLLER_STATUS` and `<prefix>WRENCH`. The messages are
//! encoded on the control thread into preallocated slots and published by a thread of their own
//! through liblcm ([`teleskill_lcm::SlotPublisher`]): the cycle never blocks and allocates
//! nothing; a full queue drops messages and counts them (also reported in
//! `controller_status_t.dropped_messages`).
//!
//! `controller_status_t.compute_time_last/max` are the step's own compute time, measured with the
//! monotonic clock around the step ([`LoopOutput::compute_ns`]; the publishing is not part of it),
//! and `late_cycles` counts steps whose compute time exceeded the controller period.
//! `missed_cycles` counts robot-clock periods without a state: a gap of Δt between two states
//! adds round(Δt / period) − 1.

use crate::{LoopOutput, ModeKind, Phase, RobotLoop, RobotState, DOF};
use std::sync::Arc;
use std::time::Duration;
use teleskill_control::safety::flags;
use teleskill_lcm::{ComputeTimes, ControllerStatus, LcmError, SlotPublisher, SlotStats, Wrench};
use teleskill_lcm::RobotState as RobotStateMsg;

/// Channel suffixes, in the order of the publisher's channel numbers.
pub const CHANNEL_SUFFIXES: [&str; 3] = ["ROBOT_STATE", "CONTROLLER_STATUS", "WRENCH"];

/// What one cycle reports, in plain numbers (built from a [`LoopOutput`], or by a C driver from
/// its own structs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleReport {
    /// Torque sent this cycle [N·m] (published as `tau_j_d`, the last commanded torque).
    pub tau: [f64; DOF],
    pub phase: Phase,
    pub mode: ModeKind,
    /// The controller's status number, −1 when it did not run (idle, a repeated state).
    pub controller_status: i32,
    /// The controller's safety flags (`teleskill_control::safety::flags`).
    pub safety_flags: u32,
    /// Compute time of the step [ns].
    pub compute_ns: u64,
}

impl CycleReport {
    pub fn from_output(out: &LoopOutput) -> Self {
        CycleReport {
            tau: out.tau,
            phase: out.phase,
            mode: out.mode,
            controller_status: out.controller_status.map_or(-1, |s| s as i32),
            safety_flags: if out.controller_status.is_some() { out.control.safety_flags } else { 0 },
            compute_ns: out.compute_ns,
        }
    }
}

/// robot_state_t's SAFETY_* bits from the controller's safety flags.
pub fn safety_bits(f: u32) -> i32 {
    let map = [
        (flags::JOINT_LIMIT, RobotStateMsg::SAFETY_JOINT_LIMIT_REPULSION),
        (flags::SATURATED, RobotStateMsg::SAFETY_TORQUE_SATURATED),
        (flags::RATE_LIMITED, RobotStateMsg::SAFETY_TORQUE_RATE_LIMITED),
        (flags::STALE_TARGET, RobotStateMsg::SAFETY_WATCHDOG_EXPIRED),
        (flags::CONTACT_FORCE, RobotStateMsg::SAFETY_FORCE_LIMITED),
        (flags::NON_FINITE, RobotStateMsg::SAFETY_NON_FINITE_INPUT),
    ];
    map.iter().filter(|(t, _)| f & t != 0).fold(0, |acc, (_, b)| acc | b)
}

/// robot_state_t's MODE_* of a phase and mode.
pub fn message_mode(phase: Phase, mode: ModeKind) -> i8 {
    match (phase, mode) {
        (Phase::Idle, _) => RobotStateMsg::MODE_IDLE,
        (_, ModeKind::Hold | ModeKind::Impedance) => RobotStateMsg::MODE_CARTESIAN_IMPEDANCE,
        (_, ModeKind::Hybrid) => RobotStateMsg::MODE_HYBRID_FORCE_POSITION,
        (_, ModeKind::Skill) => RobotStateMsg::MODE_SKILL,
        (_, ModeKind::Follow) => RobotStateMsg::MODE_TELEOPERATION,
    }
}

/// The per-cycle publisher of the loop core (see the module documentation).
pub struct LcmOutput {
    publisher: Arc<SlotPublisher>,
    period: f64,
    state: RobotStateMsg,
    status: ControllerStatus,
    wrench: Wrench,
    times: ComputeTimes,
    last_time: Option<f64>,
    /// Use this `utime` instead of the wall clock (tests, replays).
    utime_override: Option<i64>,
}

impl LcmOutput {
    /// liblcm on `url` (`None`: `LCM_DEFAULT_URL`, else LCM's default), channels
    /// `<prefix>ROBOT_STATE|CONTROLLER_STATUS|WRENCH`, `capacity` message slots (three per
    /// cycle) allocated now; `period` is the controller period [s] (late / missed cycles).
    pub fn new(url: Option<&str>, prefix: &str, capacity: usize, period: f64) -> Result<Self, LcmError> {
        if !(period.is_finite() && period > 0.0) {
            return Err(LcmError::InvalidName(format!("period {period}: must be finite and > 0")));
        }
        let names: Vec<String> = CHANNEL_SUFFIXES.iter().map(|s| format!("{prefix}{s}")).collect();
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let publisher = Arc::new(SlotPublisher::spawn(url, &refs, capacity)?);
        Ok(LcmOutput {
            publisher,
            period,
            state: RobotStateMsg::default(),
            status: ControllerStatus::default(),
            wrench: Wrench { frame_id: "base".into(), ..Default::default() },
            times: ComputeTimes::new(),
            last_time: None,
            utime_override: None,
        })
    }

    /// Stamps every following message with `utime` [µs] instead of the wall clock (`None`: the
    /// wall clock again).
    pub fn set_utime(&mut self, utime: Option<i64>) {
        self.utime_override = utime;
    }

    /// Queues the three messages of one cycle. Never blocks, never allocates; `false` when some
    /// were dropped (counted).
    pub fn publish(&mut self, state: &RobotState, report: &CycleReport) -> bool {
        let utime = self.utime_override.unwrap_or_else(teleskill_lcm::slots::utime_now);
        self.times.record(report.compute_ns as f64 * 1e-9, self.period);
        let st = &mut self.status;
        st.cycles += 1;
        if let Some(prev) = self.last_time {
            let gap = state.time - prev;
            if gap.is_finite() && gap > 1.5 * self.period {
                st.missed_cycles += ((gap / self.period).round() as i64 - 1).max(0);
            }
        }
        if state.time.is_finite() {
            self.last_time = Some(state.time);
        }
        st.utime = utime;
        st.status = report.controller_status;
        st.late_cycles = self.times.late;
        st.saturated_cycles += (report.safety_flags & flags::SATURATED != 0) as i64;
        st.rate_limited_cycles += (report.safety_flags & flags::RATE_LIMITED != 0) as i64;
        st.dropped_messages = self.publisher.stats().dropped as i64;
        st.compute_time_last = self.times.last;
        st.compute_time_max = self.times.max;

        let s = &mut self.state;
        s.utime = utime;
        s.q = state.q;
        // the Cartesian modes have no joint-space reference
        s.q_d = [f64::NAN; DOF];
        s.dq = state.dq;
        s.tau_j = state.tau_j;
        s.tau_j_d = report.tau;
        // libfranka's tau_ext_hat_filtered is not part of the loop core's state
        s.tau_ext_hat = [f64::NAN; DOF];
        s.o_t_ee = state.o_t_ee;
        s.o_f_ext_hat_k = state.o_f_ext_hat_k;
        s.controller_mode = message_mode(report.phase, report.mode);
        s.status_code = report.controller_status;
        s.safety_flags = safety_bits(report.safety_flags);

        let w = &mut self.wrench;
        w.utime = utime;
        w.raw = state.o_f_ext_hat_k;
        w.filtered = state.o_f_ext_hat_k;
        w.covariance_diagonal = [f64::NAN; 6];

        let a = self.publisher.push(0, &self.state);
        let b = self.publisher.push(1, &self.status);
        let c = self.publisher.push(2, &self.wrench);
        a && b && c
    }

    /// The publisher thread (shared: counters and flush from another thread while this output is
    /// being pushed to). Its thread ends when the last handle is dropped.
    pub fn publisher(&self) -> Arc<SlotPublisher> {
        self.publisher.clone()
    }

    /// The publisher's counters.
    pub fn stats(&self) -> SlotStats {
        self.publisher.stats()
    }

    /// Compute-time statistics so far.
    pub fn compute_times(&self) -> ComputeTimes {
        self.times
    }

    /// Waits until everything queued was handed to liblcm (not for the control loop).
    pub fn flush(&self, timeout: Duration) -> bool {
        self.publisher.flush(timeout)
    }
}

impl RobotLoop {
    /// Publishes every following cycle's LCM messages through `output` (`None`: stop publishing;
    /// the previous output is returned, so its thread can be flushed and joined outside the
    /// real-time loop).
    pub fn set_lcm_output(&mut self, output: Option<LcmOutput>) -> Option<LcmOutput> {
        std::mem::replace(&mut self.lcm_out, output)
    }

    /// The configured LCM output (counters, flush).
    pub fn lcm_output(&self) -> Option<&LcmOutput> {
        self.lcm_out.as_ref()
    }

    pub(crate) fn publish_cycle(&mut self, state: &RobotState, out: &LoopOutput) {
        if let Some(l) = self.lcm_out.as_mut() {
            l.publish(state, &CycleReport::from_output(out));
        }
    }
}
