//! The realistic plant (model mismatch, friction, sensing, delay) and the estimation built for
//! it: friction identification from a slow sweep, the momentum observer, the velocity
//! estimator. Truths: the plant's generating parameters and true state, never our own output.

use teleskill::dynamics::{pipeline, DynamicsData7};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::estimator::VelocityEstimator;
use teleskill_control::friction::{identify_sweep, SweepSample, DEFAULT_SMOOTHING_VELOCITY};
use teleskill_control::observer::MomentumObserver;
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::plant::{perturbed_model, PlantConfig, RealisticPlant, Rng};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, SimConfig, TaskController, Vector6, Vector7};

const KP: [f64; 7] = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0];
const KD: [f64; 7] = [40.0, 40.0, 40.0, 30.0, 8.0, 6.0, 2.0];

fn sim_cfg() -> SimConfig {
    SimConfig { joint_damping: 0.0, ..SimConfig::default() }
}

/// Joint PD on the plant's measured q, q̇ (nominal gravity added by the plant's firmware).
fn pd(plant: &RealisticPlant, q_d: &Vector7, dq_d: &Vector7) -> Vector7 {
    let (q, dq) = (plant.measured_q(), plant.measured_dq());
    Vector7::from_fn(|i, _| KP[i] * (q_d[i] - q[i]) + KD[i] * (dq_d[i] - dq[i]))
}

#[test]
fn same_seed_same_plant_and_delay_shifts_the_command() {
    let model = panda();
    let command = |k: usize| Vector7::from_fn(|i, _| 0.01 * k as f64 * (1.0 + i as f64));
    let run = |seed: u64| {
        let mut p = RealisticPlant::new(&model, sim_cfg(), PlantConfig::realistic(seed), &Q_READY).unwrap();
        for k in 0..50 {
            p.step(&command(k)).unwrap();
        }
        (p.truth().q, *p.measured_wrench())
    };
    let (qa, wa) = run(3);
    let (qb, wb) = run(3);
    let (qc, _) = run(4);
    assert_eq!(qa, qb);
    assert_eq!(wa, wb);
    assert_ne!(qa, qc);
    // the torque acting in cycle k is the command of cycle k − d plus the nominal model's
    // gravity at the state the cycle starts from (firmware gravity); zero command before
    let mut g = DynamicsData7::new(&model).unwrap();
    for d in [0usize, 1, 2] {
        let cfg = PlantConfig { delay_cycles: d, ..PlantConfig::realistic(5) };
        let mut p = RealisticPlant::new(&model, sim_cfg(), cfg, &Q_READY).unwrap();
        for k in 0..30 {
            teleskill::dynamics::gravity(&model, &mut g, p.truth().q.as_slice()).unwrap();
            p.step(&command(k)).unwrap();
            let expected = if k >= d { command(k - d) } else { Vector7::zeros() } + g.gravity_torque;
            assert!((p.applied_torque() - expected).amax() < 1e-12, "d {d} k {k}");
        }
    }
}

#[test]
fn sensing_is_quantised_filtered_and_noisy_as_configured() {
    let model = panda();
    let mut p = RealisticPlant::new(&model, sim_cfg(), PlantConfig::realistic(11), &Q_READY).unwrap();
    let q_d = Vector7::from_column_slice(&Q_READY);
    let (mut fz, mut fz2, mut raw_z, mut raw_z2, n) = (0.0, 0.0, 0.0, 0.0, 3000);
    p.truth_mut().external_wrench = Vector6::new(0.0, 0.0, 12.0, 0.0, 0.0, 0.0);
    for k in 0..(n + 500) {
        let tau = pd(&p, &q_d, &Vector7::zeros());
        p.step(&tau).unwrap();
        let res = p.config().encoder_resolution;
        for i in 0..7 {
            let (qm, qt) = (p.measured_q()[i], p.truth().q[i]);
            assert!((qm - qt).abs() <= 0.5 * res + 1e-15, "joint {i}: {qm} vs {qt}");
            assert!((qm / res - (qm / res).round()).abs() < 1e-6);
        }
        if k >= 500 {
            let w = p.measured_wrench()[2];
            fz += w;
            fz2 += w * w;
            // the raw z reading minus the known tool weight and contact, in sensor axes
            let r = p.truth().tip().0;
            let f_true = r.transpose() * (nalgebra::Vector3::new(0.0, 0.0, 12.0) + nalgebra::Vector3::new(0.0, 0.0, -9.81 * model.end_effector().mass));
            let e = p.raw_wrench()[0] - f_true[0];
            raw_z += e;
            raw_z2 += e * e;
        }
    }
    let nf = n as f64;
    let (mean, sd) = (fz / nf, (fz2 / nf - (fz / nf).powi(2)).sqrt());
    let raw_sd = (raw_z2 / nf - (raw_z / nf).powi(2)).sqrt();
    println!("F/T: filtered mean {mean:.3} N (truth 12), sd {sd:.3} N; raw sd {raw_sd:.3} N (configured 0.3)");
    // the raw noise is what was configured; the pipeline removes bias and tool weight (tare)
    // and filters the noise down
    assert!((raw_sd - 0.3).abs() < 0.03, "{raw_sd}");
    assert!((mean - 12.0).abs() < 0.1, "{mean}");
    assert!(sd < 0.15, "{sd}");
}

#[test]
fn friction_identified_from_a_slow_sweep_matches_the_plant() {
    // One joint at a time sweeps back and forth at four speeds while the others hold; the
    // fit of F_c, F_v and the gravity-model error is compared with the plant's true friction.
    let model = panda();
    let mut p = RealisticPlant::new(&model, sim_cfg(), PlantConfig::realistic(21), &Q_READY).unwrap();
    let truth = *p.friction();
    let mut data = DynamicsData7::new(&model).unwrap();
    let speeds = [0.1, 0.2, 0.3, 0.45];
    let amp = 0.35;
    let mut worst_c = 0.0f64;
    let mut worst_v = 0.0f64;
    for j in 0..7 {
        let home = Vector7::from_column_slice(&Q_READY);
        let mut samples = Vec::new();
        let mut q_d = home;
        // move smoothly to the start of the sweep (home − amp) and settle
        move_joint(&mut p, &mut q_d, j, home[j] - amp);
        for &v in &speeds {
            for dir in [1.0, -1.0] {
                // from −amp to +amp (dir 1) or back, smooth start/stop over t_a
                let t_a = 0.1f64.max(v / 5.0);
                let travel = 2.0 * amp;
                let t_total = travel / v + t_a;
                let start = home[j] - dir * amp;
                let steps = (t_total / 1e-3) as usize + 200;
                for k in 0..steps {
                    let t = k as f64 * 1e-3;
                    // trapezoid in velocity with cosine ramps of t_a
                    let (s, ds, cruise) = trapezoid(t, t_a, t_total);
                    q_d[j] = start + dir * travel * s;
                    let mut dq_d = Vector7::zeros();
                    dq_d[j] = dir * v * ds;
                    let tau = pd(&p, &q_d, &dq_d);
                    p.step(&tau).unwrap();
                    if cruise && t > t_a + 0.3 {
                        // modelled gravity is what the plant's firmware adds already; the Coriolis
                        // torque of a single moving joint on itself is 0 (M_jj does not depend on q_j)
                        pipeline(&model, &mut data, p.measured_q().as_slice(), p.measured_dq().as_slice()).unwrap();
                        samples.push(SweepSample { position: p.measured_q()[j], velocity: dir * v, torque: tau[j] - data.coriolis_torque[j] });
                    }
                }
            }
        }
        move_joint(&mut p, &mut q_d, j, home[j]);
        let fit = identify_sweep(&samples, DEFAULT_SMOOTHING_VELOCITY, 0.05).unwrap();
        let ec = (fit.friction.coulomb - truth[j].coulomb).abs();
        let ev = (fit.friction.viscous - truth[j].viscous).abs();
        println!(
            "joint {}: F_c {:.4} (true {:.4}), F_v {:.4} (true {:.4}), gravity error {:.3?} N·m, rms {:.4} N·m, {} samples",
            j + 1,
            fit.friction.coulomb,
            truth[j].coulomb,
            fit.friction.viscous,
            truth[j].viscous,
            fit.gravity_error,
            fit.rms_residual,
            fit.samples
        );
        worst_c = worst_c.max(ec / truth[j].coulomb);
        worst_v = worst_v.max(ev);
    }
    println!("worst relative Coulomb error {:.2} %, worst viscous error {:.4} N·m·s/rad", worst_c * 100.0, worst_v);
    // the viscous part is only ≤ 0.045 N·m at the sweep's 0.45 rad/s, under ≈ 0.2 N·m of
    // PD noise from the quantised, filtered velocity: it is identified less precisely
    assert!(worst_c < 0.03, "Coulomb {worst_c}");
    assert!(worst_v < 0.05, "viscous {worst_v}");
}

/// Moves joint `j` of the PD target `q_d` to `goal` in 1 s (min-jerk), then holds 0.3 s.
fn move_joint(p: &mut RealisticPlant, q_d: &mut Vector7, j: usize, goal: f64) {
    let start = q_d[j];
    for k in 0..1300 {
        let x = (k as f64 * 1e-3).min(1.0);
        let s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
        let ds = 30.0 * x * x * (1.0 - x) * (1.0 - x);
        q_d[j] = start + (goal - start) * s;
        let mut dq_d = Vector7::zeros();
        dq_d[j] = (goal - start) * ds;
        let tau = pd(p, q_d, &dq_d);
        p.step(&tau).unwrap();
    }
}

/// Position fraction s ∈ [0, 1] of a velocity trapezoid with cosine ramps of length `t_a`
/// that covers 1 in `t_total` (cruise speed 1/(t_total − t_a)); returns (s, ṡ·(t_total − t_a), cruising).
fn trapezoid(t: f64, t_a: f64, t_total: f64) -> (f64, f64, bool) {
    let vc = 1.0 / (t_total - t_a);
    let pi = std::f64::consts::PI;
    if t <= 0.0 {
        (0.0, 0.0, false)
    } else if t < t_a {
        let v = 0.5 * (1.0 - (pi * t / t_a).cos());
        let s = 0.5 * (t - t_a / pi * (pi * t / t_a).sin()) * vc;
        (s, v, false)
    } else if t < t_total - t_a {
        (vc * (t - 0.5 * t_a), 1.0, true)
    } else if t < t_total {
        let u = t_total - t;
        let v = 0.5 * (1.0 - (pi * u / t_a).cos());
        let s = 1.0 - 0.5 * (u - t_a / pi * (pi * u / t_a).sin()) * vc;
        (s, v, false)
    } else {
        (1.0, 0.0, false)
    }
}

/// The plant driven by a joint PD through sinusoids of every joint (a few rad/s).
fn sinusoid_target(t: f64) -> (Vector7, Vector7) {
    let mut q = Vector7::from_column_slice(&Q_READY);
    let mut dq = Vector7::zeros();
    for i in 0..7 {
        let (a, w) = (0.2, 2.0 + 0.7 * i as f64);
        q[i] += a * (w * t).sin();
        dq[i] = a * w * (w * t).cos();
    }
    (q, dq)
}

#[test]
fn velocity_estimator_tracks_the_true_velocity_from_quantised_positions() {
    let model = panda();
    let mut p = RealisticPlant::new(&model, sim_cfg(), PlantConfig::realistic(5), &Q_READY).unwrap();
    let res = p.config().encoder_resolution;
    let mut est = VelocityEstimator::new(1e-3, res, 50.0).unwrap();
    let (mut se, mut sd, mut raw, mut n) = (0.0, 0.0, 0.0, 0.0);
    let mut q_prev = *p.measured_q();
    let mut max_e = 0.0f64;
    for k in 0..4000 {
        let (q_d, dq_d) = sinusoid_target(k as f64 * 1e-3);
        let tau = pd(&p, &q_d, &dq_d);
        p.step(&tau).unwrap();
        let v = *est.step(p.measured_q());
        let truth = p.truth().dq;
        let diff = (p.measured_q() - q_prev) / 1e-3;
        q_prev = *p.measured_q();
        if k > 500 {
            se += (v - truth).norm_squared();
            sd += (p.measured_dq() - truth).norm_squared();
            raw += (diff - truth).norm_squared();
            n += 7.0;
            max_e = max_e.max((v - truth).amax());
        }
    }
    let (rms, rms_lp, rms_raw) = ((se / n).sqrt(), (sd / n).sqrt(), (raw / n).sqrt());
    println!("velocity RMS error: estimator {rms:.4} rad/s (max {max_e:.4}), plant's 200 Hz filtered differences {rms_lp:.4}, raw differences {rms_raw:.4}");
    assert!(rms < 0.01, "{rms}");
    assert!(rms < rms_raw, "no better than raw differences");
    assert!(max_e < 0.05, "{max_e}");
}

/// Runs the observer on the plant (no model mismatch, no delay, friction as realistic) with
/// gain `k`; returns (RMS of r − τ_d,filtered, RMS of τ_d) where τ_d = −τ_f is the true
/// friction torque and τ_d,filtered its first-order low-pass ṙ = K(τ_d − r) — the observer's
/// theoretical response (De Luca et al. 2006, eq. 7).
fn observer_error(k: f64, exact_sensing: bool) -> (f64, f64) {
    let model = panda();
    let mut cfg = PlantConfig { mass_error: 0.0, com_error: 0.0, delay_cycles: 0, ..PlantConfig::realistic(9) };
    if exact_sensing {
        cfg.encoder_resolution = 0.0;
    }
    let mut p = RealisticPlant::new(&model, sim_cfg(), cfg, &Q_READY).unwrap();
    let mut obs = MomentumObserver::new([k; 7], 1e-3).unwrap();
    let mut data = DynamicsData7::new(&model).unwrap();
    let mut est = VelocityEstimator::new(1e-3, 2e-5, 50.0).unwrap();
    let (mut se, mut sf, mut n) = (0.0, 0.0, 0.0);
    let mut filtered = Vector7::zeros();
    for step in 0..4000 {
        let (q_d, dq_d) = sinusoid_target(step as f64 * 1e-3);
        let tau = pd(&p, &q_d, &dq_d);
        p.step(&tau).unwrap();
        let (q, dq) = if exact_sensing { (p.truth().q, p.truth().dq) } else { (*p.measured_q(), *est.step(p.measured_q())) };
        pipeline(&model, &mut data, q.as_slice(), dq.as_slice()).unwrap();
        let r = *obs.step(&data, &dq, p.applied_torque());
        let f = -p.truth().friction_torque();
        filtered += (f - filtered) * (k * 1e-3);
        if step > 1000 {
            se += (r - filtered).norm_squared();
            sf += f.norm_squared();
            n += 7.0;
        }
    }
    ((se / n).sqrt(), (sf / n).sqrt())
}

#[test]
fn momentum_observer_estimates_the_friction_torque() {
    let (exact, rms_f) = observer_error(100.0, true);
    let (sensed, _) = observer_error(20.0, false);
    println!(
        "observer vs low-passed true friction (RMS {rms_f:.4} N·m): exact state, K = 100/s: {exact:.4} N·m; \
         2e-5 rad encoder + velocity estimator, K = 20/s: {sensed:.4} N·m"
    );
    assert!(rms_f > 0.3);
    assert!(exact < 0.02 * rms_f, "{exact} vs {rms_f}");
    assert!(sensed < 0.25 * rms_f, "{sensed} vs {rms_f}");
}

#[test]
fn default_controller_holds_and_reaches_on_the_realistic_plant() {
    // Not the bars (ctrl's defaults are changing; the Python test asserts them): here
    // the loop must stay finite, working and within a loose bound on the mismatched plant.
    let model = panda();
    let mut p = RealisticPlant::new(&model, sim_cfg(), PlantConfig::realistic(1), &Q_READY).unwrap();
    let mut ctrl = TaskController::new(&model, ControllerConfig::panda(&model)).unwrap();
    let mut d = DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::forward_kinematics(&model, &mut d, &Q_READY).unwrap();
    let (p0, o0) = (d.o_t_tip.p, quaternion_from_matrix(&d.o_t_tip.r));
    let mut input = ControlInput::at_rest(&Q_READY, p0, o0);
    let mut out = ControlOutput::default();
    let mut max_e = 0.0f64;
    for _ in 0..2500 {
        let t = p.time();
        let s = if t >= 2.0 { 1.0 } else { let x = t / 2.0; x * x * x * (10.0 - 15.0 * x + 6.0 * x * x) };
        input.time = t;
        input.q = *p.measured_q();
        input.dq = *p.measured_dq();
        input.wrench_ext = *p.measured_wrench();
        input.target_position = p0 + nalgebra::Vector3::new(0.0, 0.2, 0.0) * s;
        input.target_time = t;
        ctrl.step(&input, &mut out);
        assert!(out.tau.iter().all(|v| v.is_finite()));
        p.step(&out.tau).unwrap();
        let err = (p.truth().tip().1 - input.target_position).norm();
        max_e = max_e.max(err);
    }
    println!("default controller, realistic plant, 0.2 m quasi-static reach: max error {:.2} mm", max_e * 1e3);
    assert!(max_e < 0.05, "{max_e}");
}

#[test]
fn perturbed_models_differ_in_gravity_by_a_realistic_amount() {
    let model = panda();
    let truth = perturbed_model(&model, 0.1, 0.005, &mut Rng::new(1)).unwrap();
    let (mut a, mut b) = (DynamicsData7::new(&model).unwrap(), DynamicsData7::new(&truth).unwrap());
    pipeline(&model, &mut a, &Q_READY, &[0.0; 7]).unwrap();
    pipeline(&truth, &mut b, &Q_READY, &[0.0; 7]).unwrap();
    let dg = (a.gravity_torque - b.gravity_torque).amax();
    let g = a.gravity_torque.amax();
    println!("gravity mismatch at Q_READY: {dg:.3} N·m of {g:.3}");
    assert!(dg > 0.01 * g && dg < 0.2 * g, "{dg} of {g}");
}
