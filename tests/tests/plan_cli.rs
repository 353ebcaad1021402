//! `protograsp plan --json` prints the plan the browser makes, byte for byte: on the shipped
//! rendered mug snapshot its `choice` is `web/tests/data/mug_plan.json`, the recorded native
//! plan the browser's wasm-bindgen test and the end-to-end test compare the page with. Bad
//! start joints are refused with a message and a non-zero exit code. On a two-object scene
//! `--target` chooses the object planned on.
//!
//! The binary is looked up next to this test's executable (built by `cargo test --workspace`
//! or `cargo build`); the test says so and passes without checking when it is missing.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

const CAMERA: &str = "--camera-pose=0.15,0.0,0.75,0.199262,-0.67845,0.67845,-0.199262";

#[test]
fn the_cli_plans_the_mug_as_the_browser_does() {
    let Some(bin) = protograsp_tests::workspace_bin("protograsp") else {
        eprintln!("skipping: the protograsp binary is not built next to this test");
        return;
    };
    let out = Command::new(&bin)
        .arg("plan")
        .arg(root().join("www/assets/mug_snapshot.pcd"))
        .arg("--dict")
        .arg(root().join("www/assets/dictionary.json"))
        .args([CAMERA, "--seed", "0", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let recorded = std::fs::read_to_string(root().join("web/tests/data/mug_plan.json")).unwrap();
    assert!(
        text.trim_end() == format!("{{\"choice\":{recorded}}}"),
        "`protograsp plan --json` differs from web/tests/data/mug_plan.json (re-bless it with PROTOGRASP_BLESS=1 cargo test -p protograsp-web after a deliberate change)"
    );
    let bad = Command::new(&bin)
        .arg("plan")
        .arg(root().join("www/assets/mug_snapshot.pcd"))
        .arg("--dict")
        .arg(root().join("www/assets/dictionary.json"))
        .args(["--start", "0,0,0", "--json"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("--start") && err.contains("7 numbers"),
        "{err}"
    );
}

/// A two-object snapshot: the first scene with two objects that `protograsp scenes generate`
/// draws from the default pool (rendered with the Kinect model, as `evaluate` sees it), with
/// its camera pose and the two true objects: their centres and their mesh vertices at their
/// poses (base frame).
struct TwoObjects {
    snapshot: PathBuf,
    camera: String,
    centres: [[f64; 3]; 2],
    surfaces: [Vec<protograsp::geometry::DVec3>; 2],
}

fn two_objects(bin: &std::path::Path) -> TwoObjects {
    let out = std::env::temp_dir().join(format!("protograsp-plan-cli-{}", std::process::id()));
    let gen = Command::new(bin)
        .args(["scenes", "generate", "--pool"])
        .arg(root().join("data/pools/default.json"))
        .args([
            "--seed",
            "0",
            "--count",
            "1",
            "--objects",
            "2",
            "--split",
            "dev",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        gen.status.success(),
        "{}",
        String::from_utf8_lossy(&gen.stderr)
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dev.json")).unwrap()).unwrap();
    let s = &file["scenes"][0];
    let num = |v: &serde_json::Value| v.as_f64().expect("a number");
    let object = |o: &serde_json::Value| {
        let p: Vec<f64> = o["pose"].as_array().unwrap().iter().map(num).collect();
        assert_eq!(num(&o["scale"]), 1.0);
        let pose =
            protograsp::Pose::try_from_parts([p[0], p[1], p[2]], [p[3], p[4], p[5], p[6]]).unwrap();
        let mesh =
            protograsp::io::read_mesh_file(&out.join(o["object"].as_str().unwrap())).unwrap();
        let surface = mesh
            .vertices
            .iter()
            .map(|v| pose.transform_point(*v))
            .collect();
        ([p[0], p[1], p[2]], surface)
    };
    let (a, sa) = object(s);
    let (b, sb) = object(&s["others"][0]);
    let camera: Vec<String> = s["camera_pose"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.to_string())
        .collect();
    TwoObjects {
        snapshot: out.join(s["snapshot"].as_str().expect("snapshot written")),
        camera: format!("--camera-pose={}", camera.join(",")),
        centres: [a, b],
        surfaces: [sa, sb],
    }
}

/// Which of the two true objects a grasp is on: the one whose surface (mesh vertices) is
/// nearest the fitted part's position.
fn object_of(plan: &serde_json::Value, s: &TwoObjects) -> usize {
    let p = &plan["part_pose"]["position"];
    let x = protograsp::geometry::DVec3::new(
        p[0].as_f64().unwrap(),
        p[1].as_f64().unwrap(),
        p[2].as_f64().unwrap(),
    );
    let d = |k: usize| {
        s.surfaces[k]
            .iter()
            .map(|v| v.distance(x))
            .fold(f64::INFINITY, f64::min)
    };
    usize::from(d(1) < d(0))
}

fn plan_json(
    bin: &std::path::Path,
    s: &TwoObjects,
    target: Option<&[f64; 3]>,
) -> serde_json::Value {
    let mut c = Command::new(bin);
    c.arg("plan")
        .arg(&s.snapshot)
        .arg("--dict")
        .arg(root().join("www/assets/dictionary.json"))
        .args([s.camera.as_str(), "--seed", "0", "--json"]);
    if let Some(t) = target {
        c.arg(format!("--target={},{},{}", t[0], t[1], t[2]));
    }
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()["choice"].clone()
}

/// `protograsp plan --target x,y,z` plans on the object at that point: on a two-object scene
/// the plan without a target is on one object, with the other object's centre as the target
/// the chosen grasp and every candidate are on the other one. A target that is not a point
/// is refused.
#[test]
fn the_target_chooses_the_object_planned_on() {
    let Some(bin) = protograsp_tests::workspace_bin("protograsp") else {
        eprintln!("skipping: the protograsp binary is not built next to this test");
        return;
    };
    let s = two_objects(&bin);
    let free = plan_json(&bin, &s, None);
    let on = object_of(&free["grasp"], &s);
    let other = 1 - on;
    let aimed = plan_json(&bin, &s, Some(&s.centres[other]));
    assert!(aimed["grasp"].is_object(), "{}", aimed["reasons"]);
    assert_eq!(
        object_of(&aimed["grasp"], &s),
        other,
        "the plan with --target is not on the targeted object"
    );
    let cands = aimed["candidates"].as_array().unwrap();
    assert!(!cands.is_empty());
    for c in cands {
        assert_eq!(object_of(&c["preview"]["plan"], &s), other);
    }
    // The planner's own choice, targeted, is the same object again.
    let same = plan_json(&bin, &s, Some(&s.centres[on]));
    assert_eq!(object_of(&same["grasp"], &s), on);
    let bad = Command::new(&bin)
        .arg("plan")
        .arg(&s.snapshot)
        .arg("--dict")
        .arg(root().join("www/assets/dictionary.json"))
        .args(["--target", "0.5,0.1", "--json"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("--target") && err.contains("x,y,z"), "{err}");
    let _ = std::fs::remove_dir_all(s.snapshot.parent().and_then(|p| p.parent()).unwrap());
}
