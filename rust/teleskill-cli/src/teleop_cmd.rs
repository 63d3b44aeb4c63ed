//! `teleskill teleop`: the bilateral teleoperation loop in the built-in simulator — a scripted
//! operator hand on the simulated Touch (`touch-sim`), the leader and follower ends of
//! `teleskill-teleop` over a simulated link (delay, jitter, loss), the default impedance
//! controller on the built-in Panda with a wall, the passivity layer; a live status line on
//! stderr and an optional recording (CSV for `teleskill dmp fit --demo`).

use crate::args::Args;
use nalgebra::Vector3;
use teleskill_teleop::recorder::{RecordRow, Recorder};
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};

const USAGE: &str = "usage:
  teleskill teleop [--leader touch-sim] [--follower sim] [--script press|reach] [--duration S]
                   [--round-trip S] [--jitter F] [--loss F] [--passivity on|off]
                   [--force-scale K] [--record OUT.csv] [--status on|off]
The leader is the simulated Touch moved by a scripted hand: `press` pushes onto a wall 2 cm
below the start, `reach` draws a 6 cm curved reach in free space. The follower is the built-in
Panda simulator with the default impedance controller. Real devices (touch, spacemouse) and
the Franka follower are driven by the drivers in cpp/ and are not selectable here yet.";

fn number(a: &Args, flag: &str, default: f64, lo: f64, hi: f64) -> Result<f64, String> {
    match a.get(flag) {
        None => Ok(default),
        Some(s) => {
            let v: f64 = s.parse().map_err(|_| format!("--{flag}: '{s}' is not a number"))?;
            if v.is_finite() && v >= lo && v <= hi {
                Ok(v)
            } else {
                Err(format!("--{flag}: {s} is outside [{lo}, {hi}]"))
            }
        }
    }
}

fn minjerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5), 30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4))
}

/// Entry point of `teleskill teleop …`.
pub fn run(argv: &[String]) -> Result<(), String> {
    if argv.first().map(String::as_str) == Some("help") {
        return Err(crate::args::help(USAGE));
    }
    let a = Args::parse_with_help(argv, &["leader", "follower", "script", "duration", "round-trip", "jitter", "loss", "passivity", "force-scale", "record", "status"], USAGE)?;
    match a.get("leader").unwrap_or("touch-sim") {
        "touch-sim" => {}
        "touch" | "spacemouse" => return Err(format!("--leader {}: real devices run through the drivers in cpp/ (not from this command yet); use touch-sim", a.get("leader").unwrap_or(""))),
        other => return Err(format!("--leader: unknown leader '{other}' (touch-sim)")),
    }
    match a.get("follower").unwrap_or("sim") {
        "sim" => {}
        "franka" => return Err("--follower franka: the Franka loop core is not available yet; use sim".into()),
        other => return Err(format!("--follower: unknown follower '{other}' (sim)")),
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
    cfg.passivity.enabled = match a.get("passivity").unwrap_or("on") {
        "on" => true,
        "off" => false,
        other => return Err(format!("--passivity: '{other}' (on, off)")),
    };
    if script == "reach" {
        cfg.wall_depth = 0.5;
    }
    let status = match a.get("status").unwrap_or("on") {
        "on" => true,
        "off" => false,
        other => return Err(format!("--status: '{other}' (on, off)")),
    };
    let steps = (duration / 1e-3).round() as usize;
    let mut recorder = match a.get("record") {
        Some(_) => {
            let mut r = Recorder::new(steps + 1)?;
            r.start();
            Some(r)
        }
        None => None,
    };
    let mut rig = BilateralRig::new(cfg)?;
    let mut s = RigSample::default();
    let w = 2.0 * std::f64::consts::PI * 8.0;
    let mut peak_force: f64 = 0.0;
    for k in 0..steps {
        let t = k as f64 * 1e-3;
        let (hand, hv) = if script == "press" {
            let (m, dm) = minjerk(t - 0.2);
            let depth = -(cfg.wall_depth + 0.0146);
            (Vector3::new(0.0, 0.0, depth * m), Vector3::new(0.0, 0.0, depth * dm))
        } else {
            // a curved 6 cm reach over 3 s with an 8 Hz, 0.3 mm tremor
            let (m, dm) = minjerk((t - 0.5) / 3.0);
            let dm = dm / 3.0;
            let tr = if (0.5..3.5).contains(&t) { 3e-4 } else { 0.0 };
            let pi = std::f64::consts::PI;
            (
                Vector3::new(0.06 * m + tr * (w * t).sin(), 0.03 * (pi * m).sin() + tr * (w * t + 1.0).sin(), -0.03 * m + tr * (w * t + 2.0).sin()),
                Vector3::new(0.06 * dm + tr * w * (w * t).cos(), 0.03 * pi * (pi * m).cos() * dm + tr * w * (w * t + 1.0).cos(), -0.03 * dm + tr * w * (w * t + 2.0).cos()),
            )
        };
        rig.step(&hand, &hv, true, &mut s);
        peak_force = peak_force.max(s.wrench[2]);
        if let Some(r) = recorder.as_mut() {
            r.push(&RecordRow::from_rig(&s));
        }
        if status && k % 500 == 0 {
            eprint!(
                "\rt {:6.2} s | contact {:6.2} N | device {:5.2} N | energy {:+.4} J | follower {:?} | controller {:?}   ",
                s.time, s.wrench[2], s.device_force.norm(), s.energy, s.follower_status.unwrap_or(teleskill_teleop::FollowerStatus::NoLeader), s.controller_status.unwrap_or(teleskill_control::Status::Working)
            );
        }
    }
    if status {
        eprintln!();
    }
    println!("teleop: {:.3} s simulated, final contact {:.2} N (peak {:.2} N), device {:.2} N, energy {:+.4} J", duration, s.wrench[2], peak_force, s.device_force.norm(), s.energy);
    if let (Some(r), Some(path)) = (recorder.as_mut(), a.get("record")) {
        r.stop();
        let tmp = format!("{path}.part");
        let f = std::fs::File::create(&tmp).map_err(|e| format!("{tmp}: {e}"))?;
        r.write_csv(std::io::BufWriter::new(f)).map_err(|e| format!("{tmp}: {e}"))?;
        std::fs::rename(&tmp, path).map_err(|e| format!("{path}: {e}"))?;
        println!("teleop: recorded {} rows to {path}", r.rows().len());
    }
    Ok(())
}
