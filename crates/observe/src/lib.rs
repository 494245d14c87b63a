//! The progress hook of long computations: eigensolves, descriptor families,
//! batch transport, collection builds.
//!
//! A library function that may run for long takes an `&dyn Observer` and
//! calls [`Observer::progress`] with a [`Progress`] event as it goes; it never
//! prints, reads environment variables or sleeps for it. The command-line
//! tool turns events into progress bars (or plain lines when stderr is not a
//! terminal); the experiment runner into per-pair lines; tests into counts.
//! [`Silent`] ignores everything, and any `Fn(&Progress)` closure is an
//! observer.
//!
//! Key decision: events are plain data borrowed for the call (no allocation
//! is forced on the hot path), and observers must be cheap: a computation
//! may emit an event per iteration.
//!
//! ```
//! use std::sync::atomic::{AtomicUsize, Ordering};
//! use modlat_observe::{Observer, Progress};
//! let seen = AtomicUsize::new(0);
//! let count = |p: &Progress<'_>| { seen.fetch_add(1, Ordering::Relaxed); assert_eq!(p.task, "demo"); };
//! for i in 0..3 {
//!     count.progress(&Progress { task: "demo", done: i + 1, total: Some(3), detail: "" });
//! }
//! assert_eq!(seen.load(Ordering::Relaxed), 3);
//! ```

/// One progress event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress<'a> {
    /// What is running, e.g. `eigensolve`, `descriptors`, `transport`, `collection`.
    pub task: &'a str,
    /// Units done so far (iterations, families, functions, shapes).
    pub done: u64,
    /// Units in all, when known.
    pub total: Option<u64>,
    /// A short free-form detail (e.g. the family or shape name); may be empty.
    pub detail: &'a str,
}

/// Receives progress events. Must be cheap and must not panic.
pub trait Observer: Send + Sync {
    /// Called as work advances; may be called from several threads.
    fn progress(&self, event: &Progress<'_>);
}

/// Ignores every event.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Silent;

impl Observer for Silent {
    fn progress(&self, _event: &Progress<'_>) {}
}

impl<F: Fn(&Progress<'_>) + Send + Sync> Observer for F {
    fn progress(&self, event: &Progress<'_>) {
        self(event)
    }
}
