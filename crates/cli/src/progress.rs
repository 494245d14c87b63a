//! Progress messages on stderr for phases that take more than a second.

use std::time::Instant;

/// Times a phase and reports it on stderr when it took more than a second
/// (or always, with `MODLAT_PROGRESS=1`). Silent under `--json` callers that pass `quiet`.
pub struct Phase {
    name: String,
    start: Instant,
    quiet: bool,
}

impl Phase {
    /// Starts a phase.
    pub fn start(name: impl Into<String>, quiet: bool) -> Self {
        let name = name.into();
        if !quiet && std::env::var_os("MODLAT_PROGRESS").is_some() {
            eprintln!("modlat: {name} ...");
        }
        Self { name, start: Instant::now(), quiet }
    }

    /// Ends the phase and returns its duration in seconds.
    pub fn done(self) -> f64 {
        let s = self.start.elapsed().as_secs_f64();
        if !self.quiet && (s > 1.0 || std::env::var_os("MODLAT_PROGRESS").is_some()) {
            eprintln!("modlat: {} took {:.2} s", self.name, s);
        }
        s
    }
}
