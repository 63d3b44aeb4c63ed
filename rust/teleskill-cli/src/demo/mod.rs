//! `teleskill demo …`: the thesis' teleoperation → skill → compliant execution workflow, run on
//! the built-in simulated Panda (no hardware), with a summary table, PNG plots and a CSV log.
//!
//! - [`dough`]: dough rolling (thesis Ch. 5–6) with a human-corrected force skill and perception.
//! - [`layup`]: composite layup (thesis §7.5): a scripted operator stroke → DMP → coverage plan of
//!   a flat and an inclined part → every strip executed under Cartesian impedance + null space,
//!   pressing with K_z.
//! - [`teleop`]: bilateral teleoperation on `teleskill-teleop`'s simulated rig under delay →
//!   recorded follower path → DMP → playback on the follower.
//! - [`lcmlog`]: every demo's `run.lcmlog` (robot_state_t, wrench_t, skill_status_t).
//!
//! Exit codes (stable, also printed by `--help`): 0 the run met every acceptance figure;
//! 1 an error (I/O, simulation failure); 2 bad command line; 3 the run finished but missed an
//! acceptance figure (the artefacts are written all the same, so it can be inspected).

mod dough;
mod font;
mod layup;
mod lcmlog;
mod markers;
mod plot;
mod progress;
mod stroke;
mod teleop;

use std::path::PathBuf;

/// Exit code: the run finished but missed an acceptance figure.
pub const EXIT_ACCEPTANCE: i32 = 3;
/// Exit code: bad command line.
pub const EXIT_USAGE: i32 = 2;

const HELP: &str = "teleskill demo — the teleoperation-to-skill workflow on the built-in simulated Panda

usage:
  teleskill demo layup [--out DIR] [--force N] [--seed N]
      composite layup (thesis §7.5): a scripted operator hand with tremor teleoperates one
      stroke through the simulated haptic leader (bilateral rig, 50 ms link); the follower's
      path is recorded (DIR/demonstration.csv), learned as a DMP (DIR/skill.json), generalised to every strip
      of a coverage plan over a flat 0.26 m x 0.27 m part and an inclined part, and executed
      by the simulated Panda under Cartesian impedance + null-space control, pressing with
      K_z = 6000 N/m. Writes DIR/run.csv (250 Hz log), DIR/summary.json, DIR/*.png.
      --out DIR    artefact folder (default ./teleskill-out/layup/)
      --force N    commanded contact force [N] (default 10; 2..40)
      --seed N     seed of the scripted operator's tremor (default 7)
  teleskill demo dough [--out DIR] [--seed N]
      dough rolling (thesis Ch. 5-6): hybrid force/position rolling of a soft deformable dough
      with a learned 5.5 N force skill; a scripted operator corrects the force (eq 5.22), the
      correction is folded into the skill, which then rolls this dough and a second dough of
      other hardness; a rendered camera view with four markers -> homography -> mask -> edge ->
      Table 6.1 metrics sets each stroke's goal at the detected edge until the shape target.
      Writes DIR/run.csv, summary.json, force.png, camera_*.png, top_view_*.png.
      --out DIR    artefact folder (default ./teleskill-out/dough/)
  teleskill demo teleop [--out DIR] [--round-trip S] [--force-scale K]
      bilateral teleoperation (thesis §3.3): a scripted hand on the simulated haptic stylus
      pushes the follower (built-in Panda, impedance control) onto a surface 2 cm below, slides
      4 cm along it and holds, over a delayed link with the passivity layer; the stylus renders
      the contact force times K. The follower path is recorded (DIR/demonstration.csv), learned
      as a DMP (DIR/skill.json) and played back on a fresh follower against the same surface.
      Writes DIR/run.csv (250 Hz), run.lcmlog, summary.json, teleop.png, playback.png.
      --out DIR          artefact folder (default ./teleskill-out/teleop/)
      --round-trip S     round-trip delay of the link [s] (default 0.1; 0..0.15)
      --force-scale K    force feedback scale (default 0.2; 0.15..0.25)
  teleskill demo markers IMAGE
      teleskill's ArUco detector (the dough demo's perception) on a binary PGM (P5) or PPM
      (P6) image: prints the DICT_4X4_50 markers with ids 0-3 as JSON (id, four corners in
      px, clockwise from the marker's top-left, pixel centres at integers as in OpenCV).
  Every demo also writes DIR/run.lcmlog (LCM eventlog, play with lcm-logplayer): channels
  TELESKILL_ROBOT_STATE (robot_state_t), TELESKILL_WRENCH (wrench_t), TELESKILL_SKILL_STATUS
  (skill_status_t while a skill runs), 250 Hz.
  teleskill        (no arguments) runs `teleskill demo layup`

exit codes:
  0  every acceptance figure met (layup: tracking < 5 mm / 0.02 rad, full coverage, force
     within 2 N; dough: corrected force error < 1 N where the uncorrected one exceeds 3 N,
     Table 6.1 shape reached on both doughs; teleop: device/contact force ratio within 5 %
     of K while holding, playback within 5 mm of the recorded path)
  1  error (I/O, simulation failure)
  2  bad command line
  3  the run finished but missed an acceptance figure (artefacts written)
";

/// Entry point of `teleskill demo …` (argv without the word `demo`).
pub fn run(argv: &[String]) -> Result<(), String> {
    match argv.first().map(String::as_str) {
        Some("layup") => finish(layup_from_args(&argv[1..])),
        Some("dough") => finish(dough_from_args(&argv[1..])),
        Some("teleop") => finish(teleop_from_args(&argv[1..])),
        Some("markers") => finish(markers_from_args(&argv[1..])),
        Some("-h") | Some("--help") | Some("help") => {
            print!("{HELP}");
            Ok(())
        }
        None => usage("demo needs a scenario: layup or dough"),
        Some(other) => usage(&format!("unknown demo '{other}' (available: layup, dough, teleop, markers)")),
    }
}

/// What `teleskill` with no arguments runs.
pub fn main_job() -> Result<(), String> {
    finish(layup_from_args(&[]))
}

enum Outcome {
    Passed,
    Failed(String),
    Usage(String),
    Help,
}

fn finish(r: Result<Outcome, String>) -> Result<(), String> {
    match r? {
        Outcome::Passed => Ok(()),
        Outcome::Help => {
            print!("{HELP}");
            Ok(())
        }
        Outcome::Usage(m) => usage(&m),
        Outcome::Failed(m) => {
            eprintln!("teleskill: demo: acceptance not met: {m}");
            std::process::exit(EXIT_ACCEPTANCE);
        }
    }
}

fn usage(message: &str) -> Result<(), String> {
    eprintln!("teleskill: demo: {message}\n\n{HELP}");
    std::process::exit(EXIT_USAGE);
}

fn layup_from_args(argv: &[String]) -> Result<Outcome, String> {
    let mut opts = layup::Options { out: PathBuf::from("teleskill-out").join("layup"), force: 10.0, seed: 7 };
    let mut it = argv.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().cloned().ok_or_else(|| format!("{name} needs a value"));
        match a.as_str() {
            "-h" | "--help" => return Ok(Outcome::Help),
            "--out" => match out_dir(value("--out")) {
                Ok(p) => opts.out = p,
                Err(m) => return Ok(Outcome::Usage(m)),
            },
            "--force" => match value("--force").map(|v| v.parse::<f64>().map_err(|_| format!("--force: '{v}' is not a number"))) {
                Ok(Ok(f)) if (2.0..=40.0).contains(&f) => opts.force = f,
                Ok(Ok(f)) => return Ok(Outcome::Usage(format!("--force: {f} N is outside 2..40 N"))),
                Ok(Err(m)) | Err(m) => return Ok(Outcome::Usage(m)),
            },
            "--seed" => match seed(value("--seed")) {
                Ok(s) => opts.seed = s,
                Err(m) => return Ok(Outcome::Usage(m)),
            },
            other => return Ok(Outcome::Usage(format!("unexpected argument '{other}'"))),
        }
    }
    let report = layup::run(&opts)?;
    Ok(outcome_of(&report.out, &report.failures))
}

fn dough_from_args(argv: &[String]) -> Result<Outcome, String> {
    let mut opts = dough::Options { out: PathBuf::from("teleskill-out").join("dough"), seed: 7 };
    let mut it = argv.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().cloned().ok_or_else(|| format!("{name} needs a value"));
        match a.as_str() {
            "-h" | "--help" => return Ok(Outcome::Help),
            "--out" => match out_dir(value("--out")) {
                Ok(p) => opts.out = p,
                Err(m) => return Ok(Outcome::Usage(m)),
            },
            "--seed" => match seed(value("--seed")) {
                Ok(s) => opts.seed = s,
                Err(m) => return Ok(Outcome::Usage(m)),
            },
            other => return Ok(Outcome::Usage(format!("unexpected argument '{other}'"))),
        }
    }
    let report = dough::run(&opts)?;
    Ok(outcome_of(&report.out, &report.failures))
}

fn teleop_from_args(argv: &[String]) -> Result<Outcome, String> {
    let mut opts = teleop::Options { out: PathBuf::from("teleskill-out").join("teleop"), round_trip: 0.1, force_scale: 0.2 };
    let mut it = argv.iter();
    let number = |name: &str, v: Result<String, String>, lo: f64, hi: f64| -> Result<f64, String> {
        let v = v?;
        let x: f64 = v.parse().map_err(|_| format!("{name}: '{v}' is not a number"))?;
        if x.is_finite() && (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(format!("{name}: {v} is outside {lo}..{hi}"))
        }
    };
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().cloned().ok_or_else(|| format!("{name} needs a value"));
        match a.as_str() {
            "-h" | "--help" => return Ok(Outcome::Help),
            "--out" => match out_dir(value("--out")) {
                Ok(p) => opts.out = p,
                Err(m) => return Ok(Outcome::Usage(m)),
            },
            "--round-trip" => match number("--round-trip", value("--round-trip"), 0.0, 0.15) {
                Ok(x) => opts.round_trip = x,
                Err(m) => return Ok(Outcome::Usage(m)),
            },
            "--force-scale" => match number("--force-scale", value("--force-scale"), 0.15, 0.25) {
                Ok(x) => opts.force_scale = x,
                Err(m) => return Ok(Outcome::Usage(m)),
            },
            other => return Ok(Outcome::Usage(format!("unexpected argument '{other}'"))),
        }
    }
    let report = teleop::run(&opts)?;
    Ok(outcome_of(&report.out, &report.failures))
}

fn markers_from_args(argv: &[String]) -> Result<Outcome, String> {
    match argv {
        [a] if a == "-h" || a == "--help" => Ok(Outcome::Help),
        [a] if !a.starts_with('-') => {
            println!("{}", markers::run(std::path::Path::new(a))?);
            Ok(Outcome::Passed)
        }
        [] => Ok(Outcome::Usage("markers needs an image (PGM or PPM)".into())),
        _ => Ok(Outcome::Usage(format!("markers takes one image, got {:?}", argv))),
    }
}

/// `--out DIR`: a non-empty path.
fn out_dir(value: Result<String, String>) -> Result<PathBuf, String> {
    match value? {
        v if v.is_empty() => Err("--out: empty path".into()),
        v => Ok(PathBuf::from(v)),
    }
}

/// `--seed N`: a non-negative integer.
fn seed(value: Result<String, String>) -> Result<u64, String> {
    let v = value?;
    v.parse::<u64>().map_err(|_| format!("--seed: '{v}' is not a non-negative integer"))
}

/// Says where a demo wrote its artefacts and turns its missed acceptance figures into the outcome.
fn outcome_of(out: &std::path::Path, failures: &[String]) -> Outcome {
    println!("wrote {}", out.display());
    if failures.is_empty() {
        Outcome::Passed
    } else {
        Outcome::Failed(failures.join("; "))
    }
}
