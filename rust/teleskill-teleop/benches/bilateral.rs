//! Timing of one full bilateral step on the simulated rig: leader read (feedback packet in,
//! force law, passivity controller, clamp, packet out), the two simulated links, follower
//! (packet in, mapping, silence check, passivity controller), the default impedance
//! controller step and — reported separately — the simulator step that stands in for the
//! robot. Prints median and p99 against the 1 ms cycle.
//! Run: `cargo bench -p teleskill-teleop --bench bilateral`.

use nalgebra::{UnitQuaternion, Vector3};
use std::time::Instant;
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample, RotationConfig};

fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (v[v.len() / 2], v[(v.len() as f64 * 0.99) as usize])
}

fn main() {
    let n = 20_000;
    for (label, rt, six) in [("0 ms", 0.0, false), ("200 ms ±20 % 5 % loss", 0.2, false), ("6-axis leader, rotational stop, 200 ms ±20 % 5 % loss", 0.2, true)] {
        let cfg = RigConfig { round_trip: rt, jitter: 0.2, loss: 0.05, ..RigConfig::default() };
        let mut rig = if six { BilateralRig::with_rotation(cfg, RotationConfig::default()).unwrap() } else { BilateralRig::new(cfg).unwrap() };
        let mut s = RigSample::default();
        let mut total = Vec::with_capacity(n);
        for k in 0..n + 1000 {
            let z = -0.035 * ((k as f64) / 2000.0).min(1.0);
            let t0 = Instant::now();
            if six {
                let hq = UnitQuaternion::from_scaled_axis(Vector3::z() * (-5.0 * z));
                rig.step6(&Vector3::new(0.0, 0.0, z), &Vector3::zeros(), &hq, &Vector3::zeros(), true, &mut s);
            } else {
                rig.step(&Vector3::new(0.0, 0.0, z), &Vector3::zeros(), true, &mut s);
            }
            if k >= 1000 {
                total.push(t0.elapsed().as_nanos() as f64 * 1e-3);
            }
        }
        // the simulator's own share: one simulator step alone at the same state
        let mut sim_only = Vec::with_capacity(2000);
        let tau = rig.output.tau;
        for _ in 0..2000 {
            let t0 = Instant::now();
            let _ = rig.sim.step(&tau);
            sim_only.push(t0.elapsed().as_nanos() as f64 * 1e-3);
        }
        let (m, p99) = stats(total);
        let (sm, sp) = stats(sim_only);
        println!("bilateral step incl. simulated robot ({label}): median {m:.1} µs, p99 {p99:.1} µs = {:.1} % / {:.1} % of the 1 ms cycle; simulator step alone median {sm:.1} µs, p99 {sp:.1} µs → loop without the simulated robot ≈ {:.1} µs median",
            m / 10.0, p99 / 10.0, m - sm);
    }
}
