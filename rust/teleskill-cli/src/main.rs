//! The `teleskill` command-line tool: scripting front-end over the core crates.
//!
//! With no arguments it runs the main job on the embedded default (the built-in Panda).

mod args;
mod control_cmd;
mod dynamics_cmd;
mod dmp_cmd;
mod filters_cmd;
mod policy_cmd;

use std::process::ExitCode;

const USAGE: &str = "teleskill — manipulator dynamics, control, skills and filters

usage:
  teleskill                         run the main job on the built-in simulated Panda
  teleskill dynamics (--urdf FILE --tip FRAME [--lock JOINT=VALUE]... | --builtin panda)
                     --cases CASES.json --out OUT.json
  teleskill dmp fit --demo DEMO.csv --out SKILL.json [--basis N]
  teleskill dmp rollout --skill SKILL.json [--start x,y,z,qw,qx,qy,qz] [--goal ...]
                        [--duration S] [--dt S] --out TRAJ.csv
  teleskill dmp sequence ...        chained primitives (see `teleskill dmp help`)
  teleskill metrics tlx FILE.csv    NASA-TLX / study summary
  teleskill metrics (homography | contour | mask | ultrasound | thickness) ...
  teleskill control serve [--config CFG.json]   lock-step controller over stdin/stdout
  teleskill control sim             min-jerk reach in the built-in simulator
  teleskill policy (check | infer | demo | run) --model M.onnx --spec S.json ...   learned policies
  teleskill bench (dynamics | control | dmp | filters)
";

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let result = match argv.first().map(String::as_str) {
        None => dynamics_cmd::main_job(),
        Some("dynamics") => dynamics_cmd::run(&argv[1..]),
        Some("dmp") => dmp_cmd::run(&argv[1..]),
        Some("control") => control_cmd::run(&argv[1..]),
        Some("policy") => policy_cmd::run(&argv[1..]),
        Some("metrics") => filters_cmd::run_metrics(&argv[1..]),
        Some("bench") => match argv.get(1).map(String::as_str) {
            Some("dynamics") => dynamics_cmd::bench(),
            Some("dmp") => dmp_cmd::bench(),
            Some("filters") => filters_cmd::bench(),
            Some("control") => control_cmd::bench(),
            _ => Err(format!("bench needs one of: dynamics, control, dmp, filters\n\n{USAGE}")),
        },
        Some("-h") | Some("--help") | Some("help") => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown command '{other}'\n\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("teleskill: {message}");
            ExitCode::FAILURE
        }
    }
}
