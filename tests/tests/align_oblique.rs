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

/// Render, align with and without the camera pose; returns (ADD-S with the pose to the truth,
/// ADD-S without to the truth, ADD-S between the two), metres, all in the camera frame.
fn run(v: &View, seed: u64) -> (f64, f64, f64) {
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
    eprintln!(
        "{} at {} deg elevation, azimuth {}: ADD-S with pose {:.2} mm, without {:.2} mm, between {:.2} mm; estimated camera {:.3} m above the table, tilt {:.1} deg (true {:.3} m, {:.1} deg)",
        v.name,
        v.elevation,
        v.azimuth,
        e_with * 1e3,
        e_without * 1e3,
        agree * 1e3,
        po.height,
        po.tilt_deg,
        cam.pose.t.z,
        true_tilt
    );
    (e_with, e_without, agree)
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
        let (e_with, _, agree) = run(v, k as u64);
        assert!(e_with < 0.008, "{}: ADD-S with the pose {e_with}", v.name);
        assert!(
            agree < 0.002,
            "{}: with and without differ by {agree} m",
            v.name
        );
    }
}

/// The accuracy table of BENCHMARKS.md (8 views):
/// `cargo test --release -p protograsp-tests --test align_oblique -- --ignored --nocapture`.
#[test]
#[ignore = "measurement for BENCHMARKS.md, about a minute"]
fn oblique_accuracy_table() {
    let mut rows: Vec<(f64, f64, f64)> = VIEWS
        .iter()
        .enumerate()
        .map(|(k, v)| run(v, k as u64))
        .collect();
    let med = |f: fn(&(f64, f64, f64)) -> f64, rows: &mut Vec<(f64, f64, f64)>| {
        let mut x: Vec<f64> = rows.iter().map(f).collect();
        x.sort_by(f64::total_cmp);
        (x[(x.len() - 1) / 2] + x[x.len() / 2]) / 2.0
    };
    eprintln!(
        "median ADD-S: with pose {:.2} mm, without {:.2} mm, between {:.2} mm",
        med(|r| r.0, &mut rows) * 1e3,
        med(|r| r.1, &mut rows) * 1e3,
        med(|r| r.2, &mut rows) * 1e3
    );
}
