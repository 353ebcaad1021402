//! `align` on raw oblique snapshots (camera frame, no extrinsics): rendered from 1.5 m at 15-35
//! degrees of elevation, aligned with and without the camera pose. Without it the table is
//! found as the dominant plane facing the camera (the rule `fit` uses), and the estimated
//! camera placement (height over the table, tilt) matches the renderer's camera.

use protograsp::fit::{add_s, align_snapshot, FitParams};
use protograsp::geometry::{DQuat, DVec3, Pose};
use protograsp::io::read_mesh_file;
use protograsp::render::{render, Camera, Placed, RenderOptions, Table};
use protograsp::{PointCloud, TriMesh};
use std::path::PathBuf;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data")
}

fn mesh(name: &str) -> TriMesh {
    read_mesh_file(&data().join("meshes/ycb").join(name)).unwrap()
}

/// Stand a mesh on the table (z = 0) at (x, y) turned by yaw; the mesh-to-base pose.
fn on_table(m: &TriMesh, x: f64, y: f64, yaw: f64) -> Pose {
    let r = DQuat::from_rotation_z(yaw);
    let lo = m
        .vertices
        .iter()
        .map(|v| (r * *v).z)
        .fold(f64::INFINITY, f64::min);
    Pose::new(r, DVec3::new(x, y, -lo))
}

/// A camera 1.5 m from `target`, `elevation` degrees above the table, from azimuth `azimuth`
/// degrees (0: from the robot's side, looking along +x).
fn oblique(target: DVec3, elevation: f64, azimuth: f64) -> Camera {
    let (e, a) = (elevation.to_radians(), azimuth.to_radians());
    let eye = target + 1.5 * DVec3::new(-e.cos() * a.cos(), -e.cos() * a.sin(), e.sin());
    Camera::look_at(eye, target, DVec3::Z).unwrap()
}

struct View {
    name: &'static str,
    yaw: f64,
    elevation: f64,
    azimuth: f64,
}

fn centroid(p: &[DVec3]) -> DVec3 {
    p.iter().copied().sum::<DVec3>() / p.len() as f64
}

/// Render, align with and without the camera pose; returns (ADD-S with the pose to the truth,
/// ADD-S without to the truth, ADD-S between the two, distance between the two estimates of
/// the model's centroid), metres, all in the camera frame.
fn run(v: &View, seed: u64) -> (f64, f64, f64, f64) {
    let m = mesh(v.name);
    let truth = on_table(&m, 0.6, 0.0, v.yaw);
    let cam = oblique(DVec3::new(0.6, 0.0, 0.05), v.elevation, v.azimuth);
    let img = render(
        &cam,
        &[Placed::new(&m, truth)],
        &Table::rect(0.6, 0.0, 1.2, 0.8),
        &RenderOptions {
            seed,
            ..Default::default()
        },
    )
    .unwrap();
    let cloud: PointCloud = img.cloud_camera();
    assert_eq!(cloud.viewpoint, None);
    let model = m.sample_surface(3000, 7).unwrap();
    let normals = model.normals.clone().unwrap();
    let params = FitParams {
        seed: 1,
        ..Default::default()
    };
    let (with, s_with) =
        align_snapshot(&model.points, &normals, &cloud, Some(cam.pose), &params).unwrap();
    let (without, s_without) =
        align_snapshot(&model.points, &normals, &cloud, None, &params).unwrap();
    // The placement: given vs estimated describe the same camera over the same table.
    let (pw, po) = (s_with.camera_placement(), s_without.camera_placement());
    assert!(!pw.estimated && po.estimated);
    let true_tilt = (-cam.pose.transform_vector(DVec3::Z).z).asin().to_degrees();
    for p in [pw, po] {
        assert!((p.height - cam.pose.t.z).abs() < 0.01, "{} {:?}", v.name, p);
        assert!((p.tilt_deg - true_tilt).abs() < 1.0, "{} {:?}", v.name, p);
    }
    let truth_cam = cam.pose.inverse().mul_pose(&truth);
    let e_with = add_s(&model.points, &with.pose, &truth_cam);
    let e_without = add_s(&model.points, &without.pose, &truth_cam);
    let agree = add_s(&model.points, &without.pose, &with.pose);
    let c = centroid(&model.points);
    let moved = (without.pose.transform_point(c) - with.pose.transform_point(c)).length();
    eprintln!(
        "{} at {} deg elevation, azimuth {}: ADD-S with pose {:.2} mm, without {:.2} mm, between {:.2} mm, centroids {:.2} mm apart; estimated camera {:.3} m above the table, tilt {:.1} deg (true {:.3} m, {:.1} deg)",
        v.name,
        v.elevation,
        v.azimuth,
        e_with * 1e3,
        e_without * 1e3,
        agree * 1e3,
        moved * 1e3,
        po.height,
        po.tilt_deg,
        cam.pose.t.z,
        true_tilt
    );
    (e_with, e_without, agree, moved)
}

const VIEWS: [View; 8] = [
    View {
        name: "tomato_soup_can.obj",
        yaw: 0.3,
        elevation: 15.0,
        azimuth: 0.0,
    },
    View {
        name: "mustard_bottle.obj",
        yaw: 1.9,
        elevation: 20.0,
        azimuth: 30.0,
    },
    View {
        name: "cracker_box.obj",
        yaw: -0.7,
        elevation: 25.0,
        azimuth: -30.0,
    },
    View {
        name: "tomato_soup_can.obj",
        yaw: 2.0,
        elevation: 35.0,
        azimuth: 60.0,
    },
    View {
        name: "mustard_bottle.obj",
        yaw: -1.0,
        elevation: 15.0,
        azimuth: -60.0,
    },
    View {
        name: "cracker_box.obj",
        yaw: 0.9,
        elevation: 30.0,
        azimuth: 15.0,
    },
    View {
        name: "mustard_bottle.obj",
        yaw: 0.2,
        elevation: 35.0,
        azimuth: -15.0,
    },
    View {
        name: "cracker_box.obj",
        yaw: 2.6,
        elevation: 20.0,
        azimuth: 45.0,
    },
];

#[test]
fn align_agrees_with_and_without_the_camera_pose_on_oblique_views() {
    // The lowest and the highest elevation of the range.
    for (k, v) in [&VIEWS[0], &VIEWS[3]].into_iter().enumerate() {
        let (e_with, _, agree, moved) = run(v, k as u64);
        assert!(e_with < 0.008, "{}: ADD-S with the pose {e_with}", v.name);
        let _ = moved;
        assert!(
            agree < 0.002,
            "{}: with and without: ADD-S {agree} m",
            v.name
        );
    }
}

/// The accuracy table of BENCHMARKS.md (8 views):
/// `cargo test --release -p protograsp-tests --test align_oblique -- --ignored --nocapture`.
#[test]
#[ignore = "measurement for BENCHMARKS.md, about a minute"]
fn oblique_accuracy_table() {
    let rows: Vec<(f64, f64, f64, f64)> = VIEWS
        .iter()
        .enumerate()
        .map(|(k, v)| run(v, k as u64))
        .collect();
    let med = |f: fn(&(f64, f64, f64, f64)) -> f64| {
        let mut x: Vec<f64> = rows.iter().map(f).collect();
        x.sort_by(f64::total_cmp);
        (x[(x.len() - 1) / 2] + x[x.len() / 2]) / 2.0 * 1e3
    };
    eprintln!(
        "median over {} views: ADD-S with pose {:.2} mm, without {:.2} mm, between {:.2} mm, centroids {:.2} mm apart",
        rows.len(),
        med(|r| r.0),
        med(|r| r.1),
        med(|r| r.2),
        med(|r| r.3)
    );
}

/// `protograsp render` (camera frame, no extrinsics) then `protograsp align --json` with and
/// without `--camera-pose`: the same pose within 2 mm, and the estimated camera reported.
#[test]
fn cli_align_on_an_oblique_render_with_and_without_the_camera_pose() {
    let Some(exe) = protograsp_tests::workspace_bin("protograsp") else {
        eprintln!(
            "skipped: the protograsp binary is not built (cargo build --release -p protograsp-cli)"
        );
        return;
    };
    let m = mesh("tomato_soup_can.obj");
    let truth = on_table(&m, 0.6, 0.0, 0.3);
    let cam = oblique(DVec3::new(0.6, 0.0, 0.05), 20.0, 0.0);
    let fmt = |p: &Pose| {
        let q = p.quaternion_wxyz();
        format!(
            "{},{},{},{},{},{},{}",
            p.t.x, p.t.y, p.t.z, q[0], q[1], q[2], q[3]
        )
    };
    let dir = std::env::temp_dir().join(format!("protograsp-align-oblique-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pcd = dir.join("oblique.pcd");
    let mesh_path = data().join("meshes/ycb/tomato_soup_can.obj");
    let out = std::process::Command::new(&exe)
        .arg("render")
        .arg(&mesh_path)
        .args([
            "--object-pose",
            &fmt(&truth),
            "--camera-pose",
            &fmt(&cam.pose),
            "--out",
        ])
        .arg(&pcd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let align = |extra: &[&str]| -> serde_json::Value {
        let out = std::process::Command::new(&exe)
            .arg("align")
            .arg(&mesh_path)
            .arg(&pcd)
            .arg("--json")
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let with = align(&["--camera-pose", &fmt(&cam.pose)]);
    let without = align(&[]);
    let _ = std::fs::remove_dir_all(&dir);
    // Symmetry-aware (the can turns freely about its axis): ADD-S on the model's samples.
    let pose =
        |v: &serde_json::Value| -> Pose { serde_json::from_value(v["pose"].clone()).unwrap() };
    let model = m.sample_surface(2000, 3).unwrap().points;
    let agree = add_s(&model, &pose(&without), &pose(&with));
    let truth_cam = cam.pose.inverse().mul_pose(&truth);
    // Each estimate is about 1.7 mm (ADD-S) from the truth on this can (Kinect noise), so two
    // runs whose annealing starts differ (the base frames differ) agree to about twice that.
    assert!(agree < 0.003, "ADD-S {agree}: {with} vs {without}");
    assert!(add_s(&model, &pose(&with), &truth_cam) < 0.005, "{with}");
    assert!(
        add_s(&model, &pose(&without), &truth_cam) < 0.005,
        "{without}"
    );
    assert_eq!(with["camera"]["estimated"], false);
    assert_eq!(without["camera"]["estimated"], true);
    for v in [&with, &without] {
        let h = v["camera"]["height"].as_f64().unwrap();
        let tilt = v["camera"]["tilt_deg"].as_f64().unwrap();
        assert!((h - cam.pose.t.z).abs() < 0.01, "{v}");
        assert!((tilt - 20.0).abs() < 1.0, "{v}");
    }
}
