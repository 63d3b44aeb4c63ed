//! The 1 kHz path of the loop core allocates nothing: every mode's step, every mode command,
//! the stop, the error report and the recovery, measured with the counting allocator.

use nalgebra::{Quaternion, Vector3};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::{SimConfig, Simulator, Vector7};
use teleskill_robot::*;
use teleskill_testkit::{allocations_during, CountingAllocator};

#[global_allocator]
static A: CountingAllocator = CountingAllocator;

fn state_of(sim: &Simulator, s: &mut RobotState) {
    s.time = sim.time;
    s.q.copy_from_slice(sim.q.as_slice());
    s.dq.copy_from_slice(sim.dq.as_slice());
}

#[test]
fn no_allocation_per_cycle_in_any_mode() {
    let model = panda();
    let mut core = RobotLoop::new(&model, LoopConfig::franka(&model)).unwrap();
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).unwrap();
    let (p0, o0) = core.controlled_pose(&Q_READY).unwrap();
    // a skill (loading allocates: done before the loop)
    let n = 500;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    let pos = t.iter().map(|&ti| p0 + Vector3::new(0.0, 0.04 * ti / 0.5, 0.0)).collect();
    let q: Quaternion<f64> = *o0.quaternion();
    let demo = teleskill_skills::demo::Demo::new(t, pos, Some(vec![q; n])).unwrap();
    core.load_skill(teleskill_skills::learn::fit_cartesian(&demo, &teleskill_skills::LearnConfig::default()).unwrap()).unwrap();
    let mut s = RobotState::at_rest(0.0, Q_READY);
    state_of(&sim, &mut s);
    let mut out = LoopOutput::default();
    let quat = [q.w, q.i, q.j, q.k];
    let target = [p0.x + 0.02, p0.y, p0.z];
    let cycle = |core: &mut RobotLoop, sim: &mut Simulator, s: &mut RobotState, out: &mut LoopOutput, k: usize| {
        for _ in 0..k {
            state_of(sim, s);
            core.step(s, out);
            let _ = sim.step(&Vector7::from_column_slice(&out.tau));
        }
    };
    let count = allocations_during(|| {
        let _ = core.step(&s, &mut out); // idle
        core.start(&s).unwrap();
        cycle(&mut core, &mut sim, &mut s, &mut out, 100);
        core.set_impedance_target(&target, &quat).unwrap();
        cycle(&mut core, &mut sim, &mut s, &mut out, 100);
        core.set_hybrid(&target, &quat, &[0.0, 0.0, -2.0, 0.0, 0.0, 0.0]).unwrap();
        cycle(&mut core, &mut sim, &mut s, &mut out, 100);
        let time = sim.time;
        core.set_follow_target(&target, &quat, time).unwrap();
        cycle(&mut core, &mut sim, &mut s, &mut out, 200); // goes stale: watchdog hold
        core.set_skill(None).unwrap();
        cycle(&mut core, &mut sim, &mut s, &mut out, 200);
        core.request_stop();
        cycle(&mut core, &mut sim, &mut s, &mut out, 100);
        state_of(&sim, &mut s);
        core.recover(&s).unwrap();
        core.set_hold().unwrap();
        cycle(&mut core, &mut sim, &mut s, &mut out, 50);
        // non-finite and repeated states
        let mut bad = s;
        bad.q[2] = f64::NAN;
        core.step(&bad, &mut out);
        core.step(&s, &mut out);
        core.report_error();
        cycle(&mut core, &mut sim, &mut s, &mut out, 20);
        state_of(&sim, &mut s);
        core.recover(&s).unwrap();
        core.shutdown();
    });
    assert_eq!(count, 0, "the loop core allocated {count} times");
    assert_eq!((out.phase, core.phase()), (Phase::Error, Phase::Idle));
}

/// With the per-cycle LCM output configured (liblcm's file:// provider stands in for the
/// network), the cycle still allocates nothing; every cycle's three messages reach the log, with
/// the state that was fed, the torque that was sent and the step's measured compute time.
#[test]
fn no_allocation_per_cycle_with_lcm_output() {
    use teleskill_lcm::{ControllerStatus, LcmMessage, Log, Wrench};
    let model = panda();
    let mut core = RobotLoop::new(&model, LoopConfig::franka(&model)).unwrap();
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).unwrap();
    let dir = std::env::temp_dir().join(format!("tsk-robot-lcm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cycles.lcmlog");
    let url = format!("file://{}?mode=w", path.display());
    let period = core.config().controller.period;
    let output = lcm_out::LcmOutput::new(Some(&url), "RB_", 4096, period).unwrap();
    assert!(core.set_lcm_output(Some(output)).is_none());
    let (p0, o0) = core.controlled_pose(&Q_READY).unwrap();
    let q = o0.quaternion();
    let quat = [q.w, q.i, q.j, q.k];
    let mut s = RobotState::at_rest(0.0, Q_READY);
    state_of(&sim, &mut s);
    let mut out = LoopOutput::default();
    let n = 300;
    let mut fed = Vec::with_capacity(n + 1);
    let mut sent = Vec::with_capacity(n + 1);
    let mut compute = Vec::with_capacity(n + 1);
    core.start(&s).unwrap();
    let count = allocations_during(|| {
        core.set_impedance_target(&[p0.x, p0.y + 0.02, p0.z], &quat).unwrap();
        for k in 0..n {
            state_of(&sim, &mut s);
            s.o_f_ext_hat_k[2] = -0.01 * k as f64;
            if k == 150 {
                // two robot periods without a state: counted as missed cycles
                s.time += 2.0 * period;
                sim.time += 2.0 * period;
            }
            core.step(&s, &mut out);
            fed.push(s);
            sent.push(out.tau);
            compute.push(out.compute_ns);
            let _ = sim.step(&Vector7::from_column_slice(&out.tau));
        }
    });
    assert_eq!(count, 0, "the loop core with LCM output allocated {count} times");
    let output = core.set_lcm_output(None).unwrap();
    assert!(output.flush(std::time::Duration::from_secs(10)));
    let stats = output.stats();
    assert_eq!((stats.queued, stats.published, stats.dropped, stats.failed), (3 * n as u64, 3 * n as u64, 0, 0));
    drop(output);
    let events: Vec<_> = Log::open_read(path.to_str().unwrap()).unwrap().collect();
    let states: Vec<_> = events.iter().filter(|e| e.channel == "RB_ROBOT_STATE").map(|e| teleskill_lcm::RobotState::decode(&e.data).unwrap()).collect();
    let statuses: Vec<_> = events.iter().filter(|e| e.channel == "RB_CONTROLLER_STATUS").map(|e| ControllerStatus::decode(&e.data).unwrap()).collect();
    let wrenches: Vec<_> = events.iter().filter(|e| e.channel == "RB_WRENCH").map(|e| Wrench::decode(&e.data).unwrap()).collect();
    assert_eq!((states.len(), statuses.len(), wrenches.len()), (n, n, n));
    let mut max_s = 0.0f64;
    for k in 0..n {
        assert_eq!(states[k].q, fed[k].q);
        assert_eq!(states[k].dq, fed[k].dq);
        assert_eq!(states[k].o_t_ee, fed[k].o_t_ee);
        assert_eq!(states[k].tau_j_d, sent[k]);
        assert_eq!(wrenches[k].raw, fed[k].o_f_ext_hat_k);
        assert_eq!(states[k].controller_mode, teleskill_lcm::RobotState::MODE_CARTESIAN_IMPEDANCE);
        let c = &statuses[k];
        assert_eq!(c.cycles, k as i64 + 1);
        let secs = compute[k] as f64 * 1e-9;
        max_s = max_s.max(secs);
        assert_eq!(c.compute_time_last, secs);
        assert_eq!(c.compute_time_max, max_s);
        assert!(secs > 0.0 && secs < 1.0, "compute time {secs} s");
        assert_eq!(c.missed_cycles, if k < 150 { 0 } else { 2 });
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The console's set-points on the 1 kHz path: the gate's ramp, feeding the ramped stiffness to
/// the loop core every cycle, and an accepted command allocate nothing (a refusal's reason does:
/// commands are taken between cycles).
#[test]
fn operator_ramp_and_set_stiffness_allocate_nothing() {
    use teleskill_robot::operator::{OperatorBounds, OperatorGate, OperatorMode};
    let model = panda();
    let mut core = RobotLoop::new(&model, LoopConfig::franka(&model)).unwrap();
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).unwrap();
    let mut gate = OperatorGate::new(OperatorBounds::default(), [2000.0; 3], 0.2, OperatorMode::Autonomous).unwrap();
    let mut s = RobotState::at_rest(0.0, Q_READY);
    state_of(&sim, &mut s);
    let mut out = LoopOutput::default();
    core.start(&s).unwrap();
    let cmd = teleskill_lcm::OperatorCommand { seq: 1, kind: teleskill_lcm::OperatorCommand::KIND_STIFFNESS, value: 800.0, ..Default::default() };
    let count = allocations_during(|| {
        gate.apply(&cmd, 0.0).unwrap();
        for _ in 0..600 {
            gate.ramp(1e-3);
            let k = gate.stiffness();
            core.set_stiffness([k[0], k[1], k[2], 150.0, 150.0, 150.0]).unwrap();
            state_of(&sim, &mut s);
            core.step(&s, &mut out);
            let _ = sim.step(&Vector7::from_column_slice(&out.tau));
        }
    });
    assert_eq!(count, 0, "{count} allocations");
    assert_eq!(gate.stiffness(), [800.0; 3]);
    assert!(out.control.stiffness[0] < 900.0, "the controller follows: {}", out.control.stiffness[0]);
}
