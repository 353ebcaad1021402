//! The exports as JavaScript sees them, in a real browser (headless Chromium):
//!
//! ```sh
//! CHROMEDRIVER=/usr/bin/chromedriver \
//! CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner \
//!   cargo test -p protograsp-web --target wasm32-unknown-unknown
//! ```
//!
//! (`web/.cargo/config.toml` sets the runner when cargo runs inside `web/`.)
#![cfg(target_arch = "wasm32")]

use protograsp_web::{about, dict::Dict, fit, load_geometry, robot, teach, Mesh};
use wasm_bindgen::prelude::*;
use wasm_bindgen_test::*;

wasm_bindgen_test_configure!(run_in_browser);

const DICT: &[u8] = include_bytes!("../../www/assets/dictionary.json");
const DEMOS: &str = include_str!("../../www/assets/demos.json");
const SOUP: &[u8] = include_bytes!("../../www/assets/meshes/ycb/tomato_soup_can.ply");
const MUG: &[u8] = include_bytes!("../../www/assets/mug_snapshot.pcd");
const MUG_CAMERA: [f64; 7] = [0.15, 0.0, 0.75, 0.199262, -0.67845, 0.67845, -0.199262];

/// The message of a JsError as JavaScript sees it.
fn message(e: JsError) -> String {
    let v: JsValue = e.into();
    js_sys::Reflect::get(&v, &"message".into())
        .ok()
        .and_then(|m| m.as_string())
        .unwrap_or_default()
}

#[wasm_bindgen_test]
fn about_says_what_this_build_does() {
    let v: serde_json::Value = serde_json::from_str(&about()).unwrap();
    assert_eq!(v["dictionary_version"], 1);
    assert_eq!(v["fit"], fit::AVAILABLE);
}

#[wasm_bindgen_test]
fn a_snapshot_loads_to_flat_arrays() {
    let g = load_geometry(MUG, "mug.pcd").unwrap();
    assert_eq!(
        (g.kind(), g.width(), g.height()),
        ("cloud".to_string(), 640, 480)
    );
    assert_eq!(g.positions().len(), 3 * g.count());
    assert!(g.colors().is_none());
}

#[wasm_bindgen_test]
fn bad_files_throw_errors_with_the_core_message() {
    let e = load_geometry(b"hello\n", "notes.pcd").err().unwrap();
    let m = message(e);
    assert!(m.starts_with("format: notes.pcd"), "{m}");
    let e = Dict::parse(
        br#"{"format": "protograsp-dictionary", "version": 2}"#,
        "v2.json",
    )
    .err()
    .unwrap();
    assert!(message(e).contains("version"));
    let e = Mesh::load(MUG, "mug.pcd").err().unwrap();
    assert!(message(e).contains("point cloud"));
}

#[wasm_bindgen_test]
fn dictionary_json_and_postcard() {
    let d = Dict::parse(DICT, "dictionary.json").unwrap();
    assert_eq!(d.length(), 7);
    let pc = d.to_postcard().unwrap();
    let back = Dict::parse(&pc, "d.postcard").unwrap();
    assert_eq!(back.summary(), d.summary());
    assert_eq!(d.points(0).unwrap().len() % 3, 0);
    assert!(d.points(99).is_err());
}

#[wasm_bindgen_test]
fn kinematics_for_drawing() {
    let info: serde_json::Value = serde_json::from_str(&robot::arm_info().unwrap()).unwrap();
    let n = info["links"].as_array().unwrap().len();
    assert_eq!(robot::arm_link_poses(&[0.0; 7]).unwrap().len(), 7 * n);
    assert!(robot::arm_link_poses(&[0.0; 6]).is_err());
    assert_eq!(robot::hand_boxes("parallel", 0.0, None).unwrap().len(), 100);
    assert!(robot::hand_link_poses("cylindric", 1.0, Some(1.0)).is_ok());
}

#[wasm_bindgen_test]
fn teach_check_of_a_shipped_demo() {
    let set = protograsp::grasp::DemoSet::from_json(DEMOS).unwrap();
    let demo = set
        .demos
        .iter()
        .find(|d| d.object.ends_with("tomato_soup_can.obj"))
        .unwrap();
    let soup = Mesh::load(SOUP, "tomato_soup_can.ply").unwrap();
    let json = serde_json::to_string(demo).unwrap();
    let chk: serde_json::Value =
        serde_json::from_str(&teach::teach_check(&soup, &json).unwrap()).unwrap();
    assert_eq!(chk["ok"], true);
    let c: serde_json::Value =
        serde_json::from_str(&teach::teach_candidates(&soup, &json, 0).unwrap()).unwrap();
    assert_eq!(c.as_array().unwrap().len(), 3);
}

#[wasm_bindgen_test]
fn progress_callback_reports_and_cancels() {
    // A callback that records its calls in a global array and asks to stop at once.
    let cb = js_sys::Function::new_with_args(
        "stage, done, total",
        "(globalThis.pgCalls ||= []).push([stage, done, total]); return true;",
    );
    let e = fit::fit(MUG, "mug.pcd", DICT, Some(MUG_CAMERA.to_vec()), 0, Some(cb))
        .err()
        .unwrap();
    let m = message(e);
    assert!(m.starts_with("cancelled"), "{m}");
    let calls =
        js_sys::Array::from(&js_sys::Reflect::get(&js_sys::global(), &"pgCalls".into()).unwrap());
    assert!(calls.length() >= 1);
    let first = js_sys::Array::from(&calls.get(0));
    assert!(first.get(0).as_string().is_some());
}

#[wasm_bindgen_test]
fn fit_in_the_browser() {
    let cb = js_sys::Function::new_with_args("stage, done, total", "return false;");
    let json = fit::fit(MUG, "mug.pcd", DICT, Some(MUG_CAMERA.to_vec()), 0, Some(cb)).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["prototypes"].as_array().unwrap().len(), 7);
    let best = &v["best"];
    assert!(best.is_object(), "{}", v["reason"]);
    assert_eq!(best["joints"].as_array().unwrap().len(), 7);
    assert!(best["wrist_pose"]["quaternion_wxyz"].is_array());
}

/// The browser plans the rendered mug exactly as the native build does (the JSON text the
/// native test records in `tests/data/mug_plan.json`, byte for byte).
#[wasm_bindgen_test]
fn plan_in_the_browser_equals_the_native_plan() {
    let native = include_str!("data/mug_plan.json");
    let json = protograsp_web::plan::plan_grasp(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        Some(MUG_CAMERA.to_vec()),
        0,
        None,
        None,
        None,
    )
    .unwrap();
    assert!(json == native, "browser plan differs from the native one");
}

/// The page's two-worker plan rests on this: the browser's fallback fit (what the second
/// worker computes) is the native one byte for byte (`tests/data/mug_wide_fit.postcard`,
/// recorded by the native test `the_plan_in_steps_is_the_plan`), and the first step of the
/// plan in steps is the native plan when the standard fit holds.
#[wasm_bindgen_test]
fn the_fallback_fit_in_the_browser_equals_the_native_one() {
    use protograsp::progress::Silent;
    let native = include_bytes!("data/mug_wide_fit.postcard");
    let camera = Some(MUG_CAMERA.to_vec());
    let wide = protograsp_web::plan::fallback_impl(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        camera.clone(),
        0,
        None,
        "wide",
        &Silent,
    )
    .unwrap();
    assert!(
        wide == native,
        "the browser's wide fit differs from the native one"
    );
    let first = protograsp_web::plan::plan_start_impl(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        camera,
        0,
        None,
        None,
        &Silent,
    )
    .unwrap();
    assert_eq!(
        first,
        protograsp_web::plan::Staged::Done(include_str!("data/mug_plan.json").to_string())
    );
}
