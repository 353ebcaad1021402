//! Progress reports and cancellation for long work.
//!
//! Long computations take a `&dyn Progress`. They call [`Progress::advance`] as units of work
//! finish and stop with [`ErrorKind::Cancelled`](crate::ErrorKind::Cancelled) as soon as
//! [`Progress::cancelled`] returns true. Implementations must be `Sync`: the matrix and the fit
//! report from several threads.

use core::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Observer of long work.
pub trait Progress: Sync {
    /// A stage of `total` units begins (called once per stage, before any `advance`).
    fn begin(&self, _stage: &str, _total: u64) {}
    /// `n` more units of the current stage are done.
    fn advance(&self, _n: u64) {}
    /// Whether the caller wants the work to stop.
    fn cancelled(&self) -> bool {
        false
    }
}

/// A progress observer that ignores everything and never cancels.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;
impl Progress for Silent {}

/// Counts units and can be cancelled from another thread; handy in tests and front ends.
#[derive(Debug, Default)]
pub struct Counter {
    /// Units done so far in the current stage.
    pub done: AtomicUsize,
    /// Total units announced for the current stage.
    pub total: AtomicUsize,
    /// Set to request cancellation.
    pub cancel: AtomicBool,
    /// Cancel automatically once `done` reaches this (0 = never).
    pub cancel_after: AtomicUsize,
}

impl Progress for Counter {
    fn begin(&self, _stage: &str, total: u64) {
        self.done.store(0, Ordering::Relaxed);
        self.total.store(total as usize, Ordering::Relaxed);
    }
    fn advance(&self, n: u64) {
        let d = self.done.fetch_add(n as usize, Ordering::Relaxed) + n as usize;
        let after = self.cancel_after.load(Ordering::Relaxed);
        if after != 0 && d >= after {
            self.cancel.store(true, Ordering::Relaxed);
        }
    }
    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}
