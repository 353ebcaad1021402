//! Native tests of the page's simulation: the shipped mug plan graded on the true mug (the
//! grade the page must show, recorded), and the completed-object path on the same snapshot.

use super::*;
use protograsp::geometry::DVec3;
use protograsp::plan::GraspChoice;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(p: &str) -> Vec<u8> {
    std::fs::read(root().join(p)).unwrap_or_else(|e| panic!("{p}: {e}"))
}

/// The rendered mug's pose (`www/assets/README.md`), mass and friction (`data/scenes/novel.json`).
pub const MUG_POSE: [f64; 7] = [0.6, 0.0, 0.040652, 1.0, 0.0, 0.0, 0.0];
const MUG_MASS: f64 = 0.118;
const MUG_FRICTION: f64 = 0.5;
const MUG_CAMERA: [f64; 7] = [0.15, 0.0, 0.75, 0.199262, -0.67845, 0.67845, -0.199262];

fn mug_execution() -> (GraspChoice, String) {
    let plan = read("web/tests/data/mug_plan.json");
    let choice: GraspChoice = serde_json::from_slice(&plan).unwrap();
    let exec = serde_json::json!({"grasp": choice.grasp, "motion": choice.motion}).to_string();
    (choice, exec)
}

/// The grade of the recorded mug plan (`web/tests/data/mug_plan.json`, the page's plan of
/// `www/assets/mug_snapshot.pcd`) on the true mug: `web/tests/data/mug_grade.json`, which the
/// end-to-end test compares with the outcome the page shows after "simulate".
/// `PROTOGRASP_BLESS=1` rewrites it after a deliberate change (of the plan or the engine).
#[test]
fn the_mug_plan_grades_as_recorded_on_the_true_mug() {
    let (choice, exec) = mug_execution();
    let mesh = read("www/assets/meshes/ycb-novel/mug.ply");
    let coll = read("www/assets/meshes/ycb-novel/mug_collision.obj");
    let sim = simulate_mesh_impl(
        &exec,
        None,
        &mesh,
        "mug.ply",
        Some((&coll, "mug_collision.obj")),
        &MUG_POSE,
        MUG_MASS,
        MUG_FRICTION,
    )
    .unwrap();
    assert_eq!(sim.object, "mesh");
    assert!(sim.approach_samples > 10, "{}", sim.approach_samples);
    assert_eq!(sim.frames.len(), sim.grade.trace.len());
    // While the object settles it stays where it was placed (it rests on the table).
    let f0 = &sim.frames[0];
    let placed = DVec3::new(MUG_POSE[0], MUG_POSE[1], MUG_POSE[2]);
    let at = DVec3::new(f0.object[0], f0.object[1], f0.object[2]);
    assert!((at - placed).length() < 0.01, "{:?}", f0.object);
    // The drawn palm ends the approach at the plan's grasp joints' palm.
    let arm = Chain::iiwa7().unwrap();
    let motion = choice.motion.as_ref().unwrap();
    let grasp_palm = protograsp_grade::palm_pose(&arm, &motion.grasp).unwrap();
    let close = sim
        .frames
        .iter()
        .find(|f| f.phase == Phase::Close)
        .expect("a closing phase");
    let p = DVec3::new(close.palm[0], close.palm[1], close.palm[2]);
    // (its height is the engine's, in f32)
    assert!(
        (p - grasp_palm.t).length() < 1e-6,
        "{p} vs {}",
        grasp_palm.t
    );

    let json = serde_json::to_string_pretty(&sim.grade).unwrap();
    let path = root().join("web/tests/data/mug_grade.json");
    if std::env::var("PROTOGRASP_BLESS").as_deref() == Ok("1") {
        std::fs::write(&path, &json).unwrap();
    }
    let recorded = std::fs::read_to_string(&path).unwrap();
    assert!(
        recorded == json,
        "the grade differs from {} (outcome now {:?}: {}); PROTOGRASP_BLESS=1 to rewrite after a deliberate change",
        path.display(),
        sim.grade.outcome,
        sim.grade.reason
    );
}

#[test]
fn the_completed_mug_is_where_the_mug_is_and_simulates() {
    let (_, exec) = mug_execution();
    let snap = read("www/assets/mug_snapshot.pcd");
    let sim =
        simulate_completed_impl(&exec, None, &snap, "mug_snapshot.pcd", Some(&MUG_CAMERA)).unwrap();
    assert_eq!(sim.object, "completed");
    assert!(sim.points.len() > 500, "{}", sim.points.len());
    // The completed points, in the base frame, surround the true mug's axis (the mug is
    // 8 cm tall and about 12 cm across with its handle, centred on (0.6, 0)).
    let f0 = &sim.frames[0];
    let pose = pose_from(&f0.object, "frame").unwrap();
    let pts: Vec<DVec3> = sim
        .points
        .iter()
        .map(|p| pose.transform_point(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)))
        .collect();
    let c = pts.iter().sum::<DVec3>() / pts.len() as f64;
    assert!(
        (c.x - 0.6).abs() < 0.03 && c.y.abs() < 0.03,
        "centroid of the completed mug {c}"
    );
    let top = pts.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    assert!((top - 0.081).abs() < 0.015, "top {top}");
    // Bad input is an error, not a panic.
    assert!(simulate_completed_impl("{", None, &snap, "s.pcd", None).is_err());
    assert!(simulate_completed_impl(&exec, None, b"x", "s.pcd", None).is_err());
    assert!(simulate_completed_impl(&exec, Some(&[0.0; 3]), &snap, "s.pcd", None).is_err());
}
