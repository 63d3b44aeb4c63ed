//! Per-stage cost of the dynamics pipeline on the built-in Panda (development aid; the
//! benchmark of record is `teleskill bench dynamics`). `profile_pipeline [STAGE] [N]` runs one
//! stage N times (for `valgrind --tool=callgrind`, which counts instructions regardless of load);
//! with no argument it times every stage.
use std::hint::black_box;
use std::time::Instant;
use teleskill::dynamics::{self, DynamicsData7};

fn main() {
    let model = teleskill::panda::panda();
    let mut data = DynamicsData7::new(&model).unwrap();
    let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.6, 0.7];
    let dq = [0.2, -0.3, 0.1, 0.4, -0.2, 0.5, -0.1];
    dynamics::pipeline(&model, &mut data, &q, &dq).unwrap();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let stages = ["forward_kinematics", "jacobian", "mass_matrix", "coriolis", "task_space", "pipeline"];
    let selected: Vec<&str> = match args.first() {
        Some(s) => vec![stages.iter().copied().find(|x| x == s).expect("unknown stage")],
        None => stages.to_vec(),
    };
    let n: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(200_000);
    for stage in selected {
        let t = Instant::now();
        for _ in 0..n {
            match stage {
                "forward_kinematics" => { dynamics::forward_kinematics(&model, &mut data, black_box(&q)).unwrap(); }
                "jacobian" => dynamics::jacobian(&model, &mut data, black_box(&q)).unwrap(),
                "mass_matrix" => dynamics::mass_matrix(&model, &mut data, black_box(&q)).unwrap(),
                "coriolis" => dynamics::coriolis(&model, &mut data, black_box(&q), black_box(&dq)).unwrap(),
                "task_space" => dynamics::task_space(black_box(&mut data)).unwrap(),
                _ => dynamics::pipeline(&model, &mut data, black_box(&q), black_box(&dq)).unwrap(),
            }
        }
        println!("{stage:>20}: {:8.1} ns", t.elapsed().as_nanos() as f64 / n as f64);
    }
}
