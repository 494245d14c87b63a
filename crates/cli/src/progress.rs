//! Progress on stderr: a phase announces itself when it starts and reports
//! its time when it took more than a second.

use std::time::Instant;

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
