//! [`Progress`] reported to JavaScript: to a callback, or as worker messages.
//!
//! A wasm call blocks its worker, so cancellation cannot arrive as a message. The observer is
//! told `(stage, done, total)` at most every [`INTERVAL_MS`] (and at every stage start and end)
//! and reports it one of two ways:
//!
//! * [`Guard::new`]: a JavaScript callback `progress(stage, done, total)` that cancels the work
//!   by returning a truthy value (the exported functions' `progress` argument);
//! * [`Guard::posting`]: the page's worker ([`crate::worker`]) posts
//!   `{id, progress: {stage, done, total}}` itself (`DedicatedWorkerGlobalScope.postMessage`)
//!   and cancels when the page sets the `SharedArrayBuffer` flag it was given
//!   (`Atomics.load(flag, 0) != 0`; the page is cross-origin isolated when `protograsp serve`
//!   sends the headers); without isolation the page cancels by terminating the worker.
//!
//! The core asks for `Progress: Sync`; `JsValue` is not `Sync`, so the sink lives in a
//! thread-local slot (wasm32-unknown-unknown without atomics has one thread) and
//! [`JsProgress`] itself is an empty handle.

use protograsp::progress::{Progress, Silent};
use std::cell::RefCell;
use std::rc::Rc;
use wasm_bindgen::{JsCast, JsValue};

/// Shortest time between two reports within a stage, milliseconds.
pub const INTERVAL_MS: f64 = 50.0;

/// Posts one message with its transfer list (the worker's `postMessage`, or a test's
/// recorder).
pub type Post = Rc<dyn Fn(&JsValue, &js_sys::Array)>;

/// Where reports go.
enum Reporter {
    Callback(js_sys::Function),
    Post {
        id: JsValue,
        post: Post,
        flag: Option<js_sys::Int32Array>,
    },
}

struct Sink {
    to: Reporter,
    stage: String,
    done: u64,
    total: u64,
    last_ms: f64,
    cancelled: bool,
}

thread_local! {
    static SINK: RefCell<Option<Sink>> = const { RefCell::new(None) };
}

/// Milliseconds from the global `performance.now()` (window or worker), for intervals and
/// timings; `Date.now()` where there is no `performance` (never in a browser).
pub fn now_ms() -> f64 {
    js_sys::Reflect::get(&js_sys::global(), &"performance".into())
        .ok()
        .and_then(|p| p.dyn_into::<web_sys::Performance>().ok())
        .map(|p| p.now())
        .unwrap_or_else(js_sys::Date::now)
}

/// The progress handle passed to the core while a [`Guard`] is alive.
#[derive(Debug, Clone, Copy, Default)]
pub struct JsProgress;

/// Installs a sink for the duration of one call; removes it when dropped.
pub struct Guard {
    active: bool,
}

impl Guard {
    fn install(to: Reporter) -> Guard {
        SINK.with(|s| {
            if let Ok(mut s) = s.try_borrow_mut() {
                *s = Some(Sink {
                    to,
                    stage: String::new(),
                    done: 0,
                    total: 0,
                    last_ms: f64::NEG_INFINITY,
                    cancelled: false,
                });
            }
        });
        Guard { active: true }
    }

    /// Install `cb` (or nothing): the returned guard's [`Guard::progress`] reports to it.
    pub fn new(cb: Option<js_sys::Function>) -> Guard {
        match cb {
            Some(cb) => Guard::install(Reporter::Callback(cb)),
            None => Guard { active: false },
        }
    }

    /// Report as `{id, progress: {stage, done, total}}` messages through `post`; cancel once
    /// `flag[0]` is non-zero.
    pub fn posting(id: JsValue, post: Post, flag: Option<js_sys::Int32Array>) -> Guard {
        Guard::install(Reporter::Post { id, post, flag })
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

enum Call {
    Callback(js_sys::Function),
    Post(JsValue, Post, Option<js_sys::Int32Array>),
}

fn set(o: &js_sys::Object, k: &str, v: &JsValue) {
    // Setting a property on a fresh plain object cannot fail.
    let _ = js_sys::Reflect::set(o, &k.into(), v);
}

/// Report if due (or `force`), outside any borrow of the slot.
fn report(force: bool) {
    let due = SINK.with(|s| {
        let mut s = s.try_borrow_mut().ok()?;
        let sink = s.as_mut()?;
        let now = now_ms();
        if !force && now - sink.last_ms < INTERVAL_MS && sink.done < sink.total {
            return None;
        }
        sink.last_ms = now;
        let call = match &sink.to {
            Reporter::Callback(f) => Call::Callback(f.clone()),
            Reporter::Post { id, post, flag } => Call::Post(id.clone(), post.clone(), flag.clone()),
        };
        Some((call, sink.stage.clone(), sink.done, sink.total))
    });
    let Some((call, stage, done, total)) = due else {
        return;
    };
    let cancel = match call {
        Call::Callback(cb) => {
            let r = cb.call3(
                &JsValue::NULL,
                &stage.into(),
                &(done as f64).into(),
                &(total as f64).into(),
            );
            // A throwing callback cancels too: better than running on unobserved.
            r.map(|v| v.is_truthy()).unwrap_or(true)
        }
        Call::Post(id, post, flag) => {
            let p = js_sys::Object::new();
            set(&p, "stage", &stage.into());
            set(&p, "done", &(done as f64).into());
            set(&p, "total", &(total as f64).into());
            let m = js_sys::Object::new();
            set(&m, "id", &id);
            set(&m, "progress", &p);
            post(&m, &js_sys::Array::new());
            flag.map(|f| flag_set(&f)).unwrap_or(false)
        }
    };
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

/// Whether the page raised the cancel flag (`Atomics.load(flag, 0) != 0`).
pub(crate) fn flag_set(flag: &js_sys::Int32Array) -> bool {
    js_sys::Atomics::load(flag, 0)
        .map(|v| v != 0)
        .unwrap_or(false)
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
