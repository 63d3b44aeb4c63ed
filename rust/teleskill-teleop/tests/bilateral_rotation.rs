//! The rotational port of the passivity layer: a 6-axis leader (gimbal 5.3·10⁻⁴ kg·m², wrist
//! 2 N·m/rad and 0.045 N·m·s/rad, torque scale 0.06, 2 N·m device) turns the follower's tool
//! about the base z axis onto a 2000 N·m/rad rotational stop 0.1 rad away (13× the
//! controller's rotational stiffness) and keeps turning, at 50–200 ms round trip with ±20 %
//! jitter and 5 % loss — the translational wall test of `bilateral.rs` on the torque–angular
//! velocity pair. With the layer the contact torque settles and the energy through both ports
//! stays ≥ −2·E₀; without it the same run keeps oscillating and generates energy.
//! Plots of both go to target/tmp/teleop.

use nalgebra::{UnitQuaternion, Vector3};
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample, RotationConfig};
use teleskill_teleop::PassivityConfig;

const T_END: f64 = 5.0;
/// Hand rotation about z [rad]: 0.1 rad beyond the stop.
const TURN: f64 = 0.2;

fn minjerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5), 30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4))
}

#[allow(dead_code)]
struct Run {
    samples: Vec<RigSample>,
    contact: f64,
    /// (max − min)/2 of the contact torque −m_z over [contact + 2 s, contact + 3 s] [N·m].
    amplitude: f64,
    mean: f64,
    energy_min: f64,
    e0: f64,
}

fn turn(round_trip: f64, passive: bool) -> Run {
    turn_with(round_trip, passive, rotation())
}

fn turn_with(round_trip: f64, passive: bool, rot: RotationConfig) -> Run {
    // the translational wall is out of reach (0.5 m below): only the rotational stop is met
    let cfg = RigConfig { round_trip, jitter: 0.2, loss: 0.05, wall_depth: 0.5, passivity: PassivityConfig { enabled: passive, ..PassivityConfig::default() }, ..RigConfig::default() };
    let mut rig = BilateralRig::with_rotation(cfg, rot).unwrap();
    let n = (T_END / rig.dt) as usize;
    let mut samples = Vec::with_capacity(n);
    let mut s = RigSample::default();
    for k in 0..n {
        let t = k as f64 * rig.dt;
        let (m, dm) = minjerk(t - 0.2);
        let hq = UnitQuaternion::from_scaled_axis(Vector3::z() * (TURN * m));
        rig.step6(&Vector3::zeros(), &Vector3::zeros(), &hq, &(Vector3::z() * (TURN * dm)), true, &mut s);
        samples.push(s);
    }
    let contact = samples.iter().find(|s| -s.wrench[5] > 0.1).map(|s| s.time).expect("the tool reached the rotational stop");
    let w: Vec<f64> = samples.iter().filter(|s| s.time >= contact + 2.0 && s.time < contact + 3.0).map(|s| -s.wrench[5]).collect();
    assert!(w.len() > 900, "contact too late: {contact} s");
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

fn plot(name: &str, runs: &[Run]) {
    use plotters::prelude::*;
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("teleop");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let root = BitMapBackend::new(&path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).unwrap();
    let (top, bottom) = root.split_vertically(420);
    let colours = [RED, BLUE, GREEN, MAGENTA];
    let mut c = ChartBuilder::on(&top).margin(10).build_cartesian_2d(0.0..T_END, -5.0..60.0).unwrap();
    let mut d = ChartBuilder::on(&bottom).margin(10).build_cartesian_2d(0.0..T_END, -0.6..0.6).unwrap();
    for (i, r) in runs.iter().enumerate() {
        let col = colours[i % colours.len()];
        c.draw_series(LineSeries::new(r.samples.iter().map(|s| (s.time, -s.wrench[5])), &col)).unwrap();
        d.draw_series(LineSeries::new(r.samples.iter().map(|s| (s.time, s.device_torque.z)), &col)).unwrap();
    }
    root.present().unwrap();
}

#[test]
fn rotational_contact_settles_with_the_passivity_layer_and_oscillates_without() {
    let delays = [0.05, 0.1, 0.2];
    let with: Vec<Run> = delays.iter().map(|&rt| turn(rt, true)).collect();
    let without: Vec<Run> = delays.iter().map(|&rt| turn(rt, false)).collect();
    for (i, rt) in delays.iter().enumerate() {
        let (a, b) = (&with[i], &without[i]);
        println!(
            "rotation, round trip {:>3.0} ms: with passivity ±{:.3} N·m around {:.2} N·m (energy min {:.4} J); without ±{:.3} N·m around {:.2} N·m (energy min {:.4} J)",
            rt * 1e3, a.amplitude, a.mean, a.energy_min, b.amplitude, b.mean, b.energy_min
        );
    }
    plot("rotation_with_passivity.png", &with);
    plot("rotation_without_passivity.png", &without);
    for (i, rt) in delays.iter().enumerate() {
        let r = &with[i];
        // the oscillation has decayed to under 2 % of the held contact torque
        assert!(r.amplitude < 0.02 * r.mean, "{rt} s: oscillation ±{} N·m around {}", r.amplitude, r.mean);
        assert!(r.energy_min >= -2.0 * r.e0 - 1e-9, "{rt} s: energy {} J", r.energy_min);
        // a real contact, held: the wrist pushes through the torque scale
        assert!(r.mean > 2.0, "{rt} s: mean {} N·m", r.mean);
        for s in &r.samples {
            assert!(s.device_torque.norm() <= 2.0 + 1e-12);
        }
    }
    for (i, rt) in delays.iter().enumerate() {
        let b = &without[i];
        assert!(b.amplitude > 0.2 * b.mean.abs().max(1.0), "{rt} s without passivity: only ±{} N·m around {}", b.amplitude, b.mean);
        assert!(b.energy_min < -2.0 * b.e0, "{rt} s: the plain loop generated energy ({} J)", b.energy_min);
    }
}

#[test]
fn the_rotational_rig_step_does_not_change_the_translational_results_without_a_wrist() {
    // a rig built with the rotational half but stepped without wrist motion feels no torque
    let mut rig = BilateralRig::with_rotation(RigConfig::default(), RotationConfig::default()).unwrap();
    let mut s = RigSample::default();
    for _ in 0..500 {
        rig.step6(&Vector3::zeros(), &Vector3::zeros(), &UnitQuaternion::identity(), &Vector3::zeros(), true, &mut s);
    }
    assert!(s.device_torque.norm() < 1e-9 && s.wrench[5].abs() < 1e-9);
    assert!(BilateralRig::with_rotation(RigConfig::default(), RotationConfig { gimbal_inertia: f64::NAN, ..RotationConfig::default() }).is_err());
}

/// The rig's rotational half for these tests: torque scale 0.06 (loop gain ≈ 4 against the
/// wrist), a 2 N·m device and a lightly damped stop (1 N·m·s/rad) — a setting the plain loop
/// cannot hold at 50 ms (the rig's default, k_t = 0.02 with 5 N·m·s/rad, stays stable without
/// the layer, so it would prove nothing).
fn rotation() -> RotationConfig {
    RotationConfig { torque_scale: 0.06, max_torque: 2.0, wall_damping: 1.0, ..RotationConfig::default() }
}
