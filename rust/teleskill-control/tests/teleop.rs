//! Teleoperation paths closed through the controller and simulator: SpaceMouse → target
//! bridge → impedance; leader with clutch → mapping → impedance; hybrid force on a sloping
//! plane in a task frame.

mod common;
use common::*;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use teleskill::panda::Q_READY;
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use teleskill_control::controller::GainFrame;
use teleskill_control::teleop::{SpaceMouseIntegrator, TeleopMapping};
use teleskill_control::{Mode, PlaneContact, SimConfig, Vector6};

#[test]
fn spacemouse_twist_through_bridge_moves_the_robot_and_dead_band_holds_it() {
    let mut rig = Rig::ready(default_config());
    let (p0, q0) = rig.tip();
    let mut mouse = SpaceMouseIntegrator::new(p0, q0);
    let mut bridge = TargetBridge::new(BridgeConfig::default(), p0, q0).unwrap();
    let mut goal = (p0, q0);
    for k in 0..3000 {
        // noise inside the dead band all along; a 1 s push of 0.55 on x (→ 0.05 m/s) and 0.25 on yaw
        let mut twist = Vector6::new(0.03, -0.04, 0.02, 0.01, -0.03, 0.04);
        if (500..1500).contains(&k) {
            twist[0] = 0.55;
            twist[5] = 0.25;
        }
        if k % 33 == 0 {
            // the device is read at ~30 Hz
            goal = mouse.update(&(twist * 1.0), 33e-3);
            bridge.set_target(goal.0, goal.1);
        }
        let r = bridge.step(1e-3);
        rig.set_target(r.position, r.orientation, r.velocity, r.acceleration);
        rig.tick();
    }
    let (p, q) = rig.tip();
    let moved = p - p0;
    println!("SpaceMouse: moved {:.2} mm along x, {:.3} mm across, yaw {:.4} rad; error to integrated goal {:.3} mm",
        moved.x * 1e3, (moved.y.powi(2) + moved.z.powi(2)).sqrt() * 1e3, q.angle_to(&q0), (p - goal.0).norm() * 1e3);
    // ≈ 30 readings × 33 ms × 0.05 m/s
    assert!((moved.x - 0.05).abs() < 3e-3, "{moved}");
    assert!((moved.y.powi(2) + moved.z.powi(2)).sqrt() < 1e-3, "dead band must hold the other axes: {moved}");
    assert!((q.angle_to(&q0) - 0.1).abs() < 0.01, "{}", q.angle_to(&q0));
    assert!((p - goal.0).norm() < 1e-3);
    assert_eq!(rig.out.safety_counters.rate_limited, 0);
}

#[test]
fn clutch_regrip_does_not_move_the_robot_in_closed_loop() {
    let mut rig = Rig::ready(default_config());
    let (p0, q0) = rig.tip();
    // leader base rotated 90° about z, workspace scale 0.5
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2).into_inner();
    let mut map = TeleopMapping::new(r, 0.5, 1.0, p0, q0);
    let mut bridge = TargetBridge::new(BridgeConfig::default(), p0, q0).unwrap();
    let mut leader = Vector3::new(0.1, 0.0, 0.05);
    let mut max_jump: f64 = 0.0;
    let mut prev_goal = p0;
    let mut before_regrip = Vector3::zeros();
    let mut across_regrip = 0.0;
    for k in 0..5000 {
        let engaged = !(1500..2500).contains(&k);
        if k < 1500 {
            leader.x += 0.04e-3; // 6 cm of hand motion
        } else if k < 2500 {
            leader.x -= 0.06e-3; // the hand returns while released
        } else if k < 4000 {
            leader.x += 0.02e-3;
        }
        let (gp, gq) = map.update(&leader, &UnitQuaternion::identity(), engaged);
        max_jump = max_jump.max((gp - prev_goal).norm());
        prev_goal = gp;
        if k % 10 == 0 {
            bridge.set_target(gp, gq);
        }
        let rf = bridge.step(1e-3);
        rig.set_target(rf.position, rf.orientation, rf.velocity, rf.acceleration);
        rig.tick();
        if k == 2490 {
            before_regrip = rig.tip().0;
        }
        if k == 2510 {
            across_regrip = (rig.tip().0 - before_regrip).norm();
        }
    }
    let d = rig.tip().0 - p0;
    println!("clutch: max target step {:.4} mm/tick, robot motion over the 20 ticks around re-grip {:.4} mm, total y {:.2} mm", max_jump * 1e3, across_regrip * 1e3, d.y * 1e3);
    // the target never steps more than the engaged hand motion per tick (0.5 × 0.04 mm)
    assert!(max_jump < 0.021e-3, "{max_jump}");
    assert!(across_regrip < 0.1e-3, "{across_regrip}");
    // leader +x maps to robot +y at half scale: 6 cm + 3 cm of engaged hand motion → 4.5 cm
    assert!((d.y - 0.045).abs() < 2e-3, "{d}");
}

#[test]
fn hybrid_force_on_a_sloping_plane_in_the_task_frame() {
    let tilt = 20f64.to_radians();
    let rf: Matrix3<f64> = Rotation3::from_axis_angle(&Vector3::y_axis(), tilt).into_inner();
    let n = rf * Vector3::z();
    let mut cfg = default_config();
    cfg.impedance.frame = GainFrame::Task(rf);
    cfg.hybrid.position_axes = [true, true, false, true, true, true];
    let model = teleskill::panda::panda();
    let mut probe = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::pipeline(&model, &mut probe, &Q_READY, &[0.0; 7]).unwrap();
    let p_start = probe.o_t_tip.p;
    let plane = PlaneContact { point: p_start - n * 0.01, normal: n, ..PlaneContact::horizontal(0.0) };
    let mut rig = Rig::new(cfg, SimConfig { plane: Some(plane), ..SimConfig::default() }, &Q_READY);
    let (p0, q0) = rig.tip();
    let delta = -n * 0.0105;
    for _ in 0..1500 {
        let (s, ds, dds) = min_jerk(rig.sim.time, 1.0);
        rig.set_target(p0 + delta * s, q0, lin6(delta * ds), lin6(delta * dds));
        rig.tick();
    }
    rig.input.mode = Mode::Hybrid;
    let push = -n * 10.0;
    rig.input.desired_wrench = Vector6::new(push.x, push.y, push.z, 0.0, 0.0, 0.0);
    let mut max_f: f64 = 0.0;
    let mut tail = 0.0;
    for k in 0..3000 {
        rig.refresh_target();
        rig.tick();
        let w = rig.sim.contact_wrench();
        let f = Vector3::new(w[0], w[1], w[2]).dot(&n);
        max_f = max_f.max(f);
        if k >= 2000 {
            tail += (f - 10.0).abs() / 1000.0;
        }
    }
    // in-plane position held (task-frame x, y of the error)
    let e = rf.transpose() * Vector3::new(rig.out.pose_error[0], rig.out.pose_error[1], rig.out.pose_error[2]);
    println!("sloping plane 20°: normal force overshoot {:.3} N, steady |error| {tail:.1e} N, in-plane error {:.1e} mm", max_f - 10.0, (e.x.powi(2) + e.y.powi(2)).sqrt() * 1e3);
    assert!(max_f - 10.0 < 2.0 && tail < 0.5);
    assert!((e.x.powi(2) + e.y.powi(2)).sqrt() < 2e-3, "{e}");
}
