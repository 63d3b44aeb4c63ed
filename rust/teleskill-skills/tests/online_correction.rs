//! The thesis' iterative multi-pass human correction (§5.3, eqs. 5.10–5.11, 5.21–5.22) with the
//! learned H applied online: a simulated operator wants the reach raised by a 3 cm bump in z
//! between t = 0.5 s and 1.5 s and corrects through the haptic correction dynamics on top of the
//! skill + H. Checked against the generating truth (the operator's intended path and the forcing
//! that produces it, `H*(s) = −(τ² Δ̈ + α_z τ Δ̇ + α_z β_z Δ)`):
//! - the operator's correction shrinks pass by pass and H alone then follows the intended path;
//! - the LWPR-style learner and the per-basis RLS (`CorrectionTerm`) fitted to the same samples
//!   are compared against H* (numbers recorded in BENCHMARKS.md, printed here);
//! - the corrected skill (H folded into the weights) reproduces the intended path.
mod common;

use nalgebra::{Vector3, Vector6};
use teleskill_skills::cartesian::*;
use teleskill_skills::correction::{CorrectionTerm, Mode};
use teleskill_skills::demo::Demo;
use teleskill_skills::learn::{fit_cartesian, LearnConfig};
use teleskill_skills::lwpr::{LocalRegressionConfig, OnlineCorrection};
use teleskill_skills::quat;

const DT: f64 = 1e-3;
const STEPS: usize = 2500; // 2 s motion + 0.5 s settling

fn reach() -> Demo {
    let n = 2001;
    let (a, b) = (Vector3::new(0.4, -0.2, 0.2), Vector3::new(0.6, 0.1, 0.25));
    let (mut t, mut p, mut q) = (vec![], vec![], vec![]);
    for i in 0..n {
        let ti = 2.0 * i as f64 / (n - 1) as f64;
        let s = common::min_jerk(ti / 2.0);
        t.push(ti);
        p.push(a + (b - a) * s + Vector3::new(0.0, 0.0, 0.05) * (std::f64::consts::PI * s).sin());
        q.push(quat::exp_half(&(Vector3::z() * (0.5 * 0.6 * s))));
    }
    Demo::new(t, p, Some(q)).unwrap()
}

/// The operator's intended offset Δ_z(t) [m] and its derivatives: a 3 cm sin² bump over 0.5–1.5 s.
fn bump(t: f64) -> (f64, f64, f64) {
    if !(0.5..1.5).contains(&t) {
        return (0.0, 0.0, 0.0);
    }
    let w = std::f64::consts::PI; // sin²(π(t − 0.5)) over one second
    let a = w * (t - 0.5);
    (0.03 * a.sin().powi(2), 0.03 * w * (2.0 * a).sin(), 0.03 * 2.0 * w * w * (2.0 * a).cos())
}

#[test]
fn multi_pass_correction_with_h_applied_online_converges() {
    let model = fit_cartesian(&reach(), &LearnConfig::default()).unwrap();
    let cfg = DmpConfig::default();
    let input0 = CartesianInput::fixed(&model.demo_goal);
    // Nominal (H = 0) reference: the intended path is nominal + Δ.
    let mut nominal = CartesianDmp::new(&model, &cfg).unwrap();
    let mut out = nominal.output();
    let nominal_path: Vec<Vector3<f64>> = (0..STEPS)
        .map(|_| {
            nominal.step(&model, &input0, &mut out);
            out.position
        })
        .collect();
    let intended = |k: usize| nominal_path[k] + Vector3::new(0.0, 0.0, bump((k + 1) as f64 * DT).0);

    let lcfg = LocalRegressionConfig { mask: [false, false, true, false, false, false], ..LocalRegressionConfig::default() };
    let (k_c, b_c) = (400.0, 40.0);
    let mut online = OnlineCorrection::new(&lcfg, k_c, b_c).unwrap();
    // The per-basis RLS learner sees exactly the same samples (s, target) for the comparison.
    let mut rls = CorrectionTerm::new(&model.basis, lcfg.mask, 0.999, 1e3).unwrap();
    rls.mode = Mode::Correction;
    let mut residual = vec![];
    let mut path_error = vec![];
    for _pass in 0..7 {
        let mut dmp = CartesianDmp::new(&model, &cfg).unwrap();
        let mut out = dmp.output();
        let mut input = input0;
        let (mut max_dy, mut max_e) = (0.0f64, 0.0f64);
        let mut last_ref = dmp.output().position;
        let mut last_target = intended(0) - Vector3::new(0.0, 0.0, 0.0);
        for k in 0..STEPS {
            let (s, x, tau) = (dmp.canonical_time(), dmp.phase(), dmp.tau());
            input.coupling = online.coupling(s);
            let applied = input.coupling;
            dmp.step(&model, &input, &mut out);
            // Operator: drives δy towards (intended − skill reference) through eq. 5.22 with a
            // PD input u = k_c r + b_c ṙ (no acceleration feed-forward: the human lags).
            let r = intended(k) - out.position;
            let r_prev = last_target - last_ref;
            let r_dot = (r - r_prev) / DT;
            last_ref = out.position;
            last_target = intended(k);
            let u = Vector6::new(0.0, 0.0, k_c * r.z + b_c * r_dot.z, 0.0, 0.0, 0.0);
            let dy = online.step(&u, s, tau, model.gains.alpha_z, DT);
            let d = &online.dynamics;
            rls.update(&model.basis, x, &(applied + CorrectionTerm::target(&d.offset, &d.rate, &d.accel, tau, model.gains.alpha_z)));
            let commanded = out.position + dy.fixed_rows::<3>(0);
            max_dy = max_dy.max(dy.norm());
            max_e = max_e.max((commanded - intended(k)).norm());
        }
        online.end_pass();
        residual.push(max_dy);
        path_error.push(max_e);
    }
    // H alone (autonomous operator: no input), applied online.
    let mut dmp = CartesianDmp::new(&model, &cfg).unwrap();
    let mut out = dmp.output();
    let mut input = input0;
    let mut h_only = 0.0f64;
    for k in 0..STEPS {
        input.coupling = online.coupling(dmp.canonical_time());
        dmp.step(&model, &input, &mut out);
        h_only = h_only.max((out.position - intended(k)).norm());
    }
    println!(
        "multi-pass: operator correction per pass [mm] {:?}; commanded path error [mm] {:?}; H alone vs intended {:.3} mm; {} receptive fields (centres {:.2}…{:.2})",
        residual.iter().map(|v| (v * 1e4).round() / 10.0).collect::<Vec<_>>(),
        path_error.iter().map(|v| (v * 1e4).round() / 10.0).collect::<Vec<_>>(),
        h_only * 1e3,
        online.applied().len(),
        online.applied().centres().fold(f64::INFINITY, f64::min),
        online.applied().centres().fold(f64::NEG_INFINITY, f64::max),
    );
    assert!(residual[0] > 0.02, "the first pass needs most of the 3 cm: {}", residual[0]);
    assert!(residual[1] < 0.2 * residual[0] && residual[2] < 0.5 * residual[1], "the correction shrinks pass by pass: {residual:?}");
    assert!(residual.iter().skip(3).all(|r| *r < 0.02 * residual[0]), "and stays small: {residual:?}");
    assert!(h_only < 1e-3, "H alone follows the intended path: {h_only}");
    // Every sample of the passes (s ∈ [0, 1.25]) is data: the fields cover it, within capacity.
    assert!(online.applied().len() <= 64 && online.applied().refused() == 0);

    // Fit against the generating truth H*(s) = −(τ² Δ̈ + α_z τ Δ̇ + α_z β_z Δ), both learners, same samples.
    let tau = model.demo_duration;
    let alpha = model.gains.alpha_z;
    let (mut e_lwpr, mut e_rls, mut sq_lwpr, mut sq_rls, mut peak) = (0.0f64, 0.0f64, 0.0, 0.0, 0.0f64);
    let m = 1000;
    for i in 0..=m {
        let s = i as f64 / m as f64;
        let (d, dd, ddd) = bump(s * tau);
        let truth = -(tau * tau * ddd + alpha * tau * dd + alpha * alpha * 0.25 * d);
        let x = (-model.gains.alpha_x * s).exp();
        let l = online.applied().eval(s)[2] - truth;
        let r = rls.eval(&model.basis, x)[2] - truth;
        e_lwpr = e_lwpr.max(l.abs());
        e_rls = e_rls.max(r.abs());
        sq_lwpr += l * l;
        sq_rls += r * r;
        peak = peak.max(truth.abs());
    }
    let (rms_lwpr, rms_rls) = ((sq_lwpr / (m + 1) as f64).sqrt(), (sq_rls / (m + 1) as f64).sqrt());
    println!(
        "H fit vs H* (peak {peak:.2}): LWPR-style max {e_lwpr:.3} rms {rms_lwpr:.3}; per-basis RLS max {e_rls:.3} rms {rms_rls:.3} (ratio rms {:.2})",
        rms_rls / rms_lwpr
    );
    // H* jumps by τ²·Δ̈(0.5 s) = 2.4 where the sin² bump starts and ends (its second derivative
    // does): no smooth learner meets it there, so the bound is on the rms.
    assert!(rms_lwpr < 0.02 * peak, "LWPR-style H within 2 % rms of the truth's peak: {rms_lwpr} of {peak}");

    // Fold into a new skill: it reproduces the intended path without any coupling.
    let dmp0 = CartesianDmp::new(&model, &cfg).unwrap();
    let corrected = online.fold_into(&model, dmp0.position_scaling(), dmp0.orientation_scaling()).unwrap();
    let mut replay = CartesianDmp::new(&corrected, &cfg).unwrap();
    let mut out = replay.output();
    let mut folded = 0.0f64;
    for k in 0..STEPS {
        replay.step(&corrected, &input0, &mut out);
        folded = folded.max((out.position - intended(k)).norm());
    }
    println!("folded skill vs intended path: {:.3} mm", folded * 1e3);
    assert!(folded < 1.5e-3, "{folded}");
}
