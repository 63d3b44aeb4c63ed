//! The console's view of the LCM stream: the latest message of each channel it shows, fed by a
//! live subscription or by a log player, and the JSON snapshot the page draws.

use serde_json::{json, Value};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleskill_lcm::{ControllerStatus, LcmMessage, OperatorStatus, RobotState, SkillStatus, TeleopState, Wrench};

/// The channel suffixes the console reads, after the prefix (`TELESKILL_`).
pub const SUFFIXES: [&str; 6] = ["ROBOT_STATE", "WRENCH", "CONTROLLER_STATUS", "SKILL_STATUS", "TELEOP_STATE", "OPERATOR_STATUS"];

/// A live stream with no message for longer than this is stale: the page greys out and no
/// command is forwarded [s].
pub const STALE_AFTER: f64 = 0.5;

/// Names of `robot_state_t.SAFETY_*` bits, in bit order.
const SAFETY_NAMES: [(i32, &str); 6] = [
    (RobotState::SAFETY_JOINT_LIMIT_REPULSION, "joint limit"),
    (RobotState::SAFETY_TORQUE_SATURATED, "torque saturated"),
    (RobotState::SAFETY_TORQUE_RATE_LIMITED, "torque rate limited"),
    (RobotState::SAFETY_WATCHDOG_EXPIRED, "watchdog expired"),
    (RobotState::SAFETY_FORCE_LIMITED, "force limited"),
    (RobotState::SAFETY_NON_FINITE_INPUT, "non-finite input"),
];

fn mode_name(m: i8) -> &'static str {
    match m {
        RobotState::MODE_IDLE => "idle",
        RobotState::MODE_JOINT_IMPEDANCE => "joint impedance",
        RobotState::MODE_CARTESIAN_IMPEDANCE => "Cartesian impedance",
        RobotState::MODE_HYBRID_FORCE_POSITION => "hybrid force/position",
        RobotState::MODE_TELEOPERATION => "teleoperation",
        RobotState::MODE_SKILL => "skill",
        RobotState::MODE_GRAVITY_COMPENSATION => "gravity compensation",
        _ => "unknown",
    }
}

/// `operator_command_t.MODE_*` names, as the page spells them.
pub const OPERATOR_MODES: [&str; 3] = ["teleoperation", "autonomous", "collaboration"];

/// The latest message of every channel, and when the stream last spoke.
#[derive(Default)]
pub struct Latest {
    pub robot: Option<RobotState>,
    pub wrench: Option<Wrench>,
    pub controller: Option<ControllerStatus>,
    pub skill: Option<SkillStatus>,
    pub teleop: Option<TeleopState>,
    pub operator: Option<OperatorStatus>,
    /// Stream time of the newest message [µs since the epoch]: its event time (log) or `utime`.
    pub time_us: Option<i64>,
    /// When the newest message arrived (live streams).
    pub received: Option<Instant>,
    /// Messages that did not decode (counted, not shown).
    pub bad_messages: u64,
}

impl Latest {
    /// Takes one message of channel suffix number `which` (into [`SUFFIXES`]); `time_us` is the
    /// stream time to show for it. `false` when it did not decode (counted, not shown).
    pub fn take(&mut self, which: usize, data: &[u8], time_us: i64) -> bool {
        let ok = match which {
            0 => RobotState::decode(data).map(|m| self.robot = Some(m)).is_ok(),
            1 => Wrench::decode(data).map(|m| self.wrench = Some(m)).is_ok(),
            2 => ControllerStatus::decode(data).map(|m| self.controller = Some(m)).is_ok(),
            3 => SkillStatus::decode(data).map(|m| self.skill = Some(m)).is_ok(),
            4 => TeleopState::decode(data).map(|m| self.teleop = Some(m)).is_ok(),
            5 => OperatorStatus::decode(data).map(|m| self.operator = Some(m)).is_ok(),
            _ => false,
        };
        if ok {
            self.time_us = Some(self.time_us.map_or(time_us, |t| t.max(time_us)));
        } else {
            self.bad_messages += 1;
        }
        ok
    }

    /// Seconds since the newest message arrived (`None` before any).
    pub fn age(&self, now: Instant) -> Option<f64> {
        self.received.map(|r| now.saturating_duration_since(r).as_secs_f64())
    }

    /// A live stream is stale when no robot state has decoded for [`STALE_AFTER`] s (or none
    /// ever did): the page greys out and no command is forwarded.
    pub fn stale(&self, now: Instant) -> bool {
        self.age(now).map_or(true, |a| a > STALE_AFTER)
    }

    /// The snapshot's stream part (no session fields), as a JSON object.
    pub fn to_json(&self) -> Value {
        let robot = self.robot.as_ref().map(|r| {
            let safety: Vec<&str> = SAFETY_NAMES.iter().filter(|(bit, _)| r.safety_flags & bit != 0).map(|(_, n)| *n).collect();
            json!({
                "position": [r.o_t_ee[12], r.o_t_ee[13], r.o_t_ee[14]],
                "force_ext": r.o_f_ext_hat_k,
                "mode": r.controller_mode,
                "mode_name": mode_name(r.controller_mode),
                "status_code": r.status_code,
                "safety": safety,
            })
        });
        let wrench = self.wrench.as_ref().map(|w| json!({"filtered": w.filtered, "raw": w.raw, "frame": w.frame_id}));
        let controller = self.controller.as_ref().map(|c| {
            json!({
                "cycles": c.cycles, "late": c.late_cycles, "missed": c.missed_cycles, "saturated": c.saturated_cycles,
                "rate_limited": c.rate_limited_cycles, "dropped": c.dropped_messages,
                "compute_last": c.compute_time_last, "compute_max": c.compute_time_max, "status": c.status,
            })
        });
        let skill = self.skill.as_ref().map(|s| {
            json!({"name": s.skill_name, "phase": s.phase, "tau": s.tau, "correction": s.correction_active, "index": s.sequence_index, "length": s.sequence_length})
        });
        let teleop = self.teleop.as_ref().map(|t| json!({"clutch": t.clutch_engaged, "buttons": t.buttons, "force_feedback": t.force_feedback, "mode": t.mode}));
        let operator = self.operator.as_ref().map(|o| {
            json!({
                "stiffness": o.stiffness, "stiffness_target": o.stiffness_target, "force_scale": o.force_scale,
                "mode": OPERATOR_MODES.get(o.mode as usize).copied().unwrap_or("unknown"),
                "recording": o.recording, "stopped": o.stopped,
                "bounds": {"stiffness": o.stiffness_bounds, "force_scale": o.force_scale_bounds},
                "force_limit": o.force_limit, "commanded_force": o.commanded_wrench, "tracking_error": o.tracking_error,
                "delay": o.teleop_delay, "energy": o.passivity_energy,
                "last": {"seq": o.last_seq, "accepted": o.last_accepted, "reason": o.last_reason},
            })
        });
        json!({
            "t": self.time_us.map(|t| t as f64 * 1e-6),
            "robot": robot, "wrench": wrench, "controller": controller, "skill": skill, "teleop": teleop, "operator": operator,
        })
    }
}

/// The channel suffix number of `channel` under `prefix`.
pub fn suffix_of(channel: &str, prefix: &str) -> Option<usize> {
    let rest = channel.strip_prefix(prefix)?;
    SUFFIXES.iter().position(|s| *s == rest)
}

pub type Shared = Arc<Mutex<Latest>>;

/// One message of a loaded log, of a channel the console shows.
struct Event {
    time_us: i64,
    which: usize,
    data: Vec<u8>,
}

/// Largest log the replay loads [bytes] and most events it keeps.
pub const MAX_LOG_BYTES: u64 = 2 << 30;
pub const MAX_LOG_EVENTS: usize = 5_000_000;

/// A loaded LCM log and a clock over it that plays, pauses and seeks.
pub struct Replay {
    events: Vec<Event>,
    start_us: i64,
    end_us: i64,
    /// Index of the next event to apply.
    next: usize,
    /// `latest` must be rebuilt at the replay time (after a load or a seek).
    rebuild: bool,
    /// Which channels the log has at all (a rebuild stops scanning once it found them all).
    present: [bool; SUFFIXES.len()],
    /// Replay time [µs] and, while playing, the wall instant it was taken at.
    t_us: i64,
    playing_since: Option<Instant>,
}

impl Replay {
    /// Reads `path` (an LCM log), keeping the events of the channels under `prefix`. Refuses a
    /// file over [`MAX_LOG_BYTES`], one with more than [`MAX_LOG_EVENTS`] such events, and one
    /// with none.
    pub fn load(path: &str, prefix: &str) -> Result<Replay, String> {
        let size = std::fs::metadata(path).map_err(|e| format!("{path}: {e}"))?.len();
        if size > MAX_LOG_BYTES {
            return Err(format!("{path}: {size} bytes, the replay reads logs of at most {MAX_LOG_BYTES} bytes"));
        }
        let mut log = teleskill_lcm::Log::open_read(path).map_err(|e| format!("{path}: {e}"))?;
        let mut events = Vec::new();
        while let Some(e) = log.read_next() {
            if let Some(which) = suffix_of(&e.channel, prefix) {
                if events.len() == MAX_LOG_EVENTS {
                    return Err(format!("{path}: more than {MAX_LOG_EVENTS} events on {prefix}* channels"));
                }
                events.push(Event { time_us: e.timestamp, which, data: e.data });
            }
        }
        if events.is_empty() {
            return Err(format!("{path}: no events on the channels {prefix}{{{}}} (not an LCM log of teleskill, or another prefix)", SUFFIXES.join(",")));
        }
        // logs are written in time order; a log that is not (merged by hand) is sorted stably
        events.sort_by_key(|e| e.time_us);
        let (start_us, end_us) = (events[0].time_us, events[events.len() - 1].time_us);
        let mut present = [false; SUFFIXES.len()];
        for e in &events {
            present[e.which] = true;
        }
        Ok(Replay { events, start_us, end_us, next: 0, rebuild: true, present, t_us: start_us, playing_since: None })
    }

    pub fn start(&self) -> f64 {
        self.start_us as f64 * 1e-6
    }
    pub fn end(&self) -> f64 {
        self.end_us as f64 * 1e-6
    }
    pub fn playing(&self) -> bool {
        self.playing_since.is_some()
    }

    /// The replay time now [µs].
    fn now_us(&self, now: Instant) -> i64 {
        match self.playing_since {
            Some(since) => (self.t_us + now.saturating_duration_since(since).as_micros() as i64).min(self.end_us),
            None => self.t_us,
        }
    }

    pub fn time(&self, now: Instant) -> f64 {
        self.now_us(now) as f64 * 1e-6
    }

    pub fn play(&mut self, now: Instant) {
        if self.playing_since.is_none() {
            if self.t_us >= self.end_us {
                self.seek_us(self.start_us);
            }
            self.playing_since = Some(now);
        }
    }

    pub fn pause(&mut self, now: Instant) {
        self.t_us = self.now_us(now);
        self.playing_since = None;
    }

    fn seek_us(&mut self, t: i64) {
        self.t_us = t.clamp(self.start_us, self.end_us);
        self.rebuild = true;
    }

    /// Moves to `t` [Unix s] (clamped into the log), keeping play or pause.
    pub fn seek(&mut self, t: f64, now: Instant) -> Result<(), String> {
        if !t.is_finite() {
            return Err("seek: the time must be a finite number".into());
        }
        let playing = self.playing();
        self.seek_us((t * 1e6).round() as i64);
        if playing {
            self.playing_since = Some(now);
        }
        Ok(())
    }

    /// Applies the events up to the replay time to `latest`. After a seek it rebuilds `latest`
    /// from the newest event of each channel at or before that time.
    pub fn advance(&mut self, latest: &mut Latest, now: Instant) {
        let t = self.now_us(now);
        if t >= self.end_us && self.playing_since.is_some() {
            self.t_us = self.end_us;
            self.playing_since = None;
        }
        if self.rebuild {
            self.rebuild = false;
            *latest = Latest::default();
            let upto = self.events.partition_point(|e| e.time_us <= t);
            // channels absent from the log count as seen
            let mut seen = self.present.map(|p| !p);
            for e in self.events[..upto].iter().rev() {
                if !seen[e.which] {
                    seen[e.which] = true;
                    latest.take(e.which, &e.data, e.time_us);
                    if seen.iter().all(|s| *s) {
                        break;
                    }
                }
            }
            self.next = upto;
            latest.time_us = Some(t);
            return;
        }
        while self.next < self.events.len() && self.events[self.next].time_us <= t {
            let e = &self.events[self.next];
            latest.take(e.which, &e.data, e.time_us);
            self.next += 1;
        }
        latest.time_us = Some(t);
    }
}

/// Subscribes to the channels under `prefix` on `url` and keeps `shared` up to date, on its own
/// thread, until the process ends.
pub fn spawn_live(url: Option<&str>, prefix: &str, shared: Shared) -> Result<(), String> {
    let mut lcm = teleskill_lcm::Lcm::new(url).map_err(|e| e.to_string())?;
    let regex = format!("^{prefix}({})$", SUFFIXES.join("|"));
    let p = prefix.to_string();
    lcm.subscribe(&regex, move |channel, data, _recv_us| {
        if let Some(which) = suffix_of(channel, &p) {
            let mut l = shared.lock().unwrap_or_else(|e| e.into_inner());
            // stream time: the sender's utime would need a decode per type; the receive time
            // of this machine's clock serves the page's plots
            let now_us = teleskill_lcm::slots::utime_now();
            // the stream is fresh while the robot's state arrives and decodes: neither junk nor
            // the other channels keep a silent robot looking alive
            if l.take(which, data, now_us) && which == 0 {
                l.received = Some(Instant::now());
            }
        }
    })
    .map_err(|e| e.to_string())?;
    std::thread::Builder::new()
        .name("console-lcm".into())
        .spawn(move || loop {
            if lcm.handle_timeout(100).is_err() {
                std::thread::sleep(Duration::from_millis(10));
            }
        })
        .map_err(|e| e.to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wrench(fz: f64) -> Vec<u8> {
        let w = Wrench { filtered: [0.0, 0.0, fz, 0.0, 0.0, 0.0], frame_id: "base".into(), ..Default::default() };
        let mut buf = vec![0u8; 256];
        let n = w.encode(&mut buf).unwrap();
        buf.truncate(n);
        buf
    }

    /// Wrench events every 10 ms with fz = k, and a skill status once at 15 ms.
    fn replay() -> Replay {
        let mut events: Vec<Event> = (0..100).map(|k| Event { time_us: 1_000_000 + k * 10_000, which: 1, data: wrench(k as f64) }).collect();
        let s = SkillStatus { skill_name: "sweep".into(), ..Default::default() };
        let mut buf = vec![0u8; 256];
        let n = s.encode(&mut buf).unwrap();
        events.insert(2, Event { time_us: 1_015_000, which: 3, data: buf[..n].to_vec() });
        let mut present = [false; SUFFIXES.len()];
        present[1] = true;
        present[3] = true;
        Replay { start_us: events[0].time_us, end_us: events[events.len() - 1].time_us, events, next: 0, rebuild: true, present, t_us: 1_000_000, playing_since: None }
    }

    fn fz(l: &Latest) -> f64 {
        l.wrench.as_ref().unwrap().filtered[2]
    }

    #[test]
    fn seek_rebuilds_the_newest_message_of_each_channel() {
        let (mut r, mut l, now) = (replay(), Latest::default(), Instant::now());
        r.advance(&mut l, now);
        assert_eq!(fz(&l), 0.0);
        assert!(l.skill.is_none());
        r.seek(1.5054, now).unwrap();
        r.advance(&mut l, now);
        // the newest wrench at or before 1.5054 s is k = 50; the skill status (15 ms) is kept
        assert_eq!(fz(&l), 50.0);
        assert_eq!(l.skill.as_ref().unwrap().skill_name, "sweep");
        assert_eq!(l.time_us, Some(1_505_400));
        // backwards, and clamped at both ends
        r.seek(1.0, now).unwrap();
        r.advance(&mut l, now);
        assert_eq!(fz(&l), 0.0);
        assert!(l.skill.is_none());
        r.seek(99.0, now).unwrap();
        r.advance(&mut l, now);
        assert_eq!(fz(&l), 99.0);
        assert!(r.seek(f64::NAN, now).is_err());
    }

    #[test]
    fn play_applies_events_in_order_and_stops_at_the_end() {
        let (mut r, mut l, t0) = (replay(), Latest::default(), Instant::now());
        r.advance(&mut l, t0);
        r.play(t0);
        r.advance(&mut l, t0 + Duration::from_millis(255));
        assert_eq!(fz(&l), 25.0);
        r.pause(t0 + Duration::from_millis(255));
        r.advance(&mut l, t0 + Duration::from_secs(5));
        assert_eq!(fz(&l), 25.0, "paused");
        r.play(t0 + Duration::from_secs(5));
        r.advance(&mut l, t0 + Duration::from_secs(20));
        assert_eq!(fz(&l), 99.0);
        assert!(!r.playing(), "stops at the end");
    }

    #[test]
    fn undecodable_messages_are_counted_not_shown() {
        let mut l = Latest::default();
        l.take(1, &[1, 2, 3], 5);
        l.take(9, &wrench(1.0), 6);
        assert!(l.wrench.is_none() && l.bad_messages == 2 && l.time_us.is_none());
        assert_eq!(suffix_of("TELESKILL_WRENCH", "TELESKILL_"), Some(1));
        assert_eq!(suffix_of("TELESKILL_WRENCHX", "TELESKILL_"), None);
        assert_eq!(suffix_of("OTHER_WRENCH", "TELESKILL_"), None);
    }
}
