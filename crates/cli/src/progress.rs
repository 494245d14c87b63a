//! Progress on stderr: a phase announces itself when it starts and reports
//! its time when it took more than a second; [`Bar`] turns the library's
//! [`modlat_observe::Progress`] events into a progress bar on a terminal and
//! into plain lines (every tenth of the work) otherwise.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::Instant;

use modlat_observe::{Observer, Progress};

/// A timed phase of a command.
pub struct Phase {
    name: String,
    start: Instant,
    quiet: bool,
}

impl Phase {
    /// Starts a phase, announcing it on stderr unless `quiet`.
    pub fn start(name: impl Into<String>, quiet: bool) -> Self {
        let name = name.into();
        if !quiet {
            eprintln!("modlat: {name} ...");
        }
        Self { name, start: Instant::now(), quiet }
    }

    /// Ends the phase and returns its duration in seconds.
    pub fn done(self) -> f64 {
        let s = self.start.elapsed().as_secs_f64();
        if !self.quiet && s > 1.0 {
            eprintln!("modlat: {} took {:.2} s", self.name, s);
        }
        s
    }
}

/// A progress observer drawing on stderr.
pub struct Bar {
    terminal: bool,
    quiet: bool,
    /// Last tenth printed (plain mode) and whether a bar line is open.
    state: Mutex<(u64, bool)>,
}

impl Bar {
    /// A bar on stderr: drawn in place on a terminal, plain lines otherwise; nothing when `quiet`.
    pub fn new(quiet: bool) -> Self {
        Self { terminal: std::io::stderr().is_terminal(), quiet, state: Mutex::new((0, false)) }
    }

    /// Ends an open bar line.
    pub fn finish(&self) {
        if let Ok(mut s) = self.state.lock()
            && s.1
        {
            eprintln!();
            s.1 = false;
        }
    }
}

impl Observer for Bar {
    fn progress(&self, p: &Progress<'_>) {
        if self.quiet {
            return;
        }
        let Ok(mut state) = self.state.lock() else { return };
        let detail = if p.detail.is_empty() { String::new() } else { format!(" {}", p.detail) };
        match p.total {
            Some(total) if total > 0 => {
                let done = p.done.min(total);
                if self.terminal {
                    let filled = (30 * done / total) as usize;
                    eprint!(
                        "\rmodlat: {:<12} [{}{}] {done}/{total}{detail}",
                        p.task,
                        "#".repeat(filled),
                        " ".repeat(30 - filled)
                    );
                    let _ = std::io::stderr().flush();
                    state.1 = done < total;
                    if done == total {
                        eprintln!();
                    }
                } else {
                    let tenth = 10 * done / total;
                    if tenth > state.0 || done == total {
                        state.0 = if done == total { 0 } else { tenth };
                        eprintln!("modlat: {} {done}/{total}{detail}", p.task);
                    }
                }
            }
            _ => {
                if !self.terminal && p.done.is_multiple_of(10) {
                    eprintln!("modlat: {} {}{detail}", p.task, p.done);
                }
            }
        }
    }
}
