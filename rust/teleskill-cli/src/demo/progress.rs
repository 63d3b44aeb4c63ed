//! Progress reporting: a progress bar when stderr is a terminal, plain lines on stdout otherwise
//! (CI logs, pipes), so a log never fills with carriage-return redraws.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::{IsTerminal, Write};

pub struct Progress {
    bar: Option<ProgressBar>,
}

impl Progress {
    /// A reporter over `total` units (here: simulated milliseconds).
    pub fn new(total: u64) -> Progress {
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new(total);
            let style = ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {percent:>3}% {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            Progress { bar: Some(bar) }
        } else {
            Progress { bar: None }
        }
    }

    /// Moves to `position` (no output without a terminal).
    pub fn set_position(&self, position: u64) {
        if let Some(b) = &self.bar {
            b.set_position(position);
        }
    }

    /// A milestone: the bar's message on a terminal, one line otherwise.
    pub fn milestone(&self, message: &str) {
        match &self.bar {
            Some(b) => b.set_message(message.to_string()),
            // a closed pipe (e.g. `| head`) must not abort the run
            None => {
                let _ = writeln!(std::io::stdout(), "  {message}");
            }
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
