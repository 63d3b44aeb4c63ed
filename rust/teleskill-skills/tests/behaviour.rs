//! Moving goals, phase stopping, correction learning, incremental learning, the Algorithm 1
//! tree and the skill file format.
mod common;

use nalgebra::{Vector3, Vector6};
use teleskill_skills::bt::algorithm1::{self, Dough, RollingTask};
use teleskill_skills::bt::NodeStatus;
use teleskill_skills::cartesian::*;
use teleskill_skills::correction::{CorrectionDynamics, CorrectionTerm, Mode};
use teleskill_skills::demo::Demo;
use teleskill_skills::learn::{fit_cartesian, IncrementalLearner, LearnConfig};
use teleskill_skills::library::{Metadata, Skill, SkillLibrary};
use teleskill_skills::{quat, Error};

fn pick_place_demo() -> Demo {
    let n = 2001;
    let (mut t, mut p, mut q) = (vec![], vec![], vec![]);
    let (a, b) = (Vector3::new(0.4, -0.2, 0.2), Vector3::new(0.6, 0.1, 0.2));
    for i in 0..n {
        let ti = 2.0 * i as f64 / (n - 1) as f64;
        let s = common::min_jerk(ti / 2.0);
        t.push(ti);
        p.push(a + (b - a) * s + Vector3::new(0.0, 0.0, 0.12) * (std::f64::consts::PI * s).sin());
        q.push(quat::exp_half(&(Vector3::z() * (0.5 * 0.7 * s))));
    }
    Demo::new(t, p, Some(q)).unwrap()
}

fn run(model: &CartesianModel, dmp: &mut CartesianDmp, input: &CartesianInput, steps: usize) -> Vec<CartesianOutput> {
    let mut out = dmp.output();
    (0..steps)
        .map(|_| {
            dmp.step(model, input, &mut out);
            out
        })
        .collect()
}

#[test]
fn moving_goal_is_reached_with_temporal_coupling() {
    // Thesis §4.4.1: demonstrated A→B; during execution the target moves from B to C at a known
    // constant velocity; τ adapts by eqs. 4.20–4.22.
    let m = fit_cartesian(&pick_place_demo(), &LearnConfig::default()).unwrap();
    let cfg = DmpConfig { temporal_coupling_gain: 2.0, ..DmpConfig::default() };
    let mut dmp = CartesianDmp::new(&m, &cfg).unwrap();
    let b = m.demo_goal.position;
    let c = b + Vector3::new(0.0, 0.15, 0.05);
    let move_time = 1.0;
    let v = (c - b) / move_time;
    let mut out = dmp.output();
    let tau0 = dmp.tau();
    let mut peak_speed: f64 = 0.0;
    let mut input = CartesianInput::fixed(&m.demo_goal);
    let mut taus = vec![];
    for k in 0..6000 {
        let t = k as f64 * 1e-3;
        if t < move_time {
            input.goal_position = b + v * t;
            input.goal_velocity = v;
        } else {
            input.goal_position = c;
            input.goal_velocity = Vector3::zeros();
        }
        assert_ne!(dmp.step(&m, &input, &mut out), Status::NonFinite);
        peak_speed = peak_speed.max(out.velocity.norm());
        taus.push(out.tau);
    }
    let demo_peak = {
        let d = pick_place_demo();
        d.position.windows(2).map(|w| (w[1] - w[0]).norm() / 1e-3).fold(0.0, f64::max)
    };
    let scale = (c - m.demo_start.position).norm() / m.demo_displacement().norm();
    println!("moving goal: end error {:.4} mm, τ {tau0:.3} → {:.3} s, peak speed {peak_speed:.3} (demo×scale {:.3})",
        (out.position - c).norm() * 1e3, out.tau, demo_peak * scale);
    assert!((out.position - c).norm() < 0.01e-3);
    assert!(out.tau > tau0 * 1.05, "τ grew as the goal moved away");
    assert!(taus.windows(2).all(|w| (w[1] - w[0]).abs() < 0.01), "τ changes smoothly");
    assert!(peak_speed <= 1.5 * demo_peak * scale, "velocity stays in the demo's range");
}

#[test]
fn phase_stopping_waits_while_tracking_error_is_large() {
    let m = fit_cartesian(&pick_place_demo(), &LearnConfig::default()).unwrap();
    let cfg = DmpConfig { phase_stop_gain: 1e4, ..DmpConfig::default() };
    let mut dmp = CartesianDmp::new(&m, &cfg).unwrap();
    let mut input = CartesianInput::fixed(&m.demo_goal);
    run(&m, &mut dmp, &input, 500);
    let s_before = dmp.canonical_time();
    input.tracking_error = 0.05; // 5 cm: factor 1/(1 + 1e4·0.0025) = 1/26
    run(&m, &mut dmp, &input, 1000);
    let ds_blocked = dmp.canonical_time() - s_before;
    assert!((ds_blocked - 1.0 / 2.0 / 26.0).abs() < 1e-9, "{ds_blocked}");
    input.tracking_error = 0.0;
    let tail = run(&m, &mut dmp, &input, 4000);
    assert!((tail.last().unwrap().position - m.demo_goal.position).norm() < 1e-5);
}

#[test]
fn human_correction_is_learned_and_folded_into_a_new_skill() {
    let m = fit_cartesian(&pick_place_demo(), &LearnConfig::default()).unwrap();
    let cfg = DmpConfig::default();
    let mut nominal = CartesianDmp::new(&m, &cfg).unwrap();
    let input = CartesianInput::fixed(&m.demo_goal);
    let nominal_traj = run(&m, &mut nominal, &input, 2000);
    // The operator pushes up (z) in the middle of the motion through the correction dynamics.
    let mut term = CorrectionTerm::new(&m.basis, [false, false, true, false, false, false], 1.0, 1e3).unwrap();
    term.mode = Mode::Correction;
    let mut corrected = vec![];
    for pass in 0..3 {
        let mut dyn_ = CorrectionDynamics::new(100.0, 20.0).unwrap();
        let mut dmp = CartesianDmp::new(&m, &cfg).unwrap();
        let mut out = dmp.output();
        corrected.clear();
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let push = if (0.6..1.2).contains(&t) { 3.0 } else { 0.0 };
            dyn_.step(&Vector6::new(0.0, 0.0, push, 0.0, 0.0, 0.0), 1e-3);
            let x = dmp.phase();
            let target = CorrectionTerm::target(&dyn_.offset, &dyn_.rate, &dyn_.accel, dmp.tau(), m.gains.alpha_z);
            term.update(&m.basis, x, &target);
            // The nominal skill runs without H (recording pass); the human offset is added on top.
            dmp.step(&m, &input, &mut out);
            corrected.push(out.position + dyn_.offset.fixed_rows::<3>(0).into_owned());
        }
        let _ = pass;
    }
    let max_offset = corrected.iter().zip(&nominal_traj).map(|(c, n)| (c - n.position).norm()).fold(0.0, f64::max);
    assert!(max_offset > 0.01, "the correction is significant ({max_offset} m)");
    // Autonomous mode: H = 0.
    term.mode = Mode::Autonomous;
    assert_eq!(term.eval(&m.basis, 0.5), Vector6::zeros());
    let dmp0 = CartesianDmp::new(&m, &cfg).unwrap();
    let new_model = term.fold_into(&m, dmp0.position_scaling(), dmp0.orientation_scaling()).unwrap();
    let mut replay = CartesianDmp::new(&new_model, &cfg).unwrap();
    let replayed = run(&new_model, &mut replay, &input, 2000);
    let err = replayed.iter().zip(&corrected).map(|(r, c)| (r.position - c).norm()).fold(0.0, f64::max);
    println!("correction: max offset {:.2} mm, corrected skill reproduces it to {:.3} mm", max_offset * 1e3, err * 1e3);
    assert!(err < 0.05 * max_offset, "{err}");
    // The new skill round-trips through the library under a new name.
    let skill = Skill { name: "pick_place_corrected".into(), metadata: Metadata::new("correction", 2000), model: new_model };
    let back = Skill::from_json(&skill.to_json()).unwrap();
    assert_eq!(back.model.weights, skill.model.weights);
}

#[test]
fn incremental_gradient_law_converges_to_the_batch_forcing_term() {
    let m = fit_cartesian(&pick_place_demo(), &LearnConfig::default()).unwrap();
    let mut w = vec![Vector6::zeros(); m.basis.len()];
    let mut learner = IncrementalLearner::new(&m.basis, 0.1, 0.15).unwrap();
    let xs: Vec<f64> = (0..2001).map(|i| (-m.gains.alpha_x * i as f64 / 2000.0).exp()).collect();
    let err_of = |w: &[Vector6<f64>]| xs.iter().map(|&x| (m.basis.forcing(x, w) - m.basis.forcing(x, &m.weights)).norm()).fold(0.0, f64::max);
    let scale = xs.iter().map(|&x| m.basis.forcing(x, &m.weights).norm()).fold(0.0, f64::max);
    let e0 = err_of(&w);
    // The law's gain is x·ψ: late in the motion (x ≈ 0.04 at s = 0.7, where the pick-and-place
    // arc's deviation still acts) each pass moves the weights by ~λx² only, hence many passes.
    for _ in 0..800 {
        for &x in &xs {
            let target = m.basis.forcing(x, &m.weights);
            learner.update(&m.basis, &mut w, x, &target);
        }
    }
    let e1 = err_of(&w);
    println!("incremental law: max forcing error {e0:.2} → {e1:.4} (peak forcing {scale:.1})");
    assert!(e1 < 0.02 * scale && e1 < 0.05 * e0);
}

#[test]
fn algorithm1_tree_rolls_until_the_shape_is_reached() {
    // A straight stroke skill, generalised by every primitive of the loop.
    let n = 1001;
    let t: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let p: Vec<Vector3<f64>> = t.iter().map(|&ti| Vector3::new(0.1 * common::min_jerk(ti), 0.0, 0.0)).collect();
    let m = fit_cartesian(&Demo::new(t, p, None).unwrap(), &LearnConfig { n_basis: 20, ..LearnConfig::default() }).unwrap();
    let home = Pose::new(Vector3::new(0.3, 0.0, 0.45), [0.0, 1.0, 0.0, 0.0]);
    let dough = Dough { centre: Vector3::new(0.5, 0.0, 0.05), semi_axes: [0.06, 0.05], desired_radius: 0.1, stretch: 0.5, tolerance: 0.01 };
    let mut task = RollingTask::new(m, home, dough, 0.16, &DmpConfig::default()).unwrap();
    let mut tree = algorithm1::tree().unwrap();
    let mut status = NodeStatus::Running;
    let mut max_step: f64 = 0.0;
    let mut last = task.reference.position;
    let mut min_z = f64::INFINITY;
    for _ in 0..200_000 {
        status = tree.tick(&mut task);
        max_step = max_step.max((task.reference.position - last).norm());
        last = task.reference.position;
        min_z = min_z.min(last.z);
        if status != NodeStatus::Running {
            break;
        }
    }
    println!("algorithm 1: {} passes, semi-axes {:?}, {} ticks", task.passes, task.dough.semi_axes, task.ticks);
    assert_eq!(status, NodeStatus::Success);
    assert!(task.dough.reached());
    assert!(task.passes >= 4, "both axes needed several passes");
    assert!((task.reference.position - home.position).norm() < 1e-3, "returned home");
    assert!(max_step < 1e-3, "continuous reference (max {max_step} m per tick)");
    assert!((min_z - 0.05).abs() < 2e-3, "rolled at the dough height");
}

#[test]
fn skill_files_reject_bad_content() {
    let m = fit_cartesian(&pick_place_demo(), &LearnConfig::default()).unwrap();
    let skill = Skill { name: "pp".into(), metadata: Metadata::new("generated", 2001), model: m };
    let json = skill.to_json();
    assert_eq!(Skill::from_json(&json).unwrap(), skill);
    let truncated = &json[..json.len() / 2];
    assert!(Skill::from_json(truncated).unwrap_err().to_string().contains("truncated"));
    let future = json.replace("\"version\": 2", "\"version\": 7");
    assert_eq!(Skill::from_json(&future).unwrap_err(), Error::UnsupportedVersion { found: 7, supported: 2 });
    // A version-1 file (fixed-goal weights) is refused with the way out, not misread.
    let old = json.replace("\"version\": 2", "\"version\": 1");
    assert!(Skill::from_json(&old).unwrap_err().to_string().contains("refit"), "{}", Skill::from_json(&old).unwrap_err());
    // Absurd but finite content: a weight of 1e308, a duration of 1e-300 s, a start at 1e300 m.
    let w = skill.model.weights[3][0];
    let huge = json.replacen(&format!("{w:?}"), "1e308", 1);
    assert_ne!(huge, json);
    assert!(Skill::from_json(&huge).unwrap_err().to_string().contains("exceeds the limit"), "{}", Skill::from_json(&huge).unwrap_err());
    let tiny = json.replacen("\"duration_s\": 2.0", "\"duration_s\": 1e-300", 1);
    assert!(Skill::from_json(&tiny).unwrap_err().to_string().contains("demo_duration"));
    let far = json.replacen(&format!("{:?}", skill.model.demo_start.position.x), "1e300", 1);
    assert_ne!(far, json);
    assert!(Skill::from_json(&far).is_err());
    let other = json.replace("teleskill-skill", "something-else");
    assert!(Skill::from_json(&other).unwrap_err().to_string().contains("not a teleskill-skill"));
    let nan = json.replacen("\"duration_s\": 2.0", "\"duration_s\": -1.0", 1);
    assert!(Skill::from_json(&nan).is_err());
    let mut lib = SkillLibrary::default();
    lib.insert(skill.clone());
    let back = SkillLibrary::from_json(&lib.to_json()).unwrap();
    assert_eq!(back.get("pp"), Some(&skill));
    // Atomic save: a failed save leaves the previous file intact.
    let dir = std::env::temp_dir().join(format!("teleskill-skills-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("pp.json");
    skill.save(&path).unwrap();
    let before = std::fs::read_to_string(&path).unwrap();
    assert!(skill.save(&dir.join("missing-dir").join("x.json")).is_err());
    assert_eq!(std::fs::read_to_string(&path).unwrap(), before);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_step_that_ends_non_finite_leaves_the_state_untouched() {
    // Finite but overflowing inputs (a 1e308 coupling with a new goal) pass the entry check and
    // blow up inside the step: the goal re-anchoring done before must be undone.
    let m = fit_cartesian(&pick_place_demo(), &LearnConfig::default()).unwrap();
    let mut dmp = CartesianDmp::new(&m, &DmpConfig::default()).unwrap();
    let mut input = CartesianInput::fixed(&m.demo_goal);
    run(&m, &mut dmp, &input, 300);
    let mut twin = dmp.clone();
    let mut bad = input;
    bad.goal_position += Vector3::new(0.05, 0.0, 0.0);
    bad.goal_orientation = quat::exp_half(&(Vector3::x() * 0.3)) * m.demo_goal.orientation;
    bad.coupling = Vector6::repeat(1e308);
    let mut out = dmp.output();
    assert_eq!(dmp.step(&m, &bad, &mut out), Status::NonFinite);
    input.goal_position += Vector3::new(0.02, 0.0, 0.0);
    let a = run(&m, &mut dmp, &input, 200);
    let b = run(&m, &mut twin, &input, 200);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.position, y.position);
        assert_eq!(x.orientation, y.orientation);
    }
}
