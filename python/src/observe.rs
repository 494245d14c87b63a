//! A Python callable as a `modlat_observe::Observer`: each progress event
//! re-acquires the GIL for the call. The first exception the callable
//! raises is kept and re-raised once the computation returns (the Rust
//! computation itself cannot be interrupted by it); later events are then
//! not delivered.

use std::sync::Mutex;

use modlat::observe::{Observer, Progress};
use pyo3::prelude::*;

/// Forwards progress events to an optional Python callable
/// `progress(task: str, done: int, total: int | None, detail: str)`.
pub struct PyObserver {
    callback: Option<Py<PyAny>>,
    failure: Mutex<Option<PyErr>>,
}

impl PyObserver {
    /// An observer calling `callback` (none: silent).
    pub fn new(callback: Option<Py<PyAny>>) -> Self {
        Self { callback, failure: Mutex::new(None) }
    }

    /// The callable's first exception, if it raised one.
    pub fn finish(self) -> PyResult<()> {
        match self.failure.into_inner() {
            Ok(Some(e)) => Err(e),
            _ => Ok(()),
        }
    }

    /// `result`, unless the callable raised first (then its exception).
    pub fn wrap<T>(self, result: PyResult<T>) -> PyResult<T> {
        let value = result?;
        self.finish()?;
        Ok(value)
    }
}

impl Observer for PyObserver {
    fn progress(&self, event: &Progress<'_>) {
        let Some(callback) = &self.callback else { return };
        let Ok(mut failure) = self.failure.lock() else { return };
        if failure.is_some() {
            return;
        }
        Python::attach(|py| {
            if let Err(e) = callback.call1(py, (event.task, event.done, event.total, event.detail)) {
                *failure = Some(e);
            }
        });
    }
}
