//! The demonstration of the layup and dough demos, made by teleoperation: a scripted operator
//! hand (with physiological tremor) holds the simulated haptic stylus of `teleskill-teleop`'s
//! bilateral rig (Touch-like: 0.08 kg, 3.3 N), the follower — the built-in Panda under the
//! default impedance controller — follows over a delayed link with the passivity layer, presses
//! onto the rig's surface and rolls one stroke along it while the stylus renders the scaled
//! contact force. The operator presses the record button (`Recorder::button`) once the roller
//! sits on the surface and again after the stroke, so the recording (the follower's path at
//! 1 kHz, the CSV that `teleskill dmp fit --demo` reads) holds exactly the stroke.
//!
//! What the recording carries is what the loop made of the hand: the follower's lag behind the
//! delayed target, friction on the surface, the tremor as the impedance passed it through.

use nalgebra::Vector3;
use teleskill_teleop::recorder::{RecordRow, Recorder};
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};

/// The operator's script (leader base = robot base axes; the mapping scales the stylus motion
/// by `position_scale` onto the follower).
#[derive(Debug, Clone, Copy)]
pub(super) struct StrokeScript {
    /// Stroke of the follower along the surface [m] (the stylus moves it / `position_scale`).
    pub stroke: Vector3<f64>,
    /// Duration of the stroke [s] (minimum-jerk speed profile).
    pub duration: f64,
    /// Workspace scale stylus → follower (a Touch's workspace is ~16 cm wide).
    pub position_scale: f64,
    pub round_trip: f64,
    pub force_scale: f64,
    /// Coulomb friction of the roller on the rig's surface.
    pub friction: f64,
    /// Seed of the tremor phases.
    pub seed: u64,
}

/// What the teleoperated stroke produced.
pub(super) struct Recording {
    /// Recorder CSV (`t,x,y,z,qw,qx,qy,qz,…,leader_*`).
    pub csv: String,
    pub rows: Vec<RecordRow>,
    /// Mean contact force and device force along z while recording [N].
    pub contact_force: f64,
    pub device_force: f64,
}

const DT: f64 = 1e-3;
const T_PRESS: (f64, f64) = (0.2, 1.1);
const T_RECORD: f64 = 1.4;
const T_STROKE0: f64 = 1.5;
const AFTER: f64 = 0.2;
/// The hand goes this far (follower units) below the surface: the contact force it sets.
const HAND_BEYOND: f64 = 0.009;
/// A firm grip (see the `demo teleop` notes on the relaxed grip chattering at 100 ms).
const HAND_DAMPING: f64 = 20.0;
/// Tremor: three components at 8–12 Hz (physiological tremor band), amplitude per axis [m].
const TREMOR_FREQS: [f64; 3] = [8.3, 9.7, 11.4];
const TREMOR_AMPLITUDE: f64 = 1.0e-4;
/// The slow lateral bow of a hand stroke [m, follower units].
const BOW: f64 = 6e-4;

fn min_jerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (s * s * s * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) * (1.0 - s))
}

/// Runs the rig with the scripted hand and returns the recorded stroke.
pub(super) fn teleoperate(script: &StrokeScript) -> Result<Recording, String> {
    // A sliding stroke spends at the follower (surface friction) what the operator puts in at
    // the leader, joule for joule (the scaled feedback makes the two powers equal): with the
    // default split σ = 0.5 half of it stays at the leader and the follower runs out of credit
    // mid-stroke. σ = 0 (Ryu & Preusche's observer pair) credits all of it to the follower.
    let passivity = teleskill_teleop::passivity::PassivityConfig { leader_share: 0.0, leader_rotation_share: 0.0, follower_share: 0.0, ..Default::default() };
    let cfg = RigConfig { round_trip: script.round_trip, force_scale: script.force_scale, position_scale: script.position_scale, hand_damping: HAND_DAMPING, seed: script.seed, passivity, ..RigConfig::default() };
    let mut rig = BilateralRig::new(cfg)?;
    if let Some(plane) = rig.sim.cfg.plane.as_mut() {
        plane.friction = script.friction;
    }
    let s = script.position_scale;
    let depth = (cfg.wall_depth + HAND_BEYOND) / s;
    let stroke = script.stroke / s;
    let dir = script.stroke.normalize();
    let lateral = Vector3::z().cross(&dir).normalize();
    let t_end_stroke = T_STROKE0 + script.duration;
    let t_stop = t_end_stroke + AFTER;
    let steps = ((t_stop + 0.05) / DT).round() as usize;
    let mut phases = [[0.0; 3]; 3];
    let mut rng = super::layup::Rng(script.seed);
    for p in phases.iter_mut().flatten() {
        *p = rng.next_f64() * std::f64::consts::TAU;
    }
    let mut recorder = Recorder::new(steps + 1)?;
    let mut sample = RigSample::default();
    let (mut f_sum, mut d_sum, mut n) = (0.0, 0.0, 0usize);
    for k in 0..steps {
        let t = k as f64 * DT;
        let (mz, dmz) = min_jerk((t - T_PRESS.0) / (T_PRESS.1 - T_PRESS.0));
        let sx = (t - T_STROKE0) / script.duration;
        let (mx, dmx) = min_jerk(sx);
        // tremor grows while the hand moves
        let gain = if (0.0..=1.0).contains(&sx) { 0.5 + 0.5 * (std::f64::consts::PI * sx).sin() } else { 0.5 };
        let (mut tr, mut dtr) = (Vector3::zeros(), Vector3::zeros());
        for c in 0..3 {
            for (j, f) in TREMOR_FREQS.iter().enumerate() {
                let w = std::f64::consts::TAU * f;
                tr[c] += (w * t + phases[c][j]).sin();
                dtr[c] += w * (w * t + phases[c][j]).cos();
            }
        }
        let tr = tr * (TREMOR_AMPLITUDE * gain / s);
        let dtr = dtr * (TREMOR_AMPLITUDE * gain / s);
        let bow = lateral * (BOW / s * (std::f64::consts::PI * sx.clamp(0.0, 1.0)).sin());
        let hand = Vector3::new(0.0, 0.0, -depth * mz) + stroke * mx + bow + tr;
        let hand_v = Vector3::new(0.0, 0.0, -depth * dmz / (T_PRESS.1 - T_PRESS.0)) + stroke * (dmx / script.duration) + dtr;
        // the record button: pressed for 30 ms at the start and at the end of the stroke
        let pressed = (T_RECORD..T_RECORD + 0.03).contains(&t) || (t_stop..t_stop + 0.03).contains(&t);
        recorder.button(pressed, t);
        rig.step(&hand, &hand_v, true, &mut sample);
        if !sample.follower.iter().chain(sample.wrench.iter()).all(|v| v.is_finite()) {
            return Err(format!("teleoperated stroke became non-finite at t = {t:.3} s"));
        }
        if recorder.push(&RecordRow::from_rig(&sample)) {
            f_sum += sample.wrench[2];
            d_sum += sample.device_force.z;
            n += 1;
        }
    }
    if recorder.is_recording() || recorder.rows().len() < 100 {
        return Err(format!("the record button did not give a stroke recording ({} rows)", recorder.rows().len()));
    }
    let mut buf = Vec::new();
    recorder.write_csv(&mut buf).map_err(|e| format!("demonstration CSV: {e}"))?;
    let csv = String::from_utf8(buf).map_err(|e| format!("demonstration CSV: {e}"))?;
    Ok(Recording { csv, rows: recorder.rows().to_vec(), contact_force: f_sum / n.max(1) as f64, device_force: d_sum / n.max(1) as f64 })
}
