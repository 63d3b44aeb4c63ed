//! Guarded approach and contact transitions in the built-in simulator (the plane's contact
//! wrench is the truth for impact and press force), robustness of the default damping to
//! actuation delay, the no-target default and the gravity-convention seed of the rate limiter.

mod common;
use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::{ContactConfig, ContactState, ControlInput, ControlOutput, LossAction, Mode, PlaneContact, SimConfig, Simulator, Status, StopCause, TaskController, Vector6, Vector7};

/// A rig whose plane lies `gap` below the tip at the ready pose.
fn rig_above_plane(gap: f64, contact: ContactConfig) -> Rig {
    let model = panda();
    let mut probe = teleskill::dynamics::DynamicsData7::new(&model).unwrap();
    teleskill::dynamics::pipeline(&model, &mut probe, &Q_READY, &[0.0; 7]).unwrap();
    let z_plane = probe.o_t_tip.p.z - gap;
    let sim_cfg = SimConfig { plane: Some(PlaneContact::horizontal(z_plane)), ..SimConfig::default() };
    let mut rig = Rig::new(default_config(), sim_cfg, &Q_READY);
    rig.ctrl.set_contact_config(contact).unwrap();
    rig
}

struct Press {
    contact_ms: Option<usize>,
    peak: f64,
    tail_mean: f64,
    tail_max: f64,
    max_approach_speed: f64,
}

/// Switches to hybrid with `force` N down and runs `n` ms; forces from the plant.
fn press_from_free_space(rig: &mut Rig, force: f64, n: usize) -> Press {
    rig.input.mode = Mode::Hybrid;
    rig.input.desired_wrench = Vector6::new(0.0, 0.0, -force, 0.0, 0.0, 0.0);
    let mut r = Press { contact_ms: None, peak: 0.0, tail_mean: 0.0, tail_max: 0.0, max_approach_speed: 0.0 };
    let mut touched = false;
    for k in 0..n {
        rig.refresh_target();
        rig.tick();
        let f = rig.sim.contact_wrench()[2];
        r.peak = r.peak.max(f);
        if r.contact_ms.is_none() && rig.out.contact.state == ContactState::InContact {
            r.contact_ms = Some(k);
        }
        if !touched {
            // speed towards the plane until the plant first pushes back (the truth of contact)
            r.max_approach_speed = r.max_approach_speed.max(-rig.out.velocity[2]);
            touched = f > 0.0;
        }
        if k >= n - 1000 {
            r.tail_mean += (f - force).abs() / 1000.0;
            r.tail_max = r.tail_max.max((f - force).abs());
        }
    }
    r
}

#[test]
fn free_space_switch_approaches_and_presses_with_a_bounded_impact() {
    // the plane (20 kN/m, 300 N·s/m) itself pushes back with c·v = 15 N the instant a 50 mm/s
    // tool touches it, and an undamped contact peaks at v·√(k·Λ): at 50 mm/s the bound of
    // 1.5 × target holds from a 20 N target up; a 10 N press at 50 mm/s (2.5 × the default
    // approach speed) peaks at ≈ 19 N (printed): the plane's c·v alone is 15 N on touch
    for (speed, force) in [(0.01, 10.0), (0.02, 10.0), (0.03, 10.0), (0.05, 20.0), (0.05, 10.0)] {
        let cfg = ContactConfig { approach_speed: speed, ..ContactConfig::default() };
        let mut rig = rig_above_plane(0.02, cfg);
        let r = press_from_free_space(&mut rig, force, 2000 + (0.02 / speed * 1000.0) as usize);
        println!(
            "approach {:.0} mm/s, {force} N: contact after {:?} ms, max approach speed {:.1} mm/s, impact peak {:.2} N ({:.2} × target), steady |error| mean {:.3} N max {:.3} N",
            speed * 1e3, r.contact_ms, r.max_approach_speed * 1e3, r.peak, r.peak / force, r.tail_mean, r.tail_max
        );
        let t = r.contact_ms.expect("no contact");
        // 2 cm at the approach speed (plus the acceleration phase), not sooner
        assert!(t as f64 >= 0.9 * 0.02 / speed * 1e3, "contact after {t} ms at {speed} m/s");
        assert!(r.max_approach_speed < speed * 1.1 + 1e-3, "{}", r.max_approach_speed);
        if force == 10.0 && speed > 0.03 {
            assert!(r.peak < 2.0 * force, "impact {} N at {speed} m/s", r.peak);
        } else {
            assert!(r.peak <= 1.5 * force, "impact {} N at {speed} m/s", r.peak);
        }
        assert!(r.tail_mean < 0.5 && r.tail_max < 1.5, "{} {}", r.tail_mean, r.tail_max);
        assert_eq!(rig.out.contact.contacts, 1);
        assert_eq!(rig.out.safety_counters.contact_force, 0);
    }
    // without the guarded approach nothing bounds the speed at touch (here the ramped force law
    // and the mode blend alone set it; on the realistic plant of the issue it was 144 mm/s)
    let cfg = ContactConfig { guarded_approach: false, ..ContactConfig::default() };
    let mut rig = rig_above_plane(0.02, cfg);
    let r = press_from_free_space(&mut rig, 10.0, 1500);
    println!("unguarded: impact peak {:.1} N, speed at touch {:.0} mm/s", r.peak, r.max_approach_speed * 1e3);
    assert!(r.max_approach_speed > 0.015, "{}", r.max_approach_speed);
    let slow = ContactConfig { approach_speed: 0.005, ..ContactConfig::default() };
    let mut rig = rig_above_plane(0.02, slow);
    let r = press_from_free_space(&mut rig, 10.0, 5500);
    println!("guarded at 5 mm/s: speed at touch {:.1} mm/s, impact peak {:.2} N", r.max_approach_speed * 1e3, r.peak);
    assert!(r.max_approach_speed < 0.0056, "{}", r.max_approach_speed);
}

#[test]
fn lost_contact_is_detected_and_reapproached_or_held() {
    for action in [LossAction::Reapproach, LossAction::Hold] {
        let cfg = ContactConfig { on_loss: action, ..ContactConfig::default() };
        let mut rig = rig_above_plane(0.005, cfg);
        let r = press_from_free_space(&mut rig, 10.0, 1500);
        assert!(r.contact_ms.is_some() && rig.out.contact.state == ContactState::InContact);
        // the surface drops away by 1 cm
        let mut plane = rig.sim.cfg.plane.unwrap();
        plane.point.z -= 0.01;
        rig.sim.cfg.plane = Some(plane);
        let z_lost = rig.tip().0.z;
        let mut lost_ms = None;
        let mut max_speed: f64 = 0.0;
        for k in 0..2000 {
            rig.refresh_target();
            rig.tick();
            if lost_ms.is_none() && rig.out.contact.losses == 1 {
                lost_ms = Some(k);
            }
            max_speed = max_speed.max(rig.out.velocity.fixed_rows::<3>(0).norm());
        }
        let z_end = rig.tip().0.z;
        println!("{action:?}: loss detected after {lost_ms:?} ms, max speed {:.0} mm/s, tip moved {:.1} mm, state {:?}, force {:.2} N",
            max_speed * 1e3, (z_lost - z_end) * 1e3, rig.out.contact.state, rig.sim.contact_wrench()[2]);
        let k = lost_ms.expect("loss not detected");
        assert!(k < 100, "{k}");
        // the force law never ran away into the void
        assert!(max_speed < 0.2, "{max_speed}");
        match action {
            LossAction::Reapproach => {
                assert_eq!(rig.out.contact.state, ContactState::InContact);
                assert_eq!(rig.out.contact.contacts, 2);
                assert!((rig.sim.contact_wrench()[2] - 10.0).abs() < 1.0);
            }
            LossAction::Hold => {
                assert_eq!(rig.out.contact.state, ContactState::Holding);
                assert!(rig.sim.contact_wrench()[2] == 0.0);
                assert!((z_lost - z_end) < 0.01, "held {} mm lower", (z_lost - z_end) * 1e3);
            }
        }
    }
}

#[test]
fn contact_stop_is_a_last_resort_that_releases_and_says_why() {
    let mut rig = rig_above_plane(0.005, ContactConfig::default());
    press_from_free_space(&mut rig, 10.0, 1500);
    rig.sim.external_wrench = Vector6::new(0.0, 70.0, 0.0, 0.0, 0.0, 0.0);
    rig.refresh_target();
    rig.tick();
    rig.sim.external_wrench = Vector6::zeros();
    assert_eq!(rig.out.contact.stop_cause, StopCause::ContactForce);
    assert!((rig.out.contact.stop_value - 70.0).abs() < 2.0, "{}", rig.out.contact.stop_value);
    let mut last = Status::Working;
    for _ in 0..700 {
        rig.refresh_target();
        last = rig.tick();
    }
    println!("contact stop: {:?} {:.1} N, status {last:?}, plane force after {:.2} N", rig.out.contact.stop_cause, rig.out.contact.stop_value, rig.sim.contact_wrench()[2]);
    assert_eq!(last, Status::Stopped);
    assert!(rig.sim.contact_wrench()[2] < 2.0, "press not released: {}", rig.sim.contact_wrench()[2]);
    rig.ctrl.reset();
    assert_eq!(rig.ctrl.contact_report().stop_cause, StopCause::None);
}

/// Reach of 0.3 m with the command delayed by `delay` cycles (sent after `delay` ms); returns
/// the RMS position error over the move [m] and the max orientation error [rad].
fn delayed_reach(cfg: teleskill_control::ControllerConfig, delay: usize) -> (f64, f64) {
    let mut rig = Rig::new(cfg, SimConfig::default(), &Q_READY);
    let (p0, q0) = rig.tip();
    let delta = Vector3::new(0.0, 0.3, -0.05);
    let mut queue = vec![Vector7::zeros(); delay + 1];
    let (mut sum, mut n, mut max_o) = (0.0, 0usize, 0.0f64);
    for k in 0..2500 {
        let (s, ds, dds) = min_jerk(rig.sim.time, 2.0);
        rig.set_target(p0 + delta * s, q0, lin6(delta * ds), lin6(delta * dds));
        rig.control();
        queue[k % (delay + 1)] = rig.out.tau;
        let sent = queue[(k + 1) % (delay + 1)];
        rig.sim.step(&sent).unwrap();
        let (p, q) = rig.tip();
        let (s, _, _) = min_jerk(rig.sim.time, 2.0);
        let e = (p - (p0 + delta * s)).norm();
        if !e.is_finite() {
            return (f64::INFINITY, f64::INFINITY);
        }
        sum += e * e;
        n += 1;
        max_o = max_o.max(q.angle_to(&q0));
    }
    ((sum / n as f64).sqrt(), max_o)
}

#[test]
fn default_damping_is_stable_with_one_and_two_cycles_of_actuation_delay() {
    for delay in [1, 2] {
        let (rms, o) = delayed_reach(default_config(), delay);
        println!("default damping, {delay} cycle(s) delay: RMS {:.3} mm, max orientation error {:.4} rad", rms * 1e3, o);
        assert!(rms < 2e-3 && o < 0.01, "{rms} {o}");
    }
    // the old default (damping from fixed nominal inertias, 0.05 kg·m² for rotation) is not: its
    // wrist damping pole dt·d/M₇₇ ≈ 0.8 passes 1 cycle of delay here (the realistic plant's
    // filtered velocity adds the lag that broke it) but not 2
    let mut old = default_config();
    old.impedance.nominal_inertia = [3.0, 3.0, 3.0, 0.05, 0.05, 0.05];
    let (rms, o) = delayed_reach(old, 2);
    println!("nominal-inertia damping, 2 cycles delay: RMS {:.3} mm, max orientation error {:.4} rad", rms * 1e3, o);
    assert!(!(rms < 2e-3 && o < 0.01), "{rms} {o}");
}

#[test]
fn a_controller_without_a_target_holds_the_pose_it_starts_in() {
    let model = panda();
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).unwrap();
    let p0 = *sim.tip().1;
    let mut ctrl = TaskController::new(&model, default_config()).unwrap();
    // the base origin as the target: what a zero-initialised C or Python input carries
    let mut input = ControlInput::at_rest(&Q_READY, Vector3::zeros(), UnitQuaternion::identity());
    let mut out = ControlOutput::default();
    let mut drift: f64 = 0.0;
    for _ in 0..1000 {
        input.time = sim.time;
        input.target_time = sim.time;
        input.q = sim.q;
        input.dq = sim.dq;
        assert_eq!(ctrl.step(&input, &mut out), Status::Working);
        sim.step(&out.tau).unwrap();
        drift = drift.max((sim.tip().1 - p0).norm());
    }
    println!("no target: max drift {:.4} mm", drift * 1e3);
    assert!(drift < 0.2e-3, "{drift}");
}

#[test]
fn the_rate_limiter_starts_from_the_torque_that_holds_the_arm() {
    // a plant that does not add gravity, a controller that does: the first command must be g(q)
    // at once (seeded from it), not ramped up from zero while the arm sags
    let model = panda();
    let mut cfg = default_config();
    cfg.gravity_compensation = true;
    let sim_cfg = SimConfig { robot_adds_gravity: false, ..SimConfig::default() };
    let mut rig = Rig::new(cfg, sim_cfg, &Q_READY);
    rig.last_tau = teleskill::dynamics::DynamicsData7::new(&model)
        .map(|mut d| {
            teleskill::dynamics::pipeline(&model, &mut d, &Q_READY, &[0.0; 7]).unwrap();
            Vector7::from_column_slice(d.gravity_torque.as_slice())
        })
        .unwrap();
    let (p0, _) = rig.tip();
    let mut sag: f64 = 0.0;
    for _ in 0..500 {
        rig.refresh_target();
        rig.tick();
        sag = sag.max((rig.tip().0 - p0).norm());
    }
    println!("controller adds gravity: max sag at start {:.4} mm", sag * 1e3);
    assert!(sag < 0.1e-3, "{sag}");
    assert_eq!(rig.out.safety_counters.rate_limited, 0);
}
