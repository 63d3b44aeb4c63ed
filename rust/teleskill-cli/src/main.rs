//! The `teleskill` command-line tool: scripting front-end over the core crates.
//!
//! With no arguments it runs the main job on the embedded default (the built-in Panda).

mod args;
mod cjson;
mod control_cmd;
mod demo;
mod dynamics_cmd;
mod dmp_cmd;
mod filters_cmd;
mod lcm_cmd;
mod teleop_cmd;
mod policy_cmd;
mod robot_cmd;
mod console_cmd;

use std::process::ExitCode;

const USAGE: &str = "teleskill — manipulator dynamics, control, skills and filters

usage:
  teleskill                         run the main job (`teleskill demo layup`) on the built-in simulated Panda
  teleskill demo layup [--out DIR]  composite layup demo: teleoperated stroke -> DMP -> coverage -> compliant execution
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
  teleskill teleop [--script press|reach] [--round-trip S] [--record OUT.csv] ...
                                    bilateral loop: simulated Touch → built-in Panda (`teleop --help`)
  teleskill policy (check | infer | demo | run) --model M.onnx --spec S.json ...   learned policies
  teleskill robot sim [--duration S] [--lcm-url URL]   the robot loop core on the simulated Panda,
                                    in real time over LCM (takes the console's commands)
  teleskill console [--lcm URL | --log FILE] [--listen ADDR] [--token T]
                                    the operator's web console (`teleskill console --help`)
  teleskill bench (dynamics | control | dmp | filters)
  teleskill lcm (doctor | log-to-csv | spy | types)   LCM tools (see `teleskill lcm help`)
  teleskill --version               print the version

Every command and subcommand answers --help (or -h) with its options.
";

/// `teleskill bench …`: no options besides the suite name.
fn bench(argv: &[String]) -> Result<(), String> {
    const BENCH_USAGE: &str = "usage: teleskill bench (dynamics | control | dmp | filters)

Prints median nanoseconds per call of the suite's 1 kHz calls as one JSON line.";
    if argv.iter().any(|a| args::is_help_flag(a)) || argv.first().map(String::as_str) == Some("help") {
        return Err(args::help(BENCH_USAGE));
    }
    if let Some(extra) = argv.get(1) {
        return Err(format!("bench {}: unexpected argument '{extra}' (bench takes no options)", argv[0]));
    }
    match argv.first().map(String::as_str) {
        Some("dynamics") => dynamics_cmd::bench(),
        Some("dmp") => dmp_cmd::bench(),
        Some("filters") => filters_cmd::bench(),
        Some("control") => control_cmd::bench(),
        _ => Err(format!("bench needs one of: dynamics, control, dmp, filters\n\n{BENCH_USAGE}")),
    }
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    // the command words before the first option name the command in generic help texts
    let words: Vec<&str> = argv.iter().map(String::as_str).take_while(|a| !a.starts_with('-')).collect();
    args::set_command_path(format!("teleskill {}", words.join(" ")).trim_end().to_string());
    let result = match argv.first().map(String::as_str) {
        None => demo::main_job(),
        Some("demo") => demo::run(&argv[1..]),
        Some("dynamics") => dynamics_cmd::run(&argv[1..]),
        Some("dmp") => dmp_cmd::run(&argv[1..]),
        Some("control") => control_cmd::run(&argv[1..]),
        Some("lcm") => lcm_cmd::run(&argv[1..]),
        Some("teleop") => teleop_cmd::run(&argv[1..]),
        Some("policy") => policy_cmd::run(&argv[1..]),
        Some("robot") => robot_cmd::run(&argv[1..]),
        Some("console") => console_cmd::run(&argv[1..]),
        Some("metrics") => filters_cmd::run_metrics(&argv[1..]),
        Some("bench") => bench(&argv[1..]),
        Some("-h") | Some("--help") | Some("help") => {
            print!("{USAGE}");
            Ok(())
        }
        Some("-V") | Some("--version") => {
            println!("teleskill {}", env!("CARGO_PKG_VERSION"));
            Ok(())
        }
        Some(other) => Err(format!("unknown command '{other}'\n\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => match message.strip_prefix(args::HELP_MARKER) {
            Some(help) => {
                println!("{}", help.trim_end());
                ExitCode::SUCCESS
            }
            None => {
                eprintln!("teleskill: {message}");
                ExitCode::FAILURE
            }
        },
    }
}
