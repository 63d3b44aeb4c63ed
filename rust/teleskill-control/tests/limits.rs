//! Limits on what a user can ask: a 5 m reach, a 1 m/s feed-forward, a reference outside the
//! workspace, a joint driven by a constant torque. In every case the joint speeds stay within
//! the Panda's limits (2.175 / 2.61 rad/s), nothing becomes non-finite, every command passes
//! the per-tick checks of the rig, and the flags name the limit that acted.

mod common;
use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::safety::{flags, PANDA_JOINT_VELOCITY_MAX};
use teleskill_control::{SafetyConfig, SafetyLayer, SimConfig, Simulator, Status, Vector6, Vector7};

/// Largest |q̇ᵢ| / v_maxᵢ seen so far.
fn speed_ratio(dq: &Vector7) -> f64 {
    (0..7).map(|i| dq[i].abs() / PANDA_JOINT_VELOCITY_MAX[i]).fold(0.0, f64::max)
}

struct Run {
    max_ratio: f64,
    max_tip_speed: f64,
    flags: u32,
}

/// Runs `n` ticks with the target set by `target(t)` → (p, v, a); checks finiteness each tick.
fn run(rig: &mut Rig, n: usize, mut target: impl FnMut(f64) -> (Vector3<f64>, Vector6, Vector6)) -> Run {
    let (_, q0) = rig.tip();
    let mut r = Run { max_ratio: 0.0, max_tip_speed: 0.0, flags: 0 };
    for _ in 0..n {
        let (p, v, a) = target(rig.sim.time);
        rig.set_target(p, q0, v, a);
        let st = rig.tick();
        assert_ne!(st, Status::NonFinite, "controller saw a non-finite state at t = {}", rig.sim.time);
        assert!(rig.sim.q.iter().chain(rig.sim.dq.iter()).all(|v| v.is_finite()), "plant diverged at t = {}", rig.sim.time);
        let ratio = speed_ratio(&rig.sim.dq);
        r.max_ratio = r.max_ratio.max(ratio);
        r.max_tip_speed = r.max_tip_speed.max(rig.out.velocity.fixed_rows::<3>(0).norm());
        r.flags |= rig.out.safety_flags;
    }
    r
}

fn names(f: u32) -> Vec<&'static str> {
    flags::names(f).collect()
}

#[test]
fn five_metre_min_jerk_reach_stays_within_joint_speed_limits() {
    // the `control sim --distance 5` case: a 5 m reach along +y in 2 s asks for 4.7 m/s peak
    let mut rig = Rig::ready(default_config());
    let (p0, _) = rig.tip();
    let delta = Vector3::new(0.0, 5.0, 0.0);
    let r = run(&mut rig, 3000, |t| {
        let (s, ds, dds) = min_jerk(t, 2.0);
        (p0 + delta * s, lin6(delta * ds), lin6(delta * dds))
    });
    println!("5 m reach: max |dq|/limit {:.3}, max tip speed {:.3} m/s, flags {:?}", r.max_ratio, r.max_tip_speed, names(r.flags));
    assert!(r.max_ratio < 1.0, "joint speed {} × limit", r.max_ratio);
    assert!(r.max_tip_speed < 1.2, "tip speed {}", r.max_tip_speed);
    for bit in [flags::WORKSPACE, flags::FEEDFORWARD, flags::POSE_ERROR] {
        assert!(r.flags & bit != 0, "limit {bit:#x} did not act: {:?}", names(r.flags));
    }
    // it ends at rest at the workspace face y = 0.9 (or as close as the arm reaches)
    let (p, _) = rig.tip();
    assert!(p.y > 0.5 && p.y < 0.9 + 1e-3, "{}", p.y);
    println!("5 m reach: final joint speed {:.3} rad/s", rig.sim.dq.amax());
    assert!(rig.out.safety_counters.feedforward > 0 && rig.out.safety_counters.workspace > 0);
}

#[test]
fn one_metre_per_second_feedforward_is_bounded() {
    // a stationary target with a 1 m/s (and 3 rad/s) feed-forward twist: inconsistent on purpose
    let mut rig = Rig::ready(default_config());
    let (p0, _) = rig.tip();
    let v = Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 3.0);
    let r = run(&mut rig, 2000, |_| (p0, v, Vector6::zeros()));
    println!("1 m/s ff: max |dq|/limit {:.3}, max tip speed {:.3}, flags {:?}", r.max_ratio, r.max_tip_speed, names(r.flags));
    assert!(r.max_ratio < 1.0, "joint speed {} × limit", r.max_ratio);
    assert!(r.flags & flags::FEEDFORWARD != 0, "{:?}", names(r.flags)); // 3 rad/s > 2 rad/s
    // a moving 1 m/s reference along +y for 0.3 s (consistent position and velocity, starting
    // and stopping with a velocity step): within the joint and Cartesian speed limits
    let mut rig = Rig::ready(default_config());
    let (p0, _) = rig.tip();
    let r = run(&mut rig, 1500, |t| {
        let s = t.min(0.3);
        let vx = if t < 0.3 { 1.0 } else { 0.0 };
        (p0 + Vector3::new(0.0, s, 0.0), Vector6::new(0.0, vx, 0.0, 0.0, 0.0, 0.0), Vector6::zeros())
    });
    // a 1 m/s velocity *step* used to drive joint 2 through the others' torques (off-diagonal
    // inertia) to ≈ 1.09 × its limit; the feed-forward twist now changes no faster than
    // max_cartesian_acceleration, so the damping term never sees the whole step at once
    println!("1 m/s step: max |dq|/limit {:.3}", r.max_ratio);
    assert!(r.max_ratio < 1.0, "joint speed {} × limit", r.max_ratio);
    assert!(r.max_tip_speed < 1.2, "{}", r.max_tip_speed);
}

#[test]
fn reference_outside_the_workspace_is_clamped_and_safe() {
    let mut rig = Rig::ready(default_config());
    let far = Vector3::new(3.0, -2.0, 2.5);
    let r = run(&mut rig, 4000, |_| (far, Vector6::zeros(), Vector6::zeros()));
    println!("outside: max |dq|/limit {:.3}, flags {:?}", r.max_ratio, names(r.flags));
    assert!(r.max_ratio < 1.0, "joint speed {} × limit", r.max_ratio);
    assert!(r.flags & flags::WORKSPACE != 0 && r.flags & flags::POSE_ERROR != 0, "{:?}", names(r.flags));
    let (p, _) = rig.tip();
    let box_max = SafetyConfig::panda(&panda()).workspace_max;
    for i in 0..3 {
        assert!(p[i] <= box_max[i] + 1e-3, "tip left the box on axis {i}: {p}");
    }
}

#[test]
fn joint_velocity_brake_holds_a_wrist_driven_by_constant_torque() {
    // 5 N·m on the last joint (≈ 0.004 kg·m²) would spin it to > 100 rad/s in 0.1 s; the
    // safety layer alone must hold it under 2.61 rad/s
    let model = panda();
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).unwrap();
    let mut safety = SafetyLayer::new(SafetyConfig::panda(&model)).unwrap();
    let mut want = Vector7::zeros();
    want[6] = 5.0;
    want[4] = -5.0;
    let mut out = Vector7::zeros();
    let (mut max_ratio, mut acted) = (0.0f64, 0u32);
    for _ in 0..1500 {
        let d = sim.dynamics();
        let m = nalgebra::SMatrix::<f64, 7, 7>::from_column_slice(d.mass_matrix.as_slice());
        safety.set_joint_model(&m, &Vector7::from_column_slice(d.coriolis_torque.as_slice()));
        let (q, dq) = (sim.q, sim.dq);
        acted |= safety.apply(&q, &dq, &want, &Vector7::zeros(), &mut out);
        sim.step(&out).unwrap();
        max_ratio = max_ratio.max(speed_ratio(&sim.dq));
    }
    println!("brake: max |dq|/limit {max_ratio:.3}, |dq7| {:.3}", sim.dq[6]);
    assert!(acted & flags::JOINT_VELOCITY != 0);
    assert!(max_ratio < 1.0, "{max_ratio}");
    // and without it (limit set very high) the same torque does exceed the limit: the test can fail
    let mut cfg = SafetyConfig::panda(&model);
    cfg.joint_velocity_max = [1e6; 7];
    let mut safety = SafetyLayer::new(cfg).unwrap();
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).unwrap();
    let mut ratio = 0.0f64;
    for _ in 0..300 {
        let (q, dq) = (sim.q, sim.dq);
        safety.apply(&q, &dq, &want, &Vector7::zeros(), &mut out);
        sim.step(&out).unwrap();
        ratio = ratio.max(speed_ratio(&sim.dq));
    }
    assert!(ratio > 1.5, "{ratio}");
    let _ = UnitQuaternion::<f64>::identity();
}

#[test]
fn nominal_joint_inertia_matches_the_mass_matrix_at_ready() {
    // the brake's start-up inertias are the mass matrix diagonal at Q_READY to 25 %
    let model = panda();
    let mut d = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::pipeline(&model, &mut d, &Q_READY, &[0.0; 7]).unwrap();
    println!("{:?}", (0..7).map(|i| d.mass_matrix[(i, i)]).collect::<Vec<_>>());
    for i in 0..7 {
        let m = d.mass_matrix[(i, i)];
        let n = teleskill_control::safety::PANDA_NOMINAL_JOINT_INERTIA[i];
        assert!((n - m).abs() <= 0.25 * m, "joint {i}: nominal {n} vs M_ii {m}");
    }
}
