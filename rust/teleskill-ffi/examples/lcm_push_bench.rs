//! What publishing a controller step costs the control thread, side by side:
//! - teleskill: `tsk_lcm_publisher_push_control` (three messages encoded into preallocated slots,
//!   queued for the publisher thread);
//! - liblcm called directly from the control thread, the way a plain C loop does it: the same
//!   three messages encoded and handed to `lcm_publish` synchronously.
//! Both write through liblcm's file:// provider (no network needed; udpm costs more per publish).
//!
//! cargo run --release -p teleskill-ffi --example lcm_push_bench [-- STEPS]

use std::ffi::CString;
use std::time::Instant;
use teleskill_ffi::*;
use teleskill_lcm::{ControllerStatus, Lcm, RobotState, Wrench};

fn main() {
    let steps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(200_000);
    let dir = std::env::temp_dir().join(format!("tsk-lcm-push-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut input: tsk_control_input = unsafe { std::mem::zeroed() };
    let mut output: tsk_control_output = unsafe { std::mem::zeroed() };
    input.q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    output.orientation = [0.0, 1.0, 0.0, 0.0];
    output.position = [0.3, 0.0, 0.5];

    // teleskill: push from the control thread, publish on another; queue sized so nothing drops
    let url = CString::new(format!("file://{}?mode=w", dir.join("push.lcmlog").display())).unwrap();
    let prefix = CString::new("BENCH_").unwrap();
    let mut p = std::ptr::null_mut();
    let mut worst_push = 0u128;
    let mut samples: Vec<u64> = Vec::with_capacity(steps);
    let push_ns = unsafe {
        assert_eq!(tsk_lcm_publisher_new(url.as_ptr(), prefix.as_ptr(), 1 << 16, &mut p), tsk_status::TSK_OK);
        let mut total = 0u128;
        let mut done = 0usize;
        while done < steps {
            let batch = (steps - done).min(20_000);
            for i in 0..batch {
                input.q[0] = i as f64 * 1e-6;
                let t = Instant::now();
                let s = tsk_lcm_publisher_push_control(p, i as i64, &input, &output);
                let dt = t.elapsed().as_nanos();
                assert_eq!(s, tsk_status::TSK_OK);
                total += dt;
                samples.push(dt as u64);
                worst_push = worst_push.max(dt);
            }
            done += batch;
            assert_eq!(tsk_lcm_publisher_flush(p, 60_000), tsk_status::TSK_OK);
        }
        let mut st = tsk_lcm_stats::default();
        tsk_lcm_publisher_stats(p, &mut st);
        assert_eq!(st.dropped, 0);
        tsk_lcm_publisher_free(p);
        total as f64 / steps as f64
    };

    // liblcm directly: encode + lcm_publish of the same three messages on the control thread
    let lcm = Lcm::new(Some(&format!("file://{}?mode=w", dir.join("direct.lcmlog").display()))).unwrap();
    let ch = [CString::new("BENCH_ROBOT_STATE").unwrap(), CString::new("BENCH_CONTROLLER_STATUS").unwrap(), CString::new("BENCH_WRENCH").unwrap()];
    let mut state = RobotState::default();
    let status = ControllerStatus::default();
    let wrench = Wrench { frame_id: "base".into(), ..Default::default() };
    let mut buf = vec![0u8; 1024];
    let mut worst_direct = 0u128;
    let mut dsamples: Vec<u64> = Vec::with_capacity(steps);
    let t_all = Instant::now();
    for i in 0..steps {
        state.utime = i as i64;
        state.q[0] = i as f64 * 1e-6;
        let t = Instant::now();
        lcm.publish_message(&ch[0], &state, &mut buf).unwrap();
        lcm.publish_message(&ch[1], &status, &mut buf).unwrap();
        lcm.publish_message(&ch[2], &wrench, &mut buf).unwrap();
        let dt = t.elapsed().as_nanos();
        dsamples.push(dt as u64);
        worst_direct = worst_direct.max(dt);
    }
    let direct_ns = t_all.elapsed().as_nanos() as f64 / steps as f64;
    drop(lcm);
    let _ = std::fs::remove_dir_all(&dir);
    let pct = |v: &mut Vec<u64>, q: f64| {
        v.sort_unstable();
        v[((v.len() - 1) as f64 * q) as usize]
    };
    let (m1, p1) = (pct(&mut samples, 0.5), pct(&mut samples, 0.99));
    let (m2, p2) = (pct(&mut dsamples, 0.5), pct(&mut dsamples, 0.99));
    println!("steps: {steps} (3 messages each), file:// provider; per step: mean, median, p99, worst [ns]");
    println!("teleskill push_control (control thread): {push_ns:8.0} {m1:8} {p1:8} {worst_push:10}");
    println!("liblcm lcm_publish x3 (control thread):  {direct_ns:8.0} {m2:8} {p2:8} {worst_direct:10}");
    println!("ratio teleskill/liblcm-direct: mean {:.3}, median {:.3}", push_ns / direct_ns, m1 as f64 / m2 as f64);
}
