//! `run.lcmlog`: a demo run as an LCM event log (liblcm's eventlog through `teleskill_lcm::Log`),
//! playable with `lcm-logplayer` and readable by any LCM tool with teleskill's `lcm_types/`.
//!
//! Channels: [`STATE_CHANNEL`] (`robot_state_t`), [`WRENCH_CHANNEL`] (`wrench_t`, the contact
//! wrench in the base frame) and [`SKILL_CHANNEL`] (`skill_status_t`, while a skill runs). Event
//! timestamps and `utime` are the wall-clock time the run started plus the simulated time, so
//! the log replays at the simulated rate. Encoding reuses one buffer (no allocation per event).

use nalgebra::{Matrix3, Vector3, Vector6};
use std::path::Path;
use teleskill_lcm::{LcmMessage, Log, RobotState, SkillStatus, Wrench};

pub const STATE_CHANNEL: &str = "TELESKILL_ROBOT_STATE";
pub const WRENCH_CHANNEL: &str = "TELESKILL_WRENCH";
pub const SKILL_CHANNEL: &str = "TELESKILL_SKILL_STATUS";

/// One robot state sample (what `robot_state_t` carries that the simulator knows).
pub struct StateSample<'a> {
    pub t: f64,
    pub q: &'a [f64],
    pub dq: &'a [f64],
    pub tau_cmd: &'a [f64],
    pub rotation: &'a Matrix3<f64>,
    pub position: &'a Vector3<f64>,
    pub wrench: &'a Vector6<f64>,
    /// One of `robot_state_t.MODE_*`.
    pub mode: i8,
    pub status_code: i32,
    pub safety_flags: i32,
}

pub struct LcmLog {
    log: Log,
    path: String,
    t0_us: i64,
    buf: Vec<u8>,
    state: RobotState,
    wrench: Wrench,
    skill: SkillStatus,
    pub events: u64,
}

impl LcmLog {
    pub fn create(path: &Path) -> Result<LcmLog, String> {
        let p = path.to_str().ok_or_else(|| format!("{}: not a UTF-8 path", path.display()))?.to_string();
        let log = Log::create(&p).map_err(|e| format!("{p}: {e}"))?;
        let t0_us = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_micros() as i64).unwrap_or(0);
        Ok(LcmLog {
            log,
            path: p,
            t0_us,
            buf: vec![0u8; 4096],
            state: RobotState::default(),
            wrench: Wrench { frame_id: "base".into(), ..Default::default() },
            skill: SkillStatus::default(),
            events: 0,
        })
    }

    /// The `utime` of simulated time `t` [µs].
    pub fn utime(&self, t: f64) -> i64 {
        self.t0_us + (t * 1e6).round() as i64
    }

    fn put<T: LcmMessage>(log: &mut Log, path: &str, buf: &mut [u8], channel: &str, utime: i64, msg: &T) -> Result<(), String> {
        let n = msg.encode(buf).map_err(|e| format!("{path}: {e}"))?;
        log.write(channel, utime, &buf[..n]).map_err(|e| format!("{path}: {e}"))
    }

    /// Writes one `robot_state_t` and one `wrench_t` (same `utime`).
    pub fn state(&mut self, s: &StateSample) -> Result<(), String> {
        let utime = self.utime(s.t);
        let st = &mut self.state;
        st.utime = utime;
        for j in 0..7 {
            st.q[j] = s.q.get(j).copied().unwrap_or(0.0);
            st.dq[j] = s.dq.get(j).copied().unwrap_or(0.0);
            st.tau_j_d[j] = s.tau_cmd.get(j).copied().unwrap_or(0.0);
            // no joint reference in Cartesian modes: the measured position
            st.q_d[j] = st.q[j];
        }
        for c in 0..3 {
            for r in 0..3 {
                st.o_t_ee[4 * c + r] = s.rotation[(r, c)];
            }
            st.o_t_ee[12 + c] = s.position[c];
            st.o_t_ee[4 * c + 3] = 0.0;
        }
        st.o_t_ee[15] = 1.0;
        for i in 0..6 {
            st.o_f_ext_hat_k[i] = s.wrench[i];
        }
        st.controller_mode = s.mode;
        st.status_code = s.status_code;
        st.safety_flags = s.safety_flags;
        Self::put(&mut self.log, &self.path, &mut self.buf, STATE_CHANNEL, utime, &self.state)?;
        self.wrench.utime = utime;
        for i in 0..6 {
            self.wrench.raw[i] = s.wrench[i];
            self.wrench.filtered[i] = s.wrench[i];
        }
        Self::put(&mut self.log, &self.path, &mut self.buf, WRENCH_CHANNEL, utime, &self.wrench)?;
        self.events += 2;
        Ok(())
    }

    /// Writes one `skill_status_t`.
    pub fn skill(&mut self, t: f64, name: &str, phase: f64, tau: f64, index: i32, length: i32) -> Result<(), String> {
        let utime = self.utime(t);
        if self.skill.skill_name != name {
            self.skill.skill_name = name.to_string();
        }
        self.skill.utime = utime;
        self.skill.phase = phase;
        self.skill.tau = tau;
        self.skill.correction_active = false;
        self.skill.sequence_index = index;
        self.skill.sequence_length = length;
        Self::put(&mut self.log, &self.path, &mut self.buf, SKILL_CHANNEL, utime, &self.skill)?;
        self.events += 1;
        Ok(())
    }
}
