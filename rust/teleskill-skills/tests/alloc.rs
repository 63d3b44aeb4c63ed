//! Zero allocations per step: DMP rollout (composite, with temporal coupling and phase stopping),
//! sequence stepping across a junction, force DMP, correction update/eval, the incremental law
//! and behaviour-tree ticking (the Algorithm 1 example), counted by a `#[global_allocator]`.
mod common;

use nalgebra::{Vector1, Vector3, Vector6};
use teleskill_skills::bt::algorithm1::{self, Dough, RollingTask};
use teleskill_skills::bt::NodeStatus;
use teleskill_skills::cartesian::*;
use teleskill_skills::correction::{CorrectionDynamics, CorrectionTerm, Mode};
use teleskill_skills::demo::Demo;
use teleskill_skills::force::{fit_force, ForceDmp};
use teleskill_skills::learn::{fit_cartesian, EndVelocity, IncrementalLearner, LearnConfig};
use teleskill_skills::sequence::{Sequence, SequenceItem, SequenceStatus};
use teleskill_skills::lwpr::{LocalRegressionConfig, OnlineCorrection};
use teleskill_skills::wrench_drive::WrenchDrive;
use teleskill_skills::ScalingMode;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

/// Allocations made by `f` on this thread.
fn count<F: FnOnce()>(f: F) -> usize {
    teleskill_testkit::allocations_during(f) as usize
}

#[test]
fn counter_sees_allocations() {
    assert!(count(|| drop(std::hint::black_box(vec![1u8; 64]))) >= 1);
}

#[test]
fn steps_do_not_allocate() {
    let (demo, _) = common::curved_demo(2001, 2.0, 0.0, 0.0, 1);
    let model = fit_cartesian(&demo, &LearnConfig::default()).unwrap();
    const STEPS: usize = 3000;

    // Composite DMP with a moving goal, temporal coupling and phase stopping.
    let cfg = DmpConfig { temporal_coupling_gain: 2.0, phase_stop_gain: 100.0, ..DmpConfig::default() };
    let mut dmp = CartesianDmp::new(&model, &cfg).unwrap();
    let mut input = CartesianInput::fixed(&model.demo_goal);
    let mut out = dmp.output();
    let n = count(|| {
        for k in 0..STEPS {
            input.goal_position = model.demo_goal.position + Vector3::new(0.0, 1e-5 * k as f64, 0.0);
            input.goal_velocity = Vector3::new(0.0, 1e-2, 0.0);
            input.tracking_error = 1e-3;
            let _ = dmp.step(&model, &input, &mut out);
        }
        // Re-targeting the orientation re-anchors the error state: still no allocation.
        input.goal_orientation = model.demo_start.orientation;
        let _ = dmp.step(&model, &input, &mut out);
        dmp.reset(&model, &model.demo_start, &Vector3::zeros(), &Vector3::zeros(), &model.demo_goal).unwrap();
    });
    assert_eq!(n, 0, "CartesianDmp::step allocated {n} times");
    assert!(out.position.iter().all(|v| v.is_finite()));

    // Sequence across a junction.
    let half = demo.len() / 2;
    let seg = |a: usize, b: usize| {
        let t0 = demo.t[a];
        Demo::new(
            demo.t[a..b].iter().map(|t| t - t0).collect(),
            demo.position[a..b].to_vec(),
            Some(demo.orientation.as_ref().unwrap()[a..b].to_vec()),
        )
        .unwrap()
    };
    let lc = LearnConfig { end_velocity: EndVelocity::FromDemo, ..LearnConfig::default() };
    let models = vec![fit_cartesian(&seg(0, half + 1), &lc).unwrap(), fit_cartesian(&seg(half, demo.len()), &LearnConfig::default()).unwrap()];
    let items = [SequenceItem { model: 0, goal: models[0].demo_goal }, SequenceItem { model: 1, goal: models[1].demo_goal }];
    let mut seq = Sequence::new(&models, &items, &models[0].demo_start, &DmpConfig::default()).unwrap();
    let mut switched = false;
    let n = count(|| {
        for _ in 0..2 * STEPS {
            let st = seq.step(&models, &mut out);
            switched |= seq.current() == 1;
            if st == SequenceStatus::Finished {
                break;
            }
        }
    });
    assert!(switched);
    assert_eq!(n, 0, "Sequence::step allocated {n} times");

    // Force DMP.
    let prof: Vec<Vector1<f64>> = (0..1001).map(|i| Vector1::new(-10.0 * common::min_jerk(i as f64 / 1000.0))).collect();
    let fm = fit_force(&prof, 1e-3, 30, ScalingMode::Identity).unwrap();
    let mut fd = ForceDmp::new(&fm, 1e-3, None).unwrap();
    let n = count(|| {
        for _ in 0..STEPS {
            std::hint::black_box(fd.step(&fm));
        }
    });
    assert_eq!(n, 0, "ForceDmp::step allocated {n} times");

    // Correction term and dynamics; incremental law.
    let mut term = CorrectionTerm::new(&model.basis, [true; 6], 0.999, 1e3).unwrap();
    term.mode = Mode::Correction;
    let mut dynamics = CorrectionDynamics::new(100.0, 20.0).unwrap();
    let mut learner = IncrementalLearner::new(&model.basis, 0.1, 0.15).unwrap();
    let mut weights = model.weights.clone();
    let n = count(|| {
        for k in 0..STEPS {
            let x = (-4.6 * k as f64 / STEPS as f64).exp();
            dynamics.step(&Vector6::repeat(0.5), 1e-3);
            let target = CorrectionTerm::target(&dynamics.offset, &dynamics.rate, &dynamics.accel, 2.0, 60.0);
            term.update(&model.basis, x, &target);
            std::hint::black_box(term.eval(&model.basis, x));
            std::hint::black_box(learner.update(&model.basis, &mut weights, x, &target));
        }
    });
    assert_eq!(n, 0, "correction/incremental updates allocated {n} times");

    // Moving full-pose goal (orientation goal rate fed forward) across the demonstrated end.
    let mut dmp = CartesianDmp::new(&model, &DmpConfig { temporal_coupling_gain: 2.0, ..DmpConfig::default() }).unwrap();
    let mut input = CartesianInput::fixed(&model.demo_goal);
    let w_g = Vector3::new(0.1, -0.2, 0.3);
    let n = count(|| {
        for k in 0..STEPS {
            input.goal_orientation = teleskill_skills::quat::exp_half(&(w_g * (0.5e-3 * k as f64))) * model.demo_goal.orientation;
            let _ = dmp.step_with_goal_rate(&model, &input, &w_g, &mut out);
        }
    });
    assert_eq!(n, 0, "CartesianDmp::step_with_goal_rate allocated {n} times");

    // Force skill driving a desired wrench.
    let mut drive = WrenchDrive::new(&fm, [2], &[true, true, false, true, true, true], 1e-3, None).unwrap();
    let mut wrench = Vector6::zeros();
    let n = count(|| {
        for _ in 0..STEPS {
            std::hint::black_box(drive.drive(&fm, &mut wrench));
        }
    });
    assert_eq!(n, 0, "WrenchDrive::drive allocated {n} times");

    // Online correction: LWPR-style learning up to its field capacity, coupling, end of pass.
    let mut online = OnlineCorrection::new(&LocalRegressionConfig { max_fields: 16, ..LocalRegressionConfig::default() }, 100.0, 20.0).unwrap();
    let n = count(|| {
        for pass in 0..2 {
            for k in 0..STEPS {
                let s = k as f64 / STEPS as f64;
                std::hint::black_box(online.coupling(s));
                std::hint::black_box(online.step(&Vector6::repeat(0.5 + pass as f64), s, 2.0, 60.0, 1e-3));
            }
            online.end_pass();
        }
    });
    assert!(online.live().refused() > 0, "the capacity was reached inside the counted region");
    assert_eq!(n, 0, "OnlineCorrection allocated {n} times");

    // Behaviour tree: the Algorithm 1 example ticked to completion.
    let t: Vec<f64> = (0..501).map(|i| i as f64 / 500.0).collect();
    let p: Vec<Vector3<f64>> = t.iter().map(|&ti| Vector3::new(0.1 * common::min_jerk(ti), 0.0, 0.0)).collect();
    let stroke = fit_cartesian(&Demo::new(t, p, None).unwrap(), &LearnConfig { n_basis: 20, ..LearnConfig::default() }).unwrap();
    let home = Pose::new(Vector3::new(0.3, 0.0, 0.45), [0.0, 1.0, 0.0, 0.0]);
    let dough = Dough { centre: Vector3::new(0.5, 0.0, 0.05), semi_axes: [0.08, 0.08], desired_radius: 0.1, stretch: 0.6, tolerance: 0.01 };
    let mut task = RollingTask::new(stroke, home, dough, 0.16, &DmpConfig::default()).unwrap();
    let mut tree = algorithm1::tree().unwrap();
    let mut status = NodeStatus::Running;
    let n = count(|| {
        for _ in 0..100_000 {
            status = tree.tick(&mut task);
            if status != NodeStatus::Running {
                break;
            }
        }
    });
    assert_eq!(status, NodeStatus::Success);
    assert!(task.ticks > 1000);
    assert_eq!(n, 0, "BehaviorTree::tick allocated {n} times");
}
