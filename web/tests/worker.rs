//! The page's worker protocol (`protograsp_web::worker`) inside a real dedicated Web Worker of
//! headless Chromium: files read from `Blob`s with `FileReaderSync`, progress posted as
//! messages, cancellation by the shared flag, timings from the worker's `performance`.
//!
//! ```sh
//! CHROMEDRIVER=/usr/bin/chromedriver wasm-pack test --headless --chrome --release web
//! ```
#![cfg(target_arch = "wasm32")]

use js_sys::{Array, Int32Array, Object, Reflect, Uint8Array};
use protograsp_web::{fit, progress::Post, worker};
use std::cell::RefCell;
use std::rc::Rc;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use wasm_bindgen_test::*;

wasm_bindgen_test_configure!(run_in_dedicated_worker);

const DICT: &[u8] = include_bytes!("../../www/assets/dictionary.json");
const MUG: &[u8] = include_bytes!("../../www/assets/mug_snapshot.pcd");
const SOUP: &[u8] = include_bytes!("../../www/assets/meshes/ycb/tomato_soup_can.ply");
const DEMOS: &str = include_str!("../../www/assets/demos.json");
const MUG_CAMERA: [f64; 7] = [0.15, 0.0, 0.75, 0.199262, -0.67845, 0.67845, -0.199262];

type Log = Rc<RefCell<Vec<(JsValue, Array)>>>;

/// A poster that records every message (and its transfer list) instead of sending it.
fn recorder() -> (Post, Log) {
    let log: Log = Rc::default();
    let l = log.clone();
    (
        Rc::new(move |m: &JsValue, t: &Array| l.borrow_mut().push((m.clone(), t.clone()))),
        log,
    )
}

fn get(o: &JsValue, k: &str) -> JsValue {
    Reflect::get(o, &k.into()).unwrap()
}

fn obj(pairs: &[(&str, JsValue)]) -> JsValue {
    let o = Object::new();
    for (k, v) in pairs {
        Reflect::set(&o, &(*k).into(), v).unwrap();
    }
    o.into()
}

fn file(bytes: &[u8], name: &str) -> web_sys::File {
    let parts = Array::of1(&Uint8Array::from(bytes));
    web_sys::File::new_with_u8_array_sequence(&parts, name).unwrap()
}

fn call(post: &Post, id: u32, op: &str, args: JsValue) {
    worker::handle(
        &obj(&[("id", id.into()), ("op", op.into()), ("args", args)]),
        post,
    );
}

/// The one final message of call `id` (with `ok`), and how many progress messages it had.
fn outcome(log: &Log, id: u32) -> (JsValue, Array, usize) {
    let log = log.borrow();
    let mine: Vec<_> = log
        .iter()
        .filter(|(m, _)| get(m, "id").as_f64() == Some(id as f64))
        .collect();
    let finals: Vec<_> = mine
        .iter()
        .filter(|(m, _)| !get(m, "ok").is_undefined())
        .collect();
    assert_eq!(finals.len(), 1, "exactly one answer to call {id}");
    let (m, t) = finals[0];
    assert!(
        std::ptr::eq(*mine.last().unwrap(), *finals[0]),
        "the answer comes last"
    );
    (m.clone(), t.clone(), mine.len() - 1)
}

fn error_of(m: &JsValue) -> String {
    assert_eq!(get(m, "ok"), false);
    get(m, "error").as_string().unwrap()
}

#[wasm_bindgen_test]
fn runs_in_a_dedicated_worker() {
    assert!(js_sys::global()
        .dyn_into::<web_sys::DedicatedWorkerGlobalScope>()
        .is_ok());
}

#[wasm_bindgen_test]
fn init_answers_about() {
    let (post, log) = recorder();
    worker::handle(
        &obj(&[
            ("id", 1.into()),
            ("op", "init".into()),
            ("flag", JsValue::NULL),
        ]),
        &post,
    );
    let (m, _, progress) = outcome(&log, 1);
    assert_eq!(progress, 0);
    assert_eq!(get(&m, "ok"), true);
    assert_eq!(
        get(&get(&m, "result"), "dictionary_version").as_f64(),
        Some(1.0)
    );
}

#[wasm_bindgen_test]
fn a_file_is_read_in_the_worker_and_its_arrays_transferred() {
    let (post, log) = recorder();
    call(
        &post,
        7,
        "loadGeometry",
        obj(&[
            ("bytes", file(MUG, "mug.pcd").into()),
            ("name", "mug.pcd".into()),
        ]),
    );
    let (m, transfer, _) = outcome(&log, 7);
    let g = get(&m, "result");
    assert_eq!(get(&g, "kind").as_string().as_deref(), Some("cloud"));
    assert_eq!(
        (get(&g, "width").as_f64(), get(&g, "height").as_f64()),
        (Some(640.0), Some(480.0))
    );
    let positions: js_sys::Float32Array = get(&g, "positions").dyn_into().unwrap();
    assert_eq!(
        positions.length() as f64,
        3.0 * get(&g, "count").as_f64().unwrap()
    );
    // Same answer from the same bytes given as a Uint8Array (no FileReaderSync).
    call(
        &post,
        8,
        "loadGeometry",
        obj(&[
            ("bytes", Uint8Array::from(MUG).into()),
            ("name", "mug.pcd".into()),
        ]),
    );
    let (m2, _, _) = outcome(&log, 8);
    let p2: js_sys::Float32Array = get(&get(&m2, "result"), "positions").dyn_into().unwrap();
    assert_eq!(positions.to_vec(), p2.to_vec());
    // The positions' buffer is in the transfer list (moved to the page, not copied).
    assert!(transfer
        .iter()
        .any(|b| b == JsValue::from(positions.buffer())));
}

#[wasm_bindgen_test]
fn fit_posts_progress_then_the_same_result_as_the_export() {
    let (post, log) = recorder();
    let camera: Array = MUG_CAMERA.iter().map(|&x| JsValue::from(x)).collect();
    call(
        &post,
        3,
        "fit",
        obj(&[
            ("bytes", file(MUG, "mug_snapshot.pcd").into()),
            ("name", "mug_snapshot.pcd".into()),
            ("dict", Uint8Array::from(DICT).into()),
            ("cameraPose", camera.into()),
            ("seed", 0.into()),
        ]),
    );
    let (m, _, progress) = outcome(&log, 3);
    assert_eq!(get(&m, "ok"), true, "{:?}", get(&m, "error").as_string());
    assert!(progress >= 2, "progress messages: {progress}");
    for (p, _) in log
        .borrow()
        .iter()
        .filter(|(p, _)| !get(p, "progress").is_undefined())
    {
        let p = get(p, "progress");
        assert!(get(&p, "stage").as_string().is_some_and(|s| !s.is_empty()));
        assert!(
            get(&p, "done").as_f64().unwrap()
                <= get(&p, "total")
                    .as_f64()
                    .unwrap()
                    .max(get(&p, "done").as_f64().unwrap())
        );
    }
    let r = get(&m, "result");
    let seconds = get(&r, "seconds").as_f64().unwrap();
    assert!(seconds > 0.0 && seconds < 600.0, "{seconds}");
    Reflect::delete_property(r.unchecked_ref::<Object>(), &"seconds".into()).unwrap();
    // Both through JavaScript's JSON (0.0 and 0 print alike there).
    let js = |v: &JsValue| js_sys::JSON::stringify(v).unwrap().as_string().unwrap();
    let export = fit::fit(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        Some(MUG_CAMERA.to_vec()),
        0,
        None,
    )
    .unwrap();
    assert_eq!(js(&r), js(&js_sys::JSON::parse(&export).unwrap()));
}

#[wasm_bindgen_test]
fn the_flag_cancels_a_running_fit() {
    // A plain (unshared) Int32Array: Atomics work on it too, and the recorder raises it at the
    // first progress message, as the page would on a click.
    let buf = js_sys::ArrayBuffer::new(4);
    let flag = Int32Array::new(&buf);
    let (inner, log) = recorder();
    let f = flag.clone();
    let post: Post = Rc::new(move |m: &JsValue, t: &Array| {
        if !get(m, "progress").is_undefined() {
            js_sys::Atomics::store(&f, 0, 1).unwrap();
        }
        inner(m, t)
    });
    worker::handle(
        &obj(&[
            ("id", 1.into()),
            ("op", "init".into()),
            ("flag", buf.into()),
        ]),
        &post,
    );
    call(
        &post,
        2,
        "fit",
        obj(&[
            ("bytes", Uint8Array::from(MUG).into()),
            ("name", "mug.pcd".into()),
            ("dict", Uint8Array::from(DICT).into()),
        ]),
    );
    let (m, _, progress) = outcome(&log, 2);
    assert!(progress >= 1);
    let e = error_of(&m);
    assert!(e.starts_with("cancelled"), "{e}");
    // The next call starts with the flag lowered.
    call(&post, 3, "about", JsValue::UNDEFINED);
    assert_eq!(get(&outcome(&log, 3).0, "ok"), true);
    assert_eq!(flag.get_index(0), 0);
    worker::handle(
        &obj(&[
            ("id", 4.into()),
            ("op", "init".into()),
            ("flag", JsValue::NULL),
        ]),
        &post,
    );
}

#[wasm_bindgen_test]
fn meshes_stay_in_the_worker_between_calls() {
    let (post, log) = recorder();
    let name = "meshes/ycb/tomato_soup_can.obj";
    call(
        &post,
        1,
        "loadMesh",
        obj(&[
            ("name", name.into()),
            ("bytes", file(SOUP, "tomato_soup_can.ply").into()),
            ("file", "tomato_soup_can.ply".into()),
        ]),
    );
    let g = get(&outcome(&log, 1).0, "result");
    assert_eq!(get(&g, "kind").as_string().as_deref(), Some("mesh"));
    let set = protograsp::grasp::DemoSet::from_json(DEMOS).unwrap();
    let demo = set.demos.iter().find(|d| d.object == name).unwrap();
    let demo = js_sys::JSON::parse(&serde_json::to_string(demo).unwrap()).unwrap();
    call(
        &post,
        2,
        "check",
        obj(&[("name", name.into()), ("demo", demo.clone())]),
    );
    assert_eq!(get(&get(&outcome(&log, 2).0, "result"), "ok"), true);
    call(
        &post,
        3,
        "candidates",
        obj(&[("name", name.into()), ("demo", demo), ("seed", 0.into())]),
    );
    assert_eq!(Array::from(&get(&outcome(&log, 3).0, "result")).length(), 3);
    call(
        &post,
        4,
        "check",
        obj(&[
            ("name", "meshes/never/loaded.obj".into()),
            ("demo", JsValue::NULL),
        ]),
    );
    assert!(error_of(&outcome(&log, 4).0).contains("not loaded"));
}

#[wasm_bindgen_test]
fn bad_messages_get_errors_not_panics() {
    let (post, log) = recorder();
    call(&post, 1, "frobnicate", JsValue::UNDEFINED);
    let e = error_of(&outcome(&log, 1).0);
    assert!(
        e.contains("unknown operation \"frobnicate\"") && e.contains("loadGeometry"),
        "{e}"
    );
    call(
        &post,
        2,
        "loadGeometry",
        obj(&[("bytes", 42.into()), ("name", "x.pcd".into())]),
    );
    assert!(error_of(&outcome(&log, 2).0).contains("expected a File, Blob"));
    call(
        &post,
        3,
        "loadGeometry",
        obj(&[
            ("bytes", file(b"hello\n", "notes.pcd").into()),
            ("name", "notes.pcd".into()),
        ]),
    );
    assert!(error_of(&outcome(&log, 3).0).starts_with("format: notes.pcd"));
    call(
        &post,
        4,
        "fit",
        obj(&[
            ("bytes", Uint8Array::from(MUG).into()),
            ("name", "mug.pcd".into()),
            ("dict", Uint8Array::from(DICT).into()),
            ("seed", (-1).into()),
        ]),
    );
    assert!(error_of(&outcome(&log, 4).0).contains("seed"));
    call(
        &post,
        5,
        "prepare",
        obj(&[
            ("bytes", Uint8Array::from(MUG).into()),
            ("name", "mug.pcd".into()),
            ("cameraPose", Array::of2(&1.into(), &2.into()).into()),
        ]),
    );
    assert!(error_of(&outcome(&log, 5).0).contains("7 numbers"));
}
