//! Zero heap allocations per step: controller (impedance, Λ-aware, hybrid, blend, null space,
//! safety), simulator, target bridge and SpaceMouse integrator, counted by a global allocator.
//! One test in this binary, so no other test allocates concurrently.

use nalgebra::Vector3;
use teleskill_testkit::allocations;
use teleskill::panda::{panda, Q_READY};
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use teleskill_control::controller::DampingMode;
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::teleop::SpaceMouseIntegrator;
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, Mode, PlaneContact, SimConfig, Simulator, TaskController, Vector6, Vector7};

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

#[test]
fn no_allocation_in_the_loop() {
    let model = panda();
    for lambda_aware in [false, true] {
        let mut cfg = ControllerConfig::panda(&model);
        cfg.nullspace.centring_gain = 100.0;
        cfg.nullspace.posture_stiffness = 5.0;
        cfg.impedance.integral_gain = [100.0; 6];
        if lambda_aware {
            cfg.impedance.damping = DampingMode::LambdaAware;
        }
        let mut ctrl = TaskController::new(&model, cfg).unwrap();
        let z = 0.45;
        let sim_cfg = SimConfig { plane: Some(PlaneContact::horizontal(z)), ..SimConfig::default() };
        let mut sim = Simulator::new(&model, sim_cfg, &Q_READY).unwrap();
        let (r, p) = sim.tip();
        let q0 = quaternion_from_matrix(r);
        let mut input = ControlInput::at_rest(&Q_READY, *p, q0);
        input.posture = Some(input.q);
        let mut bridge = TargetBridge::new(BridgeConfig::default(), *p, q0).unwrap();
        let mut mouse = SpaceMouseIntegrator::new(*p, q0);
        let mut out = ControlOutput::default();
        let n = 3000;
        let before = allocations();
        for k in 0..n {
            let (mp, mq) = mouse.update(&Vector6::new(0.3, 0.0, -0.8, 0.0, 0.0, 0.2), 1e-3);
            if k % 50 == 0 {
                bridge.set_target(mp, mq);
            }
            let rf = bridge.step(1e-3);
            input.time = sim.time;
            input.q = sim.q;
            input.dq = sim.dq;
            input.wrench_ext = sim.measured_wrench();
            input.target_position = rf.position;
            input.target_orientation = rf.orientation;
            input.target_velocity = rf.velocity;
            input.target_acceleration = rf.acceleration;
            input.target_time = sim.time;
            input.mode = if (k / 1000) % 2 == 1 { Mode::Hybrid } else { Mode::Impedance };
            input.desired_wrench = Vector6::new(0.0, 0.0, -5.0, 0.0, 0.0, 0.0);
            if k == 2900 {
                input.q[1] = f64::NAN;
            }
            ctrl.step(&input, &mut out);
            sim.step(&out.tau).unwrap();
        }
        // the limit paths: a far target with a 5 m/s feed-forward and fast joints (the joint
        // velocity bound's Cholesky, the Cartesian brake, the feed-forward clamp)
        ctrl.reset(); // clears the contact stop the plane latched, so the law runs
        input.mode = Mode::Impedance;
        input.wrench_ext = Vector6::zeros();
        input.q = sim.q;
        input.dq = Vector7::from_column_slice(&[2.0, -2.0, 2.0, 2.0, 2.5, -2.5, 2.5]);
        input.target_position = Vector3::new(5.0, 5.0, 5.0);
        input.target_velocity = Vector6::new(5.0, 0.0, 0.0, 0.0, 0.0, 9.0);
        input.target_acceleration = Vector6::new(50.0, 0.0, 0.0, 0.0, 0.0, 90.0);
        for _ in 0..50 {
            input.time += 1e-3;
            input.target_time = input.time;
            ctrl.step(&input, &mut out);
        }
        assert!(out.safety_counters.joint_velocity > 0 && out.safety_counters.cartesian_speed > 0 && out.safety_counters.feedforward > 0, "{:?}", out.safety_counters);
        input.stop = true;
        for _ in 0..100 {
            input.time += 1e-3;
            ctrl.step(&input, &mut out);
        }
        let count = allocations() - before;
        println!("lambda_aware={lambda_aware}: {count} allocations over {} steps (tip moved to {:.3?})", n + 100, Vector3::from(sim.tip().1.xyz()));
        assert_eq!(count, 0);
        assert!(out.safety_counters.non_finite >= 1);
    }
    // the counter does see this thread's allocations
    assert!(teleskill_testkit::allocations_during(|| drop(std::hint::black_box(vec![0u8; 32]))) >= 1);
}
