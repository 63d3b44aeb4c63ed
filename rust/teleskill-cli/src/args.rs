//! Minimal `--flag value` parsing shared by the subcommands (no dependency needed).
//!
//! Every subcommand parses its options with [`Args::parse`] (or [`Args::parse_with_help`]), so
//! every one answers `--help` / `-h` the same way: the parse returns an error carrying
//! [`HELP_MARKER`], which `main` prints on stdout with exit status 0. The option list in the
//! help is the very list the parser accepts, so the two cannot drift; an unknown option is an
//! error naming the accepted ones.

use std::sync::OnceLock;

/// An `Err` text starting with this marker is a help request, not a failure: `main` prints the
/// rest on stdout and exits 0. Build such texts with [`help`].
pub const HELP_MARKER: &str = "\u{1}help\u{1}";

/// The command words typed before the options (e.g. `teleskill dmp fit`), set once by `main`
/// so the generic help of a subcommand can name itself.
static COMMAND_PATH: OnceLock<String> = OnceLock::new();

/// Records the command words (called once by `main`).
pub fn set_command_path(path: String) {
    let _ = COMMAND_PATH.set(path);
}

fn command_path() -> &'static str {
    COMMAND_PATH.get().map(String::as_str).unwrap_or("teleskill")
}

/// A help request carrying `text` (returned as `Err(help(..))` by a subcommand).
pub fn help(text: &str) -> String {
    format!("{HELP_MARKER}{text}")
}

/// Is `arg` a request for help?
pub fn is_help_flag(arg: &str) -> bool {
    arg == "--help" || arg == "-h"
}

/// Parsed `--name value` pairs in order; repeated flags keep every value.
pub struct Args {
    pairs: Vec<(String, String)>,
}

fn option_list(flags: &[&str]) -> String {
    let mut out = String::from("options:\n");
    for f in flags {
        out.push_str(&format!("  --{f} VALUE\n"));
    }
    out.push_str("  -h, --help   print this help and exit\n");
    out
}

impl Args {
    /// Parses `--name value` pairs; `flags` lists the accepted names (without `--`).
    /// `--help` / `-h` in an option position returns a help request listing `flags`.
    pub fn parse(argv: &[String], flags: &[&str]) -> Result<Args, String> {
        Self::parse_inner(argv, flags, None)
    }

    /// As [`Args::parse`], with `usage` (the command's own description of its options) printed
    /// above the option list on `--help`.
    pub fn parse_with_help(argv: &[String], flags: &[&str], usage: &str) -> Result<Args, String> {
        Self::parse_inner(argv, flags, Some(usage))
    }

    fn parse_inner(argv: &[String], flags: &[&str], usage: Option<&str>) -> Result<Args, String> {
        let mut pairs = Vec::new();
        let mut it = argv.iter();
        while let Some(a) = it.next() {
            if is_help_flag(a) {
                let text = match usage {
                    Some(u) => format!("{}\n\n{}", u.trim_end(), option_list(flags)),
                    None => format!("usage: {} [options]\n\n{}", command_path(), option_list(flags)),
                };
                return Err(help(&text));
            }
            let name = a.strip_prefix("--").ok_or_else(|| format!("unexpected argument '{a}'"))?;
            if !flags.contains(&name) {
                return Err(format!("unknown option --{name} (accepted: {})", flags.iter().map(|f| format!("--{f}")).collect::<Vec<_>>().join(", ")));
            }
            let value = it.next().ok_or_else(|| format!("--{name} needs a value"))?;
            pairs.push((name.to_string(), value.clone()));
        }
        Ok(Args { pairs })
    }

    /// The last value of `--name`, if given.
    pub fn get(&self, name: &str) -> Option<&str> {
        self.pairs.iter().rev().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
    }

    /// The value of `--name`, or an error saying it is required.
    pub fn require(&self, name: &str) -> Result<&str, String> {
        self.get(name).ok_or_else(|| format!("--{name} is required"))
    }

    /// Every value of a repeatable `--name`.
    pub fn all<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        self.pairs.iter().filter(move |(n, _)| n == name).map(|(_, v)| v.as_str())
    }
}

/// Median of timing samples [ns]; sorts in place.
pub fn median(samples: &mut [f64]) -> f64 {
    samples.sort_by(|a, b| a.total_cmp(b));
    let n = samples.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        samples[n / 2]
    } else {
        0.5 * (samples[n / 2 - 1] + samples[n / 2])
    }
}

/// Median nanoseconds per call of `f`: `rounds` rounds of `batch` calls each, after a warm-up.
pub fn time_per_call<F: FnMut()>(mut f: F, rounds: usize, batch: usize) -> f64 {
    for _ in 0..batch {
        f();
    }
    let mut samples = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let t = std::time::Instant::now();
        for _ in 0..batch {
            f();
        }
        samples.push(t.elapsed().as_nanos() as f64 / batch as f64);
    }
    median(&mut samples)
}

/// The value of `--flag` as a finite number in [lo, hi] (`default` when absent); anything
/// else is an error naming the flag and the range.
pub fn number(a: &Args, flag: &str, default: f64, lo: f64, hi: f64) -> Result<f64, String> {
    match a.get(flag) {
        None => Ok(default),
        Some(s) => {
            let v: f64 = s.parse().map_err(|_| format!("--{flag}: '{s}' is not a number"))?;
            if v.is_finite() && v >= lo && v <= hi {
                Ok(v)
            } else {
                Err(format!("--{flag}: {s} is outside [{lo}, {hi}]"))
            }
        }
    }
}
