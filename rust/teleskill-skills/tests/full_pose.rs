//! Full-pose moving goals and sequence junctions, checked against the generating truth:
//! - a goal that moves in position *and* orientation (constant ġ, ω_g) is followed like the
//!   analytic minimum-jerk transport to the moving goal, with the goal's angular velocity fed
//!   forward (no lag after the demonstrated end);
//! - a motion cut in two at its peak angular speed and sequenced again keeps its angular velocity
//!   through the junction (eq. 5.13 with a junction angular velocity learned from the demo).
mod common;

use nalgebra::{Quaternion, Vector3};
use teleskill_skills::cartesian::*;
use teleskill_skills::demo::Demo;
use teleskill_skills::learn::{fit_cartesian, EndVelocity, LearnConfig};
use teleskill_skills::quat;
use teleskill_skills::sequence::{Sequence, SequenceItem, SequenceStatus};

const DT: f64 = 1e-3;

/// A demo that *is* the minimum-jerk transport (no shape): p₀ → p_g, q₀ → q_g (70° about a tilted axis).
fn transport_demo() -> (Demo, Vector3<f64>, Quaternion<f64>, Vector3<f64>, Quaternion<f64>) {
    let (p0, pg) = (Vector3::new(0.4, -0.1, 0.3), Vector3::new(0.55, 0.1, 0.2));
    let q0 = quat::exp_half(&(Vector3::new(1.0, 0.0, 0.0) * 0.4));
    let r = Vector3::new(0.3, -0.5, 1.0).normalize() * 70f64.to_radians();
    let qg = quat::exp_half(&(r * 0.5)) * q0;
    let n = 2001;
    let (mut t, mut p, mut q) = (vec![], vec![], vec![]);
    for i in 0..n {
        let ti = 2.0 * i as f64 / (n - 1) as f64;
        let m = common::min_jerk(ti / 2.0);
        t.push(ti);
        p.push(p0 + (pg - p0) * m);
        q.push(quat::exp_half(&(r * (0.5 * m))) * q0);
    }
    (Demo::new(t, p, Some(q)).unwrap(), p0, q0, pg, qg)
}

#[test]
fn a_goal_moving_in_position_and_orientation_is_followed_like_the_generating_transport() {
    let (demo, p0, q0, pg, qg) = transport_demo();
    let model = fit_cartesian(&demo, &LearnConfig::default()).unwrap();
    let v_g = Vector3::new(0.0, 0.05, 0.02); // m/s
    let w_g = Vector3::new(0.1, 0.25, -0.3); // rad/s
    let goal_at = |t: f64| (pg + v_g * t, quat::exp_half(&(w_g * (0.5 * t))) * qg);
    // Generating truth: p = p₀ + m(s)(g(t) − p₀), q = exp(m(s) r(t)/2) q₀, r(t) = 2 log(q_g(t) q̄₀).
    let truth = |t: f64| {
        let m = common::min_jerk(t / 2.0);
        let (g, q_g) = goal_at(t);
        let r = quat::orientation_error(&q_g, &q0);
        (p0 + (g - p0) * m, quat::exp_half(&(r * (0.5 * m))) * q0)
    };
    let run = |feed_forward: bool| {
        let mut dmp = CartesianDmp::new(&model, &DmpConfig::default()).unwrap();
        let mut out = dmp.output();
        let (mut ep, mut eo, mut ew) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..3500 {
            let t = k as f64 * DT;
            let (g, q_g) = goal_at(t);
            let input = CartesianInput { goal_position: g, goal_velocity: v_g, ..CartesianInput::fixed(&Pose { position: g, orientation: q_g }) };
            let w = if feed_forward { w_g } else { Vector3::zeros() };
            assert_ne!(dmp.step_with_goal_rate(&model, &input, &w, &mut out), Status::NonFinite);
            let t1 = t + DT;
            let (p_t, q_t) = truth(t1);
            // Truth angular velocity by a central difference of the truth.
            let (_, qa) = truth(t1 + 1e-6);
            let (_, qb) = truth(t1 - 1e-6);
            let w_t = quat::log_half(&(qa * qb.conjugate())) * (2.0 / 2e-6);
            ep = ep.max((out.position - p_t).norm());
            eo = eo.max(quat::angle_between(&out.orientation, &q_t));
            ew = ew.max((out.angular_velocity - w_t).norm());
        }
        (ep, eo, ew, out)
    };
    let (ep, eo, ew, out) = run(true);
    let (_, eo_no_ff, ew_no_ff, _) = run(false);
    println!(
        "moving full-pose goal: {:.4} mm, {:.4} mrad, ω error {:.2e} rad/s (without ω_g fed forward: {:.2} mrad, {:.3} rad/s)",
        ep * 1e3,
        eo * 1e3,
        ew,
        eo_no_ff * 1e3,
        ew_no_ff
    );
    // The residual is the fit's (a pure transport learned through the smoothing differentiator,
    // its forcing term rescaled as the goal rotates), not the moving-goal formulation's.
    assert!(ep < 0.1e-3, "position {ep}");
    assert!(eo < 0.5e-3, "orientation {eo}");
    assert!(ew < 5e-3, "angular velocity {ew}");
    // After the demonstrated end the reference rotates with the goal.
    assert!((out.angular_velocity - w_g).norm() < 1e-4, "{:?}", out.angular_velocity);
    // Without the goal rate the orientation lags (the test can tell the two apart).
    assert!(eo_no_ff > 20.0 * eo.max(1e-6) && ew_no_ff > 0.05, "{eo_no_ff} {ew_no_ff}");
}

/// A curved reach rotating 160° about a tilted axis with a minimum-jerk profile: its angular speed
/// peaks at mid-motion.
fn rotating_reach() -> Demo {
    let n = 2001;
    let axis = Vector3::new(0.2, -0.6, 1.0).normalize();
    let q0 = quat::exp_half(&(Vector3::new(0.0, 1.0, 0.0) * 0.3));
    let (mut t, mut p, mut q) = (vec![], vec![], vec![]);
    for i in 0..n {
        let ti = 2.0 * i as f64 / (n - 1) as f64;
        let m = common::min_jerk(ti / 2.0);
        t.push(ti);
        p.push(Vector3::new(0.4 + 0.2 * m, -0.2 + 0.3 * m, 0.3 + 0.06 * (std::f64::consts::PI * m).sin()));
        q.push(quat::exp_half(&(axis * (0.5 * 160f64.to_radians() * m))) * q0);
    }
    Demo::new(t, p, Some(q)).unwrap()
}

#[test]
fn a_sequence_keeps_its_angular_velocity_through_the_junction() {
    let demo = rotating_reach();
    let half = demo.len() / 2;
    let seg = |a: usize, b: usize| {
        let t0 = demo.t[a];
        Demo::new(
            demo.t[a..b].iter().map(|t| t - t0).collect(),
            demo.position[a..b].to_vec(),
            Some(demo.orientation.as_ref().unwrap()[a..b].to_vec()),
        )
        .unwrap()
    };
    let first = fit_cartesian(&seg(0, half + 1), &LearnConfig { end_velocity: EndVelocity::FromDemo, ..LearnConfig::default() }).unwrap();
    let second = fit_cartesian(&seg(half, demo.len()), &LearnConfig::default()).unwrap();
    // The truth's angular velocity at the junction (t = 1 s), by a central difference.
    let q = demo.orientation.as_ref().unwrap();
    let w_truth = quat::log_half(&(q[half + 1] * q[half - 1].conjugate())) * (2.0 / (2.0 * DT));
    assert!((first.demo_goal_angular_velocity - w_truth).norm() < 0.01 * w_truth.norm(), "{:?} vs {w_truth:?}", first.demo_goal_angular_velocity);

    let run = |models: &[CartesianModel]| {
        let items = [SequenceItem { model: 0, goal: models[0].demo_goal }, SequenceItem { model: 1, goal: models[1].demo_goal }];
        let mut seq = Sequence::new(models, &items, &models[0].demo_start, &DmpConfig::default()).unwrap();
        let mut out = CartesianOutput::default();
        let (mut eo, mut ep, mut w_junction, mut max_jump, mut last_w) = (0.0f64, 0.0f64, Vector3::zeros(), 0.0f64, Vector3::zeros());
        for k in 1..demo.len() {
            let before = seq.current();
            let st = seq.step(models, &mut out);
            assert_ne!(st, SequenceStatus::NonFinite);
            if before == 0 && seq.current() == 1 {
                w_junction = out.angular_velocity;
            }
            if k > 1 {
                max_jump = max_jump.max((out.angular_velocity - last_w).norm());
            }
            last_w = out.angular_velocity;
            eo = eo.max(quat::angle_between(&out.orientation, &q[k]));
            ep = ep.max((out.position - demo.position[k]).norm());
        }
        (ep, eo, w_junction, max_jump)
    };
    let (ep, eo, w_junction, max_jump) = run(&[first.clone(), second.clone()]);
    // A first primitive learned to end at rest, for comparison: the junction then stops.
    let rest = fit_cartesian(&seg(0, half + 1), &LearnConfig { end_velocity: EndVelocity::Rest, ..LearnConfig::default() }).unwrap();
    let (_, eo_rest, w_rest, _) = run(&[rest, second]);
    let speed_ratio = w_junction.norm() / w_truth.norm();
    println!(
        "junction: |ω| {:.4} of the truth's, direction error {:.2e} rad, largest per-step |Δω| {:.2e} rad/s; path {:.3} mm / {:.3} mrad (junction learned at rest: |ω| ratio {:.3}, {:.1} mrad)",
        speed_ratio,
        w_junction.normalize().cross(&w_truth.normalize()).norm(),
        max_jump,
        ep * 1e3,
        eo * 1e3,
        w_rest.norm() / w_truth.norm(),
        eo_rest * 1e3
    );
    assert!((speed_ratio - 1.0).abs() < 0.02, "junction angular speed ratio {speed_ratio}");
    assert!(w_junction.normalize().cross(&w_truth.normalize()).norm() < 0.01);
    // Continuity: no step changes ω by more than the demo's own per-step change allows (its peak
    // angular acceleration × dt is ≈ 0.004 rad/s here).
    assert!(max_jump < 0.02, "ω jumps by {max_jump} rad/s in one step");
    assert!(ep < 1e-3 && eo < 3e-3, "{ep} {eo}");
    assert!(eo_rest > 10.0 * eo, "the learned junction angular velocity matters: {eo_rest} vs {eo}");
}
