//! `teleskill console`: the operator's web console ([`teleskill_console`]).

use crate::args::Args;
use std::io::Write;
use teleskill_console::{Console, ConsoleConfig, Source};

const USAGE: &str = "usage:
  teleskill console [--lcm URL | --log FILE] [--listen ADDR:PORT] [--token T] [--prefix P]
                    [--camera FRAME.jpg|png]
  teleskill console load --url URL [--viewers N] [--seconds S]
                    N WebSocket viewers (default 50) on a running console for S seconds (default
                    10); prints each viewer's snapshot rate as JSON
A live web page of the LCM stream (channels <P>ROBOT_STATE, WRENCH, CONTROLLER_STATUS,
SKILL_STATUS, TELEOP_STATE, OPERATOR_STATUS; P defaults to TELESKILL_): force bar, tracking
error, modes and safety flags, skill, teleoperation, loop health, with operator controls
(stiffness, force-feedback scale, mode, recording, compliant stop) sent as
teleskill.operator_command_t on <P>OPERATOR_COMMAND for the controller side to validate.
--log replays an LCM log with a time slider instead (no controls). --listen defaults to
127.0.0.1:8080 (port 0: any free port); a non-loopback address needs a token, made at start
when --token is not given, and printed with the URL. --camera shows a frame file that an image
source (e.g. an OpenCV capture loop writing with cv::imwrite, then renaming) keeps replacing.";

const FLAGS: &[&str] = &["lcm", "log", "listen", "token", "prefix", "camera"];

pub fn run(argv: &[String]) -> Result<(), String> {
    if argv.first().map(String::as_str) == Some("help") {
        return Err(crate::args::help(USAGE));
    }
    if argv.first().map(String::as_str) == Some("load") {
        return load(&argv[1..]);
    }
    let a = Args::parse_with_help(argv, FLAGS, USAGE)?;
    let source = match (a.get("lcm"), a.get("log")) {
        (Some(_), Some(_)) => return Err("--lcm and --log: give one source".into()),
        (_, Some(path)) => Source::Replay { path: path.to_string() },
        (url, None) => Source::Live { url: url.map(str::to_string) },
    };
    let mut cfg = ConsoleConfig::new(source);
    if let Some(l) = a.get("listen") {
        cfg.listen = l.parse().map_err(|_| format!("--listen '{l}': an address and port, e.g. 127.0.0.1:8080 or 0.0.0.0:8080"))?;
    }
    cfg.token = a.get("token").map(str::to_string);
    cfg.camera = a.get("camera").map(str::to_string);
    if let Some(p) = a.get("prefix") {
        cfg.prefix = p.to_string();
    }
    let console = Console::start(cfg)?;
    let url = match console.token() {
        Some(t) => format!("http://{}/?token={t}", console.local_addr()),
        None => format!("http://{}/", console.local_addr()),
    };
    println!("console: serving {url}");
    let _ = std::io::stdout().flush();
    console.wait();
    Ok(())
}

fn load(argv: &[String]) -> Result<(), String> {
    let a = Args::parse_with_help(argv, &["url", "viewers", "seconds"], USAGE)?;
    let url = a.require("url")?;
    let viewers = crate::args::number(&a, "viewers", 50.0, 1.0, 1000.0)?;
    if viewers.fract() != 0.0 {
        return Err(format!("--viewers {viewers}: a whole number"));
    }
    let seconds = crate::args::number(&a, "seconds", 10.0, 0.5, 3600.0)?;
    let rates = teleskill_console::load_test(url, viewers as usize, seconds)?;
    let min = rates.iter().copied().fold(f64::INFINITY, f64::min);
    let mut sorted = rates.clone();
    sorted.sort_by(f64::total_cmp);
    println!("{}", serde_json::json!({"viewers": rates.len(), "seconds": seconds, "rate_min": min, "rate_median": sorted[sorted.len() / 2], "rates": rates}));
    Ok(())
}
