//! The bilateral loop on the simulated rig (stylus 0.08 kg / 3.3 N, hand 300 N/m + 7 N·s/m,
//! default impedance controller on the built-in Panda, 20 kN/m wall, force scale 0.2).
//!
//! The operator's hand moves the stylus 3.46 cm down (min-jerk, 1 s) onto a wall 2 cm below
//! the start and keeps pushing. With the passivity layer the contact force settles (< 0.5 N
//! oscillation from 2 s after contact) at 0–200 ms round trip with ±20 % jitter and 5 % loss;
//! without it the same run oscillates by several newtons (the proof the test bites). Plots
//! of both go to the test's artefact directory (target/tmp/teleop).

use nalgebra::Vector3;
use teleskill_control::Status;
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};
use teleskill_teleop::{FollowerStatus, PassivityConfig};

const T_END: f64 = 5.0;

fn minjerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5), 30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4))
}

struct Run {
    samples: Vec<RigSample>,
    contact: f64,
    /// (max − min)/2 of f_ext,z over [contact + 2 s, contact + 3 s] [N].
    amplitude: f64,
    mean: f64,
    energy_min: f64,
    e0: f64,
}

fn press(cfg: RigConfig, depth_beyond_wall: f64) -> Run {
    let mut rig = BilateralRig::new(cfg).unwrap();
    let goal = -(cfg.wall_depth + depth_beyond_wall);
    let n = (T_END / rig.dt) as usize;
    let mut samples = Vec::with_capacity(n);
    let mut s = RigSample::default();
    for k in 0..n {
        let t = k as f64 * rig.dt;
        let (m, dm) = minjerk(t - 0.2);
        rig.step(&Vector3::new(0.0, 0.0, goal * m), &Vector3::new(0.0, 0.0, goal * dm), true, &mut s);
        samples.push(s);
    }
    let contact = samples.iter().find(|s| s.wrench[2] > 0.5).map(|s| s.time).expect("the follower reached the wall");
    let w: Vec<f64> = samples.iter().filter(|s| s.time >= contact + 2.0 && s.time < contact + 3.0).map(|s| s.wrench[2]).collect();
    assert!(w.len() > 900);
    let (mn, mx) = w.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    Run {
        contact,
        amplitude: (mx - mn) / 2.0,
        mean: w.iter().sum::<f64>() / w.len() as f64,
        energy_min: samples.iter().map(|s| s.energy).fold(0.0, f64::min),
        e0: cfg.passivity.initial_energy,
        samples,
    }
}

fn artefacts() -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("teleop");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Contact force (top) and device force (bottom) of each run, one colour per delay.
fn plot(name: &str, runs: &[(f64, &Run)]) {
    use plotters::prelude::*;
    let path = artefacts().join(name);
    let root = BitMapBackend::new(&path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let (top, bottom) = root.split_vertically(420);
    let colours = [RED, BLUE, GREEN, MAGENTA, BLACK];
    let mut c = ChartBuilder::on(&top).margin(10).build_cartesian_2d(0.0..T_END, -2.0..30.0).unwrap();
    let mut d = ChartBuilder::on(&bottom).margin(10).build_cartesian_2d(0.0..T_END, -1.0..3.6).unwrap();
    for (i, (_, r)) in runs.iter().enumerate() {
        let col = colours[i % colours.len()];
        c.draw_series(LineSeries::new(r.samples.iter().map(|s| (s.time, s.wrench[2])), &col)).unwrap();
        d.draw_series(LineSeries::new(r.samples.iter().map(|s| (s.time, s.device_force.z)), &col)).unwrap();
    }
    // reference lines: the 0.5 N band is drawn around each run's settled mean from contact + 2 s
    for (i, (_, r)) in runs.iter().enumerate() {
        let col = colours[i % colours.len()].mix(0.4);
        for off in [-0.5, 0.5] {
            c.draw_series(LineSeries::new([(r.contact + 2.0, r.mean + off), (T_END, r.mean + off)], &col)).unwrap();
        }
    }
    d.draw_series(LineSeries::new([(0.0, 3.3), (T_END, 3.3)], &BLACK)).unwrap();
    root.present().unwrap();
    // a legend the picture lacks (no font backend): the colours in order, and a CSV of the data
    let mut legend = String::from("colour,round_trip_s,contact_s,amplitude_N,mean_N\n");
    for (i, (rt, r)) in runs.iter().enumerate() {
        legend += &format!("{},{rt},{:.3},{:.3},{:.3}\n", ["red", "blue", "green", "magenta", "black"][i % 5], r.contact, r.amplitude, r.mean);
    }
    std::fs::write(path.with_extension("legend.csv"), legend).unwrap();
}

fn cfg(round_trip: f64, passive: bool) -> RigConfig {
    RigConfig { round_trip, jitter: 0.2, loss: 0.05, passivity: PassivityConfig { enabled: passive, ..PassivityConfig::default() }, ..RigConfig::default() }
}

#[test]
fn wall_contact_settles_with_the_passivity_layer_and_oscillates_without() {
    let delays = [0.0, 0.05, 0.1, 0.2];
    let with: Vec<Run> = delays.iter().map(|&rt| press(cfg(rt, true), 0.0146)).collect();
    let without: Vec<Run> = delays.iter().map(|&rt| press(cfg(rt, false), 0.0146)).collect();
    for (i, rt) in delays.iter().enumerate() {
        let (a, b) = (&with[i], &without[i]);
        println!("round trip {:>3.0} ms: with passivity ±{:.3} N around {:.2} N (energy min {:.4} J); without ±{:.3} N around {:.2} N",
            rt * 1e3, a.amplitude, a.mean, a.energy_min, b.amplitude, b.mean);
    }
    plot("wall_with_passivity.png", &delays.iter().zip(&with).map(|(d, r)| (*d, r)).collect::<Vec<_>>());
    plot("wall_without_passivity.png", &delays.iter().zip(&without).map(|(d, r)| (*d, r)).collect::<Vec<_>>());
    for (i, rt) in delays.iter().enumerate() {
        let r = &with[i];
        assert!(r.amplitude < 0.5, "{rt} s: oscillation ±{} N", r.amplitude);
        // passivity of the whole teleoperator (channel + follower + contact): Σ P·Δt ≥ −2·E₀
        assert!(r.energy_min >= -2.0 * r.e0 - 1e-9, "{rt} s: energy {} J", r.energy_min);
        // a real contact (the hand pushes ≈ 12 N through the scale 0.2), held
        assert!(r.mean > 8.0 && r.mean < 18.0, "{rt} s: mean {} N", r.mean);
        for s in &r.samples {
            assert!(s.device_force.norm() <= 3.3 + 1e-12, "device force {} N", s.device_force.norm());
            assert!(s.wrench[2] < 60.0);
            // delay is not loss: once the first packet is in, the stream never looks stale
            // to the follower or its controller
            if s.time > rt * 0.6 + 0.01 {
                assert_eq!(s.follower_status, Some(FollowerStatus::Following), "{rt} s at {} s", s.time);
            }
            assert_eq!(s.controller_status, Some(Status::Working), "{rt} s at {} s", s.time);
        }
    }
    // the test bites: from 50 ms on the plain position–force loop keeps oscillating by newtons
    for (i, rt) in delays.iter().enumerate().skip(1) {
        assert!(without[i].amplitude > 3.0, "{rt} s without passivity: only ±{} N", without[i].amplitude);
        assert!(without[i].energy_min < -2.0 * without[i].e0, "{rt} s: the plain loop generated energy");
    }
}

#[test]
fn a_lightly_damped_wall_is_covered_at_the_environment_port() {
    // 30 N·s/m wall damping, no delay: the channel is ideal, so only the environment-port
    // observer can see energy generated between channel and wall
    for passive in [true, false] {
        let c = RigConfig { wall_damping: 30.0, ..cfg(0.0, passive) };
        let r = press(c, 0.0146);
        println!("wall damping 30 N·s/m, 0 ms, passivity {passive}: ±{:.3} N around {:.2} N, energy min {:.4} J", r.amplitude, r.mean, r.energy_min);
        if passive {
            assert!(r.amplitude < 0.5);
            assert!(r.energy_min >= -2.0 * r.e0 - 1e-9);
        } else {
            assert!(r.amplitude > 3.0, "the lightly damped wall must oscillate without the layer: ±{}", r.amplitude);
        }
    }
}

#[test]
fn feedback_is_restoring_scaled_and_clamped() {
    // no delay, a static press: the stylus is pushed *up* (out of the wall) by 0.2·f_ext
    let r = press(cfg(0.0, true), 0.0146);
    let last = r.samples.last().unwrap();
    assert!(last.wrench[2] > 5.0);
    assert!(last.device_force.z > 0.0, "restoring sign");
    assert!((last.device_force.z - 0.2 * last.wrench[2]).abs() < 0.02 * last.wrench[2], "{} vs 0.2·{}", last.device_force.z, last.wrench[2]);
    // a hand pushing far into the wall (below the 60 N contact stop): the device saturates at
    // 3.3 N and never beyond
    let deep = press(cfg(0.1, true), 0.025);
    let fmax = deep.samples.iter().map(|s| s.device_force.norm()).fold(0.0, f64::max);
    assert!((fmax - 3.3).abs() < 1e-9, "{fmax}");
    println!("deep press: device {fmax:.3} N, contact {:.2} N, follower {:?}", deep.samples.last().unwrap().wrench[2], deep.samples.last().unwrap().follower_status);
    assert!(deep.samples.last().unwrap().wrench[2] > 16.5, "contact beyond what the device can render");
}

#[test]
fn silent_leader_holds_and_resumes_without_a_jump() {
    let mut rig = BilateralRig::new(cfg(0.1, true)).unwrap();
    let mut s = RigSample::default();
    let (mut held_at, mut max_step, mut prev) = (None, 0.0f64, rig.start);
    for k in 0..4000 {
        let t = k as f64 * 1e-3;
        // free space: the hand moves 3 cm along x and back, 1 cm in y
        let (m, dm) = minjerk((t - 0.2) / 3.0);
        let hand = Vector3::new(0.03 * m, 0.01 * m, 0.0);
        let hv = Vector3::new(0.03 * dm / 3.0, 0.01 * dm / 3.0, 0.0);
        rig.drop_leader_packets = (1.0..1.6).contains(&t);
        rig.step(&hand, &hv, true, &mut s);
        max_step = max_step.max((s.follower - prev).norm());
        prev = s.follower;
        if (1.3..1.6).contains(&t) {
            assert_eq!(s.follower_status, Some(FollowerStatus::LeaderSilent), "at {t}");
            let h = *held_at.get_or_insert(s.follower);
            assert!((s.follower - h).norm() < 2e-3, "holds");
        }
        if (0.1..1.0).contains(&t) || t > 1.8 {
            assert_eq!(s.follower_status, Some(FollowerStatus::Following), "at {t}");
        }
    }
    // no jump on resume: the robot never moves more than 0.1 mm in one tick (≤ 0.1 m/s)
    assert!(max_step < 1e-4, "{max_step}");
    // after resuming it follows the hand's motion again (from the held pose)
    let held = held_at.unwrap();
    let moved = s.follower - held;
    assert!(moved.x > 5e-3, "{moved}");
}

#[test]
fn re_clutching_never_moves_the_robot_and_steady_delay_tracks_smoothly() {
    let mut rig = BilateralRig::new(cfg(0.2, true)).unwrap();
    let mut s = RigSample::default();
    let mut xs = Vec::new();
    let mut max_acc = 0.0f64;
    let mut prev_v = 0.0;
    for k in 0..6000 {
        let t = k as f64 * 1e-3;
        // push 2 cm along x, release, come back 2 cm, grip, push 2 cm again
        let (m1, d1) = minjerk((t - 0.2) / 1.0);
        let (m2, d2) = minjerk((t - 2.0) / 1.0);
        let (m3, d3) = minjerk((t - 3.5) / 1.0);
        let hand = Vector3::new(0.02 * (m1 - m2 + m3), 0.0, 0.0);
        let hv = Vector3::new(0.02 * (d1 - d2 + d3), 0.0, 0.0);
        let clutch = !(1.8..3.3).contains(&t);
        rig.step(&hand, &hv, clutch, &mut s);
        xs.push(s.follower.x - rig.start.x);
        let v = s.follower_twist[0];
        if k > 0 {
            max_acc = max_acc.max(((v - prev_v) / 1e-3).abs());
        }
        prev_v = v;
        assert!(matches!(s.follower_status, Some(FollowerStatus::Following) | Some(FollowerStatus::NoLeader)), "{t}: {:?}", s.follower_status);
    }
    // released from 1.8 s to 3.3 s: the robot stays where it was while the hand returns
    let at = |t: f64| xs[(t * 1e3) as usize];
    assert!((at(3.3) - at(1.9)).abs() < 1e-3, "{} {}", at(1.9), at(3.3));
    // both pushes arrive: ≈ 4 cm in total (200 ms delay, no lock-up)
    assert!((at(5.9) - 0.04).abs() < 3e-3, "{}", at(5.9));
    // smooth: no feed-forward chatter under the jittered, lossy 200 ms stream
    println!("peak follower acceleration {max_acc:.2} m/s²");
    assert!(max_acc < 2.0, "{max_acc}");
}

/// A sliding stroke on a surface with friction μ = 0.3 (100 ms round trip): how far the follower
/// gets along the hand's 0.2 m stroke, as a fraction of it, and the final contact force [N].
fn friction_stroke(passivity: PassivityConfig) -> (f64, f64) {
    let cfg = RigConfig { round_trip: 0.1, hand_damping: 20.0, passivity, ..RigConfig::default() };
    let mut rig = BilateralRig::new(cfg).unwrap();
    if let Some(plane) = rig.sim.cfg.plane.as_mut() {
        plane.friction = 0.3;
    }
    let depth = cfg.wall_depth + 0.009;
    let mut s = RigSample::default();
    let (mut x0, mut x1) = (0.0, 0.0);
    for k in 0..6000 {
        let t = k as f64 * 1e-3;
        let (mz, dmz) = minjerk((t - 0.2) / 0.9);
        let (mx, dmx) = minjerk((t - 1.5) / 3.0);
        let hand = Vector3::new(0.2 * mx, 0.0, -depth * mz);
        let hand_v = Vector3::new(0.2 * dmx / 3.0, 0.0, -depth * dmz / 0.9);
        rig.step(&hand, &hand_v, true, &mut s);
        if k == 1500 {
            x0 = s.follower.x;
        }
        x1 = s.follower.x;
    }
    ((x1 - x0) / 0.2, s.wrench[2])
}

/// Issue 12: the energy a friction stroke spends at the follower is what the operator puts in
/// at the leader, joule for joule. With the leader's translational share σ_L = 0 all of it
/// reaches the follower and the stroke is covered; with the default 0.5 on every port half
/// stays at the leader and the follower stalls. Only the leader's translational share decides
/// it (the environment and rotational shares stay at 0.5).
#[test]
fn a_friction_stroke_needs_the_leader_share_at_zero() {
    let (covered, contact) = friction_stroke(PassivityConfig { leader_share: 0.0, ..PassivityConfig::default() });
    let (default, _) = friction_stroke(PassivityConfig::default());
    println!("friction stroke (mu 0.3, 100 ms): leader share 0 covers {:.1} %, the default 0.5 covers {:.1} %", covered * 100.0, default * 100.0);
    assert!(covered > 0.95, "leader share 0: {covered}");
    assert!(contact > 5.0, "the stroke ends in contact: {contact} N");
    assert!(default < 0.8, "the default no longer starves the stroke ({default}): revisit the default");
}
