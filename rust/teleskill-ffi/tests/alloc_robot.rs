//! Zero heap allocations per call of the robot loop core over the C ABI: tsk_robot_step in every
//! mode and phase (including NaN and repeated states), every mode command, the stop, the error
//! report and the recovery. Handles and the skill are made (and may allocate) before counting.

use std::ptr;
use teleskill_ffi::*;
use teleskill_testkit::allocations;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

const Q0: [f64; 7] = [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785];

#[test]
fn robot_loop_exports_do_not_allocate() {
    unsafe {
        let mut model: *mut tsk_model = ptr::null_mut();
        assert_eq!(tsk_model_new_fr3(&mut model), tsk_status::TSK_OK);
        let mut robot: *mut tsk_robot = ptr::null_mut();
        assert_eq!(tsk_robot_new(model, ptr::null(), ptr::null(), &mut robot), tsk_status::TSK_OK);
        let mut sim: *mut tsk_simulator = ptr::null_mut();
        assert_eq!(tsk_simulator_new(model, Q0.as_ptr(), 7, f64::NAN, &mut sim), tsk_status::TSK_OK);
        let mut pose = [0.0; 16];
        assert_eq!(tsk_robot_controlled_pose(robot, Q0.as_ptr(), pose.as_mut_ptr()), tsk_status::TSK_OK);
        let demo: Vec<f64> = (0..600)
            .flat_map(|i| {
                let t = i as f64 * 1e-3;
                [t, pose[12], pose[13] + 0.03 * t / 0.6, pose[14]]
            })
            .collect();
        let mut skill: *mut tsk_skill = ptr::null_mut();
        assert_eq!(tsk_skill_fit(demo.as_ptr(), 600, 4, 0, c"line".as_ptr(), &mut skill), tsk_status::TSK_OK);
        assert_eq!(tsk_robot_load_skill(robot, skill), tsk_status::TSK_OK);
        let mut state = std::mem::zeroed::<tsk_robot_state>();
        let mut out = std::mem::zeroed::<tsk_robot_output>();
        let mut wrench = [0.0; 6];
        let read = |sim: *mut tsk_simulator, s: &mut tsk_robot_state, w: &mut [f64; 6]| {
            assert_eq!(tsk_simulator_state(sim, s.q.as_mut_ptr(), s.dq.as_mut_ptr(), &mut s.time, w.as_mut_ptr()), tsk_status::TSK_OK);
        };
        read(sim, &mut state, &mut wrench);
        let cycles = |n: usize, robot: *mut tsk_robot, sim: *mut tsk_simulator, s: &mut tsk_robot_state, o: &mut tsk_robot_output, w: &mut [f64; 6]| {
            for _ in 0..n {
                read(sim, s, w);
                assert_eq!(tsk_robot_step(robot, s, o), tsk_status::TSK_OK);
                assert_eq!(tsk_simulator_step(sim, o.tau.as_ptr(), 7), tsk_status::TSK_OK);
            }
        };
        let p = [pose[12] + 0.02, pose[13], pose[14]];
        let q = [0.0, 1.0, 0.0, 0.0];
        let w6 = [0.0, 0.0, -2.0, 0.0, 0.0, 0.0];
        let before = allocations();
        assert_eq!(tsk_robot_step(robot, &state, &mut out), tsk_status::TSK_OK); // idle
        assert_eq!(tsk_robot_start(robot, &state), tsk_status::TSK_OK);
        cycles(50, robot, sim, &mut state, &mut out, &mut wrench);
        assert_eq!(tsk_robot_set_impedance_target(robot, p.as_ptr(), out.orientation.as_ptr()), tsk_status::TSK_OK);
        cycles(50, robot, sim, &mut state, &mut out, &mut wrench);
        assert_eq!(tsk_robot_set_hybrid(robot, p.as_ptr(), out.orientation.as_ptr(), w6.as_ptr()), tsk_status::TSK_OK);
        cycles(50, robot, sim, &mut state, &mut out, &mut wrench);
        assert_eq!(tsk_robot_set_follow_target(robot, p.as_ptr(), out.orientation.as_ptr(), state.time), tsk_status::TSK_OK);
        cycles(150, robot, sim, &mut state, &mut out, &mut wrench);
        assert_eq!(tsk_robot_set_skill(robot, ptr::null(), ptr::null()), tsk_status::TSK_OK);
        cycles(100, robot, sim, &mut state, &mut out, &mut wrench);
        assert_eq!(tsk_robot_set_impedance_target(robot, p.as_ptr(), q.as_ptr()), tsk_status::TSK_OK);
        assert_eq!(tsk_robot_set_hold(robot), tsk_status::TSK_OK);
        assert_eq!(tsk_robot_request_stop(robot), tsk_status::TSK_OK);
        cycles(50, robot, sim, &mut state, &mut out, &mut wrench);
        let mut nan = state;
        nan.q[1] = f64::NAN;
        assert_eq!(tsk_robot_step(robot, &nan, &mut out), tsk_status::TSK_OK);
        assert_eq!(tsk_robot_step(robot, &state, &mut out), tsk_status::TSK_OK); // repeated
        assert_eq!(tsk_robot_recover(robot, &state), tsk_status::TSK_OK);
        assert_eq!(tsk_robot_report_error(robot), tsk_status::TSK_OK);
        cycles(20, robot, sim, &mut state, &mut out, &mut wrench);
        assert_eq!(tsk_robot_recover(robot, &state), tsk_status::TSK_OK);
        assert_eq!(tsk_robot_controlled_pose(robot, Q0.as_ptr(), pose.as_mut_ptr()), tsk_status::TSK_OK);
        let mut mismatch = 0.0;
        assert_eq!(tsk_robot_start_frame_mismatch(robot, &mut mismatch), tsk_status::TSK_OK);
        assert_eq!(tsk_robot_shutdown(robot), tsk_status::TSK_OK);
        let count = allocations() - before;
        assert_eq!(count, 0, "the robot loop exports allocated {count} times");
        assert_eq!(out.phase, TSK_ROBOT_ERROR);
        tsk_skill_free(skill);
        tsk_simulator_free(sim);
        tsk_robot_free(robot);
        tsk_model_free(model);
    }
}
