//! A teleoperated demonstration, end to end: a scripted operator hand (a 3 s curved reach with
//! an 8 Hz, 0.3 mm tremor) drives the simulated stylus through a 50 ms, jittered, lossy
//! bilateral loop; a button press starts and stops the recorder; the CSV goes through the
//! demonstration parser and learner that `teleskill dmp fit` runs; the learned skill is played
//! back on the simulated Panda with the default impedance controller. The executed path must
//! stay within 1 mm of the recorded follower path smoothed by a centred 125 ms mean (one
//! tremor period: the learner, not the operator, removes the tremor).

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, SimConfig, Simulator, TaskController, Vector7};
use teleskill_skills::cartesian::{CartesianDmp, CartesianInput, DmpConfig, Pose};
use teleskill_skills::demo::Demo;
use teleskill_skills::learn::{fit_cartesian, LearnConfig};
use teleskill_teleop::recorder::{RecordRow, Recorder};
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};

fn minjerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5), 30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4))
}

#[test]
fn recorded_teleoperation_is_learned_and_played_back_within_a_millimetre() {
    // --- record
    let cfg = RigConfig { round_trip: 0.05, jitter: 0.2, loss: 0.05, wall_depth: 0.5, ..RigConfig::default() };
    let mut rig = BilateralRig::new(cfg).unwrap();
    let mut rec = Recorder::new(10_000).unwrap();
    let mut s = RigSample::default();
    let w = 2.0 * std::f64::consts::PI * 8.0;
    for k in 0..4500 {
        let t = k as f64 * 1e-3;
        let (m, dm) = minjerk((t - 0.5) / 3.0);
        let dm = dm / 3.0;
        let tremor = if (0.5..3.5).contains(&t) { 3e-4 } else { 0.0 };
        let arc = (std::f64::consts::PI * m).sin();
        let darc = std::f64::consts::PI * (std::f64::consts::PI * m).cos() * dm;
        let hand = Vector3::new(0.06 * m + tremor * (w * t).sin(), 0.03 * arc + tremor * (w * t + 1.0).sin(), -0.03 * m + tremor * (w * t + 2.0).sin());
        let hv = Vector3::new(0.06 * dm + tremor * w * (w * t).cos(), 0.03 * darc + tremor * w * (w * t + 1.0).cos(), -0.03 * dm + tremor * w * (w * t + 2.0).cos());
        rig.step(&hand, &hv, true, &mut s);
        // the operator presses the record button at 0.3 s and again at 4.2 s (with bounce)
        let pressed = (0.3..0.305).contains(&t) || (0.31..0.32).contains(&t) || (4.2..4.25).contains(&t);
        rec.button(pressed, t);
        rec.push(&RecordRow::from_rig(&s));
    }
    assert!(!rec.is_recording());
    let n = rec.rows().len();
    assert!((3899..=3901).contains(&n), "{n} rows");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("teleop");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("demo.csv");
    rec.write_csv(std::fs::File::create(&path).unwrap()).unwrap();

    // --- what `teleskill dmp fit --demo demo.csv` does
    let demo = Demo::parse_csv(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(demo.len(), n);
    let model = fit_cartesian(&demo, &LearnConfig::default()).unwrap();

    // --- playback on the simulator
    let panda = teleskill::panda::panda();
    let q0 = teleskill::panda::Q_READY;
    let mut sim = Simulator::new(&panda, SimConfig::default(), &q0).unwrap();
    let mut ctrl = TaskController::new(&panda, ControllerConfig::panda(&panda)).unwrap();
    let dcfg = DmpConfig { dt: 1e-3, duration: Some(model.demo_duration), ..DmpConfig::default() };
    let mut dmp = CartesianDmp::new(&model, &dcfg).unwrap();
    let (start, goal): (Pose, Pose) = (model.demo_start, model.demo_goal);
    dmp.reset(&model, &start, &Vector3::zeros(), &Vector3::zeros(), &goal).unwrap();
    let input_dmp = CartesianInput::fixed(&goal);
    let mut o = dmp.output();
    let (r0, p0) = sim.tip();
    let mut input = ControlInput::at_rest(&q0, *p0, UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r0)));
    let mut out = ControlOutput::default();
    let mut executed = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * 1e-3;
        if k > 0 {
            dmp.step(&model, &input_dmp, &mut o);
        }
        input.time = t;
        input.target_time = t;
        input.target_position = o.position;
        input.target_orientation = UnitQuaternion::from_quaternion(o.orientation);
        input.target_velocity = Vector6::new(o.velocity.x, o.velocity.y, o.velocity.z, o.angular_velocity.x, o.angular_velocity.y, o.angular_velocity.z);
        input.target_acceleration = Vector6::new(o.acceleration.x, o.acceleration.y, o.acceleration.z, 0.0, 0.0, 0.0);
        input.q = Vector7::from_column_slice(sim.q.as_slice());
        input.dq = Vector7::from_column_slice(sim.dq.as_slice());
        ctrl.step(&input, &mut out);
        executed.push(*sim.tip().1);
        sim.step(&out.tau).unwrap();
    }

    // --- compare with the recorded path, smoothed by a centred 125 ms mean (an independent smoother)
    let recorded: Vec<Vector3<f64>> = rec.rows().iter().map(|r| r.follower_position).collect();
    let half = 62usize;
    let mut worst = 0.0f64;
    let mut raw_worst = 0.0f64;
    for k in 0..n {
        let (a, b) = (k.saturating_sub(half), (k + half).min(n - 1));
        let mean = recorded[a..=b].iter().fold(Vector3::zeros(), |s, p| s + p) / (b - a + 1) as f64;
        worst = worst.max((executed[k] - mean).norm());
        raw_worst = raw_worst.max((executed[k] - recorded[k]).norm());
    }
    let travel = (recorded[n - 1] - recorded[0]).norm();
    println!("demo {n} rows, travel {:.1} mm; playback vs smoothed record: max {:.3} mm (vs raw record {:.3} mm)", travel * 1e3, worst * 1e3, raw_worst * 1e3);
    assert!(travel > 0.05, "the demonstration moved: {travel}");
    assert!(worst < 1e-3, "{worst}");
}

#[test]
fn the_lcm_log_holds_the_same_demonstration_as_the_csv() {
    // a short free-space move, recorded; the LCM log read back through liblcm's eventlog and
    // the converter of `teleskill lcm log-to-csv` gives the CSV's `dmp fit` columns
    let cfg = RigConfig { wall_depth: 0.5, ..RigConfig::default() };
    let mut rig = BilateralRig::new(cfg).unwrap();
    let mut rec = Recorder::new(2000).unwrap();
    rec.start();
    let mut s = RigSample::default();
    for k in 0..1500 {
        let (m, dm) = minjerk(k as f64 * 1e-3 / 1.2);
        rig.step(&Vector3::new(0.02 * m, -0.01 * m, 0.0), &Vector3::new(0.02 * dm / 1.2, -0.01 * dm / 1.2, 0.0), true, &mut s);
        rec.push(&RecordRow::from_rig(&s));
    }
    rec.stop();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("teleop");
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("demo.lcmlog");
    let opts = teleskill_teleop::recorder::LcmLogOptions { channel: "TELEOP_DEMO", leader_channel: Some("TELEOP_LEADER"), demo_id: 4, start_utime: 1_700_000_000_000_000 };
    assert_eq!(rec.write_lcm_log(log.to_str().unwrap(), &opts).unwrap(), 3000);
    let events: Vec<_> = teleskill_lcm::Log::open_read(log.to_str().unwrap()).unwrap().collect();
    assert_eq!(events.len(), 3000);
    assert_eq!(events[2].timestamp - events[0].timestamp, 1000, "one row per millisecond");
    let from_log = teleskill_lcm::convert::demo_csv(events.clone(), "TELEOP_DEMO", Default::default()).unwrap();
    let mut csv = Vec::new();
    rec.write_csv(&mut csv).unwrap();
    let csv = String::from_utf8(csv).unwrap();
    let parse = |text: &str| -> Vec<Vec<f64>> { text.lines().skip(1).map(|l| l.split(',').take(8).map(|v| v.parse().unwrap()).collect()).collect() };
    let (a, b) = (parse(&from_log), parse(&csv));
    assert_eq!(a.len(), 1500);
    for (x, y) in a.iter().zip(&b) {
        for i in 0..8 {
            assert!((x[i] - y[i]).abs() < 1e-8, "{x:?} vs {y:?}");
        }
    }
    // the leader channel carries teleop_state_t with the device force
    use teleskill_lcm::LcmMessage;
    let st = teleskill_lcm::TeleopState::decode(&events[1].data).unwrap();
    assert_eq!(events[1].channel, "TELEOP_LEADER");
    assert!((st.leader_position[0] - rec.rows()[0].leader_position.x).abs() < 1e-15);
    assert!(rec.write_lcm_log("/nonexistent-dir/x.lcmlog", &opts).is_err());
}
