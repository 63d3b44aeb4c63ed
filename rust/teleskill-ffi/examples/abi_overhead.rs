//! C ABI overhead: the dynamics pipeline on the built-in Panda called directly in Rust and
//! through the exported `tsk_dynamics_pipeline`, and one controller step directly and through
//! `tsk_controller_step` (same process, interleaved rounds, medians). Prints one JSON object;
//! the ratios are recorded in BENCHMARKS.md.
//! Run: `cargo run --release -p teleskill-ffi --example abi_overhead`.
use std::hint::black_box;
use std::time::Instant;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.6, 0.7];
    let dq = [0.2, -0.3, 0.1, 0.4, -0.2, 0.5, -0.1];
    let model = teleskill_core::panda::panda();
    let mut data = teleskill_core::dynamics::DynamicsData7::new(&model).unwrap();
    let mut cm: *mut teleskill_ffi::tsk_model = std::ptr::null_mut();
    let mut cd: *mut teleskill_ffi::tsk_dynamics = std::ptr::null_mut();
    unsafe {
        assert_eq!(teleskill_ffi::tsk_model_new_panda(&mut cm), teleskill_ffi::tsk_status::TSK_OK);
        assert_eq!(teleskill_ffi::tsk_dynamics_new(cm, &mut cd), teleskill_ffi::tsk_status::TSK_OK);
    }
    let (rounds, batch) = (300, 1000);
    let (mut direct, mut abi) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        let t = Instant::now();
        for _ in 0..batch {
            teleskill_core::dynamics::pipeline(&model, &mut data, black_box(&q), black_box(&dq)).unwrap();
            black_box(&data.nullspace_t);
        }
        direct.push(t.elapsed().as_nanos() as f64 / batch as f64);
        let t = Instant::now();
        for _ in 0..batch {
            let s = unsafe { teleskill_ffi::tsk_dynamics_pipeline(cd, cm, black_box(q.as_ptr()), 7, black_box(dq.as_ptr()), 7) };
            assert_eq!(s, teleskill_ffi::tsk_status::TSK_OK);
        }
        abi.push(t.elapsed().as_nanos() as f64 / batch as f64);
    }
    let (d, a) = (median(&mut direct), median(&mut abi));

    // one impedance step at the ready pose with a 1 cm offset target, both ways
    use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, TaskController};
    let mut ctrl = TaskController::new(&model, ControllerConfig::panda(&model)).unwrap();
    let mut out = ControlOutput::default();
    let mut input = ControlInput::at_rest(&q, nalgebra::Vector3::new(0.31, 0.0, 0.49), nalgebra::UnitQuaternion::identity());
    input.dq = nalgebra::SVector::<f64, 7>::from_column_slice(&dq);
    let mut cc: *mut teleskill_ffi::tsk_controller = std::ptr::null_mut();
    let mut cin: teleskill_ffi::tsk_control_input = unsafe { std::mem::zeroed() };
    let mut cout: teleskill_ffi::tsk_control_output = unsafe { std::mem::zeroed() };
    cin.q = q;
    cin.dq = dq;
    cin.target_position = [0.31, 0.0, 0.49];
    cin.target_orientation = [1.0, 0.0, 0.0, 0.0];
    unsafe { assert_eq!(teleskill_ffi::tsk_controller_new_panda(cm, &mut cc), teleskill_ffi::tsk_status::TSK_OK) };
    let (mut cdirect, mut cabi) = (Vec::new(), Vec::new());
    let mut time = 0.0;
    for _ in 0..rounds {
        let t = Instant::now();
        for _ in 0..batch {
            time += 1e-3;
            input.time = time;
            input.target_time = time;
            black_box(ctrl.step(black_box(&input), &mut out));
        }
        cdirect.push(t.elapsed().as_nanos() as f64 / batch as f64);
        let t = Instant::now();
        for _ in 0..batch {
            time += 1e-3;
            cin.time = time;
            cin.target_time = time;
            let s = unsafe { teleskill_ffi::tsk_controller_step(cc, black_box(&cin), &mut cout) };
            assert_eq!(s, teleskill_ffi::tsk_status::TSK_OK);
        }
        cabi.push(t.elapsed().as_nanos() as f64 / batch as f64);
    }
    let (cd_, ca) = (median(&mut cdirect), median(&mut cabi));
    println!(
        "{{\"pipeline_direct_ns\":{d:.1},\"pipeline_c_abi_ns\":{a:.1},\"overhead_ratio\":{:.4},\"controller_step_direct_ns\":{cd_:.1},\"controller_step_c_abi_ns\":{ca:.1},\"controller_overhead_ratio\":{:.4}}}",
        a / d,
        ca / cd_
    );
    unsafe {
        teleskill_ffi::tsk_controller_free(cc);
        teleskill_ffi::tsk_dynamics_free(cd);
        teleskill_ffi::tsk_model_free(cm);
    }
}
