//! Closed loop in the built-in simulator with the policy thread beside the 1 kHz loop, at
//! 20 Hz with N = 10. The policy here is the demonstrator's own command (an analytic oracle,
//! time-indexed), so any error is the runtime's (buffer, bounds, bridge, controller); faulty
//! variants jump 20 cm, emit NaN, or stop answering part-way, and must be held.

use nalgebra::Vector3;
use teleskill_policy::executor::ExecutorStatus;
use teleskill_policy::simloop::{nominal_start, run_policy, DemoTask, RunConfig, RunResult};
use teleskill_policy::{ActionChunk, BufferMode, Observation, Policy, PolicyError};

#[derive(Clone, Copy, PartialEq)]
enum Fault {
    None,
    Jump,
    Nan,
    Silent,
    OutsideWorkspace,
}

struct Oracle {
    task: DemoTask,
    start: Vector3<f64>,
    orientation: [f64; 4],
    fault: Fault,
    fault_after: f64,
}

impl Policy for Oracle {
    fn period(&self) -> f64 {
        0.05
    }
    fn act(&mut self, obs: &Observation, out: &mut ActionChunk) -> Result<bool, PolicyError> {
        let faulty = obs.time >= self.fault_after;
        if faulty && self.fault == Fault::Silent {
            return Ok(false);
        }
        out.observation_time = obs.time;
        out.period = 0.05;
        out.len = 10;
        for i in 0..10 {
            let p = self.task.position(&self.start, obs.time + (i + 1) as f64 * 0.05);
            out.waypoints[i].position = [p.x, p.y, p.z];
            out.waypoints[i].orientation = self.orientation;
        }
        if faulty {
            match self.fault {
                Fault::Jump => out.waypoints.iter_mut().take(10).for_each(|w| w.position[0] += 0.20),
                Fault::Nan => out.waypoints[3].position[2] = f64::NAN,
                Fault::OutsideWorkspace => out.waypoints.iter_mut().take(10).for_each(|w| w.position[2] = -0.05),
                _ => {}
            }
        }
        Ok(true)
    }
}

fn run(fault: Fault, fault_after: f64, mode: BufferMode) -> (RunResult, DemoTask, Vector3<f64>) {
    let task = DemoTask::default();
    let start = Vector3::from(nominal_start());
    let sim = teleskill_control::Simulator::new(&teleskill::panda::panda(), Default::default(), &teleskill::panda::Q_READY).unwrap();
    let q = teleskill_control::orientation::quaternion_from_matrix(sim.tip().0).quaternion().coords;
    let policy = Oracle { task: task.clone(), start, orientation: [q[3], q[0], q[1], q[2]], fault, fault_after };
    let mut cfg = RunConfig::new(0.05, 10, 6.0);
    cfg.executor.mode = mode;
    cfg.executor.workspace_min = [0.0, -0.5, 0.1];
    (run_policy(Box::new(policy), &cfg, &|| 0).unwrap(), task, start)
}

/// Largest distance from the executed tip positions to the commanded path (dense polyline).
fn path_error(r: &RunResult, task: &DemoTask, start: &Vector3<f64>, until: f64) -> f64 {
    let path: Vec<Vector3<f64>> = (0..=4000).map(|k| task.position(start, k as f64 * 1e-3 * task.duration / 4.0)).collect();
    r.trace
        .iter()
        .filter(|row| row.time <= until)
        .map(|row| {
            let p = Vector3::from(row.position);
            path.iter().map(|c| (c - p).norm()).fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

fn final_position(r: &RunResult) -> Vector3<f64> {
    Vector3::from(r.trace.last().unwrap().position)
}

#[test]
fn oracle_policy_tracks_the_task_within_5_mm_without_rate_limit_trips() {
    for mode in [BufferMode::TemporalEnsemble { m: 0.01 }, BufferMode::Replace] {
        let (r, task, start) = run(Fault::None, f64::INFINITY, mode);
        let err = path_error(&r, &task, &start, 6.0);
        let goal = task.position(&start, task.duration);
        let end = (final_position(&r) - goal).norm();
        println!("{mode:?}: path error {:.2} mm, final {:.2} mm, inference mean {:.1} µs, executor mean {:.2} µs max {:.1} µs",
            err * 1e3, end * 1e3, r.inference_mean * 1e6, r.executor_mean * 1e6, r.executor_max * 1e6);
        assert!(err < 5e-3, "path error {err}");
        assert!(end < 5e-3, "final error {end}");
        assert_eq!(r.safety.rate_limited, 0, "torque-rate limit tripped");
        assert_eq!(r.executor.holds, 0);
        assert_eq!(r.timeouts, 0);
        assert!(r.executor.accepted >= 110, "{}", r.executor.accepted);
        // the arm really moved along the task (the test is not passing by standing still)
        assert!((final_position(&r) - start).norm() > 0.1);
    }
}

#[test]
fn a_20_cm_jump_is_refused_and_the_arm_is_held() {
    let (r, task, start) = run(Fault::Jump, 1.0, BufferMode::TemporalEnsemble { m: 0.01 });
    assert!(r.executor.rejected_step > 20, "{:?}", r.executor);
    assert_eq!(r.executor.holds, 1);
    assert_eq!(r.trace.last().unwrap().status, ExecutorStatus::Holding);
    // until the fault the arm was on the path; after it, it stopped near where it was: it never
    // went towards the jump (+x by 20 cm)
    assert!(path_error(&r, &task, &start, 6.0) < 5e-3);
    let at_fault = r.trace.iter().find(|row| row.time >= 1.0).unwrap().position;
    let moved = (final_position(&r) - Vector3::from(at_fault)).norm();
    assert!(moved < 0.03, "moved {moved} m after the fault");
    assert_eq!(r.safety.rate_limited, 0);
    assert!(r.trace.iter().all(|row| row.position.iter().all(|v| v.is_finite())));
}

#[test]
fn nan_actions_are_refused_and_the_arm_is_held() {
    let (r, _, _) = run(Fault::Nan, 1.5, BufferMode::Replace);
    assert!(r.executor.rejected_non_finite > 20, "{:?}", r.executor);
    assert_eq!(r.executor.holds, 1);
    assert!(r.trace.iter().all(|row| row.goal.iter().chain(&row.reference).chain(&row.position).all(|v| v.is_finite())));
    assert_eq!(r.safety.non_finite, 0, "no NaN reached the controller");
    assert_eq!(r.safety.rate_limited, 0);
}

#[test]
fn actions_outside_the_workspace_are_refused() {
    let (r, _, _) = run(Fault::OutsideWorkspace, 1.0, BufferMode::Replace);
    assert!(r.executor.rejected_workspace > 20, "{:?}", r.executor);
    assert!(r.trace.iter().all(|row| row.position[2] > 0.1));
}

#[test]
fn a_policy_that_stops_answering_is_held_by_the_watchdog() {
    let (r, _, _) = run(Fault::Silent, 2.0, BufferMode::TemporalEnsemble { m: 0.01 });
    assert_eq!(r.executor.holds, 1, "{:?}", r.executor);
    // the hold starts within k = 3 periods (+ one for the buffer's lead) of the last answer
    let first_hold = r.trace.iter().find(|row| row.status == ExecutorStatus::Holding).unwrap().time;
    assert!(first_hold > 2.0 && first_hold <= 2.0 + 4.0 * 0.05 + 0.01, "hold at {first_hold}");
    // and the arm comes to rest near where it was
    let tail: Vec<_> = r.trace.iter().filter(|row| row.time > 5.0).collect();
    let spread = tail.iter().map(|row| (Vector3::from(row.position) - Vector3::from(tail[0].position)).norm()).fold(0.0, f64::max);
    assert!(spread < 1e-4, "still moving: {spread}");
    assert_eq!(r.safety.rate_limited, 0);
}
