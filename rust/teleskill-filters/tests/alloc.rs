//! Zero heap allocations per filter step: a counting global allocator records allocations made
//! by this thread while every per-sample path runs for many steps, including rejected samples.

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3, Vector6};
use teleskill_testkit::allocations;
use teleskill_filters::emg::{EmgConfig, EmgProcessor};
use teleskill_filters::kalman::{ft_constant_rate_model, Gate, KalmanFilter, KalmanState, CHI2_999};
use teleskill_filters::lowpass::{BiquadFilter, BiquadInit, FrankaLowPass, MovingAverage};
use teleskill_filters::perception::TableMapping;
use teleskill_filters::smoothing::{CriticallyDampedConfig, CriticallyDampedFilter, JerkLimitedConfig, JerkLimitedFilter};
use teleskill_filters::wrench::{default_ft_kalman, FrankaWrenchFilter, ToolPayload, WrenchInput, WrenchPipeline, WrenchPipelineConfig};

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

const STEPS: usize = 5000;

/// Every k-th sample is NaN, every m-th an outlier, so rejection paths run too.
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
    // Construction may allocate.
    let mut lp = FrankaLowPass::<6>::new(0.001, 100.0).unwrap();
    let mut bw = BiquadFilter::<6>::butterworth(0.001, 30.0, BiquadInit::FirstSample).unwrap();
    let mut ma = MovingAverage::<6>::new(25).unwrap();
    let mut kf6 = default_ft_kalman(0.001, &[1e-2; 6], &[0.01; 6], Gate::Mahalanobis(CHI2_999[5])).unwrap();
    let model12 = ft_constant_rate_model(0.001, &[1.0; 6], &[0.01; 6]).unwrap();
    let mut kf12 = KalmanFilter::new(model12, KalmanState { x: SVector::zeros(), p: SMatrix::identity() }, Gate::Mahalanobis(CHI2_999[5])).unwrap();
    let mut pipe = WrenchPipeline::new(
        WrenchPipelineConfig::new(ToolPayload { mass: 0.7, com_in_flange: Vector3::new(0.0, 0.0, 0.05) }),
        default_ft_kalman(0.001, &[1e-2; 6], &[0.01; 6], Gate::Off).unwrap(),
    )
    .unwrap();
    let mut franka = FrankaWrenchFilter::new(default_ft_kalman(0.001, &[1e-2; 6], &[0.01; 6], Gate::Off).unwrap()).unwrap();
    let mut smooth = CriticallyDampedFilter::<7>::new(
        CriticallyDampedConfig { dt: 0.001, natural_frequency: 30.0, max_velocity: 1.0, max_acceleration: 10.0 },
        SVector::zeros(),
    )
    .unwrap();
    let mut jerk = JerkLimitedFilter::<7>::new(
        JerkLimitedConfig { dt: 0.001, natural_frequency: 10.0, max_velocity: 1.0, max_acceleration: 5.0, max_jerk: 100.0 },
        SVector::zeros(),
    )
    .unwrap();
    let mut emg = EmgProcessor::new(EmgConfig {
        sample_time: 0.005,
        envelope_cutoff_hz: 4.0,
        rest: [1.0; 8],
        mvc: [40.0; 8],
        agonist: [true, true, true, true, false, false, false, false],
        antagonist: [false, false, false, false, true, true, true, true],
        cocontraction_low: 0.1,
        cocontraction_high: 0.6,
        min_scale: 0.2,
        max_scale: 1.0,
    })
    .unwrap();
    let table = TableMapping::thesis(&[[102.0, 95.0], [88.0, 610.0], [640.0, 580.0], [600.0, 120.0]]).unwrap();
    let rotation: Matrix3<f64> = *Rotation3::from_euler_angles(0.3, -0.2, 0.5).matrix();

    let before = allocations();
    let mut checksum = 0.0;
    for k in 0..STEPS {
        let s = sample(k);
        let w6 = [s; 6];
        lp.step(&w6);
        bw.step(&w6);
        ma.step(&w6);
        let z = Vector6::repeat(s);
        kf6.step(&z);
        kf12.step(&z);
        pipe.step(&WrenchInput { raw_in_sensor: z, o_r_ee: rotation });
        franka.step(&z, &rotation);
        smooth.step(&SVector::repeat(s));
        jerk.step(&SVector::repeat(s));
        emg.step(&[s * 30.0; 8]);
        if let Some(p) = table.table([300.0 + s, 200.0]) {
            checksum += p[0];
        }
        checksum += lp.output()[0] + bw.output()[0] + ma.output()[0] + kf6.state().x[0] + kf12.state().x[0];
        checksum += pipe.output().in_base[2] + franka.output().in_ee[0] + smooth.position()[0] + jerk.position()[0] + emg.output().stiffness_scale;
    }
    let during = allocations() - before;
    std::hint::black_box(checksum);
    assert_eq!(during, 0, "{during} allocations in {STEPS} steps");
    // The rejection paths really ran.
    assert!(kf6.counters().rejected_non_finite > 0 && kf6.counters().rejected_outlier > 0);
    // The counter itself works.
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > before);
    drop(v);
}
