//! `teleskill teleop`: the teleoperation app.
//!
//! Leaders: `touch-sim` (a scripted operator hand on the simulated stylus of the bilateral rig,
//! over a simulated delayed, jittered, lossy link), `touch` (a Touch / Touch X through an
//! OpenHaptics `libHD` loaded at run time: 3D Systems' library, or the project's device
//! simulator `libHD_teleskill_sim.so`, whose scripted hand then follows `--script`), and
//! `spacemouse` (libspnav loaded at run time, connected to spacenavd; rate control, eq 7.32,
//! with the §7.4.2 modes on buttons 0 and 1).
//!
//! Followers: `sim` (the default impedance controller on the built-in Panda simulator, a wall
//! 2 cm below the start for `--script press`) or `franka`: the mapped targets are published
//! over LCM as `teleskill.cartesian_target_t` on `--channel` for the robot-side loop (the
//! cpp/franka app), with no force feedback to the leader (the robot's wrench is not
//! subscribed to).
//!
//! A live status line goes to stderr; recordings to CSV (`--record`, for `teleskill dmp fit
//! --demo`) and/or an LCM log (`--record-lcm`, `demonstration_sample_t`, for `teleskill lcm
//! log-to-csv`). With `--record-button on` the device's record button (Touch: button 2,
//! SpaceMouse: button 2) starts and stops the recording instead of the whole run.

use crate::args::{number, Args};
use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector6};
use std::ffi::CString;
use std::io::Write;
use std::time::{Duration, Instant};
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::teleop::{pose_to_wxyz, TeleopMapping};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, PlaneContact, SimConfig, Simulator, TaskController, Vector7};
use teleskill_teleop::devices::{HdDevice, Spnav, SpnavEvent};
use teleskill_teleop::leader::{LeaderConfig, LeaderOutput, LeaderSide};
use teleskill_teleop::recorder::{LcmLogOptions, RecordRow, Recorder};
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};
use teleskill_teleop::spacemouse::{Mode, SpaceMouseConfig, SpaceMouseFollower};
use teleskill_teleop::{FollowerConfig, FollowerSide, FollowerStatus};

const USAGE: &str = "usage:
  teleskill teleop [--leader touch-sim|touch|spacemouse] [--follower sim|franka]
                   [--script press|reach] [--duration S] [--round-trip S] [--jitter F] [--loss F]
                   [--passivity on|off] [--force-scale K] [--status on|off]
                   [--record OUT.csv] [--record-lcm OUT.lcmlog] [--record-button on|off]
                   [--hd-lib LIB] [--spnav-lib LIB] [--trace OUT.jsonl]
                   [--lcm-url URL] [--channel NAME] [--publish on|off]
Leaders: touch-sim = the simulated Touch moved by a scripted hand (`press` pushes onto a wall
2 cm below the start, `reach` draws a 6 cm curved reach in free space), over a simulated link
(--round-trip, --jitter, --loss); touch = a Touch through the HD library --hd-lib (default
libHD.so; the project's simulator libHD_teleskill_sim.so works too, and then its scripted hand
follows --script), button 1 held = clutch when --clutch button; spacemouse = libspnav
(--spnav-lib, default libspnav.so.0) through spacenavd, buttons 0/1 switch teleoperation /
autonomous / collaboration. Followers: sim = the built-in Panda simulator with the default
impedance controller; franka = targets published over LCM (teleskill.cartesian_target_t on
--channel, default TELESKILL_CARTESIAN_TARGET; --lcm-url, default LCM_DEFAULT_URL) for the
robot-side loop, without force feedback. Real devices run in real time. --publish on (touch-sim
leader, sim follower) runs the session in real time and publishes it on --lcm-url for
`teleskill console`: robot_state_t, controller_status_t, wrench_t every cycle on TELESKILL_*,
teleop_state_t, skill_status_t and operator_status_t (delay, passivity energy) at 50 Hz. It is
a view: the session takes no console commands and says so in operator_status_t.";

const FLAGS: &[&str] = &[
    "leader", "follower", "script", "duration", "round-trip", "jitter", "loss", "passivity", "force-scale", "record", "record-lcm", "record-button", "status", "hd-lib", "spnav-lib", "trace", "lcm-url", "channel", "clutch", "publish",
];

/// Touch button bits (HD_DEVICE_BUTTON_1, _2) and the SpaceMouse record button.
const HD_BUTTON_CLUTCH: i32 = 1;
const HD_BUTTON_RECORD: i32 = 2;
const SPACEMOUSE_RECORD_BUTTON: i32 = 2;

fn on_off(a: &Args, flag: &str, default: bool) -> Result<bool, String> {
    match a.get(flag) {
        None => Ok(default),
        Some("on") => Ok(true),
        Some("off") => Ok(false),
        Some(other) => Err(format!("--{flag}: '{other}' (on, off)")),
    }
}

fn minjerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5), 30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4))
}

/// The scripted operator hand (leader base) at time `t`: position and velocity.
fn hand(script: &str, wall_depth: f64, t: f64) -> (Vector3<f64>, Vector3<f64>) {
    if script == "press" {
        let (m, dm) = minjerk(t - 0.2);
        let depth = -(wall_depth + 0.0146);
        (Vector3::new(0.0, 0.0, depth * m), Vector3::new(0.0, 0.0, depth * dm))
    } else {
        // a curved 6 cm reach over 3 s with an 8 Hz, 0.3 mm tremor
        let w = 2.0 * std::f64::consts::PI * 8.0;
        let (m, dm) = minjerk((t - 0.5) / 3.0);
        let dm = dm / 3.0;
        let tr = if (0.5..3.5).contains(&t) { 3e-4 } else { 0.0 };
        let pi = std::f64::consts::PI;
        (
            Vector3::new(0.06 * m + tr * (w * t).sin(), 0.03 * (pi * m).sin() + tr * (w * t + 1.0).sin(), -0.03 * m + tr * (w * t + 2.0).sin()),
            Vector3::new(0.06 * dm + tr * w * (w * t).cos(), 0.03 * pi * (pi * m).cos() * dm + tr * w * (w * t + 1.0).cos(), -0.03 * dm + tr * w * (w * t + 2.0).cos()),
        )
    }
}

struct Recording {
    recorder: Recorder,
    csv: Option<String>,
    lcm: Option<String>,
    by_button: bool,
}

impl Recording {
    fn new(a: &Args, steps: usize, by_button: bool) -> Result<Option<Recording>, String> {
        let (csv, lcm) = (a.get("record").map(str::to_string), a.get("record-lcm").map(str::to_string));
        if csv.is_none() && lcm.is_none() {
            if by_button {
                return Err("--record-button on needs --record or --record-lcm".into());
            }
            return Ok(None);
        }
        let mut recorder = Recorder::new(steps + 1)?;
        if !by_button {
            recorder.start();
        }
        Ok(Some(Recording { recorder, csv, lcm, by_button }))
    }

    fn finish(mut self) -> Result<(), String> {
        self.recorder.stop();
        let rows = self.recorder.rows().len();
        if let Some(path) = &self.csv {
            let tmp = format!("{path}.part");
            let f = std::fs::File::create(&tmp).map_err(|e| format!("{tmp}: {e}"))?;
            self.recorder.write_csv(std::io::BufWriter::new(f)).map_err(|e| format!("{tmp}: {e}"))?;
            std::fs::rename(&tmp, path).map_err(|e| format!("{path}: {e}"))?;
            println!("teleop: recorded {rows} rows to {path}");
        }
        if let Some(path) = &self.lcm {
            let utime = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_micros() as i64).unwrap_or(0);
            let n = self.recorder.write_lcm_log(path, &LcmLogOptions { channel: "TELEOP_DEMO", leader_channel: Some("TELEOP_LEADER"), demo_id: 0, start_utime: utime })?;
            println!("teleop: recorded {rows} rows ({n} LCM events, channels TELEOP_DEMO and TELEOP_LEADER) to {path}");
        }
        Ok(())
    }
}

/// Paces a loop at 1 kHz on the wall clock (real devices run in real time).
/// Paces a loop at 1 kHz against its start: cycle k starts at k ms.
pub(crate) struct Pacer {
    start: Instant,
    /// Cycles that started more than 2 ms after their slot.
    pub(crate) late: u64,
}

impl Pacer {
    pub(crate) fn new() -> Self {
        Pacer { start: Instant::now(), late: 0 }
    }
    /// Sleeps until cycle `k`'s slot; returns how late the cycle starts against it.
    pub(crate) fn wait_tick(&mut self, k: usize) -> Duration {
        let due = self.start + Duration::from_micros(k as u64 * 1000);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        } else if now - due > Duration::from_millis(2) {
            self.late += 1;
        }
        Instant::now().saturating_duration_since(due)
    }
    pub(crate) fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
}

/// Entry point of `teleskill teleop …`.
pub fn run(argv: &[String]) -> Result<(), String> {
    if argv.first().map(String::as_str) == Some("help") {
        return Err(crate::args::help(USAGE));
    }
    let a = Args::parse_with_help(argv, FLAGS, USAGE)?;
    let leader = a.get("leader").unwrap_or("touch-sim");
    if !matches!(leader, "touch-sim" | "touch" | "spacemouse") {
        return Err(format!("--leader: unknown leader '{leader}' (touch-sim, touch, spacemouse)"));
    }
    let follower = a.get("follower").unwrap_or("sim");
    if !matches!(follower, "sim" | "franka") {
        return Err(format!("--follower: unknown follower '{follower}' (sim, franka)"));
    }
    let script = a.get("script").unwrap_or("press");
    if !matches!(script, "press" | "reach") {
        return Err(format!("--script: unknown script '{script}' (press, reach)"));
    }
    let duration = number(&a, "duration", 5.0, 0.001, 3600.0)?;
    let mut cfg = RigConfig {
        round_trip: number(&a, "round-trip", 0.0, 0.0, 10.0)?,
        jitter: number(&a, "jitter", 0.0, 0.0, 0.99)?,
        loss: number(&a, "loss", 0.0, 0.0, 1.0)?,
        force_scale: number(&a, "force-scale", 0.2, 1e-6, 100.0)?,
        ..RigConfig::default()
    };
    cfg.passivity.enabled = on_off(&a, "passivity", true)?;
    if script == "reach" {
        cfg.wall_depth = 0.5;
    }
    let status = on_off(&a, "status", true)?;
    let by_button = on_off(&a, "record-button", false)?;
    let clutch_by_button = match a.get("clutch").unwrap_or("always") {
        "always" => false,
        "button" => true,
        other => return Err(format!("--clutch: '{other}' (always, button)")),
    };
    let steps = (duration / 1e-3).round() as usize;
    let recording = Recording::new(&a, steps, by_button)?;
    if by_button && leader == "touch-sim" {
        return Err("--record-button on: the touch-sim leader has no buttons; record the whole run".into());
    }
    if on_off(&a, "publish", false)? && (leader, follower) != ("touch-sim", "sim") {
        return Err("--publish on: the simulated session only (--leader touch-sim --follower sim); a device session publishes through its robot side".into());
    }
    let ctx = Ctx { a: &a, script, cfg, steps, status, clutch_by_button };
    match (leader, follower) {
        ("touch-sim", "sim") => touch_sim(&ctx, recording),
        ("touch", "sim") => touch_device(&ctx, recording),
        ("spacemouse", "sim") => spacemouse(&ctx, recording),
        (_, "franka") => {
            if recording.is_some() {
                return Err("--follower franka: record on the robot side (the follower state is not here); --record needs --follower sim".into());
            }
            franka(&ctx, leader)
        }
        _ => unreachable!(),
    }
}

struct Ctx<'a> {
    a: &'a Args,
    script: &'a str,
    cfg: RigConfig,
    steps: usize,
    status: bool,
    clutch_by_button: bool,
}

/// touch-sim → sim: the bilateral rig (simulated time, as fast as it computes).
/// The simulated session, published for `teleskill console` (`--publish on`): the follower's
/// state through the loop core's LCM output (every cycle), the leader and the link at 50 Hz.
struct ConsoleFeed {
    out: teleskill_robot::lcm_out::LcmOutput,
    slow: teleskill_lcm::SlotPublisher,
    teleop: teleskill_lcm::TeleopState,
    skill: teleskill_lcm::SkillStatus,
    status: teleskill_lcm::OperatorStatus,
    pacer: Pacer,
}

impl ConsoleFeed {
    fn new(url: Option<&str>, cfg: &RigConfig) -> Result<ConsoleFeed, String> {
        let out = teleskill_robot::lcm_out::LcmOutput::new(url, "TELESKILL_", 4096, 1e-3).map_err(|e| format!("LCM: {e} (try `teleskill lcm doctor`)"))?;
        let slow = teleskill_lcm::SlotPublisher::spawn(url, &["TELESKILL_TELEOP_STATE", "TELESKILL_SKILL_STATUS", "TELESKILL_OPERATOR_STATUS"], 256).map_err(|e| e.to_string())?;
        let status = teleskill_lcm::OperatorStatus {
            last_seq: -1,
            last_reason: "this teleoperation session is a view: it takes no console commands".into(),
            force_scale: cfg.force_scale,
            force_scale_bounds: [cfg.force_scale; 2],
            mode: teleskill_lcm::OperatorCommand::MODE_TELEOPERATION,
            teleop_delay: 0.5 * cfg.round_trip,
            ..Default::default()
        };
        let skill = teleskill_lcm::SkillStatus { skill_name: "teleoperation".into(), sequence_length: 1, ..Default::default() };
        let teleop = teleskill_lcm::TeleopState { mode: teleskill_lcm::TeleopState::MODE_POSITION, clutch_engaged: true, ..Default::default() };
        Ok(ConsoleFeed { out, slow, teleop, skill, status, pacer: Pacer::new() })
    }

    /// Waits for cycle `k`'s 1 kHz slot (the session runs in real time while published).
    fn wait(&mut self, k: usize) {
        self.pacer.wait_tick(k);
    }

    fn publish(&mut self, k: usize, rig: &BilateralRig, s: &RigSample, compute_ns: u64) {
        use teleskill_robot::{ModeKind, Phase};
        let mut tau = [0.0; 7];
        tau.copy_from_slice(rig.output.tau.as_slice());
        let st = &crate::robot_cmd::state_of(&rig.sim, &tau);
        let report = teleskill_robot::lcm_out::CycleReport {
            tau: st.tau_j_d,
            phase: Phase::Running,
            mode: ModeKind::Follow,
            controller_status: s.controller_status.map_or(-1, |c| c as i32),
            safety_flags: rig.output.safety_flags,
            compute_ns,
        };
        self.out.publish(st, &report);
        if k % 20 != 0 {
            return;
        }
        let utime = teleskill_lcm::slots::utime_now();
        self.teleop.utime = utime;
        self.teleop.leader_position = s.stylus.into();
        self.teleop.leader_twist = [s.stylus_velocity.x, s.stylus_velocity.y, s.stylus_velocity.z, 0.0, 0.0, 0.0];
        self.teleop.force_feedback = s.device_force.into();
        self.skill.utime = utime;
        let o = &mut self.status;
        o.utime = utime;
        crate::robot_cmd::control_status(o, &rig.output);
        // a view: the stiffness is not the operator's to set
        (o.stiffness_target, o.stiffness_bounds) = (o.stiffness, [o.stiffness[0]; 2]);
        o.force_limit = rig.controller.config().safety.max_contact_force;
        o.passivity_energy = s.energy;
        self.slow.push(0, &self.teleop);
        self.slow.push(1, &self.skill);
        self.slow.push(2, &self.status);
    }

    fn finish(self) {
        let _ = self.out.flush(Duration::from_secs(1));
        let _ = self.slow.flush(Duration::from_secs(1));
    }
}

fn touch_sim(ctx: &Ctx<'_>, mut recording: Option<Recording>) -> Result<(), String> {
    let cfg = ctx.cfg;
    let mut rig = BilateralRig::new(cfg)?;
    let mut s = RigSample::default();
    let mut peak_force: f64 = 0.0;
    let mut feed = if on_off(ctx.a, "publish", false)? { Some(ConsoleFeed::new(ctx.a.get("lcm-url"), &cfg)?) } else { None };
    if feed.is_some() {
        println!("teleop: publishing the session in real time on TELESKILL_* for `teleskill console`");
    }
    for k in 0..ctx.steps {
        let t = k as f64 * 1e-3;
        let (h, hv) = hand(ctx.script, cfg.wall_depth, t);
        if let Some(f) = feed.as_mut() {
            f.wait(k);
        }
        let started = Instant::now();
        rig.step(&h, &hv, true, &mut s);
        if let Some(f) = feed.as_mut() {
            f.publish(k, &rig, &s, started.elapsed().as_nanos() as u64);
        }
        peak_force = peak_force.max(s.wrench[2]);
        if let Some(r) = recording.as_mut() {
            r.recorder.push(&RecordRow::from_rig(&s));
        }
        if ctx.status && k % 500 == 0 {
            eprint!(
                "\rt {:6.2} s | contact {:6.2} N | device {:5.2} N | energy {:+.4} J | follower {:?} | controller {:?}   ",
                s.time, s.wrench[2], s.device_force.norm(), s.energy, s.follower_status.unwrap_or(FollowerStatus::NoLeader), s.controller_status.unwrap_or(teleskill_control::Status::Working)
            );
        }
    }
    if ctx.status {
        eprintln!();
    }
    if let Some(f) = feed {
        f.finish();
    }
    println!("teleop: {:.3} s simulated, final contact {:.2} N (peak {:.2} N), device {:.2} N, energy {:+.4} J", ctx.steps as f64 * 1e-3, s.wrench[2], peak_force, s.device_force.norm(), s.energy);
    recording.map_or(Ok(()), Recording::finish)
}

/// The follower half of the rig in process (no link): FollowerSide → impedance controller →
/// built-in Panda simulator, a wall `wall_depth` below the start.
struct SimFollower {
    sim: Simulator,
    controller: TaskController,
    side: FollowerSide,
    input: ControlInput,
    output: ControlOutput,
    start: Vector3<f64>,
}

impl SimFollower {
    fn new(cfg: &RigConfig) -> Result<Self, String> {
        let model = teleskill::panda::panda();
        let q0 = teleskill::panda::Q_READY;
        let probe = Simulator::new(&model, SimConfig::default(), &q0).map_err(|e| e.to_string())?;
        let (r0, p0) = probe.tip();
        let (q_start, p0) = (quaternion_from_matrix(r0), *p0);
        let mut plane = PlaneContact::horizontal(p0.z - cfg.wall_depth);
        plane.stiffness = cfg.wall_stiffness;
        plane.damping = cfg.wall_damping;
        let sim = Simulator::new(&model, SimConfig { plane: Some(plane), ..SimConfig::default() }, &q0).map_err(|e| e.to_string())?;
        let controller = TaskController::new(&model, ControllerConfig::panda(&model)).map_err(|e| e.to_string())?;
        let side = FollowerSide::new(FollowerConfig { position_scale: cfg.position_scale, passivity: cfg.passivity, ..FollowerConfig::default() }, p0, q_start).map_err(|e| e.to_string())?;
        Ok(SimFollower { sim, controller, side, input: ControlInput::at_rest(&q0, p0, q_start), output: ControlOutput::default(), start: p0 })
    }

    /// One tick; returns (feedback packet, tool position, orientation, twist, f_ext, status).
    #[allow(clippy::type_complexity)]
    fn step(&mut self, t: f64, dt: f64) -> (teleskill_teleop::FeedbackPacket, Vector3<f64>, UnitQuaternion<f64>, Vector6<f64>, Vector6<f64>, FollowerStatus) {
        let (r, p) = self.sim.tip();
        let (q, p) = (quaternion_from_matrix(r), *p);
        let twist: Vector6<f64> = self.sim.dynamics().jacobian.matrix * self.sim.dq;
        let f_ext = self.sim.measured_wrench();
        let fs = self.side.step(t, dt, &p, &q, &twist, &f_ext, &mut self.input);
        self.input.time = t;
        self.input.q = Vector7::from_column_slice(self.sim.q.as_slice());
        self.input.dq = Vector7::from_column_slice(self.sim.dq.as_slice());
        self.input.wrench_ext = f_ext;
        let _ = self.controller.step(&self.input, &mut self.output);
        let _ = self.sim.step(&self.output.tau);
        (self.side.feedback_packet(t, &f_ext), p, q, twist, f_ext, fs)
    }
}

fn status_line(on: bool, k: usize, text: impl FnOnce() -> String) {
    if on && k % 500 == 0 {
        eprint!("\r{}   ", text());
        let _ = std::io::stderr().flush();
    }
}

/// touch (libHD) → sim, in real time.
fn touch_device(ctx: &Ctx<'_>, mut recording: Option<Recording>) -> Result<(), String> {
    let lib = ctx.a.get("hd-lib").unwrap_or("libHD.so");
    let dev = HdDevice::open(lib)?;
    let cfg = ctx.cfg;
    let mut lc = LeaderConfig::touch();
    lc.max_force = dev.max_force();
    lc.force_scale = cfg.force_scale;
    lc.passivity = cfg.passivity;
    let mut leader = LeaderSide::new(lc).map_err(|e| e.to_string())?;
    let mut fol = SimFollower::new(&cfg)?;
    let scripted = dev.is_simulator();
    if scripted {
        println!("teleop: {lib} is the teleskill HD simulator; its hand follows --script {}", ctx.script);
    }
    let mut out = LeaderOutput::default();
    let mut pacer = Pacer::new();
    let (mut peak, mut last_contact, mut last_force) = (0.0f64, 0.0, Vector3::zeros());
    let mut prev_buttons = 0;
    let mut moved = Vector3::zeros();
    for k in 0..ctx.steps {
        pacer.wait_tick(k);
        let t = k as f64 * 1e-3;
        if scripted {
            let (h, hv) = hand(ctx.script, cfg.wall_depth, t);
            dev.sim_set_hand(&h.into(), &hv.into(), cfg.hand_stiffness, cfg.hand_damping);
        }
        let (st, err) = dev.read();
        if !err.is_empty() {
            return Err(format!("{lib}: {err}"));
        }
        let orientation = pose_to_wxyz(&st.transform).map_or(UnitQuaternion::identity(), |(_, q)| UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])));
        let clutch = !ctx.clutch_by_button || st.buttons & HD_BUTTON_CLUTCH != 0;
        let pkt = leader.step(t, 1e-3, &Vector3::from(st.position), &orientation, &Vector3::from(st.velocity), clutch, &mut out);
        dev.set_force(&out.force.into());
        fol.side.receive(&pkt, t);
        let (fb, p, q, twist, f_ext, fs) = fol.step(t, 1e-3);
        leader.receive(&fb, t);
        peak = peak.max(f_ext[2]);
        last_contact = f_ext[2];
        last_force = out.force;
        moved = p - fol.start;
        if let Some(r) = recording.as_mut() {
            if r.by_button {
                r.recorder.button(st.buttons & HD_BUTTON_RECORD != 0, t);
            }
            r.recorder.push(&RecordRow {
                time: t,
                follower_position: p,
                follower_orientation: q,
                follower_twist: twist,
                follower_wrench: f_ext,
                leader_position: Vector3::from(st.position),
                leader_orientation: orientation,
                leader_velocity: Vector3::from(st.velocity),
                leader_force: out.force,
            });
        }
        prev_buttons = st.buttons;
        status_line(ctx.status, k, || format!("t {t:6.2} s | stylus z {:+7.2} mm | contact {:6.2} N | device {:5.2} N | follower {fs:?} | servo ticks {} | late {}", st.position[2] * 1e3, f_ext[2], out.force.norm(), st.ticks, pacer.late));
    }
    if ctx.status {
        eprintln!();
    }
    let (st, _) = dev.read();
    drop(dev);
    println!(
        "teleop: touch {:.3} s real time ({:.3} s wall), final contact {:.2} N (peak {:.2} N), device {:.2} N, follower moved [{:+.4}, {:+.4}, {:+.4}] m, servo ticks {}, clamped {}, buttons {prev_buttons}, late ticks {}",
        ctx.steps as f64 * 1e-3, pacer.elapsed(), last_contact, peak, last_force.norm(), moved.x, moved.y, moved.z, st.ticks, st.clamped, pacer.late
    );
    recording.map_or(Ok(()), Recording::finish)
}

/// spacemouse (libspnav) → sim, in real time. `--trace` writes one JSON line per event batch
/// and every 50 ms: time, raw reading, drift estimate, twist, mode, target and tool pose.
fn spacemouse(ctx: &Ctx<'_>, mut recording: Option<Recording>) -> Result<(), String> {
    let lib = ctx.a.get("spnav-lib").unwrap_or("libspnav.so.0");
    let mut sm = Spnav::open(lib)?;
    let mut fo = SpaceMouseFollower::new(SpaceMouseConfig::default(), Matrix3::identity())?;
    let mut trace = match ctx.a.get("trace") {
        Some(p) => Some(std::io::BufWriter::new(std::fs::File::create(p).map_err(|e| format!("{p}: {e}"))?)),
        None => None,
    };
    println!("teleop: spacemouse connected through {lib}");
    let _ = std::io::stdout().flush();
    let mut pacer = Pacer::new();
    let mut s = fo.step(0.0);
    for k in 0..ctx.steps {
        pacer.wait_tick(k);
        let t = k as f64 * 1e-3;
        let mut events = 0;
        while let Some(ev) = sm.poll() {
            events += 1;
            match ev {
                SpnavEvent::Motion(c) => fo.filter.motion(&c),
                SpnavEvent::Button { number, pressed } => {
                    if number >= 0 {
                        fo.filter.button(number as usize, pressed, t);
                    }
                    if number == SPACEMOUSE_RECORD_BUTTON {
                        if let Some(r) = recording.as_mut().filter(|r| r.by_button) {
                            r.recorder.button(pressed, t);
                        }
                    }
                }
            }
        }
        s = fo.step(1e-3);
        if let Some(r) = recording.as_mut() {
            r.recorder.push(&RecordRow {
                time: t,
                follower_position: s.position,
                follower_orientation: s.orientation,
                follower_twist: s.twist,
                follower_wrench: fo.sim.measured_wrench(),
                leader_position: Vector3::zeros(),
                leader_orientation: UnitQuaternion::identity(),
                leader_velocity: Vector3::new(s.twist[0], s.twist[1], s.twist[2]),
                leader_force: Vector3::zeros(),
            });
        }
        if let Some(w) = trace.as_mut() {
            if events > 0 || k % 50 == 0 {
                let d = s.position - fo.start_position;
                let dt = s.target_position - fo.start_position;
                let rot = (s.orientation * fo.start_orientation.inverse()).scaled_axis();
                let rot_t = (s.target_orientation * fo.start_orientation.inverse()).scaled_axis();
                let f = &fo.filter;
                let rec = recording.as_ref().is_some_and(|r| r.recorder.is_recording());
                writeln!(
                    w,
                    "{{\"t\": {t:.4}, \"events\": {events}, \"raw\": [{}], \"bias\": [{}], \"twist\": [{}], \"mode\": {}, \"presses\": {}, \"bounces\": {}, \"target\": [{}], \"position\": [{}], \"target_rotation\": [{}], \"rotation\": [{}], \"recording\": {rec}}}",
                    join(f.raw.as_slice()), join(f.bias.as_slice()), join(s.twist.as_slice()), s.mode as i32, f.presses, f.bounces, join(dt.as_slice()), join(d.as_slice()), join(rot_t.as_slice()), join(rot.as_slice())
                )
                .map_err(|e| e.to_string())?;
            }
        }
        status_line(ctx.status, k, || {
            let d = (s.position - fo.start_position) * 1e3;
            format!("t {t:6.2} s | mode {:?} | moved [{:+6.1}, {:+6.1}, {:+6.1}] mm | controller {:?} | late {}", s.mode, d.x, d.y, d.z, s.controller_status, pacer.late)
        });
    }
    if ctx.status {
        eprintln!();
    }
    if let Some(mut w) = trace {
        w.flush().map_err(|e| e.to_string())?;
    }
    let d = s.position - fo.start_position;
    println!("teleop: spacemouse {:.3} s real time, mode {:?}, follower moved [{:+.4}, {:+.4}, {:+.4}] m, presses {}, bounces {}, late ticks {}", ctx.steps as f64 * 1e-3, s.mode, d.x, d.y, d.z, fo.filter.presses, fo.filter.bounces, pacer.late);
    if s.mode == Mode::Collaboration {
        println!("teleop: ended in collaboration mode");
    }
    recording.map_or(Ok(()), Recording::finish)
}

fn join(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.10e}")).collect::<Vec<_>>().join(",")
}

/// any leader → franka: the mapped targets published over LCM (`cartesian_target_t`), paced
/// at 1 kHz; the start pose is the built-in Panda's ready pose (the robot-side loop takes
/// the target relative to where it holds the robot). No force feedback.
fn franka(ctx: &Ctx<'_>, leader: &str) -> Result<(), String> {
    use teleskill_lcm::{CartesianTarget, Lcm};
    let channel = ctx.a.get("channel").unwrap_or("TELESKILL_CARTESIAN_TARGET");
    let c_channel = CString::new(channel).map_err(|_| "--channel: contains a NUL byte".to_string())?;
    if channel.is_empty() {
        return Err("--channel: empty".into());
    }
    let lcm = Lcm::new(ctx.a.get("lcm-url")).map_err(|e| format!("LCM: {e} (try `teleskill lcm doctor`)"))?;
    let model = teleskill::panda::panda();
    let probe = Simulator::new(&model, SimConfig::default(), &teleskill::panda::Q_READY).map_err(|e| e.to_string())?;
    let (r0, p0) = probe.tip();
    let (q0, p0) = (quaternion_from_matrix(r0), *p0);
    let mut mapping = TeleopMapping::new(Matrix3::identity(), ctx.cfg.position_scale, 1.0, p0, q0);
    enum Source {
        Script,
        Touch(HdDevice),
        Mouse(Spnav, SpaceMouseFollower),
    }
    let mut src = match leader {
        "touch-sim" => Source::Script,
        "touch" => Source::Touch(HdDevice::open(ctx.a.get("hd-lib").unwrap_or("libHD.so"))?),
        _ => Source::Mouse(Spnav::open(ctx.a.get("spnav-lib").unwrap_or("libspnav.so.0"))?, SpaceMouseFollower::new(SpaceMouseConfig::default(), Matrix3::identity())?),
    };
    let mut buf = vec![0u8; 512];
    let mut pacer = Pacer::new();
    let mut sent = 0u64;
    let mut target = (p0, q0);
    for k in 0..ctx.steps {
        pacer.wait_tick(k);
        let t = k as f64 * 1e-3;
        target = match &mut src {
            Source::Script => {
                let (h, _) = hand(ctx.script, ctx.cfg.wall_depth, t);
                mapping.update(&h, &UnitQuaternion::identity(), true)
            }
            Source::Touch(dev) => {
                if dev.is_simulator() {
                    let (h, hv) = hand(ctx.script, ctx.cfg.wall_depth, t);
                    dev.sim_set_hand(&h.into(), &hv.into(), ctx.cfg.hand_stiffness, ctx.cfg.hand_damping);
                }
                let (st, _) = dev.read();
                let clutch = !ctx.clutch_by_button || st.buttons & HD_BUTTON_CLUTCH != 0;
                mapping.update(&Vector3::from(st.position), &UnitQuaternion::identity(), clutch)
            }
            Source::Mouse(sm, fo) => {
                while let Some(ev) = sm.poll() {
                    match ev {
                        SpnavEvent::Motion(c) => fo.filter.motion(&c),
                        SpnavEvent::Button { number, pressed } if number >= 0 => {
                            fo.filter.button(number as usize, pressed, t);
                        }
                        _ => {}
                    }
                }
                // the rate-control target only (the simulated arm of `fo` is not the robot)
                let s = fo.step(1e-3);
                (s.target_position - fo.start_position + p0, s.target_orientation * fo.start_orientation.inverse() * q0)
            }
        };
        let utime = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_micros() as i64).unwrap_or(0);
        let (p, q) = target;
        let msg = CartesianTarget { utime, position: [p.x, p.y, p.z], orientation: [q.w, q.i, q.j, q.k], ..Default::default() };
        lcm.publish_message(&c_channel, &msg, &mut buf).map_err(|e| format!("LCM publish on {channel}: {e}"))?;
        sent += 1;
        status_line(ctx.status, k, || format!("t {t:6.2} s | target [{:+.4}, {:+.4}, {:+.4}] m | sent {sent} on {channel} | late {}", p.x, p.y, p.z, pacer.late));
    }
    if ctx.status {
        eprintln!();
    }
    let d = target.0 - p0;
    println!("teleop: franka follower: {sent} cartesian_target_t on {channel} ({}), target moved [{:+.4}, {:+.4}, {:+.4}] m, late ticks {}", lcm.url(), d.x, d.y, d.z, pacer.late);
    Ok(())
}
