//! Closed loop in the built-in simulator: reach, rolling stroke, force on a plane, null-space
//! centring, integral terms, zero-stiffness guidance, Λ-aware damping.

mod common;
use common::*;
use nalgebra::Vector3;
use teleskill_control::controller::DampingMode;
use teleskill_control::nullspace::centring_cost;
use teleskill_control::{Mode, SimConfig, Status, Vector6, Vector7};

/// Runs a reach of `delta` with min-jerk timing `t_end` plus 0.5 s settling; returns
/// (max position error [m], max orientation error [rad], final error [m]).
fn reach(rig: &mut Rig, delta: Vector3<f64>, t_end: f64) -> (f64, f64, f64) {
    let (p0, q0) = rig.tip();
    let mut max_e: f64 = 0.0;
    let mut max_o: f64 = 0.0;
    let n = ((t_end + 0.5) / 1e-3) as usize;
    for _ in 0..n {
        let (s, ds, dds) = min_jerk(rig.sim.time, t_end);
        rig.set_target(p0 + delta * s, q0, lin6(delta * ds), lin6(delta * dds));
        assert_eq!(rig.tick(), Status::Working);
        let (p, q) = rig.tip();
        let (s, _, _) = min_jerk(rig.sim.time, t_end);
        max_e = max_e.max((p - (p0 + delta * s)).norm());
        max_o = max_o.max(q.angle_to(&q0));
    }
    let (p, _) = rig.tip();
    (max_e, max_o, (p - (p0 + delta)).norm())
}

#[test]
fn min_jerk_reach_03m_tracks_within_2mm_and_001rad() {
    let mut rig = Rig::ready(default_config());
    let (e, o, fin) = reach(&mut rig, Vector3::new(0.0, 0.3, -0.05), 2.0);
    println!("reach: max pos err {:.3} mm, max ori err {:.4} rad, final {:.3} mm", e * 1e3, o, fin * 1e3);
    assert!(e < 2e-3, "max position error {e}");
    assert!(o < 0.01, "max orientation error {o}");
    assert!(fin < 0.5e-3, "final error {fin}");
    assert_eq!(rig.out.safety_counters.rate_limited, 0);
}

#[test]
fn lambda_aware_damping_reach_tracks() {
    let mut cfg = default_config();
    cfg.impedance.damping = DampingMode::LambdaAware;
    cfg.impedance.damping_ratio = [0.9; 6];
    let mut rig = Rig::ready(cfg);
    let (e, o, fin) = reach(&mut rig, Vector3::new(0.0, 0.3, -0.05), 2.0);
    println!("Λ-aware reach: max pos err {:.3} mm, ori {:.4} rad, final {:.3} mm", e * 1e3, o, fin * 1e3);
    assert!(e < 2e-3 && o < 0.01 && fin < 0.5e-3, "{e} {o} {fin}");
}

#[test]
fn rolling_stroke_back_and_forth_tracks_within_2mm() {
    let mut rig = Rig::ready(default_config());
    let (p0, q0) = rig.tip();
    let stroke = Vector3::new(0.2, 0.0, 0.0);
    let half = 1.0;
    let mut max_e: f64 = 0.0;
    let mut max_o: f64 = 0.0;
    let cycles = 3;
    for _ in 0..(2.0 * half * cycles as f64 / 1e-3) as usize {
        let t = rig.sim.time;
        let k = (t / half).floor() as usize;
        let tl = t - k as f64 * half;
        let (s, ds, dds) = min_jerk(tl, half);
        let (s, ds, dds) = if k % 2 == 0 { (s, ds, dds) } else { (1.0 - s, -ds, -dds) };
        rig.set_target(p0 + stroke * s, q0, lin6(stroke * ds), lin6(stroke * dds));
        rig.tick();
        let (p, q) = rig.tip();
        let tn = rig.sim.time;
        let kn = (tn / half).floor() as usize;
        let (sn, _, _) = min_jerk(tn - kn as f64 * half, half);
        let sn = if kn % 2 == 0 { sn } else { 1.0 - sn };
        max_e = max_e.max((p - (p0 + stroke * sn)).norm());
        max_o = max_o.max(q.angle_to(&q0));
    }
    println!("stroke: max pos err {:.3} mm, max ori err {:.4} rad", max_e * 1e3, max_o);
    assert!(max_e < 2e-3, "{max_e}");
    assert!(max_o < 0.01, "{max_o}");
}

#[test]
fn hybrid_force_10n_on_plane_settles_without_overshoot() {
    let (overshoot, err, rig) = press(10.0);
    println!("force 10 N: overshoot {overshoot:.3} N, steady |error| {err:.1e} N");
    assert!(overshoot < 2.0, "{overshoot}");
    assert!(err < 0.5, "{err}");
    assert_eq!(rig.ctrl.mode(), Mode::Hybrid);
    // the impedance → hybrid blend never needed the rate limiter
    assert_eq!(rig.out.safety_counters.rate_limited, 0);
    // position axes still hold: x, y within 1 mm of the start
    assert!(rig.out.pose_error[0].abs() < 1e-3 && rig.out.pose_error[1].abs() < 1e-3, "{}", rig.out.pose_error);
}

#[test]
fn nullspace_centring_moves_joints_not_the_end_effector() {
    let mut cfg = default_config();
    cfg.nullspace.centring_gain = 300.0;
    cfg.nullspace.damping = 3.0;
    let q0 = [0.0, -0.785, 1.5, -2.356, 0.0, 1.571, 0.785];
    let mut rig = Rig::new(cfg.clone(), SimConfig::default(), &q0);
    let (p0, o0) = rig.tip();
    let cost0 = centring_cost(&cfg.nullspace, &rig.sim.q);
    let mut max_dp: f64 = 0.0;
    for _ in 0..4000 {
        rig.refresh_target();
        rig.tick();
        max_dp = max_dp.max((rig.tip().0 - p0).norm());
    }
    let cost1 = centring_cost(&cfg.nullspace, &rig.sim.q);
    let dq = (rig.sim.q - Vector7::from_column_slice(&q0)).norm();
    println!("centring: Q {cost0:.4} → {cost1:.4}, |Δq| {dq:.3} rad, max EE motion {:.4} mm, ori {:.5} rad", max_dp * 1e3, rig.tip().1.angle_to(&o0));
    assert!(cost1 > cost0 + 0.005, "{cost0} → {cost1}");
    // the closest normalised distance to a joint limit grew
    let margin = |q: &Vector7| {
        (0..7).map(|i| ((q[i] - cfg.nullspace.joint_lower[i]).min(cfg.nullspace.joint_upper[i] - q[i])) / (cfg.nullspace.joint_upper[i] - cfg.nullspace.joint_lower[i])).fold(f64::INFINITY, f64::min)
    };
    let m0 = margin(&Vector7::from_column_slice(&q0));
    let m1 = margin(&rig.sim.q);
    println!("centring: closest normalised limit distance {m0:.3} → {m1:.3}");
    assert!(m1 > m0 + 0.002, "{m0} → {m1}");
    assert!(dq > 0.1, "joints barely moved: {dq}");
    assert!(max_dp < 0.5e-3, "{max_dp}");
}

#[test]
fn integral_term_removes_steady_error_and_is_bounded() {
    // 10 N constant push along x: without integral the error is 10/K = 5 mm.
    let run = |gain: f64| {
        let mut cfg = default_config();
        cfg.impedance.integral_gain = [gain, gain, gain, 0.0, 0.0, 0.0];
        cfg.impedance.integral_limit = [20.0, 20.0, 20.0, 2.0, 2.0, 2.0];
        let mut rig = Rig::ready(cfg);
        rig.sim.external_wrench = Vector6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for _ in 0..4000 {
            rig.refresh_target();
            rig.tick();
        }
        rig.out.pose_error[0]
    };
    let without = run(0.0);
    let with = run(20000.0);
    println!("integral: steady x error {:.3} mm without, {:.4} mm with", without * 1e3, with * 1e3);
    assert!((without - 0.005).abs() < 0.5e-3, "{without}");
    assert!(with.abs() < 0.1e-3, "{with}");
    // anti-windup: a 50 N push exceeds the 20 N integral bound, the error stays (50−20)/K
    let mut cfg = default_config();
    cfg.impedance.integral_gain = [20000.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    cfg.impedance.integral_limit = [20.0, 20.0, 20.0, 2.0, 2.0, 2.0];
    let mut rig = Rig::ready(cfg);
    rig.sim.external_wrench = Vector6::new(50.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for _ in 0..4000 {
        rig.refresh_target();
        rig.tick();
    }
    let e = rig.out.pose_error[0];
    println!("anti-windup: 50 N push, error {:.3} mm (expected 15)", e * 1e3);
    assert!((e - 0.015).abs() < 1e-3, "{e}");
}

#[test]
fn zero_stiffness_axis_is_free_guidance_while_others_hold() {
    let mut cfg = default_config();
    cfg.impedance.stiffness = [0.0, 2000.0, 2000.0, 150.0, 150.0, 150.0];
    cfg.impedance.extra_damping = [20.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let mut rig = Rig::ready(cfg);
    let (p0, _) = rig.tip();
    // a hand pushes 3 N along x (base) for 0.5 s, then lets go
    rig.sim.external_wrench = Vector6::new(3.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..2000 {
        if k == 500 {
            rig.sim.external_wrench = Vector6::zeros();
        }
        rig.refresh_target();
        rig.tick();
    }
    let d = rig.tip().0 - p0;
    println!("guidance: moved x {:.1} mm, y {:.3} mm, z {:.3} mm", d.x * 1e3, d.y * 1e3, d.z * 1e3);
    assert!(d.x > 0.05, "x should move freely: {}", d.x);
    assert!(d.y.abs() < 1e-3 && d.z.abs() < 1e-3, "{d}");
}

#[test]
fn stiffness_in_the_end_effector_frame_is_rotated_to_the_base() {
    // At the ready pose the tool z axis points down (−z base). Soft along tool z only.
    let mut cfg = default_config();
    cfg.impedance.frame = teleskill_control::controller::GainFrame::EndEffector;
    cfg.impedance.stiffness = [3000.0, 3000.0, 300.0, 150.0, 150.0, 150.0];
    let push = |w: Vector6| {
        let mut rig = Rig::ready(cfg.clone());
        let (p0, _) = rig.tip();
        rig.sim.external_wrench = w;
        for _ in 0..3000 {
            rig.refresh_target();
            rig.tick();
        }
        rig.tip().0 - p0
    };
    let dz = push(Vector6::new(0.0, 0.0, 6.0, 0.0, 0.0, 0.0));
    let dx = push(Vector6::new(6.0, 0.0, 0.0, 0.0, 0.0, 0.0));
    println!("EE-frame stiffness: 6 N along base z → {:.2} mm (expect 20), along base x → {:.2} mm (expect 2)", dz.z * 1e3, dx.x * 1e3);
    assert!((dz.z - 6.0 / 300.0).abs() < 0.5e-3, "{dz}");
    assert!((dx.x - 6.0 / 3000.0).abs() < 0.2e-3, "{dx}");
}
