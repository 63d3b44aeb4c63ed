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
