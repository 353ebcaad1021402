//! Native tests of the plain Rust twins of the exports (the wasm side is tested in a real
//! browser by `tests/wasm.rs`).

use crate::dict::Dict;
use crate::geometry::{check_len, load_impl, Mesh};
use crate::robot::{
    arm, arm_ik_impl, arm_info_impl, hand_boxes_impl, hand_link_poses_impl, robot_visuals_impl,
};
use crate::teach::{candidates_impl, check_impl, place_impl, rois_impl, Learner};

fn parse_clusters(s: &str) -> Result<(), protograsp::Error> {
    protograsp::learn::LearnParams::default().set_clusters(s)
}
use crate::{fit, MAX_BYTES};
use protograsp::grasp::DemoSet;
use protograsp::progress::{Counter, Silent};
use protograsp::ErrorKind;
use std::sync::atomic::Ordering;

const DICT: &[u8] = include_bytes!("../../www/assets/dictionary.json");
const DEMOS: &str = include_str!("../../www/assets/demos.json");
const SOUP: &[u8] = include_bytes!("../../www/assets/meshes/ycb/tomato_soup_can.ply");
const MUG: &[u8] = include_bytes!("../../www/assets/mug_snapshot.pcd");
const MUG_CAMERA: [f64; 7] = [0.15, 0.0, 0.75, 0.199262, -0.67845, 0.67845, -0.199262];

#[test]
fn similarity_of_a_cloud_with_itself_is_one() {
    let pcd = b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA ascii\n0 0 0\n0.01 0 0\n0 0.01 0\n";
    let s = crate::similarity_impl(pcd, "a.pcd", pcd, "b.pcd", 0.01, 0, 0).unwrap();
    assert!((s - 1.0).abs() < 1e-9);
}

#[test]
fn clouds_keep_finite_points_and_colours() {
    let pcd = b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 2\nPOINTS 4\nDATA ascii\n0 0 1 16711680\nnan nan nan 0\n0.5 0 1 65280\n0 0.5 2 255\n";
    let g = load_impl(pcd, "organised.pcd").unwrap();
    assert_eq!(
        (g.kind(), g.count(), g.total(), g.width(), g.height()),
        ("cloud".to_string(), 3, 4, 2, 2)
    );
    assert_eq!(g.positions().len(), 9);
    assert_eq!(g.colors().unwrap(), vec![255, 0, 0, 0, 255, 0, 0, 0, 255]);
    assert_eq!(g.bounds(), vec![0.0, 0.0, 1.0, 0.5, 0.5, 2.0]);
    let g = load_impl(MUG, "mug.pcd").unwrap();
    assert_eq!((g.width(), g.height(), g.count()), (640, 480, 215_520));
    assert!(g.colors().is_none());
}

#[test]
fn meshes_give_a_triangle_soup() {
    let obj = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
    let g = load_impl(obj, "square.obj").unwrap();
    assert_eq!(g.kind(), "mesh");
    assert_eq!(g.triangles().len(), 18);
    assert!(g.triangle_normals().chunks(3).all(|n| n == [0.0, 0.0, 1.0]));
    let m = Mesh::load_impl(SOUP, "tomato_soup_can.ply").unwrap();
    assert_eq!(m.faces(), 15728);
}

#[test]
fn bad_input_is_an_error_naming_the_file() {
    let e = load_impl(b"hello, not a cloud\n", "notes.pcd")
        .err()
        .unwrap();
    assert!(e.message().contains("notes.pcd"), "{e}");
    let e = load_impl(b"", "empty.ply").err().unwrap();
    assert_eq!(e.kind(), ErrorKind::Empty);
    let nan = b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\nnan nan nan\n";
    let e = load_impl(nan, "nan.pcd").err().unwrap();
    assert_eq!(e.kind(), ErrorKind::Empty);
    assert!(e.message().contains("nan.pcd"));
    assert!(check_len(MAX_BYTES, "ok").is_ok());
    let e = check_len(MAX_BYTES + 1, "huge.pcd").unwrap_err();
    assert!(
        e.message().contains("huge.pcd") && e.message().contains("200 MB"),
        "{e}"
    );
    // Truncations of a real file never panic.
    for cut in (0..MUG.len()).step_by(MUG.len() / 97) {
        let _ = load_impl(&MUG[..cut], "mug.pcd");
    }
    assert!(Mesh::load_impl(MUG, "mug.pcd").is_err());
}

#[test]
fn dictionaries_round_trip_and_refuse_other_versions() {
    let d = Dict::parse_impl(DICT, "dictionary.json").unwrap();
    let s = d.summary_value();
    assert_eq!(s["prototypes"].as_array().unwrap().len(), 7);
    assert_eq!(s["candidates"].as_array().unwrap().len(), 114);
    assert_eq!(s["embeddings"][0]["coords"].as_array().unwrap().len(), 81);
    // The pinches' embedding comes last, with its prototype.
    assert_eq!(s["embeddings"][2]["grip"], "tips");
    assert_eq!(
        s["embeddings"][2]["group"],
        "parallel preshape, fingertip pinches"
    );
    assert_eq!(s["embeddings"][0]["group"], "parallel preshape");
    assert_eq!(s["embeddings"][2]["coords"].as_array().unwrap().len(), 12);
    assert_eq!(s["prototypes"][5]["grip"], "tips");
    // The wide pinches' own embedding and prototype (the 75-degree demos).
    assert_eq!(
        s["embeddings"][3]["group"],
        "parallel preshape, fingertip pinches, opened 75 deg"
    );
    assert_eq!(s["embeddings"][3]["coords"].as_array().unwrap().len(), 6);
    assert_eq!(s["prototypes"][6]["grip"], "tips");
    assert_eq!(s["prototypes"][6]["opening"], 75f64.to_radians());
    assert_eq!(s["prototypes"][0]["grip"], "pads");
    assert_eq!(
        s["prototypes"][0]["finger_boxes"].as_array().unwrap().len(),
        100
    );
    assert_eq!(
        s["prototypes"][0]["wrist_in_part"]
            .as_array()
            .unwrap()
            .len(),
        7
    );
    let pc = d.dict.to_postcard().unwrap();
    assert!(pc.len() < DICT.len());
    let back = Dict::parse_impl(&pc, "dictionary.postcard").unwrap();
    assert_eq!(back.dict, d.dict);
    let e = Dict::parse_impl(
        br#"{"format": "protograsp-dictionary", "version": 99}"#,
        "old.json",
    )
    .err()
    .unwrap();
    assert_eq!(e.kind(), ErrorKind::Version);
    assert!(e.message().contains("old.json"));
    let e = Dict::parse_impl(b"{\"format\": \"something else\"}", "x.json")
        .err()
        .unwrap();
    assert_eq!(e.kind(), ErrorKind::Format);
    assert!(Dict::parse_impl(b"\x00\x01\x02", "x.bin").is_err());
    assert!(Dict::parse_impl(&pc[..pc.len() / 2], "cut.bin").is_err());
    assert!(Dict::parse_impl(b"{\xff", "bad.json").is_err());
}

#[test]
fn robot_kinematics_for_drawing() {
    let info = arm_info_impl().unwrap();
    assert_eq!(info["joints"].as_array().unwrap().len(), 7);
    let links = info["links"].as_array().unwrap().len();
    assert_eq!(links, 9);
    let a = arm().unwrap();
    let q = a.mid_configuration();
    let poses = a.link_poses(&q).unwrap();
    assert_eq!(poses.len(), links);
    // IK of the wrist at a reachable flange pose comes back to it.
    let flange = a.forward(&[0.3, 0.6, 0.0, -1.2, 0.0, 1.0, 0.2]).unwrap();
    let wrist = flange.mul_pose(&protograsp::kinematics::FLANGE_TO_PALM);
    let w = crate::geometry::pose7(&wrist);
    let sol = arm_ik_impl(&w, None, 0).unwrap();
    let back = a.forward(&sol).unwrap();
    assert!((back.t - flange.t).length() < 1e-3 && back.angle_to(&flange) < 1e-2);
    assert!(arm_ik_impl(&[5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], None, 0).is_err());
    assert!(arm_ik_impl(&[0.0; 3], None, 0).is_err());
    let h = hand_link_poses_impl("cylindric", 0.0, None).unwrap();
    assert!(h["links"].as_array().unwrap().len() >= 10);
    assert_eq!(h["joints"].as_object().unwrap().len(), 8);
    // Opened 75 degrees, the proximal joints stand at -75 degrees at the preshape.
    let wide = 75f64.to_radians();
    let w = hand_link_poses_impl("parallel", 0.0, Some(wide)).unwrap();
    assert!((w["joints"]["sdh_finger_12_joint"].as_f64().unwrap() + wide).abs() < 1e-12);
    assert_eq!(hand_boxes_impl("parallel", 0.5, None).unwrap().len(), 100);
    // The wide preshape's boxes are the core's (finger 1's distal box first after the palm's
    // and finger 1's knuckle and proximal boxes).
    let boxes = hand_boxes_impl("parallel", 0.0, Some(wide)).unwrap();
    let core = protograsp::kinematics::Sdh::new()
        .unwrap()
        .finger_boxes_opened(protograsp::grasp::Preshape::Parallel, wide)
        .unwrap();
    assert!((boxes[30] - core[2].pose.t.x).abs() < 1e-12);
    assert!(hand_boxes_impl("parallel", 1.5, None).is_err());
    assert!(hand_boxes_impl("parallel", 0.0, Some(2.0)).is_err());
    assert!(hand_boxes_impl("pinch", 0.0, None).is_err());
    let v = robot_visuals_impl().unwrap();
    assert_eq!(v["arm"]["iiwa_link_3"][0]["shape"]["mesh"], "link_3.stl");
    assert_eq!(v["hand"]["sdh_palm_link"][0]["shape"]["mesh"], "palm.stl");
}

#[test]
fn teach_helpers_on_a_shipped_demo() {
    let set = DemoSet::from_json(DEMOS).unwrap();
    let demo = set
        .demos
        .iter()
        .find(|d| d.object.ends_with("tomato_soup_can.obj"))
        .unwrap();
    let json = serde_json::to_string(demo).unwrap();
    let soup = Mesh::load_impl(SOUP, "tomato_soup_can.ply").unwrap();
    let r = rois_impl(demo.preshape.name()).unwrap();
    assert_eq!(r.as_array().unwrap().len(), 3);
    let c = candidates_impl(&soup.mesh, &json, 0).unwrap();
    let counts: Vec<u64> = c
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["count"].as_u64().unwrap())
        .collect();
    assert!(counts.iter().all(|&n| n > 100), "{counts:?}");
    assert_eq!(
        c[0]["points"].as_array().unwrap().len() as u64,
        3 * counts[0]
    );
    let chk = check_impl(&soup.mesh, &json).unwrap();
    assert_eq!(chk["ok"], true, "{chk}");
    // A hand far from the object cuts nothing: a clear error, not a panic.
    let mut far = demo.clone();
    far.wrist_pose.t.z += 1.0;
    let e = candidates_impl(&soup.mesh, &serde_json::to_string(&far).unwrap(), 0)
        .err()
        .unwrap();
    assert_eq!(e.kind(), ErrorKind::Empty);
    assert!(check_impl(&soup.mesh, "{").is_err());
    let placement = serde_json::json!({
        "id": "p", "object": demo.object, "object_pose": demo.object_pose, "preshape": "parallel",
        "target": [0.595, -0.0075, 0.06], "approach": [-1.0, 0.0, 0.0], "closing_axis": [0.0, 1.0, 0.0]
    });
    let p = place_impl(&soup.mesh, &placement.to_string()).unwrap();
    assert_eq!(p["check"]["ok"], true, "{p}");
}

#[test]
fn learner_needs_every_mesh_and_cancels() {
    assert!(
        parse_clusters("").is_ok()
            && parse_clusters("auto").is_ok()
            && parse_clusters("parallel=2").is_ok()
    );
    assert!(
        parse_clusters("parallel=0").is_err()
            && parse_clusters("pinch=2").is_err()
            && parse_clusters("x").is_err()
    );
    let set = DemoSet::from_json(DEMOS).unwrap();
    let soup: Vec<_> = set
        .demos
        .iter()
        .filter(|d| d.object.ends_with("tomato_soup_can.obj") && d.preshape.name() == "parallel")
        .take(2)
        .cloned()
        .collect();
    let small = serde_json::to_string(&DemoSet {
        demos: soup,
        ..set.clone()
    })
    .unwrap();
    let mut l = Learner::default();
    assert_eq!(
        l.missing_impl(&small).unwrap(),
        vec!["meshes/ycb/tomato_soup_can.obj".to_string()]
    );
    assert_eq!(
        l.learn_impl(&small, 0, "", 2, &Silent)
            .err()
            .unwrap()
            .kind(),
        ErrorKind::Mismatch
    );
    l.add_impl(
        "meshes/ycb/tomato_soup_can.obj",
        SOUP,
        Some("tomato_soup_can.ply"),
    )
    .unwrap();
    assert!(l.missing_impl(&small).unwrap().is_empty());
    let c = Counter::default();
    c.cancel.store(true, Ordering::Relaxed);
    assert_eq!(
        l.learn_impl(&small, 0, "", 2, &c).err().unwrap().kind(),
        ErrorKind::Cancelled
    );
    let json = l.learn_impl(&small, 0, "parallel=2", 2, &Silent).unwrap();
    let d = Dict::parse_impl(json.as_bytes(), "learned.json").unwrap();
    assert_eq!(d.dict.prototypes.len(), 2);
}

#[test]
fn fit_reports_in_the_cli_json_form() {
    // One prototype keeps this quick in a debug build.
    let mut d = Dict::parse_impl(DICT, "dictionary.json").unwrap().dict;
    d.prototypes.truncate(1);
    let one = d.to_json();
    let v = fit::fit_impl(
        MUG,
        "mug.pcd",
        one.as_bytes(),
        Some(MUG_CAMERA.to_vec()),
        0,
        &Silent,
    )
    .unwrap();
    assert!(v.get("best").is_some() && v.get("reason").is_some(), "{v}");
    assert_eq!(v["prototypes"].as_array().unwrap().len(), 1);
    assert_eq!(v["view"]["cloud_to_base"].as_array().unwrap().len(), 7);
    assert_eq!(v["view"]["camera_pose_estimated"], false);
    if !v["best"].is_null() {
        assert_eq!(v["best"]["joints"].as_array().unwrap().len(), 7);
        assert!(v["best"]["hand_joints"].is_object());
    }
    let c = Counter::default();
    c.cancel.store(true, Ordering::Relaxed);
    assert_eq!(
        fit::fit_impl(
            MUG,
            "mug.pcd",
            one.as_bytes(),
            Some(MUG_CAMERA.to_vec()),
            0,
            &c
        )
        .err()
        .unwrap()
        .kind(),
        ErrorKind::Cancelled
    );
    let e = fit::fit_impl(SOUP, "soup.ply", one.as_bytes(), None, 0, &Silent)
        .err()
        .unwrap();
    assert_eq!(e.kind(), ErrorKind::Mismatch);
    let e = fit::fit_impl(
        MUG,
        "mug.pcd",
        one.as_bytes(),
        Some(vec![0.0; 6]),
        0,
        &Silent,
    )
    .err()
    .unwrap();
    assert!(e.message().contains("camera pose"), "{e}");
    let (view, pts, labels) = fit::prepare_impl(MUG, "mug.pcd", Some(MUG_CAMERA.to_vec())).unwrap();
    assert_eq!(pts.len() / 3, labels.len());
    assert_eq!(view["objects"].as_array().unwrap().len(), 1);
}

/// The one-call plan of the shipped mug snapshot (seed 0, default start, any object).
fn mug_plan() -> String {
    crate::plan::plan_impl(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        Some(MUG_CAMERA.to_vec()),
        0,
        None,
        None,
        &Silent,
    )
    .unwrap()
}

/// `bytes` equal `tests/data/<file>`, the record the browser tests (`tests/wasm.rs`) compare
/// their own output with; `PROTOGRASP_BLESS=1` rewrites it first, after a deliberate change.
fn assert_recorded(file: &str, bytes: &[u8], what: &str) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(file);
    if std::env::var("PROTOGRASP_BLESS").as_deref() == Ok("1") {
        std::fs::write(&path, bytes).unwrap();
    }
    assert!(
        std::fs::read(&path).unwrap() == bytes,
        "{what} differs from {} (PROTOGRASP_BLESS=1 to rewrite after a deliberate change)",
        path.display()
    );
}

/// The plan of the shipped mug snapshot as the native build makes it: `tests/data/mug_plan.json`,
/// which the browser test compares its own plan with byte for byte.
#[test]
fn the_native_plan_of_the_mug_is_the_recorded_one() {
    let json = mug_plan();
    let choice: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(choice["verdict"], "grasp", "{}", choice["reasons"]);
    assert!(choice["motion"]["moves"]
        .as_array()
        .is_some_and(|m| !m.is_empty()));
    assert!(!choice["candidates"].as_array().unwrap().is_empty());
    assert_recorded("mug_plan.json", json.as_bytes(), "the native plan");
    // Wrong start joints are refused with a message.
    let e = crate::plan::plan_impl(
        MUG,
        "mug.pcd",
        DICT,
        None,
        0,
        Some(vec![0.0; 6]),
        None,
        &Silent,
    )
    .unwrap_err();
    assert!(e.to_string().contains("start joints"), "{e}");
    // So is a target that is not a point.
    let e = crate::plan::plan_impl(
        MUG,
        "mug.pcd",
        DICT,
        None,
        0,
        None,
        Some(vec![0.6, 0.0]),
        &Silent,
    )
    .unwrap_err();
    assert!(e.to_string().contains("target: expected 3 numbers"), "{e}");
}

/// The plan in steps as the page's two workers make it: the first step on the mug is the
/// one-call plan (its standard fit holds), the second worker's fits decode to the core's
/// fallback plans, and resuming without a waiting plan or with bytes that are not plans is
/// refused with a message. (That the steps and the one call agree when the fallbacks run is
/// tested natively on a scene that needs them, `the_plan_in_steps_with_fits_made_elsewhere_is_the_plan`
/// in the CLI, and in the page by `tests/e2e/viewer.mjs` on three such snapshots.)
#[test]
fn the_plan_in_steps_is_the_plan() {
    use crate::plan::{fallback_impl, plan_resume_impl, plan_start_impl, Made, Staged};
    let one = mug_plan();
    let first = plan_start_impl(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        Some(MUG_CAMERA.to_vec()),
        0,
        None,
        None,
        &Silent,
    )
    .unwrap();
    assert_eq!(first, Staged::Done(one));
    let bytes = fallback_impl(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        Some(MUG_CAMERA.to_vec()),
        0,
        None,
        "wide",
        &Silent,
    )
    .unwrap();
    let plans: Vec<protograsp::fit::GraspPlan> = postcard::from_bytes(&bytes).unwrap();
    let cloud = crate::fit::snapshot(MUG, "mug_snapshot.pcd").unwrap();
    let pose = crate::fit::camera(Some(MUG_CAMERA.to_vec())).unwrap();
    let scene = protograsp::fit::prepare_snapshot(&cloud, pose, &Default::default()).unwrap();
    let dict =
        protograsp::dictionary::Dictionary::from_json(std::str::from_utf8(DICT).unwrap()).unwrap();
    let robot = protograsp::plan::Robot::iiwa7_sdh().unwrap();
    let core = protograsp::plan::fallback_plans(
        &scene,
        &dict,
        &robot,
        &Default::default(),
        protograsp::plan::FitKind::Wide,
        &Silent,
    )
    .unwrap();
    assert!(!plans.is_empty());
    assert_eq!(plans, core);
    // The next fit here reuses what the first built of the snapshot: still the core's plans.
    let retry = fallback_impl(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        Some(MUG_CAMERA.to_vec()),
        0,
        None,
        "retry",
        &Silent,
    )
    .unwrap();
    let retry: Vec<protograsp::fit::GraspPlan> = postcard::from_bytes(&retry).unwrap();
    let kind = protograsp::plan::FitKind::Retry;
    let fresh =
        protograsp::plan::fallback_plans(&scene, &dict, &robot, &Default::default(), kind, &Silent);
    assert_eq!(retry, fresh.unwrap());
    // Recorded for the browser test, which checks the wasm build's fit gives the same bytes.
    assert_recorded("mug_wide_fit.postcard", &bytes, "the wide fit");
    // Previewed in two shares (one per worker): joined, the core's previews of those plans.
    let start = protograsp::plan::start_joints(None).unwrap();
    let opts = protograsp::plan::PlanOptions::default();
    let wide = protograsp::plan::FitKind::Wide;
    let share = |i| {
        let b = crate::plan::preview_share_impl("wide", &bytes, i, 2, None).unwrap();
        postcard::from_bytes::<protograsp::plan::Previewed>(&b).unwrap()
    };
    let joined = protograsp::plan::Previewed::join(vec![share(0), share(1)]).unwrap();
    let made = protograsp::plan::preview_plans(&scene, &robot, &start, &opts, wide, &core);
    assert_eq!(joined, made.unwrap());
    let e = plan_resume_impl("wide", Made::Plans(&bytes)).unwrap_err();
    assert!(e.to_string().contains("no plan is waiting"), "{e}");
    let e = plan_resume_impl("wide", Made::Plans(&[1, 2, 3])).unwrap_err();
    assert!(e.to_string().contains("the wide fit's plans"), "{e}");
    let e = plan_resume_impl("retry", Made::Previews(vec![bytes.clone()])).unwrap_err();
    assert!(e.to_string().contains("the retry fit's plans"), "{e}");
    let e = crate::plan::preview_share_impl("wide", &bytes, 2, 2, None).unwrap_err();
    assert!(e.to_string().contains("preview share 2 of 2"), "{e}");
    let e = fallback_impl(
        MUG,
        "mug_snapshot.pcd",
        DICT,
        None,
        0,
        None,
        "standard",
        &Silent,
    )
    .unwrap_err();
    assert!(e.to_string().contains("\"wide\" or \"retry\""), "{e}");
}
