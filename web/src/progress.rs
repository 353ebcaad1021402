//! [`Progress`] backed by a JavaScript callback.
//!
//! A wasm call blocks its worker, so cancellation cannot arrive as a message: the callback is
//! called with `(stage, done, total)` at most every [`INTERVAL_MS`] (and at every stage start
//! and end) and cancels the work by returning a truthy value. The page's worker returns
//! `Atomics.load(flag, 0) !== 0` on a `SharedArrayBuffer` flag when the page is cross-origin
//! isolated (`protograsp serve` sends the headers); without isolation it cancels by
//! terminating the worker.
//!
//! The core asks for `Progress: Sync`; `JsValue` is not `Sync`, so the callback lives in a
//! thread-local slot (wasm32-unknown-unknown without atomics has one thread) and
//! [`JsProgress`] itself is an empty handle.

use protograsp::progress::{Progress, Silent};
use std::cell::RefCell;

/// Shortest time between two callback calls within a stage, milliseconds.
pub const INTERVAL_MS: f64 = 50.0;

struct Sink {
    cb: js_sys::Function,
    stage: String,
    done: u64,
    total: u64,
    last_ms: f64,
    cancelled: bool,
}

thread_local! {
    static SINK: RefCell<Option<Sink>> = const { RefCell::new(None) };
}

/// The progress handle passed to the core while a [`Guard`] is alive.
#[derive(Debug, Clone, Copy, Default)]
pub struct JsProgress;

/// Installs a callback for the duration of one call; removes it when dropped.
pub struct Guard {
    active: bool,
}

impl Guard {
    /// Install `cb` (or nothing): the returned guard's [`Guard::progress`] reports to it.
    pub fn new(cb: Option<js_sys::Function>) -> Guard {
        let active = cb.is_some();
        if let Some(cb) = cb {
            SINK.with(|s| {
                if let Ok(mut s) = s.try_borrow_mut() {
                    *s = Some(Sink {
                        cb,
                        stage: String::new(),
                        done: 0,
                        total: 0,
                        last_ms: f64::NEG_INFINITY,
                        cancelled: false,
                    });
                }
            });
        }
        Guard { active }
    }

    /// The observer to hand to the core.
    pub fn progress(&self) -> &'static dyn Progress {
        if self.active {
            &JsProgress
        } else {
            &Silent
        }
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if self.active {
            SINK.with(|s| {
                if let Ok(mut s) = s.try_borrow_mut() {
                    *s = None;
                }
            });
        }
    }
}

/// Call the callback if due (or `force`), outside any borrow of the slot.
fn report(force: bool) {
    let call = SINK.with(|s| {
        let mut s = s.try_borrow_mut().ok()?;
        let sink = s.as_mut()?;
        let now = js_sys::Date::now();
        if !force && now - sink.last_ms < INTERVAL_MS && sink.done < sink.total {
            return None;
        }
        sink.last_ms = now;
        Some((sink.cb.clone(), sink.stage.clone(), sink.done, sink.total))
    });
    if let Some((cb, stage, done, total)) = call {
        let r = cb.call3(
            &wasm_bindgen::JsValue::NULL,
            &stage.into(),
            &(done as f64).into(),
            &(total as f64).into(),
        );
        // A throwing callback cancels too: better than running on unobserved.
        let cancel = r.map(|v| v.is_truthy()).unwrap_or(true);
        if cancel {
            SINK.with(|s| {
                if let Ok(mut s) = s.try_borrow_mut() {
                    if let Some(sink) = s.as_mut() {
                        sink.cancelled = true;
                    }
                }
            });
        }
    }
}

impl Progress for JsProgress {
    fn begin(&self, stage: &str, total: u64) {
        SINK.with(|s| {
            if let Ok(mut s) = s.try_borrow_mut() {
                if let Some(sink) = s.as_mut() {
                    sink.stage = stage.to_string();
                    sink.done = 0;
                    sink.total = total;
                }
            }
        });
        report(true);
    }

    fn advance(&self, n: u64) {
        SINK.with(|s| {
            if let Ok(mut s) = s.try_borrow_mut() {
                if let Some(sink) = s.as_mut() {
                    sink.done = sink.done.saturating_add(n);
                }
            }
        });
        report(false);
    }

    fn cancelled(&self) -> bool {
        SINK.with(|s| {
            s.try_borrow()
                .ok()
                .and_then(|s| s.as_ref().map(|k| k.cancelled))
                .unwrap_or(false)
        })
    }
}
