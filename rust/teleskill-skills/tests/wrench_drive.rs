//! A force DMP drives the hybrid force/position controller's desired wrench through
//! `WrenchDrive::drive`, with the real controller pressing the built-in simulated Panda on a plane:
//! the contact force follows the generating force profile.
use nalgebra::{UnitQuaternion, Vector1, Vector3};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, Mode, PlaneContact, SimConfig, Simulator, TaskController, Vector6};
use teleskill_skills::force::fit_force;
use teleskill_skills::wrench_drive::WrenchDrive;
use teleskill_skills::ScalingMode;

/// The desired wrench z [N] (negative: pressing down): 3 N → 12 N with a 1.5 N ripple → 5 N over 4 s.
fn profile(t: f64) -> f64 {
    let up = 1.0 / (1.0 + (-(t - 0.8) * 6.0).exp());
    let down = 1.0 / (1.0 + (-(t - 3.0) * 6.0).exp());
    -(3.0 + 9.0 * up * (1.0 - down) + 2.0 * down + 1.5 * (2.0 * std::f64::consts::PI * 0.8 * t).sin() * up * (1.0 - down))
}

fn min_jerk(s: f64) -> (f64, f64, f64) {
    let x = s.clamp(0.0, 1.0);
    if s >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    (x * x * x * (10.0 - 15.0 * x + 6.0 * x * x), 30.0 * x * x * (1.0 - x) * (1.0 - x), 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x))
}

#[test]
fn a_force_skill_drives_the_hybrid_controller_pressing_in_the_simulator() {
    let dt = 1e-3;
    let samples: Vec<Vector1<f64>> = (0..=4000).map(|i| Vector1::new(profile(i as f64 * dt))).collect();
    let force_model = fit_force(&samples, dt, 60, ScalingMode::Identity).unwrap();

    let model = panda();
    let mut cfg = ControllerConfig::panda(&model);
    cfg.hybrid.position_axes = [true, true, false, true, true, true];
    // Driving an axis the selection keeps in position control is refused.
    assert!(WrenchDrive::new(&force_model, [0], &cfg.hybrid.position_axes, dt, None).is_err());
    let mut drive = WrenchDrive::new(&force_model, [2], &cfg.hybrid.position_axes, dt, None).unwrap();

    let mut probe = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::pipeline(&model, &mut probe, &Q_READY, &[0.0; 7]).unwrap();
    let z_plane = probe.o_t_tip.p.z - 0.01;
    let mut sim = Simulator::new(&model, SimConfig { plane: Some(PlaneContact::horizontal(z_plane)), ..SimConfig::default() }, &Q_READY).unwrap();
    let mut ctrl = TaskController::new(&model, cfg).unwrap();
    let (r, p) = sim.tip();
    let (p0, q0): (Vector3<f64>, UnitQuaternion<f64>) = (*p, quaternion_from_matrix(r));
    let mut input = ControlInput::at_rest(&Q_READY, p0, q0);
    let mut out = ControlOutput::default();
    let mut tick = |input: &mut ControlInput, sim: &mut Simulator| {
        input.time = sim.time;
        input.q = sim.q;
        input.dq = sim.dq;
        input.wrench_ext = sim.measured_wrench();
        input.target_time = sim.time;
        ctrl.step(input, &mut out);
        assert!(out.tau.iter().all(|v| v.is_finite()));
        sim.step(&out.tau).unwrap();
    };
    // Approach: impedance, minimum-jerk to 1 mm below the plane.
    let delta = Vector3::new(0.0, 0.0, -0.011);
    for _ in 0..1500 {
        let (s, ds, dds) = min_jerk(sim.time / 1.0);
        input.target_position = p0 + delta * s;
        input.target_velocity = Vector6::new(0.0, 0.0, delta.z * ds, 0.0, 0.0, 0.0);
        input.target_acceleration = Vector6::new(0.0, 0.0, delta.z * dds, 0.0, 0.0, 0.0);
        tick(&mut input, &mut sim);
    }
    assert!(sim.contact_wrench()[2] > 0.5, "in contact before the switch");
    input.target_velocity = Vector6::zeros();
    input.target_acceleration = Vector6::zeros();
    // Switch to hybrid at the profile's start level, let the blend (0.5 s) finish.
    input.mode = Mode::Hybrid;
    input.desired_wrench[2] = force_model.demo_start[0];
    for _ in 0..800 {
        tick(&mut input, &mut sim);
    }
    // The force skill now drives S_d(t): one call per period.
    let (mut sum_err, mut max_err, mut n) = (0.0, 0.0f64, 0);
    let mut max_cmd_err = 0.0f64;
    for k in 0..4500 {
        drive.drive(&force_model, &mut input.desired_wrench);
        let t = (k + 1) as f64 * dt;
        max_cmd_err = max_cmd_err.max((input.desired_wrench[2] - profile(t.min(4.0))).abs());
        assert_eq!([input.desired_wrench[0], input.desired_wrench[1]], [0.0, 0.0], "other axes untouched");
        tick(&mut input, &mut sim);
        // Applied force (robot on environment) = −contact force on the robot; compare with the
        // generating profile after a 0.2 s lag allowance for the PI force loop to follow.
        if t > 0.2 {
            let applied = -sim.contact_wrench()[2];
            let err = (applied - profile(t.min(4.0))).abs();
            sum_err += err;
            max_err = max_err.max(err);
            n += 1;
        }
    }
    let mean_err = sum_err / n as f64;
    println!("force skill → hybrid: command vs profile max {max_cmd_err:.3} N; contact force vs profile mean {mean_err:.3} N, max {max_err:.3} N (profile 3–13.5 N)");
    assert!(max_cmd_err < 0.1, "the DMP reproduces the profile: {max_cmd_err}");
    assert!(mean_err < 0.5, "mean force error {mean_err}");
    assert!(max_err < 1.5, "max force error {max_err}");
    assert_eq!(ctrl.mode(), Mode::Hybrid);
}
