//! 02_impedance (Rust): the built-in Panda in the built-in simulator, Cartesian impedance
//! tracking a 10 cm minimum-jerk move along x over 2 s — the same scenario as
//! cpp/examples/02_impedance.{c,cpp} and python/examples/02_impedance.py.
//! Run: `cargo run --release -p teleskill-control --example 02_impedance`.
use nalgebra::Vector3;
use teleskill::panda::{panda, Q_READY};
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, SimConfig, Simulator, Status, TaskController, Vector7};

fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

fn main() {
    let model = panda();
    let mut ctrl = TaskController::new(&model, ControllerConfig::panda(&model)).expect("default config is valid");
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).expect("7-DoF model");
    let (r, p) = sim.tip();
    let start = *p;
    let orientation = nalgebra::UnitQuaternion::from_matrix(r);
    let mut input = ControlInput::at_rest(&Q_READY, start, orientation);
    let mut out = ControlOutput::default();
    let mut worst: f64 = 0.0;
    for k in 0..3000 {
        input.time = sim.time;
        input.q = sim.q;
        input.dq = sim.dq;
        input.wrench_ext = sim.measured_wrench();
        input.target_position = start + Vector3::new(0.10 * min_jerk(sim.time / 2.0), 0.0, 0.0);
        input.target_time = sim.time;
        let status = ctrl.step(&input, &mut out);
        assert_eq!(status, Status::Working);
        if k > 2500 {
            worst = worst.max(out.pose_error[0].abs());
        }
        let tau: Vector7 = out.tau;
        sim.step(&tau).expect("finite state");
    }
    println!("moved {:.4} m along x; settled |error| {worst:.2e} m", out.position.x - start.x);
    assert!(worst < 2e-3);
}
