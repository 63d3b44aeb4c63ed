//! Identities: q_d vs −q_d, orientation error continuity through 180°, null-space torque gives
//! zero task acceleration, static wrench independent of the posture target, Λ-aware damping.

mod common;
use common::*;
use nalgebra::{Matrix6, UnitQuaternion, Vector3};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::orientation::orientation_error;
use teleskill_control::{ControlInput, ControlOutput, Matrix7, TaskController, Vector7};

fn one_step(cfg: teleskill_control::ControllerConfig, input: &ControlInput) -> ControlOutput {
    let mut c = TaskController::new(&panda(), cfg).unwrap();
    // start the rate limiter at the requested torque so the law itself is compared
    let mut out = ControlOutput::default();
    c.step(input, &mut out);
    let req = out.tau_requested;
    let mut c = TaskController::new(&panda(), c.config().clone()).unwrap();
    c.safety_mut().set_last_sent(&req);
    c.step(input, &mut out);
    out
}

#[test]
fn negated_target_quaternion_gives_identical_torque() {
    let q = [0.2, -0.5, 0.3, -2.0, 0.4, 1.9, 0.5];
    let mut input = ControlInput::at_rest(&q, Vector3::new(0.4, 0.1, 0.5), UnitQuaternion::from_euler_angles(3.0, 0.2, -0.4));
    input.dq = Vector7::from_column_slice(&[0.1, -0.2, 0.05, 0.3, -0.1, 0.2, 0.4]);
    let a = one_step(default_config(), &input);
    input.target_orientation = UnitQuaternion::new_unchecked(-input.target_orientation.into_inner());
    let b = one_step(default_config(), &input);
    println!("q_d vs −q_d: |Δτ| = {:e}, |τ| = {:.3}", (a.tau - b.tau).amax(), a.tau.amax());
    assert!(a.tau.amax() > 1.0, "the test needs a non-trivial torque");
    assert_eq!(a.tau_requested, b.tau_requested);
    assert_eq!(a.tau, b.tau);
}

#[test]
fn orientation_error_is_continuous_when_the_target_passes_180_degrees() {
    // The robot follows a target spinning about z through 180° absolute; the target stream is
    // canonicalised (w ≥ 0), so its quaternion flips sign at 180°. The error must not jump.
    let axis = Vector3::z_axis();
    let n = 2000;
    let mut prev: Option<Vector3<f64>> = None;
    let mut max_jump: f64 = 0.0;
    for k in 0..=n {
        let th = 3.0 + 0.3 * k as f64 / n as f64; // 171.9° … 189.1°
        let mut qd = UnitQuaternion::from_axis_angle(&axis, th);
        if qd.w < 0.0 {
            qd = UnitQuaternion::new_unchecked(-qd.into_inner());
        }
        let cur = UnitQuaternion::from_axis_angle(&axis, th - 0.05);
        let e = orientation_error(&cur, &qd);
        if let Some(p) = prev {
            max_jump = max_jump.max((e - p).norm());
        }
        prev = Some(e);
        assert!((e.norm() - (0.025f64).sin()).abs() < 1e-12);
    }
    println!("max error change per step through 180° absolute: {max_jump:e}");
    assert!(max_jump < 1e-9, "{max_jump}");
    // Relative angle sweeping through 180°: the magnitude sin(θ/2) is continuous.
    let cur = UnitQuaternion::identity();
    let mut prev_mag: Option<f64> = None;
    for k in 0..=n {
        let th = std::f64::consts::PI - 0.1 + 0.2 * k as f64 / n as f64;
        let e = orientation_error(&cur, &UnitQuaternion::from_axis_angle(&axis, th));
        if let Some(p) = prev_mag {
            assert!((e.norm() - p).abs() < 1e-4);
        }
        prev_mag = Some(e.norm());
    }
}

#[test]
fn nullspace_torque_produces_zero_task_acceleration() {
    let model = panda();
    let mut data = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    let mut worst: f64 = 0.0;
    let mut seed = 7u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _ in 0..50 {
        let mut q = Q_READY;
        for v in q.iter_mut() {
            *v += 0.5 * rnd();
        }
        teleskill::dynamics::pipeline(&model, &mut data, &q, &[0.0; 7]).unwrap();
        let tau0 = Vector7::from_fn(|_, _| 20.0 * rnd());
        let nt = Matrix7::from_column_slice(data.nullspace_t.as_slice());
        let mut tn = Vector7::zeros();
        teleskill_control::nullspace::project_to(&nt, &tau0, &mut tn);
        // ẍ = J·M⁻¹·τ_null (q̇ = 0)
        let mut qdd = tn;
        teleskill::linalg::cholesky_solve_in_place(&data.mass_cholesky, &mut qdd);
        let xdd = data.jacobian.matrix * qdd;
        // scale: the acceleration the unprojected torque would give
        let mut qdd0 = tau0;
        teleskill::linalg::cholesky_solve_in_place(&data.mass_cholesky, &mut qdd0);
        let ref_acc = (data.jacobian.matrix * qdd0).amax();
        worst = worst.max(xdd.amax() / ref_acc);
        // and the static wrench it maps to: J̄ᵀ·τ_null = 0
        let w = data.jbar.transpose() * tn;
        assert!(w.amax() < 1e-9 * tau0.amax(), "{w}");
    }
    println!("null-space task acceleration relative to unprojected: {worst:e}");
    assert!(worst < 1e-10, "{worst}");
}

#[test]
fn static_wrench_does_not_depend_on_the_posture_target() {
    let mut cfg = default_config();
    cfg.nullspace.posture_stiffness = 20.0;
    cfg.nullspace.centring_gain = 100.0;
    let q = [0.1, -0.6, 0.2, -2.2, 0.1, 1.7, 0.7];
    let input0 = ControlInput::at_rest(&q, Vector3::new(0.35, 0.05, 0.45), UnitQuaternion::from_euler_angles(3.1, 0.1, 0.2));
    let mut a = input0;
    a.posture = Some(Vector7::from_column_slice(&Q_READY));
    let mut b = input0;
    b.posture = Some(Vector7::from_column_slice(&[1.0, 0.3, -1.0, -1.5, 1.0, 2.5, -0.5]));
    let oa = one_step(cfg.clone(), &a);
    let ob = one_step(cfg, &b);
    let model = panda();
    let mut data = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::pipeline(&model, &mut data, &q, &[0.0; 7]).unwrap();
    let wa = data.jbar.transpose() * oa.tau_requested;
    let wb = data.jbar.transpose() * ob.tau_requested;
    println!("static wrench difference {:e} (null torques differ by {:.2} N·m)", (wa - wb).amax(), (oa.tau_nullspace - ob.tau_nullspace).amax());
    assert!((oa.tau_nullspace - ob.tau_nullspace).amax() > 1.0);
    assert!((wa - wb).amax() < 1e-9, "{}", (wa - wb).amax());
}

#[test]
fn lambda_aware_damping_satisfies_its_defining_identity() {
    // D = 2ζΛ^½(Λ^-½KΛ^-½)^½Λ^½ ⇔ D·Λ⁻¹·D = 4ζ²K with D symmetric positive definite;
    // for commuting Λ = λI, K = kI it is 2ζ√(λk)·I.
    let model = panda();
    let mut data = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::pipeline(&model, &mut data, &Q_READY, &[0.0; 7]).unwrap();
    let lam = data.task_inertia;
    let k = Matrix6::from_diagonal(&nalgebra::Vector6::new(2000.0, 2000.0, 2000.0, 150.0, 150.0, 150.0));
    let zeta = 0.7;
    let d = teleskill_control::controller::lambda_aware_damping(&lam, &k, zeta).unwrap();
    let prop = d * lam.try_inverse().unwrap() * d;
    let rel = (prop - k * (4.0 * zeta * zeta)).amax() / (4.0 * zeta * zeta * 2000.0);
    println!("Λ-aware damping: |DΛ⁻¹D − 4ζ²K|/|4ζ²K| = {rel:e}");
    assert!(rel < 1e-9, "{rel}");
    assert!((d - d.transpose()).amax() < 1e-8 * d.amax());
    assert!(nalgebra::SymmetricEigen::new(d).eigenvalues.min() > 0.0);
    let scalar = teleskill_control::controller::lambda_aware_damping(&(Matrix6::identity() * 3.0), &(Matrix6::identity() * 2000.0), zeta).unwrap();
    assert!((scalar - Matrix6::identity() * (2.0 * zeta * (3.0f64 * 2000.0).sqrt())).amax() < 1e-9);
}

#[test]
fn consistent_damping_is_a_congruence_of_the_task_inertia() {
    // D = S·Λ·S, sᵢ = √(2ζ)(kᵢ/λᵢᵢ)^¼ (capped): symmetric, positive definite,
    // Dᵢᵢ = 2ζ√(kᵢ·min(λᵢᵢ, capᵢ)); and the
    // joint damping JᵀDJ relative to the joint inertia (the discrete-time pole a = dt·λ_max(M⁻¹JᵀDJ)
    // that one cycle of delay needs < 1) stays far below the one of fixed nominal inertias.
    let model = panda();
    let mut data = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::pipeline(&model, &mut data, &Q_READY, &[0.0; 7]).unwrap();
    let lam = data.task_inertia;
    let k = nalgebra::Vector6::new(2000.0, 2000.0, 2000.0, 150.0, 150.0, 150.0);
    let zeta = nalgebra::Vector6::repeat(1.0);
    let mut ic = teleskill_control::controller::ImpedanceConfig::default();
    ic.nominal_inertia = [0.0; 6];
    let d = teleskill_control::controller::consistent_damping(&lam, &k, &zeta, &ic, &[true; 6]);
    for i in 0..6 {
        let cap = teleskill_control::controller::DAMPING_INERTIA_CAP[i];
        let want = 2.0 * (k[i] * lam[(i, i)].min(cap)).sqrt();
        assert!((d[(i, i)] - want).abs() < 1e-12 * want, "axis {i}: {} vs {want}", d[(i, i)]);
    }
    assert!((d - d.transpose()).amax() < 1e-12 * d.amax());
    assert!(nalgebra::SymmetricEigen::new(d).eigenvalues.min() > 0.0);
    let m = Matrix7::from_column_slice(data.mass_matrix.as_slice());
    let j = data.jacobian.matrix;
    let pole = |d: &Matrix6<f64>| {
        // largest generalised eigenvalue of (JᵀDJ, M): eig of L⁻¹·JᵀDJ·L⁻ᵀ, M = L·Lᵀ
        let l = m.cholesky().unwrap().l();
        let li = l.try_inverse().unwrap();
        let a = li * (j.transpose() * d * j) * li.transpose();
        nalgebra::SymmetricEigen::new(a).eigenvalues.max() * 1e-3
    };
    ic.nominal_inertia = [3.0, 3.0, 3.0, 0.05, 0.05, 0.05];
    let d_old = teleskill_control::controller::consistent_damping(&lam, &k, &zeta, &ic, &[true; 6]);
    let (a_new, a_old) = (pole(&d), pole(&d_old));
    println!("damping pole dt·λmax(M⁻¹JᵀDJ): consistent {a_new:.3}, nominal inertias {a_old:.3}");
    assert!(a_new < 0.5, "{a_new}");
    assert!(a_old > a_new);
}
