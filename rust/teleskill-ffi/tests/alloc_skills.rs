//! The skills steps over the C ABI allocate nothing: DMP rollout with the full input (moving goal,
//! phase stopping, temporal coupling, coupling term, online duration change, reset), sequence
//! stepping across a junction, the plain step with one buffer as goal and pose, the refusal of
//! another skill handle, behaviour-tree ticks through a C callback, correction dynamics,
//! RLS update and evaluation, force rollout. Counted per thread by the testkit's allocator; the
//! handles are made (and may allocate) before counting starts. Also: a leaf callback that panics
//! or answers garbage is contained (TSK_ERR_BT_LEAF, tree reset), never crossing the ABI.

use std::ffi::c_void;
use std::ptr;
use teleskill_ffi::*;
use teleskill_testkit::allocations_during;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

const STEPS: usize = 3000;

fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// Rows t, x, y, z, qw, qx, qy, qz of a curved reach with a 60° turn about z, `n` samples over `duration`.
fn demo(n: usize, duration: f64) -> Vec<f64> {
    let mut rows = Vec::with_capacity(8 * n);
    for i in 0..n {
        let t = duration * i as f64 / (n - 1) as f64;
        let s = min_jerk(t / duration);
        let half = 0.5 * (std::f64::consts::FRAC_PI_3 * s);
        rows.extend_from_slice(&[t, 0.4 + 0.25 * s, -0.2 + 0.3 * s, 0.3 + 0.1 * (std::f64::consts::PI * s).sin(), half.cos(), 0.0, 0.0, half.sin()]);
    }
    rows
}

unsafe fn fit(rows: &[f64], name: &str, end: tsk_end_velocity) -> *mut tsk_skill {
    let mut cfg = std::mem::MaybeUninit::<tsk_learn_config>::uninit();
    assert_eq!(unsafe { tsk_learn_config_default(cfg.as_mut_ptr()) }, tsk_status::TSK_OK);
    let mut cfg = unsafe { cfg.assume_init() };
    cfg.n_basis = 30;
    cfg.end_velocity = end;
    let name = std::ffi::CString::new(name).unwrap();
    let mut skill = ptr::null_mut();
    assert_eq!(unsafe { tsk_skill_fit_with_config(rows.as_ptr(), rows.len() / 8, 8, &cfg, name.as_ptr(), &mut skill) }, tsk_status::TSK_OK);
    skill
}

unsafe fn info(skill: *const tsk_skill) -> tsk_skill_info {
    let mut i = std::mem::MaybeUninit::<tsk_skill_info>::uninit();
    assert_eq!(unsafe { tsk_skill_get_info(skill, i.as_mut_ptr()) }, tsk_status::TSK_OK);
    unsafe { i.assume_init() }
}

/// Leaves of a two-pass loop: condition 0 holds after `passes` completed passes, action k runs
/// for 3 ticks then succeeds.
struct Task {
    passes: usize,
    ticks: [u32; 4],
    calls: usize,
}

unsafe extern "C-unwind" fn leaf(user: *mut c_void, id: u16, kind: tsk_bt_node_kind) -> i32 {
    let task = unsafe { &mut *(user as *mut Task) };
    task.calls += 1;
    match kind {
        tsk_bt_node_kind::TSK_BT_CONDITION => i32::from(task.passes < 2),
        _ => {
            let k = id as usize;
            task.ticks[k] += 1;
            if task.ticks[k] % 3 != 0 {
                return tsk_bt_status::TSK_BT_RUNNING as i32;
            }
            if k == 1 {
                task.passes += 1;
            }
            tsk_bt_status::TSK_BT_SUCCESS as i32
        }
    }
}

unsafe extern "C-unwind" fn panicking_leaf(_user: *mut c_void, id: u16, _kind: tsk_bt_node_kind) -> i32 {
    if id == 1 {
        panic!("leaf {id} failed");
    }
    tsk_bt_status::TSK_BT_RUNNING as i32
}

unsafe extern "C-unwind" fn garbage_leaf(_user: *mut c_void, _id: u16, _kind: tsk_bt_node_kind) -> i32 {
    42
}

fn node(kind: tsk_bt_node_kind, leaf_id: u16, first_child: usize, n_children: usize) -> tsk_bt_node {
    tsk_bt_node { kind, leaf_id, first_child, n_children }
}

/// RepeatUntil(Condition 0, Sequence[Action 0, Action 1]) — the shape of the thesis' Algorithm 1.
unsafe fn loop_tree() -> *mut tsk_bt {
    use tsk_bt_node_kind::*;
    let nodes = [node(TSK_BT_REPEAT_UNTIL, 0, 0, 2), node(TSK_BT_CONDITION, 0, 0, 0), node(TSK_BT_SEQUENCE, 0, 2, 2), node(TSK_BT_ACTION, 0, 0, 0), node(TSK_BT_ACTION, 1, 0, 0)];
    let children = [1usize, 2, 3, 4];
    let mut tree = ptr::null_mut();
    assert_eq!(unsafe { tsk_bt_new(nodes.as_ptr(), nodes.len(), children.as_ptr(), children.len(), 0, &mut tree) }, tsk_status::TSK_OK);
    tree
}

#[test]
fn skill_steps_do_not_allocate() {
    unsafe {
        let rows = demo(1001, 1.0);
        let skill = fit(&rows, "reach", tsk_end_velocity::TSK_END_VELOCITY_AUTO);
        let si = info(skill);

        // DMP with phase stopping and temporal coupling, a moving goal and a coupling term.
        let mut dcfg = std::mem::MaybeUninit::<tsk_dmp_config>::uninit();
        assert_eq!(tsk_dmp_config_default(dcfg.as_mut_ptr()), tsk_status::TSK_OK);
        let mut dcfg = dcfg.assume_init();
        dcfg.phase_stop_gain = 100.0;
        dcfg.temporal_coupling_gain = 2.0;
        let mut dmp = ptr::null_mut();
        assert_eq!(tsk_dmp_new_with_config(skill, &dcfg, si.demo_start.as_ptr(), si.demo_goal.as_ptr(), &mut dmp), tsk_status::TSK_OK);
        let mut input = tsk_dmp_input { goal: si.demo_goal, goal_velocity: [0.0, 0.01, 0.0], tracking_error: 1e-3, coupling: [0.1, 0.0, -0.1, 0.0, 0.0, 0.05] };
        let mut out = tsk_dmp_output::default();
        let mut status = 0;
        let mut bad = 0usize;
        let other = fit(&rows, "other", tsk_end_velocity::TSK_END_VELOCITY_AUTO); // same data, another handle
        let mut fed_back = si.demo_goal;
        let mut twist = [0.0; 6];
        let n = allocations_during(|| {
            for k in 0..STEPS {
                input.goal[1] = si.demo_goal[1] + 1e-5 * k as f64;
                if tsk_dmp_step_input(dmp, skill, &input, &mut out, &mut status) != tsk_status::TSK_OK || status < 0 {
                    bad += 1;
                }
                if k == STEPS / 2 {
                    bad += (tsk_dmp_set_duration(dmp, 1.5) != tsk_status::TSK_OK) as usize;
                }
            }
            // The full-pose step (a goal turning at ω_g) allocates nothing either.
            let w_g = [0.0, 0.0, 0.2];
            for _ in 0..100 {
                bad += (tsk_dmp_step_full_pose(dmp, skill, &input, w_g.as_ptr(), &mut out, &mut status) != tsk_status::TSK_OK || status < 0) as usize;
            }
            // The reset and the NaN rejection path allocate nothing either.
            bad += (tsk_dmp_reset(dmp, skill, si.demo_start.as_ptr(), [0.1, 0.0, 0.0].as_ptr(), ptr::null(), si.demo_goal.as_ptr()) != tsk_status::TSK_OK) as usize;
            input.tracking_error = f64::NAN;
            let mut s2 = 0;
            bad += (tsk_dmp_step_input(dmp, skill, &input, &mut out, &mut s2) != tsk_status::TSK_OK || s2 != -1) as usize;
            bad += (tsk_dmp_get_output(dmp, &mut out) != tsk_status::TSK_OK) as usize;
            // Another skill handle is refused by its status alone.
            bad += (tsk_dmp_step_input(dmp, other, &input, &mut out, &mut s2) != tsk_status::TSK_ERR_WRONG_MODEL) as usize;
            bad += (tsk_dmp_reset(dmp, other, si.demo_start.as_ptr(), ptr::null(), ptr::null(), si.demo_goal.as_ptr()) != tsk_status::TSK_ERR_WRONG_MODEL) as usize;
        });
        assert_eq!(bad, 0);
        assert_eq!(n, 0, "tsk_dmp_step_input / set_duration / reset allocated {n} times");
        assert_eq!(out.canonical_time, 0.0, "reset restarts the canonical time");
        // The plain step with its reference fed back as the goal (one buffer for goal and pose).
        let mut plain = ptr::null_mut();
        assert_eq!(tsk_dmp_new(skill, 1e-3, 0.0, si.demo_start.as_ptr(), si.demo_goal.as_ptr(), &mut plain), tsk_status::TSK_OK);
        let n = allocations_during(|| {
            let p = fed_back.as_mut_ptr();
            for _ in 0..STEPS {
                bad += (tsk_dmp_step(plain, skill, p, ptr::null(), p, twist.as_mut_ptr(), &mut status) != tsk_status::TSK_OK || status == TSK_DMP_NON_FINITE) as usize;
            }
            bad += (tsk_dmp_step(plain, other, p, ptr::null(), p, twist.as_mut_ptr(), &mut status) != tsk_status::TSK_ERR_WRONG_MODEL) as usize;
        });
        assert_eq!(n, 0, "tsk_dmp_step allocated {n} times");
        assert_eq!(bad, 0);
        tsk_dmp_free(plain);
        tsk_skill_free(other);
        // After the reset τ is the temporal-coupling attractor for the demonstrated geometry:
        // exactly the new nominal duration.
        assert!((out.tau - 1.5).abs() < 1e-9, "τ after the duration change: {}", out.tau);

        // Sequence of two halves across a junction with the demonstrated junction velocity.
        let half = 501;
        let first = fit(&rows[..8 * half], "a", tsk_end_velocity::TSK_END_VELOCITY_FROM_DEMO);
        let mut second_rows = rows[8 * (half - 1)..].to_vec();
        let t0 = second_rows[0];
        second_rows.chunks_exact_mut(8).for_each(|r| r[0] -= t0);
        let second = fit(&second_rows, "b", tsk_end_velocity::TSK_END_VELOCITY_AUTO);
        let skills = [first as *const tsk_skill, second as *const tsk_skill];
        let items = [tsk_sequence_item { skill: 0, goal: info(first).demo_goal }, tsk_sequence_item { skill: 1, goal: info(second).demo_goal }];
        let mut seq = ptr::null_mut();
        assert_eq!(tsk_sequence_new(skills.as_ptr(), 2, items.as_ptr(), 2, si.demo_start.as_ptr(), &dcfg, &mut seq), tsk_status::TSK_OK);
        let (mut current, mut switched_at, mut finished) = (0usize, None, false);
        let n = allocations_during(|| {
            for k in 0..2 * STEPS {
                if tsk_sequence_step(seq, &mut out, &mut status, &mut current) != tsk_status::TSK_OK {
                    bad += 1;
                }
                if current == 1 && switched_at.is_none() {
                    switched_at = Some(k);
                }
                if status == 1 {
                    finished = true;
                    break;
                }
            }
        });
        assert_eq!(n, 0, "tsk_sequence_step allocated {n} times");
        assert_eq!(bad, 0);
        assert!(finished);
        let k = switched_at.expect("the sequence switched to its second item");
        assert!((495..=505).contains(&k), "switched at step {k}, the first half lasts 500 steps");

        // Behaviour tree ticked through the callback until the loop is done.
        let tree = loop_tree();
        let mut task = Task { passes: 0, ticks: [0; 4], calls: 0 };
        let mut result = tsk_bt_status::TSK_BT_RUNNING;
        let mut ticks = 0;
        let n = allocations_during(|| {
            while result == tsk_bt_status::TSK_BT_RUNNING && ticks < 1000 {
                bad += (tsk_bt_tick(tree, Some(leaf), &mut task as *mut Task as *mut c_void, &mut result) != tsk_status::TSK_OK) as usize;
                ticks += 1;
            }
        });
        assert_eq!(n, 0, "tsk_bt_tick allocated {n} times");
        assert_eq!(bad, 0);
        assert_eq!(result, tsk_bt_status::TSK_BT_SUCCESS);
        // Two passes of 5 ticks each (the second action starts on the tick the first one
        // succeeds), and one final tick where the condition holds.
        assert_eq!((ticks, task.passes, task.ticks), (11, 2, [6, 6, 0, 0]));

        // Correction: dynamics, RLS update, evaluation.
        let mut ccfg = std::mem::MaybeUninit::<tsk_correction_config>::uninit();
        assert_eq!(tsk_correction_config_default(ccfg.as_mut_ptr()), tsk_status::TSK_OK);
        let mut corr = ptr::null_mut();
        assert_eq!(tsk_correction_new(skill, ccfg.as_ptr(), &mut corr), tsk_status::TSK_OK);
        assert_eq!(tsk_correction_set_mode(corr, tsk_correction_mode::TSK_CORRECTION_ACTIVE as i32), tsk_status::TSK_OK);
        let mut state = tsk_correction_state::default();
        let mut h = [0.0; 6];
        let n = allocations_during(|| {
            for k in 0..STEPS {
                let x = (-4.6 * k as f64 / STEPS as f64).exp();
                bad += (tsk_correction_input(corr, [0.5; 6].as_ptr(), 1e-3, &mut state) != tsk_status::TSK_OK) as usize;
                bad += (tsk_correction_update(corr, x, 1.0, &state) != tsk_status::TSK_OK) as usize;
                bad += (tsk_correction_eval(corr, x, h.as_mut_ptr()) != tsk_status::TSK_OK) as usize;
            }
        });
        assert_eq!(n, 0, "correction input/update/eval allocated {n} times");
        assert_eq!(bad, 0);
        assert!(h.iter().all(|v| v.is_finite() && *v != 0.0));

        // Force rollout.
        let prof: Vec<f64> = (0..1001).flat_map(|i| [-10.0 * min_jerk(i as f64 / 1000.0), 2.0]).collect();
        let mut fs = ptr::null_mut();
        assert_eq!(tsk_force_skill_fit(prof.as_ptr(), 1001, 2, 1e-3, 30, tsk_scaling::TSK_SCALING_IDENTITY as i32, &mut fs), tsk_status::TSK_OK);
        let mut fd = ptr::null_mut();
        assert_eq!(tsk_force_dmp_new(fs, 1e-3, 0.0, &mut fd), tsk_status::TSK_OK);
        let mut w = [0.0; 2];
        let mut s = 0.0;
        let n = allocations_during(|| {
            for _ in 0..STEPS {
                bad += (tsk_force_dmp_step(fd, w.as_mut_ptr(), 2, &mut s) != tsk_status::TSK_OK) as usize;
            }
            bad += (tsk_force_dmp_reset(fd, [0.0, 2.0].as_ptr(), [-5.0, 2.0].as_ptr(), 2) != tsk_status::TSK_OK) as usize;
        });
        assert_eq!(n, 0, "tsk_force_dmp_step allocated {n} times");
        assert_eq!(bad, 0);
        assert!((w[0] + 10.0).abs() < 1e-2 && (w[1] - 2.0).abs() < 1e-2, "force rollout ends at the demo's end level: {w:?}");

        tsk_force_dmp_free(fd);
        tsk_force_skill_free(fs);
        tsk_correction_free(corr);
        tsk_bt_free(tree);
        tsk_sequence_free(seq);
        tsk_dmp_free(dmp);
        tsk_skill_free(first);
        tsk_skill_free(second);
        tsk_skill_free(skill);
    }
}

#[test]
fn leaf_panics_and_garbage_are_contained() {
    unsafe {
        let tree = loop_tree();
        // Garbage from the condition: the tick fails, the result is untouched.
        let mut result = tsk_bt_status::TSK_BT_FAILURE;
        assert_eq!(tsk_bt_tick(tree, Some(garbage_leaf), ptr::null_mut(), &mut result), tsk_status::TSK_ERR_BT_LEAF);
        assert_eq!(result, tsk_bt_status::TSK_BT_FAILURE);
        // A panic in the second action unwinds through the tree and is stopped at the boundary.
        let mut task = Task { passes: 0, ticks: [2, 0, 0, 0], calls: 0 };
        assert_eq!(tsk_bt_tick(tree, Some(leaf), &mut task as *mut Task as *mut c_void, &mut result), tsk_status::TSK_OK);
        assert_eq!(result, tsk_bt_status::TSK_BT_RUNNING, "action 0 succeeded, action 1 is running");
        assert_eq!(tsk_bt_tick(tree, Some(panicking_leaf), ptr::null_mut(), &mut result), tsk_status::TSK_ERR_BT_LEAF);
        let mut msg = [0 as std::ffi::c_char; 256];
        assert_eq!(tsk_last_error_message(msg.as_mut_ptr(), msg.len(), ptr::null_mut()), tsk_status::TSK_OK);
        let msg = std::ffi::CStr::from_ptr(msg.as_ptr()).to_string_lossy().into_owned();
        assert!(msg.contains("panicked"), "{msg}");
        // The tree was reset: the next tick starts from the condition and the first action again.
        let mut task = Task { passes: 0, ticks: [0; 4], calls: 0 };
        assert_eq!(tsk_bt_tick(tree, Some(leaf), &mut task as *mut Task as *mut c_void, &mut result), tsk_status::TSK_OK);
        assert_eq!((task.calls, task.ticks[0], task.ticks[1]), (2, 1, 0));
        assert_eq!(tsk_bt_tick(tree, None, ptr::null_mut(), &mut result), tsk_status::TSK_ERR_NULL_POINTER);
        tsk_bt_free(tree);
    }
}
