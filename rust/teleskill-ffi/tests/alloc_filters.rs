//! Zero heap allocations per call of the filter steps over the C ABI (and of the metric calls
//! documented as allocation-free), including their rejection paths: NaN samples, gated
//! outliers, wrong lengths and poses that are not transforms. Counted per thread by the
//! testkit's allocator; the handles are made (and may allocate) before counting starts.

use std::ptr;
use teleskill_ffi::*;
use teleskill_testkit::allocations;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

const STEPS: usize = 3000;

/// Column-major O_T_EE of a rotation about x by `a` with translation (0.3, 0, 0.5).
fn pose_about_x(a: f64) -> [f64; 16] {
    let (c, s) = (a.cos(), a.sin());
    [1.0, 0.0, 0.0, 0.0, 0.0, c, s, 0.0, 0.0, -s, c, 0.0, 0.3, 0.0, 0.5, 1.0]
}

/// Every 97th sample NaN, every 89th a large outlier, otherwise a slow sine.
fn sample(k: usize) -> f64 {
    if k % 97 == 0 {
        f64::NAN
    } else if k % 89 == 0 {
        1e3
    } else {
        (k as f64 * 0.01).sin()
    }
}

#[test]
fn filter_steps_do_not_allocate() {
    unsafe {
        let mut bq: *mut tsk_biquad = ptr::null_mut();
        assert_eq!(tsk_biquad_new_butterworth(1e-3, 30.0, TSK_BIQUAD_INIT_FIRST_SAMPLE, 6, &mut bq), tsk_status::TSK_OK);
        let mut ma: *mut tsk_moving_average = ptr::null_mut();
        assert_eq!(tsk_moving_average_new(25, 7, &mut ma), tsk_status::TSK_OK);
        let cd_cfg = tsk_critically_damped_config { sample_time: 1e-3, natural_frequency: 30.0, max_velocity: 1.0, max_acceleration: 10.0 };
        let mut cd: *mut tsk_critically_damped = ptr::null_mut();
        assert_eq!(tsk_critically_damped_new(&cd_cfg, [0.0; 3].as_ptr(), 3, &mut cd), tsk_status::TSK_OK);
        let jl_cfg = tsk_jerk_limited_config { sample_time: 1e-3, natural_frequency: 10.0, max_velocity: 1.0, max_acceleration: 5.0, max_jerk: 100.0 };
        let mut jl: *mut tsk_jerk_limited = ptr::null_mut();
        assert_eq!(tsk_jerk_limited_new(&jl_cfg, [0.0; 7].as_ptr(), 7, &mut jl), tsk_status::TSK_OK);

        let mut kcfg: tsk_ft_kalman_config = std::mem::zeroed();
        assert_eq!(tsk_ft_kalman_config_default(&mut kcfg), tsk_status::TSK_OK);
        kcfg.gate = TSK_FT_GATE_CHI2_999;
        let mut ft6: *mut tsk_ft_filter = ptr::null_mut();
        assert_eq!(tsk_ft_filter_new_with_config(&kcfg, &mut ft6), tsk_status::TSK_OK);
        kcfg.model = TSK_FT_MODEL_CONSTANT_RATE;
        kcfg.process_noise = [50.0; 6];
        let mut ft12: *mut tsk_ft_filter = ptr::null_mut();
        assert_eq!(tsk_ft_filter_new_with_config(&kcfg, &mut ft12), tsk_status::TSK_OK);

        let mut wcfg: tsk_wrench_config = std::mem::zeroed();
        assert_eq!(tsk_wrench_config_default(&mut wcfg), tsk_status::TSK_OK);
        wcfg.tool_mass = 0.7;
        wcfg.tool_com_in_flange = [0.0, 0.0, 0.05];
        let mut pipe6: *mut tsk_wrench_pipeline = ptr::null_mut();
        assert_eq!(tsk_wrench_pipeline_new(&wcfg, &mut pipe6), tsk_status::TSK_OK);
        wcfg.kalman = kcfg;
        let mut pipe12: *mut tsk_wrench_pipeline = ptr::null_mut();
        assert_eq!(tsk_wrench_pipeline_new(&wcfg, &mut pipe12), tsk_status::TSK_OK);
        let mut franka: *mut tsk_franka_wrench_filter = ptr::null_mut();
        assert_eq!(tsk_franka_wrench_filter_new(&wcfg.kalman, &mut franka), tsk_status::TSK_OK);

        let markers = [102.0, 95.0, 88.0, 610.0, 640.0, 580.0, 600.0, 120.0];
        let mut table: tsk_table_mapping = std::mem::zeroed();
        assert_eq!(tsk_table_mapping_new(markers.as_ptr(), TSK_THESIS_RECTIFIED_PX, TSK_THESIS_TABLE_SQUARE_M, &mut table), tsk_status::TSK_OK);
        let square = [0.0, 0.0, 2.0, 0.0, 2.0, 1.0, 0.0, 1.0];
        let mask = [0u8, 1, 1, 0, 0, 1, 1, 0];

        let mut wout: tsk_wrench_output = std::mem::zeroed();
        let mut diag: tsk_kalman_diagnostics = std::mem::zeroed();
        let mut region: tsk_region_properties = std::mem::zeroed();
        let (mut y6, mut y7, mut p3, mut v3, mut p7, mut v7, mut a7) = ([0.0; 6], [0.0; 7], [0.0; 3], [0.0; 3], [0.0; 7], [0.0; 7], [0.0; 7]);
        let mut est = [0.0; 6];
        let mut cov = [0.0; 36];
        let mut sample_status = 0;
        let mut xy = [0.0; 4];
        let mut value = 0.0;
        let mut checksum = 0.0;
        let bad_pose = [2.0; 16];

        let before = allocations();
        for k in 0..STEPS {
            let s = sample(k);
            let pose = pose_about_x(if k % 101 == 0 { f64::NAN } else { 0.5 + 1e-4 * k as f64 });
            tsk_biquad_step(bq, [s; 6].as_ptr(), y6.as_mut_ptr(), 6);
            tsk_biquad_step(bq, [s; 6].as_ptr(), y6.as_mut_ptr(), 5); // size mismatch path
            tsk_moving_average_step(ma, [s; 7].as_ptr(), y7.as_mut_ptr(), 7);
            tsk_critically_damped_step(cd, [s; 3].as_ptr(), p3.as_mut_ptr(), v3.as_mut_ptr(), 3);
            tsk_jerk_limited_step(jl, [s; 7].as_ptr(), p7.as_mut_ptr(), v7.as_mut_ptr(), a7.as_mut_ptr(), 7);
            for ft in [ft6, ft12] {
                tsk_ft_filter_step(ft, [s; 6].as_ptr(), est.as_mut_ptr(), &mut sample_status);
                tsk_ft_filter_diagnostics(ft, &mut diag);
                tsk_ft_filter_covariance(ft, cov.as_mut_ptr());
                checksum += est[0] + cov[0] + diag.updated as f64;
            }
            tsk_ft_filter_rate(ft12, est.as_mut_ptr());
            let input = tsk_wrench_input { raw_in_sensor: [s; 6], o_t_ee: pose };
            for p in [pipe6, pipe12] {
                tsk_wrench_pipeline_step(p, &input, &mut wout);
                tsk_wrench_pipeline_diagnostics(p, &mut diag);
                checksum += wout.in_base[2] + wout.cov_base[0];
            }
            let bad = tsk_wrench_input { raw_in_sensor: [s; 6], o_t_ee: bad_pose };
            assert_eq!(tsk_wrench_pipeline_step(pipe6, &bad, &mut wout), tsk_status::TSK_ERR_NOT_A_TRANSFORM);
            tsk_franka_wrench_filter_step(franka, [s; 6].as_ptr(), pose.as_ptr(), &mut wout);
            tsk_franka_wrench_filter_diagnostics(franka, &mut diag);
            tsk_table_mapping_apply(&table, [300.0 + s, 200.0, 100.0, 400.0].as_ptr(), 2, xy.as_mut_ptr());
            tsk_contour_properties(square.as_ptr(), 4, &mut region);
            tsk_mask_properties(mask.as_ptr(), 4, 2, &mut region);
            tsk_tlx_raw([10.0, 5.0, 7.0, 3.0, 12.0, 1.0].as_ptr(), TSK_THESIS_TLX_SCALE_MAX, &mut value);
            checksum += y6[0] + y7[0] + p3[0] + v3[0] + p7[0] + v7[0] + a7[0] + xy[0] + region.area + value + wout.in_ee[0];
        }
        let during = allocations() - before;
        std::hint::black_box(checksum);
        assert_eq!(during, 0, "{during} allocations in {STEPS} filter steps over the C ABI");
        // The rejection paths really ran.
        tsk_ft_filter_diagnostics(ft6, &mut diag);
        assert!(diag.rejected_non_finite > 0 && diag.rejected_outlier > 0, "{diag:?}");
        tsk_wrench_pipeline_diagnostics(pipe6, &mut diag);
        assert!(diag.rejected_non_finite > 0, "{diag:?}");

        tsk_biquad_free(bq);
        tsk_moving_average_free(ma);
        tsk_critically_damped_free(cd);
        tsk_jerk_limited_free(jl);
        tsk_ft_filter_free(ft6);
        tsk_ft_filter_free(ft12);
        tsk_wrench_pipeline_free(pipe6);
        tsk_wrench_pipeline_free(pipe12);
        tsk_franka_wrench_filter_free(franka);
    }
    // The counter itself works.
    let before = allocations();
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > before);
    drop(v);
}
