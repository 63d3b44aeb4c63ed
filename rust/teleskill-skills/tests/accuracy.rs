//! Reproduction and generalisation accuracy on generated demos (the Python tests repeat these
//! against movement_primitives).
mod common;

use nalgebra::Vector3;
use teleskill_skills::cartesian::*;
use teleskill_skills::learn::{fit_cartesian, LearnConfig};
use teleskill_skills::quat;

fn rollout(model: &CartesianModel, start: &Pose, goal: &Pose, steps: usize) -> Vec<CartesianOutput> {
    let mut dmp = CartesianDmp::new(model, &DmpConfig::default()).unwrap();
    dmp.reset(model, start, &Vector3::zeros(), &Vector3::zeros(), goal).unwrap();
    let input = CartesianInput::fixed(goal);
    let mut out = dmp.output();
    let mut v = vec![out];
    for _ in 1..steps {
        dmp.step(model, &input, &mut out);
        v.push(out);
    }
    v
}

fn errors(demo: &teleskill_skills::demo::Demo, traj: &[CartesianOutput]) -> (f64, f64) {
    let mut ep: f64 = 0.0;
    let mut eo: f64 = 0.0;
    for (i, o) in traj.iter().enumerate() {
        ep = ep.max((o.position - demo.position[i]).norm());
        eo = eo.max(quat::angle_between(&o.orientation, &demo.orientation.as_ref().unwrap()[i]));
    }
    (ep, eo)
}

#[test]
fn clean_and_noisy_reproduction() {
    let (clean, noisy) = common::curved_demo(2001, 2.0, 1e-3, 2e-3, 7);
    let m = fit_cartesian(&clean, &LearnConfig::default()).unwrap();
    let tr = rollout(&m, &m.demo_start, &m.demo_goal, clean.len());
    let (ep, eo) = errors(&clean, &tr);
    println!("clean: {:.4} mm {:.4} mrad", ep * 1e3, eo * 1e3);
    let mn = fit_cartesian(&noisy, &LearnConfig::default()).unwrap();
    let tr = rollout(&mn, &mn.demo_start, &mn.demo_goal, clean.len());
    let (ep2, eo2) = errors(&clean, &tr);
    println!("noisy vs clean: {:.4} mm {:.4} mrad", ep2 * 1e3, eo2 * 1e3);
    assert!(ep < 0.3e-3 && eo < 1.5e-3);
    assert!(ep2 < 1e-3 && eo2 < 2e-3);
}

#[test]
fn smoothing_does_not_pin_edges_to_noisy_samples() {
    let mut g = common::Gauss::new(3);
    let mut v: Vec<f64> = (0..2001).map(|_| g.sample() * 1e-3).collect();
    teleskill_skills::learn::zero_phase_lowpass(&mut v, 12.5, 1000.0);
    // Truth is 0; a 1 mm-noise sample must not survive at either edge.
    assert!(v[0].abs() < 0.4e-3 && v[2000].abs() < 0.4e-3, "{} {}", v[0], v[2000]);
}

#[test]
fn rotations_of_exactly_180_degrees_are_learned_without_jumps() {
    for &deg in &[180.0f64, 179.9, 180.1, 200.0] {
        let n = 2001;
        let axis = Vector3::new(0.3, -0.4, 1.0).normalize();
        let (mut t, mut p, mut q) = (vec![], vec![], vec![]);
        for i in 0..n {
            let ti = 2.0 * i as f64 / (n - 1) as f64;
            let s = common::min_jerk(ti / 2.0);
            t.push(ti);
            p.push(Vector3::new(0.5, 0.0, 0.3 + 0.05 * s));
            let qi = quat::exp_half(&(axis * (0.5 * deg.to_radians() * s)));
            q.push(if qi.w < 0.0 { -qi } else { qi });
        }
        let demo = teleskill_skills::demo::Demo::new(t, p, Some(q)).unwrap();
        let m = fit_cartesian(&demo, &LearnConfig::default()).unwrap();
        assert!(m.weights.iter().all(|w| w.iter().all(|v| v.is_finite())));
        let tr = rollout(&m, &m.demo_start, &m.demo_goal, n);
        let (ep, eo) = errors(&demo, &tr);
        println!("{deg}°: {:.4} mm {:.4} mrad", ep * 1e3, eo * 1e3);
        assert!(ep < 0.3e-3 && eo < 1.5e-3, "{deg}°: {ep} {eo}");
    }
}

/// A kept learn workspace gives the fresh learn's model bit for bit, whatever it learned before:
/// a longer demo, a non-uniformly sampled one (the resampling path), a translation-only one.
#[test]
fn a_reused_learn_workspace_learns_exactly_what_a_fresh_one_does() {
    use teleskill_skills::demo::Demo;
    use teleskill_skills::learn::{fit_cartesian_with, LearnWorkspace};
    let cfg = LearnConfig::default();
    let (long, noisy) = common::curved_demo(4001, 4.0, 1e-3, 2e-3, 3);
    let (short, _) = common::curved_demo(1201, 1.2, 0.0, 0.0, 5);
    // the same motion with jittered sample times (resampled inside the learner)
    let t: Vec<f64> = short.t.iter().enumerate().map(|(i, t)| if i == 0 || i + 1 == short.len() { *t } else { t + 3e-4 * ((i * 7919) % 13) as f64 / 13.0 }).collect();
    let jittered = Demo::new(t, short.position.clone(), short.orientation.clone()).unwrap();
    let translation = Demo::new(short.t.clone(), short.position.clone(), None).unwrap();
    let mut ws = LearnWorkspace::default();
    for demo in [&long, &short, &jittered, &noisy, &translation, &short] {
        let fresh = fit_cartesian(demo, &cfg).unwrap();
        let kept = fit_cartesian_with(demo, &cfg, &mut ws).unwrap();
        assert_eq!(fresh, kept);
    }
}
