//! tsk_lcm_publisher_push_control allocates nothing and never blocks: the three messages of a
//! controller step are encoded into preallocated slots and queued; a full queue drops and counts.
//! liblcm's `file://` provider stands in for the network (same publish path), and the log it
//! writes is decoded with teleskill-lcm's generated codec to check what was published.

use std::ffi::CString;
use std::ptr;
use teleskill_ffi::*;
use teleskill_lcm::{ControllerStatus, LcmMessage, Log, RobotState, Wrench};
use teleskill_testkit::allocations_during;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

fn scratch(tag: &str) -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("alloc-lcm-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn step(i: usize) -> (tsk_control_input, tsk_control_output) {
    let mut input: tsk_control_input = unsafe { std::mem::zeroed() };
    let mut output: tsk_control_output = unsafe { std::mem::zeroed() };
    input.q = [0.1 * i as f64, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8];
    input.dq[2] = 0.25;
    input.wrench_ext = [1.0, -2.0, 3.0, 0.1, 0.2, 0.3];
    input.mode = TSK_MODE_HYBRID;
    output.tau = [i as f64, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    output.position = [0.3, 0.0, 0.5];
    // 90° about z: w = x = cos 45°, in (w, x, y, z) order the z component
    output.orientation = [std::f64::consts::FRAC_1_SQRT_2, 0.0, 0.0, std::f64::consts::FRAC_1_SQRT_2];
    output.safety_flags = if i % 2 == 0 { TSK_SAFETY_SATURATED } else { TSK_SAFETY_STALE_TARGET };
    output.status = TSK_CTRL_WORKING;
    (input, output)
}

#[test]
fn push_control_allocates_nothing_and_the_log_holds_every_step() {
    let dir = scratch("push");
    let path = dir.join("out.lcmlog");
    let url = CString::new(format!("file://{}?mode=w", path.display())).unwrap();
    let prefix = CString::new("TSK_").unwrap();
    let mut publisher = ptr::null_mut();
    unsafe {
        assert_eq!(tsk_lcm_publisher_new(url.as_ptr(), prefix.as_ptr(), 4096, &mut publisher), tsk_status::TSK_OK);
        let steps: Vec<_> = (0..1000).map(step).collect();
        let mut ok = 0u64;
        // warm-up call outside the count (first use of thread-locals)
        assert_eq!(tsk_lcm_publisher_push_control(publisher, 0, &steps[0].0, &steps[0].1), tsk_status::TSK_OK);
        let n = allocations_during(|| {
            for (i, (inp, out)) in steps.iter().enumerate().skip(1) {
                ok += (tsk_lcm_publisher_push_control(publisher, 1_000_000 + i as i64, inp, out) == tsk_status::TSK_OK) as u64;
            }
        });
        assert_eq!(n, 0, "push_control allocated");
        assert_eq!(tsk_lcm_publisher_flush(publisher, 10_000), tsk_status::TSK_OK);
        let mut st = tsk_lcm_stats::default();
        assert_eq!(tsk_lcm_publisher_stats(publisher, &mut st), tsk_status::TSK_OK);
        assert_eq!(st.queued + st.dropped, 3000);
        assert_eq!(st.published, st.queued);
        assert_eq!(st.failed, 0);
        tsk_lcm_publisher_free(publisher);
        let events: Vec<_> = Log::open_read(path.to_str().unwrap()).unwrap().collect();
        assert_eq!(events.len() as u64, st.published);
        let states: Vec<RobotState> = events.iter().filter(|e| e.channel == "TSK_ROBOT_STATE").map(|e| RobotState::decode(&e.data).unwrap()).collect();
        let statuses: Vec<ControllerStatus> = events.iter().filter(|e| e.channel == "TSK_CONTROLLER_STATUS").map(|e| ControllerStatus::decode(&e.data).unwrap()).collect();
        let wrenches: Vec<Wrench> = events.iter().filter(|e| e.channel == "TSK_WRENCH").map(|e| Wrench::decode(&e.data).unwrap()).collect();
        assert_eq!(states.len() + statuses.len() + wrenches.len(), events.len());
        assert!(ok > 900, "only {ok} of 999 steps were queued whole with 4096 slots");
        let s = states.last().unwrap();
        let i = (s.utime - 1_000_000) as usize;
        let (inp, out) = step(i);
        assert_eq!(s.q, inp.q);
        assert_eq!(s.tau_j_d, out.tau);
        assert_eq!(s.o_f_ext_hat_k, inp.wrench_ext);
        assert_eq!(s.controller_mode, RobotState::MODE_HYBRID_FORCE_POSITION);
        // O_T_EE of a 90° turn about z, column-major: x axis → (0, 1, 0), y axis → (−1, 0, 0)
        let t = s.o_t_ee;
        let expect = [0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.3, 0.0, 0.5, 1.0];
        for k in 0..16 {
            assert!((t[k] - expect[k]).abs() < 1e-12, "O_T_EE[{k}] = {} (expected {})", t[k], expect[k]);
        }
        let want_bits = if i % 2 == 0 { RobotState::SAFETY_TORQUE_SATURATED } else { RobotState::SAFETY_WATCHDOG_EXPIRED };
        assert_eq!(s.safety_flags, want_bits);
        let last_status = statuses.last().unwrap();
        assert_eq!(last_status.cycles, 1000);
        assert_eq!(last_status.saturated_cycles, 500);
        assert_eq!(wrenches.last().unwrap().frame_id, "base");
        assert_eq!(wrenches.last().unwrap().raw, inp.wrench_ext);
        // per-channel order is kept
        assert!(states.windows(2).all(|w| w[0].utime < w[1].utime));
    }
}

#[test]
fn a_full_queue_drops_counts_and_does_not_allocate() {
    let dir = scratch("full");
    let url = CString::new(format!("file://{}?mode=w", dir.join("x.lcmlog").display())).unwrap();
    let prefix = CString::new("").unwrap();
    let mut publisher = ptr::null_mut();
    unsafe {
        assert_eq!(tsk_lcm_publisher_new(url.as_ptr(), prefix.as_ptr(), 2, &mut publisher), tsk_status::TSK_OK);
        let (inp, out) = step(1);
        let mut full = 0u64;
        let _ = tsk_lcm_publisher_push_control(publisher, 0, &inp, &out);
        let n = allocations_during(|| {
            for i in 0..20_000 {
                full += (tsk_lcm_publisher_push_control(publisher, i, &inp, &out) == tsk_status::TSK_ERR_LCM_QUEUE_FULL) as u64;
            }
        });
        assert_eq!(n, 0, "a dropping push allocated");
        assert!(full > 0, "three messages per step into two slots must overflow");
        assert_eq!(tsk_lcm_publisher_flush(publisher, 10_000), tsk_status::TSK_OK);
        let mut st = tsk_lcm_stats::default();
        assert_eq!(tsk_lcm_publisher_stats(publisher, &mut st), tsk_status::TSK_OK);
        assert_eq!(st.queued + st.dropped, 3 * 20_001);
        assert!(st.dropped >= full);
        assert_eq!(st.published, st.queued);
        tsk_lcm_publisher_free(publisher);
    }
}

/// tsk_lcm_publisher_push_controller: a real Panda controller steps at 1 kHz and every step is
/// pushed with its handle; nothing allocates, and each `controller_status_t` carries the
/// controller's own counters after that step (compute time in seconds, not NaN).
#[test]
fn push_controller_carries_the_controllers_timing_and_allocates_nothing() {
    let dir = scratch("ctrl");
    let path = dir.join("ctrl.lcmlog");
    let url = CString::new(format!("file://{}?mode=w", path.display())).unwrap();
    let prefix = CString::new("C_").unwrap();
    const READY: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    unsafe {
        let mut model: *mut tsk_model = ptr::null_mut();
        assert_eq!(tsk_model_new_panda(&mut model), tsk_status::TSK_OK);
        let mut ctrl: *mut tsk_controller = ptr::null_mut();
        assert_eq!(tsk_controller_new_panda(model, &mut ctrl), tsk_status::TSK_OK);
        let mut publisher = ptr::null_mut();
        assert_eq!(tsk_lcm_publisher_new(url.as_ptr(), prefix.as_ptr(), 4096, &mut publisher), tsk_status::TSK_OK);
        let mut input: tsk_control_input = std::mem::zeroed();
        let mut output: tsk_control_output = std::mem::zeroed();
        input.q = READY;
        input.target_position = [0.31, 0.0, 0.49];
        input.target_orientation = [0.0, 1.0, 0.0, 0.0];
        // before any step the controller measured nothing: NaN compute times go out
        assert_eq!(tsk_lcm_publisher_push_controller(publisher, 1, ctrl, &input, &output), tsk_status::TSK_OK);
        assert_eq!(tsk_lcm_publisher_push_controller(publisher, 1, ptr::null(), &input, &output), tsk_status::TSK_ERR_NULL_POINTER);
        let mut counters = vec![tsk_controller_counters::default(); 300];
        let mut bad = 0;
        let n = allocations_during(|| {
            for (k, c) in counters.iter_mut().enumerate() {
                input.time = k as f64 * 1e-3;
                input.target_time = input.time;
                input.q[0] = 0.01 * (0.01 * k as f64).sin();
                bad += (tsk_controller_step(ctrl, &input, &mut output) != tsk_status::TSK_OK) as usize;
                bad += (tsk_lcm_publisher_push_controller(publisher, 2 + k as i64, ctrl, &input, &output) != tsk_status::TSK_OK) as usize;
                bad += (tsk_controller_counters_get(ctrl, c) != tsk_status::TSK_OK) as usize;
            }
        });
        assert_eq!((n, bad), (0, 0), "push_controller allocated or failed");
        assert_eq!(tsk_lcm_publisher_flush(publisher, 10_000), tsk_status::TSK_OK);
        tsk_lcm_publisher_free(publisher);
        tsk_controller_free(ctrl);
        tsk_model_free(model);
        let statuses: Vec<ControllerStatus> = Log::open_read(path.to_str().unwrap())
            .unwrap()
            .filter(|e| e.channel == "C_CONTROLLER_STATUS")
            .map(|e| ControllerStatus::decode(&e.data).unwrap())
            .collect();
        assert_eq!(statuses.len(), 301);
        assert!(statuses[0].compute_time_last.is_nan() && statuses[0].cycles == 0);
        for (s, c) in statuses[1..].iter().zip(&counters) {
            assert_eq!(s.cycles as u64, c.steps);
            assert_eq!(s.compute_time_last, c.last_compute_ns as f64 * 1e-9);
            assert_eq!(s.compute_time_max, c.max_compute_ns as f64 * 1e-9);
            assert_eq!((s.late_cycles as u64, s.missed_cycles as u64), (c.late_cycles, c.missed_cycles));
            assert!(s.compute_time_last > 0.0 && s.compute_time_last <= s.compute_time_max && s.compute_time_max < 0.01);
        }
        assert_eq!(statuses.last().unwrap().cycles, 300);
    }
}
