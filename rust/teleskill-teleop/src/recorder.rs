//! Demonstration recorder: the follower's pose, twist and wrench and the leader's pose and
//! device force at the loop rate, into a buffer sized once, written as CSV whose first
//! columns are the demonstration format of `teleskill dmp fit --demo` (`t,x,y,z,qw,qx,qy,qz`;
//! its parser ignores the extra columns that follow).
//!
//! Start and stop by command ([`Recorder::start`], [`Recorder::stop`]) or by a device button
//! ([`Recorder::button`]: a debounced press toggles). Quaternions are written sign-continuous
//! (each row in the hemisphere of the previous one) as a DMP fit needs.
//! [`Recorder::write_lcm_log`] writes the same recording as an LCM log through liblcm's
//! eventlog (`teleskill-lcm`'s [`teleskill_lcm::Log`]): one `teleskill.demonstration_sample_t`
//! per row (the follower; `teleskill lcm log-to-csv` turns it into the `dmp fit` CSV) and,
//! optionally, one `teleskill.teleop_state_t` per row (the leader).

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use std::io::Write;

/// One recorded sample (base frame for the follower, leader base for the leader).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordRow {
    /// Loop time [s] (written relative to the start of the recording).
    pub time: f64,
    pub follower_position: Vector3<f64>,
    pub follower_orientation: UnitQuaternion<f64>,
    /// [m/s, rad/s] and the wrench of the environment on the follower [N, N·m].
    pub follower_twist: Vector6<f64>,
    pub follower_wrench: Vector6<f64>,
    pub leader_position: Vector3<f64>,
    pub leader_orientation: UnitQuaternion<f64>,
    pub leader_velocity: Vector3<f64>,
    /// Force rendered on the device [N].
    pub leader_force: Vector3<f64>,
}

/// CSV header: the `dmp fit` columns first, then the rest.
pub const CSV_HEADER: &str = "t,x,y,z,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz,fx,fy,fz,mx,my,mz,\
leader_x,leader_y,leader_z,leader_qw,leader_qx,leader_qy,leader_qz,leader_vx,leader_vy,leader_vz,leader_fx,leader_fy,leader_fz";

/// Default debounce of the record button [s].
pub const DEFAULT_DEBOUNCE: f64 = 0.05;

/// The recorder. [`Self::push`], [`Self::button`], [`Self::start`] and [`Self::stop`] allocate
/// nothing (the buffer is reserved at construction); writing does.
#[derive(Debug, Clone)]
pub struct Recorder {
    rows: Vec<RecordRow>,
    recording: bool,
    /// Samples offered while the buffer was full (not stored).
    pub dropped: u64,
    debounce: f64,
    button_down: bool,
    last_toggle: f64,
}

impl Recorder {
    /// A recorder holding at most `capacity` rows (e.g. 120 000 = 2 min at 1 kHz); the
    /// capacity is bounded to 10⁷ rows so an absurd request cannot exhaust memory.
    pub fn new(capacity: usize) -> Result<Self, String> {
        if capacity == 0 || capacity > 10_000_000 {
            return Err(format!("recorder capacity {capacity}: must be in 1..=10000000 rows"));
        }
        Ok(Recorder { rows: Vec::with_capacity(capacity), recording: false, dropped: 0, debounce: DEFAULT_DEBOUNCE, button_down: false, last_toggle: f64::NEG_INFINITY })
    }

    /// Starts a new recording (clears the previous one).
    pub fn start(&mut self) {
        self.rows.clear();
        self.dropped = 0;
        self.recording = true;
    }

    pub fn stop(&mut self) {
        self.recording = false;
    }

    pub fn is_recording(&self) -> bool {
        self.recording
    }

    /// Feeds the record button's state at time `now`: a press (released → pressed) toggles
    /// recording, unless it comes within the debounce time of the last toggle (contact bounce).
    pub fn button(&mut self, pressed: bool, now: f64) {
        if pressed && !self.button_down && now - self.last_toggle >= self.debounce {
            self.last_toggle = now;
            if self.recording {
                self.stop();
            } else {
                self.start();
            }
        }
        self.button_down = pressed;
    }

    /// Stores a sample while recording. Returns false if the sample was not stored (not
    /// recording, buffer full, or a non-finite value).
    pub fn push(&mut self, row: &RecordRow) -> bool {
        if !self.recording {
            return false;
        }
        let finite = row.time.is_finite()
            && row.follower_position.iter().chain(row.follower_orientation.coords.iter()).chain(row.follower_twist.iter()).chain(row.follower_wrench.iter()).all(|v| v.is_finite())
            && row.leader_position.iter().chain(row.leader_orientation.coords.iter()).chain(row.leader_velocity.iter()).chain(row.leader_force.iter()).all(|v| v.is_finite());
        if !finite || self.rows.len() == self.rows.capacity() {
            self.dropped += 1;
            return false;
        }
        self.rows.push(*row);
        true
    }

    pub fn rows(&self) -> &[RecordRow] {
        &self.rows
    }

    /// Writes the recording as CSV (header [`CSV_HEADER`]); time starts at 0.
    pub fn write_csv<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        writeln!(w, "{CSV_HEADER}")?;
        let t0 = self.rows.first().map_or(0.0, |r| r.time);
        let (mut prev_f, mut prev_l) = (None::<UnitQuaternion<f64>>, None::<UnitQuaternion<f64>>);
        let cont = |q: &UnitQuaternion<f64>, prev: &mut Option<UnitQuaternion<f64>>| {
            let q = match prev {
                Some(p) if p.coords.dot(&q.coords) < 0.0 => UnitQuaternion::new_unchecked(-q.into_inner()),
                None if q.w < 0.0 => UnitQuaternion::new_unchecked(-q.into_inner()),
                _ => *q,
            };
            *prev = Some(q);
            q
        };
        for r in &self.rows {
            let qf = cont(&r.follower_orientation, &mut prev_f);
            let ql = cont(&r.leader_orientation, &mut prev_l);
            let p = &r.follower_position;
            let v = &r.follower_twist;
            let f = &r.follower_wrench;
            let lp = &r.leader_position;
            let lv = &r.leader_velocity;
            let lf = &r.leader_force;
            writeln!(
                w,
                "{:.6},{:.9},{:.9},{:.9},{:.12},{:.12},{:.12},{:.12},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.9},{:.9},{:.9},{:.12},{:.12},{:.12},{:.12},{:.9},{:.9},{:.9},{:.6},{:.6},{:.6}",
                r.time - t0, p.x, p.y, p.z, qf.w, qf.i, qf.j, qf.k, v[0], v[1], v[2], v[3], v[4], v[5], f[0], f[1], f[2], f[3], f[4], f[5],
                lp.x, lp.y, lp.z, ql.w, ql.i, ql.j, ql.k, lv.x, lv.y, lv.z, lf.x, lf.y, lf.z
            )?;
        }
        Ok(())
    }
}

/// Where [`Recorder::write_lcm_log`] puts the rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LcmLogOptions<'a> {
    /// Channel of the `demonstration_sample_t` events (the follower).
    pub channel: &'a str,
    /// Channel of the `teleop_state_t` events (the leader), if any.
    pub leader_channel: Option<&'a str>,
    /// `demo_id` written into every sample.
    pub demo_id: i32,
    /// Unix time of the first row [µs]; each event's `utime` and log timestamp is this plus
    /// the row's time since the start of the recording.
    pub start_utime: i64,
}

impl Recorder {
    /// Writes the recording as an LCM log at `path` (created or truncated). Returns the number
    /// of events written. Quaternions are sign-continuous as in the CSV.
    pub fn write_lcm_log(&self, path: &str, opts: &LcmLogOptions<'_>) -> Result<usize, String> {
        use teleskill_lcm::{DemonstrationSample, LcmMessage, TeleopState};
        if opts.channel.is_empty() || opts.leader_channel.is_some_and(str::is_empty) {
            return Err("LCM log: empty channel name".into());
        }
        let mut log = teleskill_lcm::Log::create(path).map_err(|e| e.to_string())?;
        let t0 = self.rows.first().map_or(0.0, |r| r.time);
        let (mut prev_f, mut prev_l) = (None::<UnitQuaternion<f64>>, None::<UnitQuaternion<f64>>);
        let mut events = 0;
        let mut buf = Vec::new();
        for r in &self.rows {
            let t = r.time - t0;
            let utime = opts.start_utime.saturating_add((t * 1e6).round() as i64);
            let qf = continuous(&r.follower_orientation, &mut prev_f);
            let mut wrench = [0.0; 6];
            wrench.copy_from_slice(r.follower_wrench.as_slice());
            let sample = DemonstrationSample {
                utime,
                t,
                demo_id: opts.demo_id,
                position: [r.follower_position.x, r.follower_position.y, r.follower_position.z],
                orientation: [qf.w, qf.i, qf.j, qf.k],
                wrench,
                ..Default::default()
            };
            buf.resize(sample.encoded_size().map_err(|e| e.to_string())?, 0);
            let n = sample.encode(&mut buf).map_err(|e| e.to_string())?;
            log.write(opts.channel, utime, &buf[..n]).map_err(|e| e.to_string())?;
            events += 1;
            if let Some(ch) = opts.leader_channel {
                let ql = continuous(&r.leader_orientation, &mut prev_l);
                let lv = &r.leader_velocity;
                let state = TeleopState {
                    utime,
                    leader_position: [r.leader_position.x, r.leader_position.y, r.leader_position.z],
                    leader_orientation: [ql.w, ql.i, ql.j, ql.k],
                    leader_twist: [lv.x, lv.y, lv.z, 0.0, 0.0, 0.0],
                    buttons: 0,
                    clutch_engaged: true,
                    force_feedback: [r.leader_force.x, r.leader_force.y, r.leader_force.z],
                    mode: 1,
                };
                buf.resize(state.encoded_size().map_err(|e| e.to_string())?, 0);
                let n = state.encode(&mut buf).map_err(|e| e.to_string())?;
                log.write(ch, utime, &buf[..n]).map_err(|e| e.to_string())?;
                events += 1;
            }
        }
        Ok(events)
    }
}

/// `q` or `−q`, whichever lies in the hemisphere of the previous sample (w ≥ 0 for the first).
fn continuous(q: &UnitQuaternion<f64>, prev: &mut Option<UnitQuaternion<f64>>) -> UnitQuaternion<f64> {
    let q = match prev {
        Some(p) if p.coords.dot(&q.coords) < 0.0 => UnitQuaternion::new_unchecked(-q.into_inner()),
        None if q.w < 0.0 => UnitQuaternion::new_unchecked(-q.into_inner()),
        _ => *q,
    };
    *prev = Some(q);
    q
}

impl RecordRow {
    /// The row of one rig tick.
    pub fn from_rig(s: &crate::rig::RigSample) -> Self {
        RecordRow {
            time: s.time,
            follower_position: s.follower,
            follower_orientation: s.follower_orientation,
            follower_twist: s.follower_twist,
            follower_wrench: s.wrench,
            leader_position: s.stylus,
            leader_orientation: s.stylus_orientation,
            leader_velocity: s.stylus_velocity,
            leader_force: s.device_force,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64) -> RecordRow {
        RecordRow {
            time: t,
            follower_position: Vector3::new(t, 0.0, 0.0),
            follower_orientation: UnitQuaternion::identity(),
            follower_twist: Vector6::zeros(),
            follower_wrench: Vector6::zeros(),
            leader_position: Vector3::zeros(),
            leader_orientation: UnitQuaternion::identity(),
            leader_velocity: Vector3::zeros(),
            leader_force: Vector3::zeros(),
        }
    }

    #[test]
    fn button_toggles_with_debounce_and_buffer_is_bounded() {
        let mut r = Recorder::new(3).unwrap();
        assert!(!r.push(&row(0.0)));
        r.button(true, 0.0);
        assert!(r.is_recording());
        // bounce: released and pressed again 10 ms later does not stop
        r.button(false, 0.005);
        r.button(true, 0.01);
        assert!(r.is_recording());
        for k in 0..5 {
            r.push(&row(k as f64));
        }
        assert_eq!(r.rows().len(), 3);
        assert_eq!(r.dropped, 2);
        let mut bad = row(9.0);
        bad.follower_wrench[2] = f64::NAN;
        r.button(false, 0.5);
        r.button(true, 1.0);
        assert!(!r.is_recording());
        r.start();
        assert!(!r.push(&bad) && r.rows().is_empty());
        assert!(Recorder::new(0).is_err() && Recorder::new(usize::MAX).is_err());
    }

    #[test]
    fn csv_starts_with_the_demo_columns_and_flips_quaternions_continuously() {
        let mut r = Recorder::new(10).unwrap();
        r.start();
        let mut a = row(1.0);
        a.follower_orientation = UnitQuaternion::from_euler_angles(0.0, 0.0, 3.1);
        let mut b = row(1.001);
        // the same rotation class but past 180°: nalgebra canonicalises with w ≥ 0, so its
        // raw sign flips against the previous sample
        b.follower_orientation = UnitQuaternion::from_euler_angles(0.0, 0.0, 3.2);
        r.push(&a);
        r.push(&b);
        let mut out = Vec::new();
        r.write_csv(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("t,x,y,z,qw,qx,qy,qz,"));
        let q = |l: &str| -> Vec<f64> { l.split(',').skip(4).take(4).map(|v| v.parse().unwrap()).collect() };
        let (q1, q2) = (q(lines[1]), q(lines[2]));
        let dot: f64 = q1.iter().zip(&q2).map(|(a, b)| a * b).sum();
        assert!(dot > 0.99, "{q1:?} {q2:?}");
        assert!(lines[1].starts_with("0.000000,1.0"));
    }
}
