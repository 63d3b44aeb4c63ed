//! Fault injection, one test each. Every tick of every test also checks (in the rig) that the
//! command is finite, within 87/87/87/87/12/12/12 N·m and within 0.9 N·m of the last one sent.

mod common;
use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use teleskill_control::safety::flags;
use teleskill_control::{Mode, SimConfig, Status, Vector6};

fn settle(rig: &mut Rig, ticks: usize) {
    for _ in 0..ticks {
        rig.refresh_target();
        rig.tick();
    }
}

#[test]
fn nan_and_inf_in_state_hold_with_damping_then_recover() {
    let mut rig = Rig::ready(default_config());
    let (p0, _) = rig.tip();
    settle(&mut rig, 300);
    for k in 0..4 {
        rig.refresh_target();
        rig.input.time = rig.sim.time;
        rig.input.q = rig.sim.q;
        rig.input.dq = rig.sim.dq;
        match k {
            0 => rig.input.q[2] = f64::NAN,
            1 => rig.input.dq[5] = f64::INFINITY,
            2 => rig.input.q[0] = f64::NEG_INFINITY,
            _ => rig.input.target_position.x = f64::NAN,
        }
        let st = rig.step_checked();
        if k < 3 {
            assert_eq!(st, Status::NonFinite);
        } else {
            assert_eq!(st, Status::Holding, "NaN target → hold the current pose");
        }
        assert!(rig.out.safety_flags & flags::NON_FINITE != 0);
        rig.sim.step(&rig.out.tau).unwrap();
        rig.input.target_position = p0;
    }
    assert_eq!(rig.out.safety_counters.non_finite, 4);
    settle(&mut rig, 500);
    assert_eq!(*rig.statuses.last().unwrap(), Status::Working);
    let drift = (rig.tip().0 - p0).norm();
    println!("NaN/inf: 4 faulty ticks counted, drift after recovery {:.4} mm", drift * 1e3);
    assert!(drift < 0.5e-3, "{drift}");
}

#[test]
fn force_spike_1000n_triggers_compliant_stop() {
    let mut rig = Rig::ready(default_config());
    let (p0, _) = rig.tip();
    settle(&mut rig, 300);
    // one sensor sample of 1000 N
    rig.refresh_target();
    rig.input.time = rig.sim.time;
    rig.input.q = rig.sim.q;
    rig.input.dq = rig.sim.dq;
    rig.input.wrench_ext = Vector6::new(0.0, 0.0, -1000.0, 0.0, 0.0, 0.0);
    assert_eq!(rig.step_checked(), Status::CompliantStop);
    rig.sim.step(&rig.out.tau).unwrap();
    let mut last = Status::CompliantStop;
    let mut ticks_to_stop = 0;
    for k in 0..1000 {
        rig.refresh_target();
        last = rig.tick();
        if last == Status::Stopped && ticks_to_stop == 0 {
            ticks_to_stop = k + 2;
        }
    }
    assert_eq!(last, Status::Stopped);
    assert!(rig.out.safety_counters.contact_force >= 500);
    let drift = (rig.tip().0 - p0).norm();
    println!("1000 N spike: stopped after {ticks_to_stop} ticks (0.5 s ramp), drift {:.3} mm", drift * 1e3);
    assert!((499..=502).contains(&ticks_to_stop), "{ticks_to_stop}");
    assert!(drift < 2e-3, "{drift}");
}

#[test]
fn stale_target_holds_the_current_pose() {
    let mut rig = Rig::ready(default_config());
    let (p0, q0) = rig.tip();
    // move towards a target, then the target stream dies mid-motion
    let delta = Vector3::new(0.1, 0.0, 0.0);
    for _ in 0..600 {
        let (s, ds, dds) = min_jerk(rig.sim.time, 1.0);
        rig.set_target(p0 + delta * s, q0, lin6(delta * ds), lin6(delta * dds));
        rig.tick();
    }
    let mut hold_at = None;
    let mut held_p = Vector3::zeros();
    for k in 0..1500 {
        // stale stream keeps sending an old stamp with a target far away
        rig.input.target_position = p0 + Vector3::new(0.3, 0.3, 0.0);
        let st = rig.tick();
        if st == Status::Holding && hold_at.is_none() {
            hold_at = Some(k);
            held_p = rig.tip().0;
        }
    }
    let k = hold_at.expect("watchdog never fired");
    let end = rig.tip().0;
    println!("stale target: hold after {k} ticks, then moved {:.3} mm", (end - held_p).norm() * 1e3);
    assert!((99..=101).contains(&k), "{k}");
    // it stops the motion in progress and stays: the EE decelerates and settles near the hold pose
    assert!((end - held_p).norm() < 5e-3, "{}", (end - held_p).norm());
    assert!(rig.sim.dq.amax() < 1e-3);
    assert!(rig.out.safety_counters.stale_target >= 1400);
}

#[test]
fn exactly_singular_pose_stays_finite_and_bounded() {
    // q = 0: the arm stretched straight up, J loses rank (q4 = 0 is also past its limit).
    let q0 = [0.0; 7];
    let mut rig = Rig::new(default_config(), SimConfig::default(), &q0);
    let (p0, q_0) = rig.tip();
    rig.set_target(p0 + Vector3::new(0.1, 0.0, -0.15), q_0, Vector6::zeros(), Vector6::zeros());
    for _ in 0..1000 {
        rig.refresh_target();
        rig.tick();
    }
    let c = rig.out.safety_counters;
    println!("singular start: singular-flag ticks {}, joint-limit ticks {}, rate-limited {}, final q4 {:.3}", c.singular, c.joint_limit, c.rate_limited, rig.sim.q[3]);
    assert!(c.singular >= 1);
    assert!(c.joint_limit >= 1);
    assert!(rig.sim.q.iter().all(|v| v.is_finite()));
    assert!(rig.sim.q[3] < 0.0, "joint-limit repulsion must push q4 back into range");
}

#[test]
fn gain_changes_mid_run_are_filtered() {
    let mut rig = Rig::ready(default_config());
    rig.sim.external_wrench = Vector6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    settle(&mut rig, 1000);
    let mut max_req_step: f64 = 0.0;
    let mut prev = rig.out.tau_requested;
    for k in 0..2000 {
        if k == 0 {
            rig.ctrl.set_stiffness([500.0, 500.0, 500.0, 20.0, 20.0, 20.0]).unwrap();
        }
        if k == 1000 {
            rig.ctrl.set_stiffness([4000.0, 4000.0, 4000.0, 300.0, 300.0, 300.0]).unwrap();
            rig.ctrl.set_damping_ratio([0.7; 6]).unwrap();
        }
        rig.refresh_target();
        rig.tick();
        max_req_step = max_req_step.max((rig.out.tau_requested - prev).amax());
        prev = rig.out.tau_requested;
    }
    println!("gain change: max requested torque step {max_req_step:.3} N·m/tick, final k_x {:.1}, x error {:.3} mm", rig.out.stiffness[0], rig.out.pose_error[0] * 1e3);
    assert!(max_req_step < 0.5, "{max_req_step}");
    assert_eq!(rig.out.safety_counters.rate_limited, 0);
    assert!((rig.out.stiffness[0] - 4000.0).abs() < 1.0);
    assert!((rig.out.pose_error[0] - 10.0 / 4000.0).abs() < 0.2e-3);
    assert!(rig.ctrl.set_stiffness([1.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]).is_err());
}

#[test]
fn target_one_metre_away_in_one_tick() {
    // base turned by 1 rad: the tip at y ≈ +0.26; target 1 m away at y ≈ −0.74, at the edge of
    // the reach with the orientation held (the arm ends stretched, q4 ≈ −0.4, a few cm short)
    let mut q = teleskill::panda::Q_READY;
    q[0] = 1.0;
    let mut rig = Rig::new(default_config(), SimConfig::default(), &q);
    let (p0, q0) = rig.tip();
    settle(&mut rig, 100);
    let goal = p0 + Vector3::new(0.0, -1.0, 0.0);
    rig.set_target(goal, q0, Vector6::zeros(), Vector6::zeros());
    let mut max_speed: f64 = 0.0;
    for _ in 0..4000 {
        rig.refresh_target();
        rig.tick();
        max_speed = max_speed.max(rig.out.velocity.fixed_rows::<3>(0).norm());
    }
    let err = (rig.tip().0 - goal).norm();
    println!("1 m step (edge of reach): max EE speed {max_speed:.3} m/s, final error {:.3} mm, saturated ticks {}, joint-limit ticks {}, q {:.3?}", err * 1e3, rig.out.safety_counters.saturated, rig.out.safety_counters.joint_limit, rig.sim.q.as_slice());
    assert!(max_speed < 1.0, "{max_speed}");
    // the arm covers ≥ 90 % of the way without whipping (the target is beyond the stretched arm's
    // reach with this orientation, so where the arm ends depends on its path: 33 mm short with
    // the former fixed rotational damping and velocity-bound aim 0.9, 98 mm with the joint-space-
    // consistent damping — the one stable with two cycles of actuation delay, tests/contact.rs —
    // and aim 0.85, which keeps every case of tests/limits.rs under the joint speed limits)
    assert!(err < 0.1, "{err}");
}

#[test]
fn target_one_metre_away_outside_workspace_and_reach() {
    let mut rig = Rig::ready(default_config());
    let (p0, q0) = rig.tip();
    settle(&mut rig, 100);
    rig.set_target(p0 + Vector3::new(1.0, 0.0, 0.0), q0, Vector6::zeros(), Vector6::zeros());
    let mut max_speed: f64 = 0.0;
    for _ in 0..3000 {
        rig.refresh_target();
        rig.tick();
        max_speed = max_speed.max(rig.out.velocity.fixed_rows::<3>(0).norm());
    }
    let c = rig.out.safety_counters;
    println!("1 m step (beyond box and reach): max EE speed {max_speed:.3} m/s, clamped ticks {}, final x {:.3} m", c.workspace, rig.tip().0.x);
    assert!(c.workspace >= 3000, "target beyond x = 0.9 must be clamped");
    assert!(max_speed < 1.5, "{max_speed}");
    assert!(rig.tip().0.x > 0.6, "moves out towards the clamped target: {}", rig.tip().0.x);
}

#[test]
fn ten_hz_stepped_target_stream_through_the_bridge() {
    // 2 cm and 9° steps every 100 ms for 1 s, then the last target held.
    let run = |use_bridge: bool| {
        let mut rig = Rig::ready(default_config());
        let (p0, q0) = rig.tip();
        let mut bridge = TargetBridge::new(BridgeConfig::default(), p0, q0).unwrap();
        let mut max_step: f64 = 0.0;
        let mut goal = (p0, q0);
        for k in 0..2500 {
            if k % 100 == 0 && k <= 1000 {
                let n = (k / 100) as f64;
                goal = (p0 + Vector3::new(0.0, 0.02 * n, -0.01 * n), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.157 * n) * q0);
                bridge.set_target(goal.0, goal.1);
            }
            if use_bridge {
                let r = bridge.step(1e-3);
                rig.set_target(r.position, r.orientation, r.velocity, r.acceleration);
            } else {
                rig.set_target(goal.0, goal.1, Vector6::zeros(), Vector6::zeros());
            }
            let before = rig.last_tau;
            rig.tick();
            max_step = max_step.max((rig.out.tau - before).amax());
        }
        let err = (rig.tip().0 - goal.0).norm();
        (max_step, rig.out.safety_counters.rate_limited, err, rig.tip().1.angle_to(&goal.1))
    };
    let (raw_step, raw_limited, _, _) = run(false);
    let (step, limited, err, ang) = run(true);
    println!("10 Hz steps: raw max Δτ {raw_step:.3} N·m/tick ({raw_limited} rate-limited ticks); bridged {step:.3} N·m/tick ({limited}), final error {:.3} mm / {ang:.4} rad", err * 1e3);
    assert!(raw_limited > 0, "the raw stream should hit the rate limiter");
    assert_eq!(limited, 0);
    assert!(step < 0.3, "{step}");
    assert!(err < 0.5e-3 && ang < 2e-3, "{err} {ang}");
}

#[test]
fn stalls_and_dropped_cycles_keep_limits_and_tracking() {
    let mut rig = Rig::ready(default_config());
    let (p0, q0) = rig.tip();
    let delta = Vector3::new(0.0, 0.3, -0.05);
    let mut seed = 42u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut max_e: f64 = 0.0;
    let mut dropped = 0;
    let mut stalls = 0;
    let mut skip = 0usize;
    while rig.sim.time < 2.5 {
        let (s, ds, dds) = min_jerk(rig.sim.time, 2.0);
        rig.set_target(p0 + delta * s, q0, lin6(delta * ds), lin6(delta * dds));
        if skip > 0 {
            skip -= 1;
        } else {
            let u = rnd();
            if u < 0.03 {
                dropped += 1; // this cycle's command is lost: the robot keeps the last one
            } else {
                if u < 0.05 {
                    // a 0.3–3 ms stall: the robot runs on with the last command meanwhile
                    let stall = 0.3e-3 + 2.7e-3 * rnd();
                    skip = (stall / 1e-3).round() as usize;
                    stalls += 1;
                }
                rig.control();
            }
        }
        rig.sim.step(&rig.last_tau).unwrap();
        let (s, _, _) = min_jerk(rig.sim.time, 2.0);
        max_e = max_e.max((rig.tip().0 - (p0 + delta * s)).norm());
    }
    let h = rig.out.health;
    println!("stalls/drops: {dropped} dropped, {stalls} stalls; late {} missed {}; max error {:.3} mm, max Δτ {:.3}", h.late_cycles, h.missed_cycles, max_e * 1e3, rig.max_rate);
    assert!(h.late_cycles > 0 && h.missed_cycles >= h.late_cycles);
    assert!(max_e < 2e-3, "{max_e}");
}

#[test]
fn stop_while_pressing_35n_ramps_down_softly() {
    let (_, _, mut rig) = press(35.0);
    let f0 = rig.sim.contact_wrench()[2];
    assert!((f0 - 35.0).abs() < 0.5, "{f0}");
    let limited0 = rig.out.safety_counters.rate_limited;
    rig.input.stop = true;
    let mut max_df: f64 = 0.0;
    let mut prev = f0;
    let mut last = Status::Working;
    for _ in 0..1000 {
        rig.refresh_target();
        last = rig.tick();
        let f = rig.sim.contact_wrench()[2];
        max_df = max_df.max((f - prev).abs());
        prev = f;
    }
    println!("stop at 35 N: final force {prev:.2} N, max force change {max_df:.3} N/tick, max Δτ {:.3}", rig.max_rate);
    assert_eq!(last, Status::Stopped);
    assert_eq!(rig.out.safety_counters.rate_limited, limited0, "the ramp itself must not need the rate limiter");
    assert!(max_df < 0.5, "{max_df}");
    assert!(prev < 3.0, "{prev}");
}

#[test]
fn switch_to_impedance_while_pressing_35n_blends() {
    let (_, _, mut rig) = press(35.0);
    let limited0 = rig.out.safety_counters.rate_limited;
    rig.input.mode = Mode::Impedance;
    let mut max_step: f64 = 0.0;
    for _ in 0..1500 {
        rig.refresh_target();
        let before = rig.last_tau;
        assert!(matches!(rig.tick(), Status::Working));
        max_step = max_step.max((rig.out.tau - before).amax());
    }
    let f = rig.sim.contact_wrench()[2];
    println!("hybrid→impedance at 35 N: max Δτ {max_step:.3} N·m/tick, force after {f:.2} N, blend {}", rig.out.blend);
    assert_eq!(rig.out.safety_counters.rate_limited, limited0);
    assert!(max_step < 0.2, "{max_step}");
    assert_eq!(rig.out.blend, 1.0);
    assert_eq!(rig.ctrl.mode(), Mode::Impedance);
}
