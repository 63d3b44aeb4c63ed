//! The controller side of the operator console's commands (`teleskill.operator_command_t`).
//!
//! An operator may change set-points while the robot works (thesis §3.2, §7.4: stiffness and
//! force-feedback scale tuned online, teleoperation / autonomous / collaboration modes switched,
//! a demonstration recorded, a compliant stop). The console only forwards; this gate decides:
//!
//! - every command is checked against the bounds configured here, not the console's idea of
//!   them: a non-finite or out-of-range value, an unknown kind or mode, a repeated or older
//!   sequence number, a set-point change after a compliant stop, or a command sooner than
//!   [`OperatorBounds::min_interval`] after the last accepted one is refused with a reason that
//!   the status carries back ([`OperatorGate::fill_status`]);
//! - an accepted set-point is a target: [`OperatorGate::ramp`] moves the acting value towards
//!   it at a bounded rate every cycle (allocation-free), so a torque never steps. The
//!   controller's own first-order gain filter smooths it once more.
//!
//! A compliant stop is always accepted (it is never rate limited) and latches.

use teleskill_lcm::{OperatorCommand, OperatorStatus};

/// What an operator may set, and how fast the set-points move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorBounds {
    /// Translational stiffness a command may set, low and high [N/m].
    pub stiffness: [f64; 2],
    /// Force-feedback scale a command may set, low and high [-].
    pub force_scale: [f64; 2],
    /// Fastest change of the acting stiffness [N/m per s].
    pub stiffness_rate: f64,
    /// Fastest change of the acting force-feedback scale [1/s].
    pub force_scale_rate: f64,
    /// Shortest time between two accepted set-point commands [s].
    pub min_interval: f64,
}

impl Default for OperatorBounds {
    /// The Panda defaults: 100–3000 N/m (the controller's default 2000 N/m inside), scale
    /// 0–1, the full stiffness range crossed in no less than 1 s, at most 20 commands a second.
    fn default() -> Self {
        OperatorBounds { stiffness: [100.0, 3000.0], force_scale: [0.0, 1.0], stiffness_rate: 3000.0, force_scale_rate: 2.0, min_interval: 0.05 }
    }
}

impl OperatorBounds {
    /// Checks that the bounds themselves make sense.
    pub fn validate(&self) -> Result<(), String> {
        let pair = |name: &str, b: [f64; 2]| {
            if b.iter().all(|v| v.is_finite()) && b[0] >= 0.0 && b[0] <= b[1] {
                Ok(())
            } else {
                Err(format!("operator bounds: {name} [{}, {}] must be finite, >= 0 and ordered", b[0], b[1]))
            }
        };
        pair("stiffness", self.stiffness)?;
        pair("force_scale", self.force_scale)?;
        for (name, v) in [("stiffness_rate", self.stiffness_rate), ("force_scale_rate", self.force_scale_rate)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("operator bounds: {name} {v} must be finite and > 0"));
            }
        }
        if !(self.min_interval.is_finite() && self.min_interval >= 0.0) {
            return Err(format!("operator bounds: min_interval {} must be finite and >= 0", self.min_interval));
        }
        Ok(())
    }
}

/// Operating mode the operator selects (thesis §7.4.2); the numbers of
/// `operator_command_t.MODE_*`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i8)]
pub enum OperatorMode {
    Teleoperation = 0,
    Autonomous = 1,
    Collaboration = 2,
}

impl OperatorMode {
    pub fn from_value(v: f64) -> Option<OperatorMode> {
        [OperatorMode::Teleoperation, OperatorMode::Autonomous, OperatorMode::Collaboration].into_iter().find(|m| *m as i8 as f64 == v)
    }
}

/// What an accepted command asks the driver to do besides the ramped set-points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorAction {
    /// A set-point changed; [`OperatorGate::ramp`] carries it out.
    SetPoint,
    Mode(OperatorMode),
    Record(bool),
    Stop,
}

/// Validates operator commands and ramps the set-points they change.
#[derive(Debug, Clone)]
pub struct OperatorGate {
    bounds: OperatorBounds,
    stiffness: [f64; 3],
    stiffness_target: [f64; 3],
    force_scale: f64,
    force_scale_target: f64,
    mode: OperatorMode,
    recording: bool,
    stopped: bool,
    /// seq of the last command received (the status shows it), and of the last accepted one
    /// (a command must be newer than that: a refused one cannot block the ones after it).
    last_seq: i64,
    accepted_seq: i64,
    last_accepted: bool,
    last_reason: String,
    last_accept_time: Option<f64>,
}

impl OperatorGate {
    /// A gate acting on `stiffness` and `force_scale` now (they need not lie in the bounds: the
    /// bounds limit what an operator may set, not the configured start).
    pub fn new(bounds: OperatorBounds, stiffness: [f64; 3], force_scale: f64, mode: OperatorMode) -> Result<OperatorGate, String> {
        bounds.validate()?;
        if !(stiffness.iter().all(|v| v.is_finite() && *v >= 0.0) && force_scale.is_finite() && force_scale >= 0.0) {
            return Err("operator gate: the starting stiffness and force scale must be finite and >= 0".into());
        }
        Ok(OperatorGate {
            bounds,
            stiffness,
            stiffness_target: stiffness,
            force_scale,
            force_scale_target: force_scale,
            mode,
            recording: false,
            stopped: false,
            last_seq: -1,
            accepted_seq: -1,
            last_accepted: false,
            last_reason: String::new(),
            last_accept_time: None,
        })
    }

    pub fn bounds(&self) -> &OperatorBounds {
        &self.bounds
    }
    /// The acting (ramped) translational stiffness [N/m].
    pub fn stiffness(&self) -> [f64; 3] {
        self.stiffness
    }
    pub fn stiffness_target(&self) -> [f64; 3] {
        self.stiffness_target
    }
    /// The acting (ramped) force-feedback scale.
    pub fn force_scale(&self) -> f64 {
        self.force_scale
    }
    pub fn mode(&self) -> OperatorMode {
        self.mode
    }
    pub fn recording(&self) -> bool {
        self.recording
    }
    pub fn stopped(&self) -> bool {
        self.stopped
    }
    /// The last command's sequence number (-1 before any), whether it was accepted, and why not.
    pub fn last(&self) -> (i64, bool, &str) {
        (self.last_seq, self.last_accepted, &self.last_reason)
    }

    /// Checks `cmd` received at time `now` [s, any monotonic clock] and, when valid, takes it.
    /// The reason of a refusal is also kept for the status.
    pub fn apply(&mut self, cmd: &OperatorCommand, now: f64) -> Result<OperatorAction, String> {
        let result = self.check(cmd, now);
        self.last_seq = cmd.seq;
        match &result {
            Ok(_) => {
                self.accepted_seq = self.accepted_seq.max(cmd.seq);
                self.last_accepted = true;
                self.last_reason.clear();
            }
            Err(reason) => {
                self.last_accepted = false;
                self.last_reason.clear();
                self.last_reason.push_str(reason);
            }
        }
        result
    }

    fn check(&mut self, cmd: &OperatorCommand, now: f64) -> Result<OperatorAction, String> {
        // a stop is taken whatever its number and time: nothing may stand in its way
        if cmd.kind == OperatorCommand::KIND_STOP {
            self.stopped = true;
            if now.is_finite() {
                self.last_accept_time = Some(now);
            }
            return Ok(OperatorAction::Stop);
        }
        if cmd.seq <= self.accepted_seq {
            return Err(format!("command #{} is not newer than the last accepted #{} (repeated or reordered)", cmd.seq, self.accepted_seq));
        }
        if !now.is_finite() {
            return Err("the receive time is not finite".into());
        }
        let v = cmd.value;
        if !v.is_finite() {
            return Err(format!("value {v} is not finite"));
        }
        if self.stopped {
            return Err("the robot is in a compliant stop: no set-point changes until it is recovered".into());
        }
        if let Some(t) = self.last_accept_time {
            if now - t < self.bounds.min_interval {
                return Err(format!("rate limited: {:.3} s since the last accepted command, at least {:.3} s apart", now - t, self.bounds.min_interval));
            }
        }
        let in_range = |b: [f64; 2], what: &str, unit: &str| {
            if v >= b[0] && v <= b[1] {
                Ok(())
            } else {
                Err(format!("{what} {v} {unit} is outside the controller's bounds [{}, {}]", b[0], b[1]).replace("  ", " "))
            }
        };
        let action = match cmd.kind {
            OperatorCommand::KIND_STIFFNESS => {
                in_range(self.bounds.stiffness, "stiffness", "N/m")?;
                self.stiffness_target = [v; 3];
                OperatorAction::SetPoint
            }
            OperatorCommand::KIND_FORCE_SCALE => {
                in_range(self.bounds.force_scale, "force-feedback scale", "")?;
                self.force_scale_target = v;
                OperatorAction::SetPoint
            }
            OperatorCommand::KIND_MODE => {
                let m = OperatorMode::from_value(v).ok_or_else(|| format!("mode {v} is not one of 0 (teleoperation), 1 (autonomous), 2 (collaboration)"))?;
                self.mode = m;
                OperatorAction::Mode(m)
            }
            OperatorCommand::KIND_RECORD => {
                if v != 0.0 && v != 1.0 {
                    return Err(format!("record value {v} must be 1 (start) or 0 (stop)"));
                }
                let on = v == 1.0;
                self.recording = on;
                OperatorAction::Record(on)
            }
            k => return Err(format!("unknown command kind {k}")),
        };
        self.last_accept_time = Some(now);
        Ok(action)
    }

    /// Moves the acting set-points towards their targets by at most one `dt` [s] of the
    /// configured rates. Allocation-free; a non-finite or negative `dt` moves nothing.
    pub fn ramp(&mut self, dt: f64) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let step = self.bounds.stiffness_rate * dt;
        for (k, t) in self.stiffness.iter_mut().zip(self.stiffness_target) {
            *k += (t - *k).clamp(-step, step);
        }
        let step = self.bounds.force_scale_rate * dt;
        self.force_scale += (self.force_scale_target - self.force_scale).clamp(-step, step);
    }

    /// Writes the gate's part of `operator_status_t` (reply, set-points, bounds, mode). The
    /// driver fills the rest (time, force limit, commanded wrench, tracking error, teleoperation
    /// link). The reason string is copied into the message's existing buffer.
    pub fn fill_status(&self, msg: &mut OperatorStatus) {
        msg.last_seq = self.last_seq;
        msg.last_accepted = self.last_accepted;
        msg.last_reason.clear();
        msg.last_reason.push_str(&self.last_reason);
        msg.stiffness = self.stiffness;
        msg.stiffness_target = self.stiffness_target;
        msg.stiffness_bounds = self.bounds.stiffness;
        msg.force_scale = self.force_scale;
        msg.force_scale_bounds = self.bounds.force_scale;
        msg.mode = self.mode as i8;
        msg.recording = self.recording;
        msg.stopped = self.stopped;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: i64, kind: i8, value: f64) -> OperatorCommand {
        OperatorCommand { seq, kind, value, ..Default::default() }
    }

    fn gate() -> OperatorGate {
        OperatorGate::new(OperatorBounds::default(), [2000.0; 3], 0.2, OperatorMode::Autonomous).unwrap()
    }

    #[test]
    fn in_bounds_is_taken_and_ramped_at_the_configured_rate() {
        let mut g = gate();
        assert_eq!(g.apply(&cmd(1, OperatorCommand::KIND_STIFFNESS, 1000.0), 0.0), Ok(OperatorAction::SetPoint));
        assert_eq!(g.stiffness(), [2000.0; 3]);
        // 3000 N/m/s: 1000 N/m take 1/3 s, 3 N/m per 1 ms cycle
        g.ramp(1e-3);
        assert!((g.stiffness()[0] - 1997.0).abs() < 1e-9);
        for _ in 0..400 {
            g.ramp(1e-3);
        }
        assert_eq!(g.stiffness(), [1000.0; 3]);
        assert_eq!(g.last(), (1, true, ""));
    }

    #[test]
    fn out_of_bounds_non_finite_and_unknown_are_refused_without_change() {
        let mut g = gate();
        for (i, (kind, v)) in [(OperatorCommand::KIND_STIFFNESS, 5000.0), (OperatorCommand::KIND_STIFFNESS, 99.0), (OperatorCommand::KIND_STIFFNESS, f64::NAN), (OperatorCommand::KIND_FORCE_SCALE, 1.5), (OperatorCommand::KIND_MODE, 3.0), (OperatorCommand::KIND_RECORD, 0.5), (42, 1.0)].into_iter().enumerate() {
            let r = g.apply(&cmd(i as i64 + 1, kind, v), i as f64);
            assert!(r.is_err(), "{kind} {v} accepted");
            assert!(!g.last().1 && !g.last().2.is_empty());
            assert_eq!(g.stiffness_target(), [2000.0; 3]);
            assert_eq!(g.force_scale(), 0.2);
            assert_eq!(g.mode(), OperatorMode::Autonomous);
        }
        let r = g.apply(&cmd(20, OperatorCommand::KIND_STIFFNESS, 5000.0), 100.0).unwrap_err();
        assert!(r.contains("outside") && r.contains("3000"), "{r}");
    }

    #[test]
    fn rate_limit_repeats_and_stop() {
        let mut g = gate();
        assert!(g.apply(&cmd(1, OperatorCommand::KIND_FORCE_SCALE, 0.5), 1.0).is_ok());
        assert!(g.apply(&cmd(2, OperatorCommand::KIND_FORCE_SCALE, 0.6), 1.01).unwrap_err().contains("rate limited"));
        assert!(g.apply(&cmd(1, OperatorCommand::KIND_FORCE_SCALE, 0.6), 2.0).unwrap_err().contains("not newer"));
        // a refused command with a huge number does not block the next ones
        assert!(g.apply(&cmd(i64::MAX, 42, 0.0), 2.0).is_err());
        assert!(g.apply(&cmd(3, OperatorCommand::KIND_MODE, 0.0), 2.0).is_ok());
        assert_eq!(g.mode(), OperatorMode::Teleoperation);
        // a stop is never rate limited, needs no newer number, and latches
        assert_eq!(g.apply(&cmd(0, OperatorCommand::KIND_STOP, f64::NAN), 2.001), Ok(OperatorAction::Stop));
        assert!(g.apply(&cmd(5, OperatorCommand::KIND_STIFFNESS, 1500.0), 5.0).unwrap_err().contains("compliant stop"));
        let mut st = OperatorStatus::default();
        g.fill_status(&mut st);
        assert!(st.stopped && !st.last_accepted && st.last_seq == 5 && st.last_reason.contains("compliant stop"));
        assert_eq!(st.stiffness_bounds, [100.0, 3000.0]);
    }

    #[test]
    fn bad_bounds_and_ramp_inputs() {
        assert!(OperatorGate::new(OperatorBounds { stiffness: [10.0, 1.0], ..Default::default() }, [1.0; 3], 0.1, OperatorMode::Autonomous).is_err());
        assert!(OperatorGate::new(OperatorBounds { stiffness_rate: 0.0, ..Default::default() }, [1.0; 3], 0.1, OperatorMode::Autonomous).is_err());
        assert!(OperatorGate::new(OperatorBounds::default(), [f64::NAN; 3], 0.1, OperatorMode::Autonomous).is_err());
        let mut g = gate();
        g.apply(&cmd(1, OperatorCommand::KIND_STIFFNESS, 100.0), 0.0).unwrap();
        g.ramp(f64::NAN);
        g.ramp(-1.0);
        assert_eq!(g.stiffness(), [2000.0; 3]);
    }
}
