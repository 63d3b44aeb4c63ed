//! `teleskill robot sim`: the robot side of a lab set-up, with no hardware. The robot loop core
//! ([`teleskill_robot::RobotLoop`]) drives the built-in Panda simulator in real time at 1 kHz and
//! speaks LCM like a robot driver would: per cycle `robot_state_t`, `controller_status_t` and
//! `wrench_t` (the core's own output), at 50 Hz `skill_status_t`, `teleop_state_t` and
//! `operator_status_t`; it takes the operator console's `operator_command_t` through the
//! [`OperatorGate`] (validated against this side's bounds, ramped, answered in the status).
//!
//! The task: autonomous and collaboration modes sweep a surface 1 cm below the start (an
//! impedance target 5 mm under it moving ±3 cm along x every 6 s), teleoperation follows a
//! scripted operator hand (a 2 cm circle in the same plane) through the core's follower mode,
//! with the contact force fed back scaled by the force-feedback scale.

use crate::args::Args;
use crate::args::number;
use crate::teleop_cmd::Pacer;
use nalgebra::{UnitQuaternion, Vector3};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;
use teleskill::spatial::Pose;
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::{ControlOutput, PlaneContact, SimConfig, Simulator, Vector7};
use teleskill_lcm::{Lcm, OperatorCommand, OperatorStatus, SkillStatus, SlotPublisher, TeleopState};
use teleskill_robot::lcm_out::LcmOutput;
use teleskill_robot::operator::{OperatorAction, OperatorBounds, OperatorGate, OperatorMode};
use teleskill_robot::{pose_to_column_major, LoopConfig, LoopOutput, Phase, RobotLoop, RobotState};
use teleskill_teleop::recorder::{RecordRow, Recorder};

const USAGE: &str = "usage:
  teleskill robot sim [--duration S] [--lcm-url URL] [--prefix P] [--record-dir DIR]
                      [--stiffness-min N/m] [--stiffness-max N/m]
The robot loop core on the built-in Panda simulator, in real time at 1 kHz, over LCM:
publishes <P>ROBOT_STATE, <P>CONTROLLER_STATUS, <P>WRENCH every cycle and <P>SKILL_STATUS,
<P>TELEOP_STATE, <P>OPERATOR_STATUS at 50 Hz; takes teleskill.operator_command_t on
<P>OPERATOR_COMMAND (P defaults to TELESKILL_), validated against the stiffness bounds
(default 100-3000 N/m) and the force-feedback scale bounds 0-1, ramped, answered in
OPERATOR_STATUS. A recording started by the console is written to DIR/demo-<utime>.csv
(default: the current directory) when it stops. Runs for --duration seconds (default 3600).";

const FLAGS: &[&str] = &["duration", "lcm-url", "prefix", "record-dir", "stiffness-min", "stiffness-max"];

/// Rate of the 50 Hz messages, in cycles.
const SLOW_EVERY: usize = 20;
const SWEEP_PERIOD: f64 = 6.0;

pub fn run(argv: &[String]) -> Result<(), String> {
    match argv.first().map(String::as_str) {
        Some("sim") => sim(&argv[1..]),
        Some("help") | Some("-h") | Some("--help") => Err(crate::args::help(USAGE)),
        _ => Err(format!("robot needs a subcommand: sim\n\n{USAGE}")),
    }
}

/// The simulator's state in libfranka's shape, with `tau_cmd` as the last commanded torque and
/// the measured external wrench as `O_F_ext_hat_K`.
pub(crate) fn state_of(sim: &Simulator, tau_cmd: &[f64; 7]) -> RobotState {
    let mut s = RobotState::at_rest(sim.time, [0.0; 7]);
    s.q.copy_from_slice(sim.q.as_slice());
    s.dq.copy_from_slice(sim.dq.as_slice());
    s.tau_j_d = *tau_cmd;
    let (r, p) = sim.tip();
    s.o_t_ee = pose_to_column_major(&Pose::new(*r, *p));
    let w = sim.measured_wrench();
    s.o_f_ext_hat_k.copy_from_slice(w.as_slice());
    s
}

/// The controller's part of `operator_status_t` from one step's output: the stiffness acting
/// now, the contact wrench the impedance law commands in `o_f_ext_hat_k`'s convention (what the
/// environment exerts at equilibrium, K (p − p_d)), and the tracking error |p − p_d|, |e_o|.
pub(crate) fn control_status(o: &mut OperatorStatus, c: &ControlOutput) {
    let (k, e) = (&c.stiffness, &c.pose_error);
    o.stiffness = [k[0], k[1], k[2]];
    for i in 0..6 {
        o.commanded_wrench[i] = k[i] * e[i];
    }
    o.tracking_error = [e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm()];
}

/// The commands the LCM thread received, for the control loop to take between cycles.
struct CommandInbox {
    rx: mpsc::Receiver<OperatorCommand>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl CommandInbox {
    fn start(url: Option<&str>, channel: &str) -> Result<CommandInbox, String> {
        let mut lcm = Lcm::new(url).map_err(|e| e.to_string())?;
        let (tx, rx) = mpsc::sync_channel::<OperatorCommand>(256);
        lcm.subscribe_message::<OperatorCommand, _>(channel, move |ch, msg, _| match msg {
            // a full inbox drops the command: the console sees no answer for its seq and says so
            Ok(m) => {
                let _ = tx.try_send(m);
            }
            Err(e) => eprintln!("robot sim: {ch}: {e} (ignored)"),
        })
        .map_err(|e| e.to_string())?;
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                if lcm.handle_timeout(50).is_err() {
                    break;
                }
            }
        });
        Ok(CommandInbox { rx, stop, thread: Some(thread) })
    }
}

impl Drop for CommandInbox {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Task {
    start: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    surface_z: f64,
}

impl Task {
    /// The sweep target at time `t` (autonomous / collaboration) and its phase (1 → 0).
    fn sweep(&self, t: f64) -> (Vector3<f64>, f64) {
        let s = (t % SWEEP_PERIOD) / SWEEP_PERIOD;
        let x = 0.03 * (2.0 * std::f64::consts::PI * s).sin();
        (Vector3::new(self.start.x + x, self.start.y, self.surface_z - 0.005), 1.0 - s)
    }
    /// The scripted operator hand (teleoperation): a 2 cm circle on the surface.
    fn hand(&self, t: f64) -> Vector3<f64> {
        let w = 2.0 * std::f64::consts::PI / 4.0;
        Vector3::new(self.start.x + 0.02 * (w * t).sin(), self.start.y + 0.02 * (1.0 - (w * t).cos()), self.surface_z - 0.005)
    }
}

/// A histogram of microseconds (10 µs bins up to 20 ms, one overflow bin), allocated once; the
/// loop records into it without allocating.
struct Histogram {
    bins: Vec<u64>,
    max: f64,
}

impl Histogram {
    const BIN_US: f64 = 10.0;
    fn new() -> Self {
        Histogram { bins: vec![0; 2001], max: 0.0 }
    }
    fn record(&mut self, us: f64) {
        let i = ((us.max(0.0) / Self::BIN_US) as usize).min(self.bins.len() - 1);
        self.bins[i] += 1;
        self.max = self.max.max(us);
    }
    /// The upper edge of the bin holding the `p`-th percentile [µs].
    fn percentile(&self, p: f64) -> f64 {
        let n: u64 = self.bins.iter().sum();
        let want = ((p / 100.0) * n as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (i, c) in self.bins.iter().enumerate() {
            seen += c;
            if seen >= want {
                return (i + 1) as f64 * Self::BIN_US;
            }
        }
        self.max
    }
    fn summary(&self) -> String {
        format!("{{\"p50\": {}, \"p99\": {}, \"p99.9\": {}, \"max\": {:.1}}}", self.percentile(50.0), self.percentile(99.0), self.percentile(99.9), self.max)
    }
}

fn write_recording(rec: &Recorder, dir: &str) -> Result<String, String> {
    let utime = teleskill_lcm::slots::utime_now();
    let path = std::path::Path::new(dir).join(format!("demo-{utime}.csv"));
    let tmp = path.with_extension("csv.part");
    let f = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    rec.write_csv(std::io::BufWriter::new(f)).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path.display().to_string())
}

fn sim(argv: &[String]) -> Result<(), String> {
    let a = Args::parse_with_help(argv, FLAGS, USAGE)?;
    let duration = number(&a, "duration", 3600.0, 0.01, 86_400.0)?;
    let url = a.get("lcm-url");
    let prefix = a.get("prefix").unwrap_or("TELESKILL_");
    if prefix.is_empty() || prefix.len() > 64 || !prefix.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(format!("--prefix '{prefix}': 1-64 characters of A-Z, a-z, 0-9 and _"));
    }
    let record_dir = a.get("record-dir").unwrap_or(".").to_string();
    if !std::path::Path::new(&record_dir).is_dir() {
        return Err(format!("--record-dir {record_dir}: not a directory"));
    }
    let bounds = OperatorBounds { stiffness: [number(&a, "stiffness-min", 100.0, 0.0, 1e5)?, number(&a, "stiffness-max", 3000.0, 0.0, 1e5)?], ..OperatorBounds::default() };
    bounds.validate()?;

    let model = teleskill::panda::panda();
    let q0 = teleskill::panda::Q_READY;
    let probe = Simulator::new(&model, SimConfig::default(), &q0).map_err(|e| e.to_string())?;
    let (r0, p0) = probe.tip();
    let task = Task { start: *p0, orientation: quaternion_from_matrix(r0), surface_z: p0.z - 0.01 };
    let plane = PlaneContact::horizontal(task.surface_z);
    let mut sim = Simulator::new(&model, SimConfig { plane: Some(plane), ..SimConfig::default() }, &q0).map_err(|e| e.to_string())?;
    let cfg = LoopConfig::franka(&model);
    let rot_stiffness = [cfg.controller.impedance.stiffness[3], cfg.controller.impedance.stiffness[4], cfg.controller.impedance.stiffness[5]];
    let k0 = cfg.controller.impedance.stiffness[0];
    let force_limit = cfg.controller.safety.max_contact_force;
    let mut core = RobotLoop::new(&model, cfg).map_err(|e| e.to_string())?;
    let output = LcmOutput::new(url, prefix, 4096, 1e-3).map_err(|e| e.to_string())?;
    core.set_lcm_output(Some(output));
    let slow_names = [format!("{prefix}SKILL_STATUS"), format!("{prefix}TELEOP_STATE"), format!("{prefix}OPERATOR_STATUS")];
    let refs: Vec<&str> = slow_names.iter().map(String::as_str).collect();
    let slow = SlotPublisher::spawn(url, &refs, 256).map_err(|e| e.to_string())?;
    let inbox = CommandInbox::start(url, &format!("{prefix}OPERATOR_COMMAND"))?;
    let mut gate = OperatorGate::new(bounds, [k0; 3], 0.2, OperatorMode::Autonomous)?;

    let steps = (duration / 1e-3).round() as usize;
    let record_capacity = steps.clamp(1, 600_000);
    let mut recorder = Recorder::new(record_capacity)?;
    let mut out = LoopOutput::default();
    let mut tau = [0.0; 7];
    let mut skill = SkillStatus { skill_name: "surface sweep".into(), tau: SWEEP_PERIOD, sequence_length: 1, ..Default::default() };
    let mut teleop = TeleopState { mode: TeleopState::MODE_DISABLED, leader_orientation: [1.0, 0.0, 0.0, 0.0], ..Default::default() };
    let mut status = OperatorStatus::default();
    let o = task.orientation.into_inner();
    let o = [o.w, o.i, o.j, o.k];
    core.start(&state_of(&sim, &tau)).map_err(|e| e.to_string())?;
    core.set_impedance_target(&task.sweep(0.0).0.into(), &o).map_err(|e| e.to_string())?;
    println!("robot sim: running {duration} s at 1 kHz; LCM channels {prefix}*, commands on {prefix}OPERATOR_COMMAND");
    let (mut wake, mut compute) = (Histogram::new(), Histogram::new());
    let mut pacer = Pacer::new();
    let mut refused = 0u64;
    for k in 0..steps {
        let lateness = pacer.wait_tick(k);
        // how late this cycle started against its 1 kHz slot (after the first second: start-up
        // pays page faults and the LCM threads' start)
        let warm = k >= 1000;
        if warm {
            wake.record(lateness.as_secs_f64() * 1e6);
        }
        let t = k as f64 * 1e-3;
        // --- operator commands, between cycles
        loop {
            let cmd = match inbox.rx.try_recv() {
                Ok(c) => c,
                Err(mpsc::TryRecvError::Empty) => break,
                Err(mpsc::TryRecvError::Disconnected) => {
                    // the console can no longer reach this robot: stop compliantly, once
                    if core.phase() == Phase::Running {
                        eprintln!("robot sim: the LCM command thread ended; compliant stop");
                        core.request_stop();
                    }
                    break;
                }
            };
            match gate.apply(&cmd, pacer.elapsed()) {
                Ok(OperatorAction::Stop) => core.request_stop(),
                Ok(OperatorAction::Record(true)) => recorder.start(),
                Ok(OperatorAction::Record(false)) if recorder.is_recording() => {
                    recorder.stop();
                    // written on its own thread: the 1 kHz loop does not wait for the disk
                    // the full buffer goes to the writer, a fresh one (reserved, untouched
                    // pages) takes its place
                    let rows = std::mem::replace(&mut recorder, Recorder::new(record_capacity)?);
                    let dir = record_dir.clone();
                    let _ = std::thread::Builder::new().name("robot-sim-record".into()).spawn(move || match write_recording(&rows, &dir) {
                        Ok(p) => println!("robot sim: recorded {} rows to {p}", rows.rows().len()),
                        Err(e) => eprintln!("robot sim: recording not written: {e}"),
                    });
                }
                Ok(_) => {}
                Err(reason) => {
                    refused += 1;
                    if refused <= 100 {
                        eprintln!("robot sim: command #{} refused: {reason}", cmd.seq);
                    }
                }
            }
        }
        gate.ramp(1e-3);
        let ks = gate.stiffness();
        let _ = core.set_stiffness([ks[0], ks[1], ks[2], rot_stiffness[0], rot_stiffness[1], rot_stiffness[2]]);
        // --- the reference of the selected mode
        let hand = task.hand(t);
        if core.phase() == Phase::Running {
            let r = match gate.mode() {
                OperatorMode::Teleoperation => core.set_follow_target(&hand.into(), &o, t),
                _ => core.set_impedance_target(&task.sweep(t).0.into(), &o),
            };
            if let Err(e) = r {
                return Err(format!("robot sim: {e}"));
            }
        }
        let state = state_of(&sim, &tau);
        core.step(&state, &mut out);
        tau = out.tau;
        if warm {
            compute.record(out.compute_ns as f64 * 1e-3);
        }
        sim.step(&Vector7::from_column_slice(&out.tau)).map_err(|e| format!("robot sim: simulator: {e}"))?;
        let f_ext = nalgebra::Vector6::from_column_slice(&state.o_f_ext_hat_k);
        if recorder.is_recording() {
            let (r, p) = sim.tip();
            recorder.push(&RecordRow {
                time: t,
                follower_position: *p,
                follower_orientation: quaternion_from_matrix(r),
                follower_twist: out.control.velocity,
                follower_wrench: f_ext,
                leader_position: hand,
                leader_orientation: task.orientation,
                leader_velocity: Vector3::zeros(),
                leader_force: -f_ext.fixed_rows::<3>(0) * gate.force_scale(),
            });
        }
        if k % SLOW_EVERY == 0 {
            let utime = teleskill_lcm::slots::utime_now();
            let (_, phase) = task.sweep(t);
            let teleoperated = gate.mode() == OperatorMode::Teleoperation;
            skill.utime = utime;
            skill.phase = if teleoperated { 0.0 } else { phase };
            skill.correction_active = gate.mode() == OperatorMode::Collaboration;
            skill.skill_name.clear();
            skill.skill_name.push_str(if teleoperated { "teleoperation" } else { "surface sweep" });
            teleop.utime = utime;
            teleop.leader_position = hand.into();
            teleop.clutch_engaged = teleoperated;
            teleop.mode = if teleoperated { TeleopState::MODE_POSITION } else { TeleopState::MODE_DISABLED };
            for i in 0..3 {
                teleop.force_feedback[i] = if teleoperated { -gate.force_scale() * f_ext[i] } else { 0.0 };
            }
            gate.fill_status(&mut status);
            status.utime = utime;
            // what acts: the controller's own (filtered) stiffness, not the gate's set-point
            control_status(&mut status, &out.control);
            status.force_limit = force_limit;
            status.teleop_delay = 0.0;
            // the scripted hand has no passivity observer: nothing to report
            status.passivity_energy = f64::NAN;
            slow.push(0, &skill);
            slow.push(1, &teleop);
            slow.push(2, &status);
        }
    }
    drop(inbox);
    if refused > 100 {
        eprintln!("robot sim: {refused} commands refused in all (the first 100 printed)");
    }
    let _ = slow.flush(Duration::from_secs(1));
    if let Some(l) = core.lcm_output() {
        let _ = l.flush(Duration::from_secs(1));
    }
    println!("robot sim: {duration} s done, {} cycles started > 2 ms late, phase {:?}", pacer.late, core.phase());
    // after the first second of the run
    println!("robot sim: timing {{\"wake_late_us\": {}, \"compute_us\": {}}}", wake.summary(), compute.summary());
    Ok(())
}
