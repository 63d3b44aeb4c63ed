//! 01_dynamics (Rust): the built-in Panda's gravity torque, task-space inertia and flange
//! position at the ready pose — the same scenario as cpp/examples/01_dynamics.{c,cpp} and
//! python/examples/01_dynamics.py. Run: `cargo run --release -p teleskill --example 01_dynamics`.
use teleskill::dynamics::{pipeline, DynamicsData7};
use teleskill::panda::{panda, Q_READY};

fn main() -> Result<(), teleskill::Error> {
    let model = panda();
    let mut data = DynamicsData7::new(&model)?;
    pipeline(&model, &mut data, &Q_READY, &[0.0; 7])?;
    let p = data.o_t_tip.p;
    println!("teleskill {}", env!("CARGO_PKG_VERSION"));
    println!("flange position: {:.4} {:.4} {:.4}", p.x, p.y, p.z);
    let g: Vec<String> = data.gravity_torque.iter().map(|v| format!("{v:.4}")).collect();
    println!("g(q): {}", g.join(" "));
    let d: Vec<String> = data.task_inertia.diagonal().iter().map(|v| format!("{v:.4}")).collect();
    println!("Lambda diagonal: {}", d.join(" "));
    Ok(())
}
