//! Known-truth tests of fitting on rendered snapshots: pose recovery (ADD-S), the feasibility
//! test `R`, determinism across thread counts, and bad input.

use protograsp::dictionary::Dictionary;
use protograsp::fit::feasibility::{feasible, Refusal, World};
use protograsp::fit::{
    add_s, align, fit, fit_snapshot, fit_with, FitParams, SceneFields, SnapshotView,
};
use protograsp::geometry::{DQuat, DVec3, Pose};
use protograsp::io::read_mesh_file;
use protograsp::kinematics::{Chain, IkOptions};
use protograsp::progress::Silent;
use protograsp::render::{render, Camera, Placed, RenderOptions, Table};
use protograsp::snapshot::{prepare, PrepareParams};
use protograsp::spatial::SpatialGrid;
use protograsp::{ErrorKind, PointCloud, TriMesh};
use std::path::PathBuf;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data")
}

fn mesh(name: &str) -> TriMesh {
    read_mesh_file(&data().join("meshes/ycb").join(name)).unwrap()
}

/// Stand a mesh on the table at (x, y) turned by yaw; returns the mesh-to-base pose.
fn on_table(m: &TriMesh, x: f64, y: f64, yaw: f64) -> Pose {
    let r = DQuat::from_rotation_z(yaw);
    let lo = m
        .vertices
        .iter()
        .map(|v| (r * *v).z)
        .fold(f64::INFINITY, f64::min);
    Pose::new(r, DVec3::new(x, y, -lo))
}

fn camera() -> Camera {
    Camera::look_at(
        DVec3::new(0.0, 0.0, 0.9),
        DVec3::new(0.6, 0.0, 0.05),
        DVec3::Z,
    )
    .unwrap()
}

fn snapshot(m: &TriMesh, pose: Pose, seed: u64) -> PointCloud {
    let img = render(
        &camera(),
        &[Placed::new(m, pose)],
        &Table::rect(0.6, 0.0, 1.2, 0.8),
        &RenderOptions {
            seed,
            ..Default::default()
        },
    )
    .unwrap();
    img.cloud_camera()
}

#[test]
fn align_recovers_known_poses_of_scanned_objects() {
    let mut errs = Vec::new();
    for (k, (name, yaw)) in [
        ("tomato_soup_can.obj", 0.3),
        ("mustard_bottle.obj", 1.9),
        ("cracker_box.obj", -0.7),
    ]
    .iter()
    .enumerate()
    {
        let m = mesh(name);
        let truth = on_table(&m, 0.6, 0.05 * k as f64 - 0.05, *yaw);
        let cloud = snapshot(&m, truth, k as u64);
        let scene = prepare(&cloud, Some(camera().pose), &PrepareParams::default()).unwrap();
        let model = m.sample_surface(3000, 7).unwrap();
        let a = align(
            &model.points,
            model.normals.as_ref().unwrap(),
            &SnapshotView::new(&scene),
            &FitParams {
                seed: 1,
                ..Default::default()
            },
        )
        .unwrap();
        let e = add_s(&model.points, &a.pose, &truth);
        eprintln!("{name}: ADD-S {:.2} mm, score {:.3}", e * 1000.0, a.score);
        errs.push(e);
    }
    errs.sort_by(f64::total_cmp);
    assert!(errs[1] < 0.003, "median ADD-S {errs:?}");
    assert!(errs[2] < 0.008, "worst ADD-S {errs:?}");
}

fn dictionary() -> Dictionary {
    // Learned once by the shipped pipeline, small settings for speed.
    use protograsp::grasp::DemoSet;
    use protograsp::kinematics::Sdh;
    use protograsp::learn::{learn, LearnParams};
    let set =
        DemoSet::from_json(&std::fs::read_to_string(data().join("demos.json")).unwrap()).unwrap();
    let meshes: Vec<TriMesh> = set
        .demos
        .iter()
        .map(|d| read_mesh_file(&data().join(&d.object)).unwrap())
        .collect();
    let refs: Vec<&TriMesh> = meshes.iter().collect();
    let sdh = Sdh::new().unwrap();
    let boxes = |p, o| sdh.hand_boxes_opened(p, o);
    let mut p = LearnParams::default();
    p.dissimilarity.perturbations = 10;
    p.dissimilarity.samples = 300;
    learn(&set.demos, &refs, &boxes, &p, &Silent).unwrap().0
}

#[test]
fn fit_is_feasible_deterministic_across_threads_and_checks_its_input() {
    let dict = dictionary();
    let m = mesh("tomato_soup_can.obj");
    let cloud = snapshot(&m, on_table(&m, 0.62, 0.02, 0.4), 3);
    let params = FitParams {
        seed: 5,
        ..Default::default()
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (a, scene) =
        one.install(|| fit_snapshot(&dict, &cloud, Some(camera().pose), &params, &Silent).unwrap());
    let (b, _) =
        two.install(|| fit_snapshot(&dict, &cloud, Some(camera().pose), &params, &Silent).unwrap());
    assert!(a == b, "thread count changed the fit");
    let best = a.best.as_ref().expect("a grasp for a soup can");
    assert_eq!(best.joints.len(), 7);
    assert_eq!(best.hand_joints.len(), 8);
    // The plan is feasible by an independent re-check: FK of the joints gives the wrist.
    let arm = Chain::iiwa7().unwrap();
    arm.check_limits(&best.joints).unwrap();
    let flange = arm.forward(&best.joints).unwrap();
    let wrist = flange.mul_pose(&best.flange_to_palm);
    assert!((wrist.t - best.wrist_pose.t).length() < 1e-3);
    assert!(wrist.angle_to(&best.wrist_pose) < 2e-3);
    // The can lies between the fingers: its axis is inside the grasp region.
    let centre = wrist
        .inverse()
        .transform_point(DVec3::new(0.62, 0.02, 0.05));
    assert!(
        centre.z > 0.07 && centre.z < 0.25 && centre.x.abs() < 0.08 && centre.y.abs() < 0.08,
        "can centre in hand frame {centre}"
    );
    assert!(!scene.objects.is_empty());

    // The scene's fields, built once, serve any number of fits: each is the fit that builds
    // its own (here the same fit, and one of another seed and search).
    let view = SnapshotView::new(&scene);
    let fields = SceneFields::new(&view, params.sigma).unwrap();
    assert!(fit_with(&dict, &view, &fields, &arm, &params, &Silent).unwrap() == a);
    let mut quick = params;
    quick.seed = 6;
    quick.anneal.steps = 200;
    assert!(
        fit_with(&dict, &view, &fields, &arm, &quick, &Silent).unwrap()
            == fit(&dict, &view, &arm, &quick, &Silent).unwrap()
    );
    // Fields of another bandwidth, or of another view, are refused, not used.
    let none = SnapshotView::of_object(&scene, scene.objects.len());
    assert_eq!(
        fit_with(&dict, &none, &fields, &arm, &params, &Silent)
            .unwrap_err()
            .kind(),
        ErrorKind::Mismatch
    );
    let other = SceneFields::new(&view, params.sigma * 2.0).unwrap();
    assert_eq!(
        fit_with(&dict, &view, &other, &arm, &params, &Silent)
            .unwrap_err()
            .kind(),
        ErrorKind::Mismatch
    );

    // Bad input: empty and all-NaN clouds, a non-rotation camera pose, another dictionary version.
    let empty = PointCloud::default();
    assert!(fit_snapshot(&dict, &empty, None, &params, &Silent).is_err());
    let mut nan = cloud.clone();
    nan.points
        .iter_mut()
        .for_each(|p| *p = DVec3::splat(f64::NAN));
    assert_eq!(
        fit_snapshot(&dict, &nan, None, &params, &Silent)
            .unwrap_err()
            .kind(),
        ErrorKind::Empty
    );
    assert_eq!(
        Pose::try_from_parts([0.0; 3], [0.5, 0.0, 0.0, 0.0])
            .unwrap_err()
            .kind(),
        ErrorKind::NotARotation
    );
    let mut old = dict.clone();
    old.version = 0;
    assert_eq!(
        fit(&old, &SnapshotView::new(&scene), &arm, &params, &Silent)
            .unwrap_err()
            .kind(),
        ErrorKind::Version
    );
}

#[test]
fn feasibility_rejects_table_crossings_scene_points_and_unreachable_poses() {
    let dict = dictionary();
    let p = &dict.prototypes[0];
    let arm = Chain::iiwa7().unwrap();
    // A prototype placed so its part frame is 20 cm in front of the base, above the table.
    let empty = SpatialGrid::build(&[DVec3::new(5.0, 5.0, 5.0)], 0.02).unwrap();
    let world = |g| World {
        obstacles: g,
        table: (DVec3::Z, 0.0),
        arm: &arm,
        ik: IkOptions::default(),
        table_clearance: 0.0,
    };
    // Hand pointing down (approach -z) over a point 0.55 m ahead: feasible in free space.
    let down = DQuat::from_rotation_x(std::f64::consts::PI);
    let part_at = |z: f64| {
        Pose::new(down, DVec3::new(0.55, 0.0, z)).mul_pose(&p.grasp.wrist_in_part.inverse())
    };
    let high = part_at(0.45);
    feasible(
        &world(&empty),
        &p.finger_boxes,
        &p.grasp.wrist_in_part,
        &high,
        None,
    )
    .expect("free pose is feasible");
    // Lowered until the fingertips pass below the table plane: refused by the table.
    let low = part_at(0.10);
    assert_eq!(
        feasible(
            &world(&empty),
            &p.finger_boxes,
            &p.grasp.wrist_in_part,
            &low,
            None
        )
        .unwrap_err(),
        Refusal::Table
    );
    // A scene point inside a finger box: refused as a collision.
    let inside = p.finger_boxes[2].transformed(&high).pose.t;
    let grid = SpatialGrid::build(&[inside], 0.02).unwrap();
    assert_eq!(
        feasible(
            &world(&grid),
            &p.finger_boxes,
            &p.grasp.wrist_in_part,
            &high,
            None
        )
        .unwrap_err(),
        Refusal::Collision
    );
    // 2 m away: unreachable.
    let far =
        Pose::new(down, DVec3::new(2.0, 0.0, 0.45)).mul_pose(&p.grasp.wrist_in_part.inverse());
    assert_eq!(
        feasible(
            &world(&empty),
            &p.finger_boxes,
            &p.grasp.wrist_in_part,
            &far,
            None
        )
        .unwrap_err(),
        Refusal::Unreachable
    );
}

/// The score's fast camera-frame path agrees with the per-point visibility queries.
#[test]
fn fast_visibility_path_matches_per_point_queries() {
    use protograsp::fit::score::{
        score_terms, Model, SceneView, ScoreParams, SurfaceField, Visibility,
    };
    struct Slow<'a>(&'a SnapshotView<'a>);
    impl SceneView for Slow<'_> {
        fn object_points(&self) -> &[DVec3] {
            self.0.object_points()
        }
        fn object_normals(&self) -> &[DVec3] {
            self.0.object_normals()
        }
        fn all_points(&self) -> &[DVec3] {
            self.0.all_points()
        }
        fn table(&self) -> (DVec3, f64) {
            self.0.table()
        }
        fn camera_position(&self) -> Option<DVec3> {
            self.0.camera_position()
        }
        fn visibility(&self, x: DVec3, t: f64) -> Visibility {
            self.0.visibility(x, t)
        }
    }
    let m = mesh("mustard_bottle.obj");
    let truth = on_table(&m, 0.6, 0.0, 0.8);
    let scene = prepare(
        &snapshot(&m, truth, 1),
        Some(camera().pose),
        &PrepareParams::default(),
    )
    .unwrap();
    let view = SnapshotView::new(&scene);
    let s = m.sample_surface(800, 3).unwrap();
    let model = Model::new(&s.points, s.normals.as_ref().unwrap(), 800);
    let field = SurfaceField::build(view.object_points(), 0.01).unwrap();
    let p = ScoreParams::default();
    for dz in [0.0, 0.01, 0.05, 0.12] {
        let t = Pose::from_translation(DVec3::new(0.0, 0.0, dz)).mul_pose(&truth);
        let fast = score_terms(&model, &t, &field, &view, &p);
        let slow = score_terms(&model, &t, &field, &Slow(&view), &p);
        assert!(
            fast.facing.abs_diff(slow.facing) <= 2 && fast.free.abs_diff(slow.free) <= 3,
            "{fast:?} vs {slow:?}"
        );
        assert!(
            (fast.score - slow.score).abs() < 0.01,
            "{fast:?} vs {slow:?}"
        );
    }
    // At the true pose most facing points are confirmed; lifted 12 cm they are in free space.
    let at = score_terms(&model, &truth, &field, &view, &p);
    let up = score_terms(
        &model,
        &Pose::from_translation(DVec3::new(0.0, 0.0, 0.12)).mul_pose(&truth),
        &field,
        &view,
        &p,
    );
    assert!(at.score > 0.5 && up.score < 0.0, "{at:?} {up:?}");
}
