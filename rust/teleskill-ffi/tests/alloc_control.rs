//! Zero heap allocations per call of the 1 kHz control exports over the C ABI: controller step
//! (configured, impedance and hybrid, with NaN inputs and stale targets mixed in), simulator
//! step, target bridge (including refused non-finite targets), teleoperation laws, leader
//! mapping and SpaceMouse integration. Handles are made (and may allocate) before counting.

use std::ptr;
use teleskill_ffi::*;
use teleskill_testkit::allocations;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

const READY: [f64; 7] = [0.0, -std::f64::consts::FRAC_PI_4, 0.0, -3.0 * std::f64::consts::FRAC_PI_4, 0.0, std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_4];
const QUAT_ID: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

#[test]
fn control_loop_exports_do_not_allocate() {
    unsafe {
        let mut model: *mut tsk_model = ptr::null_mut();
        assert_eq!(tsk_model_new_panda(&mut model), tsk_status::TSK_OK);
        let mut cfg = std::mem::zeroed::<tsk_controller_config>();
        assert_eq!(tsk_controller_config_default(model, &mut cfg), tsk_status::TSK_OK);
        cfg.impedance.gain_frame = TSK_FRAME_END_EFFECTOR;
        cfg.impedance.integral_gain = [100.0; 6];
        let mut ctrl: *mut tsk_controller = ptr::null_mut();
        assert_eq!(tsk_controller_new(model, &cfg, &mut ctrl), tsk_status::TSK_OK);
        let mut sc = std::mem::zeroed::<tsk_simulator_config>();
        assert_eq!(tsk_simulator_config_default(&mut sc), tsk_status::TSK_OK);
        sc.has_plane = 1;
        sc.plane_point = [0.0, 0.0, 0.45];
        let mut sim: *mut tsk_simulator = ptr::null_mut();
        assert_eq!(tsk_simulator_new_with_config(model, &sc, READY.as_ptr(), 7, &mut sim), tsk_status::TSK_OK);
        let mut tip = [0.0; 16];
        assert_eq!(tsk_simulator_tip_pose(sim, tip.as_mut_ptr(), 16), tsk_status::TSK_OK);
        let p0 = [tip[12], tip[13], tip[14]];
        let mut bc = std::mem::zeroed::<tsk_bridge_config>();
        assert_eq!(tsk_bridge_config_default(&mut bc), tsk_status::TSK_OK);
        let mut bridge: *mut tsk_bridge = ptr::null_mut();
        assert_eq!(tsk_bridge_new(&bc, p0.as_ptr(), QUAT_ID.as_ptr(), &mut bridge), tsk_status::TSK_OK);
        let rz = [0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let mut mapping: *mut tsk_teleop_mapping = ptr::null_mut();
        assert_eq!(tsk_teleop_mapping_new(rz.as_ptr(), 0.5, 1.0, p0.as_ptr(), QUAT_ID.as_ptr(), &mut mapping), tsk_status::TSK_OK);
        let mut mc = std::mem::zeroed::<tsk_spacemouse_config>();
        assert_eq!(tsk_spacemouse_config_default(&mut mc), tsk_status::TSK_OK);
        let mut mouse: *mut tsk_spacemouse = ptr::null_mut();
        assert_eq!(tsk_spacemouse_new(&mc, p0.as_ptr(), QUAT_ID.as_ptr(), &mut mouse), tsk_status::TSK_OK);

        let mut input = std::mem::zeroed::<tsk_control_input>();
        let mut output = std::mem::zeroed::<tsk_control_output>();
        let mut reference = tsk_reference::default();
        let (mut tp, mut tq) = ([0.0; 3], [0.0; 4]);
        let (mut f, mut u) = ([0.0; 6], [0.0; 6]);
        let gains = [50.0; 6];
        let before = allocations();
        for k in 0..3000usize {
            let lp = [0.01 * (k as f64 * 1e-3).sin(), 0.0, 0.0];
            let lp_bad = [f64::NAN, 0.0, 0.0];
            let leader = if k % 211 == 0 { &lp_bad } else { &lp };
            let _ = tsk_teleop_mapping_update(mapping, leader.as_ptr(), QUAT_ID.as_ptr(), (k % 1000 < 800) as tsk_bool, tp.as_mut_ptr(), tq.as_mut_ptr());
            let twist = [0.3, 0.0, if k % 7 == 0 { f64::NAN } else { 0.0 }, 0.0, 0.0, 0.2];
            let (mut sp, mut sq) = ([0.0; 3], [0.0; 4]);
            assert_eq!(tsk_spacemouse_update(mouse, twist.as_ptr(), 1e-3, sp.as_mut_ptr(), sq.as_mut_ptr()), tsk_status::TSK_OK);
            let target = if k % 97 == 0 { [f64::NAN; 3] } else { tp };
            let _ = tsk_bridge_set_target(bridge, target.as_ptr(), tq.as_ptr());
            assert_eq!(tsk_bridge_step(bridge, 1e-3, &mut reference), tsk_status::TSK_OK);
            assert_eq!(tsk_simulator_state(sim, input.q.as_mut_ptr(), input.dq.as_mut_ptr(), &mut input.time, input.wrench_ext.as_mut_ptr()), tsk_status::TSK_OK);
            input.target_position = reference.position;
            input.target_orientation = reference.orientation;
            input.target_velocity = reference.velocity;
            input.target_acceleration = reference.acceleration;
            // a stale target now and then, a NaN joint reading, a mode switch at 1.5 s
            input.target_time = if k % 500 < 450 { input.time } else { input.time - 1.0 };
            if k % 301 == 0 {
                input.q[3] = f64::NAN;
            }
            input.mode = (k >= 1500) as i32;
            input.desired_wrench[2] = -5.0;
            assert_eq!(tsk_controller_step(ctrl, &input, &mut output), tsk_status::TSK_OK);
            assert!(output.tau.iter().all(|t| t.is_finite()));
            assert_eq!(tsk_simulator_step(sim, output.tau.as_ptr(), 7), tsk_status::TSK_OK);
            assert_eq!(tsk_teleop_follower_force(gains.as_ptr(), gains.as_ptr(), 0.5, reference.velocity.as_ptr(), gains.as_ptr(), gains.as_ptr(), f.as_mut_ptr()), tsk_status::TSK_OK);
            assert_eq!(tsk_teleop_leader_feedback(gains.as_ptr(), gains.as_ptr(), input.wrench_ext.as_ptr(), gains.as_ptr(), u.as_mut_ptr()), tsk_status::TSK_OK);
        }
        let made = allocations() - before;
        assert_eq!(made, 0, "{made} allocations in 3000 control cycles over the C ABI");
        tsk_spacemouse_free(mouse);
        tsk_teleop_mapping_free(mapping);
        tsk_bridge_free(bridge);
        tsk_simulator_free(sim);
        tsk_controller_free(ctrl);
        tsk_model_free(model);
    }
}
