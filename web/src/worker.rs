//! The page's Web Worker, in Rust: its message loop, file reading, progress and timing.
//!
//! `www/js/worker.js` only loads the package and calls [`start_worker`]; from then on this
//! module answers the page (`www/js/client.js`) through `DedicatedWorkerGlobalScope`:
//!
//! * in: `{id, op: "init", flag}` (`flag`: a `SharedArrayBuffer` of one `Int32`, or null) and
//!   `{id, op, args}` with `op` one of [`OPS`];
//! * out: `{id, ok: true, result}` (typed arrays transferred, not copied), `{id, ok: false,
//!   error}` with the core's `"kind: message"`, and `{id, progress: {stage, done, total}}`
//!   while an operation runs (see [`crate::progress`]; the flag cancels).
//!
//! File arguments (`bytes`) may be a `File` or `Blob` (read here with `FileReaderSync`, after
//! checking its size against [`crate::MAX_BYTES`]), a `Uint8Array` or an `ArrayBuffer`.
//! Timings (`seconds` of `fit` and `learn`) come from the worker's `performance.now()`.
//!
//! [`handle`] is the whole protocol for one message, with the poster passed in, so the
//! browser tests drive it without a page.

use crate::dict::Dict;
use crate::geometry::{check_len, load_impl, Mesh};
use crate::progress::{now_ms, Guard, Post};
use crate::{fit, teach};
use js_sys::{Array, Float32Array, Int32Array, Object, Reflect, Uint32Array, Uint8Array, JSON};
use protograsp::progress::Progress;
use protograsp::{Error, ErrorKind};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::{Blob, DedicatedWorkerGlobalScope, FileReaderSync, MessageEvent};

/// The operations the worker answers besides `init`.
pub const OPS: [&str; 16] = [
    "about",
    "plan",
    "planStart",
    "planResume",
    "fallbackFit",
    "previewShare",
    "loadGeometry",
    "loadDict",
    "dictPostcard",
    "prepare",
    "fit",
    "loadMesh",
    "candidates",
    "check",
    "place",
    "learn",
];

thread_local! {
    /// Training meshes kept between calls, by the name the demos give them.
    static MESHES: RefCell<BTreeMap<String, Mesh>> = const { RefCell::new(BTreeMap::new()) };
    /// The page's cancel flag, from `init`.
    static FLAG: RefCell<Option<Int32Array>> = const { RefCell::new(None) };
}

/// Set `o[k] = v` (a plain object's property: cannot fail).
pub(crate) fn set(o: &Object, k: &str, v: &JsValue) {
    let _ = Reflect::set(o, &k.into(), v);
}

fn get(o: &JsValue, k: &str) -> JsValue {
    Reflect::get(o, &k.into()).unwrap_or(JsValue::UNDEFINED)
}

fn js_message(v: &JsValue) -> String {
    v.as_string()
        .or_else(|| get(v, "message").as_string())
        .unwrap_or_else(|| format!("{v:?}"))
}

fn string(args: &JsValue, k: &str) -> Result<String, Error> {
    get(args, k)
        .as_string()
        .ok_or_else(|| Error::param(format!("argument {k:?}: expected a string")))
}

fn opt_string(args: &JsValue, k: &str) -> Option<String> {
    get(args, k).as_string().filter(|s| !s.is_empty())
}

/// A non-negative integer (seed, count): a number or a BigInt; 0 when absent.
fn uint(args: &JsValue, k: &str) -> Result<u64, Error> {
    let v = get(args, k);
    if v.is_undefined() || v.is_null() {
        return Ok(0);
    }
    if v.is_bigint() {
        return u64::try_from(v)
            .map_err(|_| Error::param(format!("argument {k:?}: not a 64-bit unsigned integer")));
    }
    match v.as_f64() {
        Some(x) if x >= 0.0 && x.fract() == 0.0 && x <= 9_007_199_254_740_991.0 => Ok(x as u64),
        _ => Err(Error::param(format!(
            "argument {k:?}: expected a non-negative integer"
        ))),
    }
}

/// A JSON-serialisable argument as its JSON text.
fn json_arg(args: &JsValue, k: &str) -> Result<String, Error> {
    let v = get(args, k);
    if v.is_undefined() {
        return Err(Error::param(format!("argument {k:?} is missing")));
    }
    JSON::stringify(&v)
        .ok()
        .and_then(|s| s.as_string())
        .ok_or_else(|| Error::param(format!("argument {k:?}: not JSON-serialisable")))
}

/// `[x, y, z, qw, qx, qy, qz]` or null.
fn pose_arg(args: &JsValue, k: &str) -> Result<Option<Vec<f64>>, Error> {
    numbers_arg(args, k, "7 numbers x y z qw qx qy qz")
}

/// An array (or `Float64Array`) of numbers, or null; `what` says what is expected, for the
/// message (the callee checks the count).
fn numbers_arg(args: &JsValue, k: &str, what: &str) -> Result<Option<Vec<f64>>, Error> {
    let v = get(args, k);
    if v.is_undefined() || v.is_null() {
        return Ok(None);
    }
    let bad = || Error::param(format!("argument {k:?}: expected {what}"));
    let a: Array = if Array::is_array(&v) {
        v.unchecked_into()
    } else if v.is_instance_of::<js_sys::Float64Array>() {
        Array::from(&v)
    } else {
        return Err(bad());
    };
    a.iter()
        .map(|x| x.as_f64().ok_or_else(bad))
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// File bytes from a `Blob`/`File` (read synchronously: this is a worker), a `Uint8Array` or
/// an `ArrayBuffer`; `name` is for messages. Sizes over [`crate::MAX_BYTES`] are refused
/// before reading.
pub fn read_bytes(v: &JsValue, name: &str) -> Result<Vec<u8>, Error> {
    if let Some(b) = v.dyn_ref::<Blob>() {
        check_len(b.size() as usize, name)?;
        let reader = FileReaderSync::new().map_err(|e| {
            Error::new(
                ErrorKind::Unsupported,
                format!(
                    "{name}: cannot read a Blob here (FileReaderSync: {}; only workers can)",
                    js_message(&e)
                ),
            )
        })?;
        let buf = reader.read_as_array_buffer(b).map_err(|e| {
            Error::new(
                ErrorKind::Io,
                format!("{name}: cannot read the file: {}", js_message(&e)),
            )
        })?;
        return Ok(Uint8Array::new(&buf).to_vec());
    }
    if let Some(a) = v.dyn_ref::<Uint8Array>() {
        check_len(a.length() as usize, name)?;
        return Ok(a.to_vec());
    }
    if let Some(a) = v.dyn_ref::<js_sys::ArrayBuffer>() {
        check_len(a.byte_length() as usize, name)?;
        return Ok(Uint8Array::new(a).to_vec());
    }
    Err(Error::param(format!(
        "{name}: expected a File, Blob, Uint8Array or ArrayBuffer"
    )))
}

fn bytes_arg(args: &JsValue, k: &str, name: &str) -> Result<Vec<u8>, Error> {
    read_bytes(&get(args, k), name)
}

fn parse_json(s: &str) -> Result<JsValue, Error> {
    JSON::parse(s).map_err(|e| Error::format(format!("result JSON: {}", js_message(&e))))
}

fn f32_array(v: &[f32], transfer: &Array) -> Float32Array {
    let a = Float32Array::from(v);
    transfer.push(&a.buffer());
    a
}

fn with_mesh<T>(name: &str, f: impl FnOnce(&Mesh) -> Result<T, Error>) -> Result<T, Error> {
    MESHES.with(|m| {
        let m = m.borrow();
        let mesh = m.get(name).ok_or_else(|| {
            Error::new(
                ErrorKind::Mismatch,
                format!("mesh {name} is not loaded in the worker"),
            )
        })?;
        f(mesh)
    })
}

fn seconds_since(t0: f64) -> f64 {
    (now_ms() - t0) / 1000.0
}

/// Run one operation: its result and the buffers to transfer with it.
fn run(op: &str, args: &JsValue, progress: &dyn Progress) -> Result<(JsValue, Array), Error> {
    let transfer = Array::new();
    let result: JsValue = match op {
        "about" => parse_json(&crate::about())?,
        "loadGeometry" => {
            let name = string(args, "name")?;
            let bytes = bytes_arg(args, "bytes", &name)?;
            let (o, t) = load_impl(&bytes, &name)?.to_js();
            return Ok((o.into(), t));
        }
        "loadDict" => {
            let name = string(args, "name")?;
            let d = Dict::parse_impl(&bytes_arg(args, "bytes", &name)?, &name)?;
            let (points, normals) = (Array::new(), Array::new());
            for p in &d.dict.prototypes {
                points.push(&f32_array(&crate::geometry::flat(&p.points), &transfer));
                normals.push(&f32_array(&crate::geometry::flat(&p.normals), &transfer));
            }
            let o = Object::new();
            set(&o, "summary", &parse_json(&d.summary_value().to_string())?);
            set(&o, "points", &points);
            set(&o, "normals", &normals);
            set(&o, "json", &d.dict.to_json().into());
            o.into()
        }
        "dictPostcard" => {
            let json = string(args, "json")?;
            let pc = Dict::parse_impl(json.as_bytes(), "dictionary.json")?
                .dict
                .to_postcard()?;
            let a = Uint8Array::from(pc.as_slice());
            transfer.push(&a.buffer());
            a.into()
        }
        "prepare" => {
            let name = string(args, "name")?;
            let bytes = bytes_arg(args, "bytes", &name)?;
            let (view, points, labels) =
                fit::prepare_impl(&bytes, &name, pose_arg(args, "cameraPose")?)?;
            let o = Object::new();
            set(&o, "view", &parse_json(&view.to_string())?);
            set(&o, "points", &f32_array(&points, &transfer));
            let l = Uint32Array::from(labels.as_slice());
            transfer.push(&l.buffer());
            set(&o, "labels", &l);
            o.into()
        }
        "fit" => {
            let name = string(args, "name")?;
            let bytes = bytes_arg(args, "bytes", &name)?;
            let dict = bytes_arg(args, "dict", "dictionary")?;
            let t0 = now_ms();
            let v = fit::fit_impl(
                &bytes,
                &name,
                &dict,
                pose_arg(args, "cameraPose")?,
                uint(args, "seed")?,
                progress,
            )?;
            let r = parse_json(&v.to_string())?;
            set(r.unchecked_ref(), "seconds", &seconds_since(t0).into());
            r
        }
        "plan" => {
            let name = string(args, "name")?;
            let bytes = bytes_arg(args, "bytes", &name)?;
            let dict = bytes_arg(args, "dict", "dictionary")?;
            let t0 = now_ms();
            let json = crate::plan::plan_impl(
                &bytes,
                &name,
                &dict,
                pose_arg(args, "cameraPose")?,
                uint(args, "seed")?,
                pose_arg(args, "start")?,
                numbers_arg(args, "target", "3 numbers x y z")?,
                progress,
            )?;
            let o = Object::new();
            set(&o, "choice", &parse_json(&json)?);
            // The exact text, for byte-for-byte comparison with `protograsp grasp --json`.
            set(&o, "choiceJson", &json.into());
            set(&o, "seconds", &seconds_since(t0).into());
            o.into()
        }
        "planStart" | "planResume" => {
            let t0 = now_ms();
            let step = if op == "planStart" {
                let name = string(args, "name")?;
                crate::plan::plan_start_impl(
                    &bytes_arg(args, "bytes", &name)?,
                    &name,
                    &bytes_arg(args, "dict", "dictionary")?,
                    pose_arg(args, "cameraPose")?,
                    uint(args, "seed")?,
                    pose_arg(args, "start")?,
                    numbers_arg(args, "target", "3 numbers x y z")?,
                    progress,
                )?
            } else {
                let fit = string(args, "fit")?;
                // `parts`: the previews of every share of the plans; else `plans`.
                let parts = get(args, "parts");
                if Array::is_array(&parts) {
                    let parts = Array::from(&parts)
                        .iter()
                        .map(|b| read_bytes(&b, &fit))
                        .collect::<Result<Vec<_>, _>>()?;
                    crate::plan::plan_resume_impl(&fit, crate::plan::Made::Previews(parts))?
                } else {
                    let plans = bytes_arg(args, "plans", &fit)?;
                    crate::plan::plan_resume_impl(&fit, crate::plan::Made::Plans(&plans))?
                }
            };
            let o = Object::new();
            match step {
                crate::plan::Staged::Done(json) => {
                    set(&o, "choice", &parse_json(&json)?);
                    set(&o, "choiceJson", &json.into());
                }
                crate::plan::Staged::Needs(fit) => {
                    set(&o, "needs", &crate::plan::fit_name(fit).into())
                }
            }
            set(&o, "seconds", &seconds_since(t0).into());
            o.into()
        }
        "fallbackFit" => {
            let name = string(args, "name")?;
            let fit = string(args, "fit")?;
            let t0 = now_ms();
            let plans = crate::plan::fallback_impl(
                &bytes_arg(args, "bytes", &name)?,
                &name,
                &bytes_arg(args, "dict", "dictionary")?,
                pose_arg(args, "cameraPose")?,
                uint(args, "seed")?,
                numbers_arg(args, "target", "3 numbers x y z")?,
                &fit,
                progress,
            )?;
            let a = Uint8Array::from(plans.as_slice());
            transfer.push(&a.buffer());
            let o = Object::new();
            set(&o, "fit", &fit.into());
            set(&o, "plans", &a);
            set(&o, "seconds", &seconds_since(t0).into());
            o.into()
        }
        "previewShare" => {
            let fit = string(args, "fit")?;
            let t0 = now_ms();
            let share = |k| usize::try_from(uint(args, k)?).map_err(|_| Error::param(k));
            let bytes = crate::plan::preview_share_impl(
                &fit,
                &bytes_arg(args, "plans", &fit)?,
                share("index")?,
                share("of")?,
                pose_arg(args, "start")?,
            )?;
            let a = Uint8Array::from(bytes.as_slice());
            transfer.push(&a.buffer());
            let o = Object::new();
            set(&o, "previews", &a);
            set(&o, "seconds", &seconds_since(t0).into());
            o.into()
        }
        "loadMesh" => {
            let name = string(args, "name")?;
            let given = get(args, "bytes");
            if !given.is_undefined() && !given.is_null() {
                let file = opt_string(args, "file").unwrap_or_else(|| name.clone());
                let m = Mesh::load_impl(&read_bytes(&given, &file)?, &file)?;
                MESHES.with(|s| s.borrow_mut().insert(name.clone(), m));
            }
            let (o, t) = with_mesh(&name, |m| {
                Ok(crate::geometry::Geometry::from_mesh(&m.mesh).to_js())
            })?;
            return Ok((o.into(), t));
        }
        "candidates" => {
            let demo = json_arg(args, "demo")?;
            let seed = uint(args, "seed")?;
            let v = with_mesh(&string(args, "name")?, |m| {
                teach::candidates_impl(&m.mesh, &demo, seed)
            })?;
            parse_json(&v.to_string())?
        }
        "check" => {
            let demo = json_arg(args, "demo")?;
            let v = with_mesh(&string(args, "name")?, |m| {
                teach::check_impl(&m.mesh, &demo)
            })?;
            parse_json(&v.to_string())?
        }
        "place" => {
            let placement = json_arg(args, "placement")?;
            let v = with_mesh(&string(args, "name")?, |m| {
                teach::place_impl(&m.mesh, &placement)
            })?;
            parse_json(&v.to_string())?
        }
        "learn" => {
            let demos = json_arg(args, "demos")?;
            let mut l = teach::Learner::default();
            let files = get(args, "meshes");
            if !files.is_object() {
                return Err(Error::param(
                    "argument \"meshes\": expected {name: {bytes, file}}",
                ));
            }
            for key in Object::keys(files.unchecked_ref::<Object>()).iter() {
                let name = key.as_string().unwrap_or_default();
                let m = get(&files, &name);
                let file = opt_string(&m, "file").unwrap_or_else(|| name.clone());
                l.add_impl(&name, &bytes_arg(&m, "bytes", &file)?, Some(&file))?;
            }
            let t0 = now_ms();
            let json = l.learn_impl(
                &demos,
                uint(args, "seed")?,
                &opt_string(args, "clusters").unwrap_or_default(),
                uint(args, "perturbations")? as usize,
                progress,
            )?;
            let o = Object::new();
            set(&o, "json", &json.into());
            set(&o, "seconds", &seconds_since(t0).into());
            o.into()
        }
        _ => {
            return Err(Error::param(format!(
                "unknown operation {op:?} (expected one of {})",
                OPS.join(", ")
            )))
        }
    };
    Ok((result, transfer))
}

fn reply(post: &Post, id: &JsValue, r: Result<(JsValue, Array), Error>) {
    let m = Object::new();
    set(&m, "id", id);
    match r {
        Ok((result, transfer)) => {
            set(&m, "ok", &true.into());
            set(&m, "result", &result);
            post(&m, &transfer);
        }
        Err(e) => {
            set(&m, "ok", &false.into());
            set(&m, "error", &e.to_string().into());
            post(&m, &Array::new());
        }
    }
}

/// Answer one message of the page's protocol (see the module docs) through `post`.
pub fn handle(msg: &JsValue, post: &Post) {
    let id = get(msg, "id");
    let op = get(msg, "op").as_string().unwrap_or_default();
    if op == "init" {
        let flag = get(msg, "flag");
        let flag = (!flag.is_null() && !flag.is_undefined()).then(|| Int32Array::new(&flag));
        FLAG.with(|f| *f.borrow_mut() = flag);
        reply(
            post,
            &id,
            parse_json(&crate::about()).map(|a| (a, Array::new())),
        );
        return;
    }
    let flag = FLAG.with(|f| f.borrow().clone());
    if let Some(f) = &flag {
        // A cancel meant for an earlier call must not stop this one.
        let _ = js_sys::Atomics::store(f, 0, 0);
    }
    let g = Guard::posting(id.clone(), post.clone(), flag);
    let r = run(&op, &get(msg, "args"), g.progress());
    drop(g);
    reply(post, &id, r);
}

/// Take over this dedicated worker's messages: answer `early` (the messages that arrived
/// while the package loaded, in order), then every later one.
#[wasm_bindgen(js_name = startWorker)]
pub fn start_worker(early: Array) -> Result<(), JsError> {
    let scope: DedicatedWorkerGlobalScope = js_sys::global()
        .dyn_into()
        .map_err(|_| JsError::new("startWorker: not running in a dedicated Web Worker"))?;
    let s = scope.clone();
    let post: Post = Rc::new(move |m: &JsValue, t: &Array| {
        if let Err(e) = s.post_message_with_transfer(m, t) {
            crate::console_error(&format!(
                "protograsp worker: postMessage failed: {}",
                js_message(&e)
            ));
        }
    });
    let p = post.clone();
    let on = Closure::<dyn FnMut(MessageEvent)>::new(move |e: MessageEvent| handle(&e.data(), &p));
    scope.set_onmessage(Some(on.as_ref().unchecked_ref()));
    // The handler lives as long as the worker.
    on.forget();
    for m in early.iter() {
        handle(&m, &post);
    }
    Ok(())
}
