//! Snapshot preprocessing (`protograsp::snapshot`) on rendered scenes: table plane, object
//! segmentation, the default base placement and visibility.

use protograsp::geometry::{DQuat, DVec3};
use protograsp::render::{
    render, Camera, DepthImage, Intrinsics, Placed, RenderOptions, Table, LABEL_OBJECT0,
};
use protograsp::snapshot::{
    fit_plane_ransac, prepare, Plane, PlaneParams, PrepareParams, Scene, Visibility,
};
use protograsp::{io, Aabb, ErrorKind, PointCloud, Pose, TriMesh};
use std::path::Path;
use std::time::Instant;

fn ycb(name: &str) -> TriMesh {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../data/meshes/ycb/{name}.obj"));
    let mut m = io::read_mesh_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let b = m.bounds();
    let c = b.center();
    m.transform(&Pose::from_translation(DVec3::new(-c.x, -c.y, -b.min.z)));
    m
}

struct Rendered {
    cam: Camera,
    img: DepthImage,
    /// World bounding boxes of the two objects.
    boxes: [Aabb; 2],
}

/// A mustard bottle and a soup can on a 1.2 m x 0.8 m table, seen from about 0.9 m.
fn two_objects(noise: bool) -> Rendered {
    let a = ycb("mustard_bottle");
    let b = ycb("tomato_soup_can");
    let pa = Pose::new(DQuat::from_rotation_z(0.4), DVec3::new(0.02, 0.1, 0.0));
    let pb = Pose::new(DQuat::from_rotation_z(-1.0), DVec3::new(-0.05, -0.12, 0.0));
    let cam = Camera::look_at(
        DVec3::new(-0.65, 0.15, 0.6),
        DVec3::new(0.0, 0.0, 0.05),
        DVec3::Z,
    )
    .unwrap();
    let opts = RenderOptions {
        noise,
        seed: 3,
        ..Default::default()
    };
    let img = render(
        &cam,
        &[Placed::new(&a, pa), Placed::new(&b, pb)],
        &Table::rect(0.1, 0.0, 1.2, 0.8),
        &opts,
    )
    .unwrap();
    let boxes = [a.transformed(&pa).bounds(), b.transformed(&pb).bounds()];
    Rendered { cam, img, boxes }
}

fn xy_inside(b: &Aabb, p: DVec3, margin: f64) -> bool {
    p.x >= b.min.x - margin
        && p.x <= b.max.x + margin
        && p.y >= b.min.y - margin
        && p.y <= b.max.y + margin
}

/// Each rendered object is found once: its cluster lies within the object's box.
fn check_objects(s: &Scene, boxes: &[Aabb; 2], to_world: &Pose) {
    assert_eq!(
        s.objects.len(),
        2,
        "{:?}",
        s.objects
            .iter()
            .map(|o| o.indices.len())
            .collect::<Vec<_>>()
    );
    let mut matched = [false; 2];
    for o in &s.objects {
        let pts: Vec<DVec3> = o
            .indices
            .iter()
            .map(|&i| to_world.transform_point(s.points[i]))
            .collect();
        let k = (0..2)
            .find(|&k| pts.iter().all(|p| boxes[k].expanded(0.01).contains(*p)))
            .unwrap_or_else(|| panic!("cluster of {} points matches no object", pts.len()));
        assert!(!matched[k]);
        matched[k] = true;
        let c = to_world.transform_point(o.centroid);
        assert!(xy_inside(&boxes[k], c, 0.0), "{c} outside {:?}", boxes[k]);
        // Top of the object seen: the cluster's height is close to the object's.
        assert!(
            (o.height - boxes[k].max.z).abs() < 0.015,
            "{} vs {}",
            o.height,
            boxes[k].max.z
        );
        assert!(o.obb.half.z > 0.3 * boxes[k].size().z);
    }
}

#[test]
fn ransac_finds_the_table_of_a_rendered_scene() {
    let r = two_objects(true);
    // Camera frame, no hint, straight RANSAC + least squares.
    let cloud = r.img.cloud_camera();
    let pts: Vec<DVec3> = cloud
        .points
        .iter()
        .copied()
        .filter(|p| p.is_finite())
        .collect();
    let fit = fit_plane_ransac(&pts, DVec3::ZERO, &PlaneParams::default()).unwrap();
    let truth = Plane::XY.transformed(&r.cam.pose.inverse());
    let ang = fit.plane.angle_to(&truth).to_degrees();
    let dd = (fit.plane.d - truth.d).abs();
    println!(
        "camera-frame plane: {ang:.4} deg, {:.3} mm off; {} inliers, rms {:.2} mm",
        dd * 1e3,
        fit.inliers,
        fit.rms * 1e3
    );
    assert!(ang < 0.5 && dd < 0.001);

    // Through prepare, camera pose known: the table is z = 0 of the world.
    let t0 = Instant::now();
    let s = prepare(
        &r.img.cloud_world(),
        Some(r.cam.pose),
        &PrepareParams::default(),
    )
    .unwrap();
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let ang = s.table.angle_to(&Plane::XY).to_degrees();
    println!(
        "prepare (pose known): table {ang:.4} deg, d {:.3} mm, {} inliers, rms {:.2} mm; {} points, {} objects; {ms:.1} ms",
        s.table.d * 1e3,
        s.table_inliers,
        s.table_rms * 1e3,
        s.points.len(),
        s.objects.len()
    );
    assert!(ang < 0.5 && s.table.d.abs() < 0.001);
    assert!(!s.camera_pose_estimated);
    assert!((s.camera_position() - r.cam.position()).length() < 1e-12);
    check_objects(&s, &r.boxes, &Pose::IDENTITY);
    // Normals: unit, facing the camera; table points get the table normal.
    for (p, n) in s.points.iter().zip(&s.normals) {
        assert!((n.length() - 1.0).abs() < 1e-9);
        assert!(n.dot(s.camera_position() - *p) >= 0.0);
    }
    // Same input, same scene (compared through Debug: the depth image holds NaNs).
    let again = prepare(
        &r.img.cloud_world(),
        Some(r.cam.pose),
        &PrepareParams::default(),
    )
    .unwrap();
    assert_eq!(format!("{s:?}"), format!("{again:?}"));
}

#[test]
fn unknown_camera_pose_gets_the_default_base_frame() {
    let r = two_objects(true);
    let p = PrepareParams::default();
    let s = prepare(&r.img.cloud_camera(), None, &p).unwrap();
    assert!(s.camera_pose_estimated);
    // Table exactly z = 0, z up.
    assert!(
        (s.table.n - DVec3::Z).length() < 1e-12 && s.table.d.abs() < 1e-12,
        "{:?}",
        s.table
    );
    // The camera is 0.6 m above the table (within the plane fit's error).
    assert!(
        (s.camera_position().z - 0.6).abs() < 0.002,
        "{}",
        s.camera_position()
    );
    // The largest object's centroid, on the table, is `reach` ahead of the base.
    let c = s.objects[0].centroid;
    assert!((c.x - p.reach).abs() < 1e-9 && c.y.abs() < 1e-9, "{c}");
    // The base x axis is the optical axis projected on the table.
    let fwd = s.camera_pose.transform_vector(DVec3::Z);
    assert!(fwd.y.abs() < 1e-9 && fwd.x > 0.0, "{fwd}");
    // The base frame is a rigid motion of the world: map world to base through the camera.
    let world_to_base = s.camera_pose.mul_pose(&r.cam.pose.inverse());
    let base_to_world = world_to_base.inverse();
    check_objects(&s, &r.boxes, &base_to_world);
    let up = world_to_base.transform_vector(DVec3::Z);
    assert!(up.angle_between(DVec3::Z).to_degrees() < 0.5);
}

#[test]
fn visibility_of_points_around_a_rendered_object() {
    let r = two_objects(false);
    let s = prepare(
        &r.img.cloud_world(),
        Some(r.cam.pose),
        &PrepareParams::default(),
    )
    .unwrap();
    let d = s
        .depth
        .as_ref()
        .expect("an organised cloud keeps its depth image");
    // Intrinsics fitted to the cloud are the Kinect's.
    let k = d.intrinsics;
    assert!((k.fx - 525.0).abs() < 1e-6 && (k.fy - 525.0).abs() < 1e-6);
    assert!((k.cx - 319.5).abs() < 1e-6 && (k.cy - 239.5).abs() < 1e-6);
    assert!(d.reprojection_rms < 1e-6);

    // A pixel in the middle of the first object's image region.
    let w = 640;
    let obj: Vec<usize> = (0..r.img.labels.len())
        .filter(|&i| r.img.labels[i] == LABEL_OBJECT0)
        .collect();
    let (su, sv) = obj.iter().fold((0, 0), |a, &i| (a.0 + i % w, a.1 + i / w));
    let (u, v) = (su / obj.len(), sv / obj.len());
    assert_eq!(
        r.img.labels[v * w + u],
        LABEL_OBJECT0,
        "object centre pixel"
    );
    let surf = r.cam.pose.transform_point(r.img.point_camera(u, v));
    let eye = r.cam.position();
    let ray = (surf - eye).normalize();
    assert!(
        matches!(s.visibility(surf), Visibility::Seen(e) if e.abs() < 1e-6),
        "{:?}",
        s.visibility(surf)
    );
    let between = eye + (surf - eye) * 0.5;
    assert!(
        matches!(s.visibility(between), Visibility::FreeSpace(e) if e < -0.3),
        "{:?}",
        s.visibility(between)
    );
    let behind = surf + ray * 0.05;
    assert!(
        matches!(s.visibility(behind), Visibility::Occluded(e) if e > 0.04),
        "{:?}",
        s.visibility(behind)
    );
    // Just in front of the surface, within the tolerance: Seen; behind the camera: out of view.
    assert!(matches!(
        s.visibility(surf - ray * 0.005),
        Visibility::Seen(_)
    ));
    assert_eq!(s.visibility(eye - ray), Visibility::OutOfView);
    assert!(matches!(
        s.visibility_with_tolerance(surf - ray * 0.005, 0.001),
        Visibility::FreeSpace(_)
    ));
    // The object points of the scene (voxel centroids) are Seen, but for a few on the
    // silhouettes whose nearest pixel sees the table behind.
    let (mut seen, mut all) = (0, 0);
    for o in &s.objects {
        for &i in &o.indices {
            all += 1;
            if matches!(s.visibility(s.points[i]), Visibility::Seen(_)) {
                seen += 1;
            }
        }
    }
    println!("{seen} of {all} object voxels Seen");
    assert!(seen * 100 >= all * 97, "{seen} of {all} object voxels Seen");
    // Pixels where nothing was measured (outside the finite table): NoReturn.
    let top_left = r.cam.pose.transform_point(k.ray(0.0, 0.0) * 5.0);
    assert_eq!(s.visibility(top_left), Visibility::NoReturn);

    // An unorganised copy has no depth image: Unknown.
    let flat = r.img.cloud_world().finite();
    let s2 = prepare(&flat, Some(r.cam.pose), &PrepareParams::default()).unwrap();
    assert!(s2.depth.is_none());
    assert_eq!(s2.visibility(surf), Visibility::Unknown);
    assert_eq!(s2.objects.len(), 2);
}

#[test]
fn bad_snapshots_give_typed_errors() {
    let p = PrepareParams::default();
    let mut nan = PointCloud::from_points(vec![DVec3::NAN; 640 * 480]);
    nan.width = 640;
    nan.height = 480;
    assert_eq!(
        prepare(&nan, None, &p).unwrap_err().kind(),
        ErrorKind::Empty
    );
    // Intrinsics of another size than the image.
    let r = two_objects(false);
    let k = Intrinsics {
        width: 320,
        ..Intrinsics::KINECT
    };
    let bad = PrepareParams {
        intrinsics: Some(k),
        ..p
    };
    assert_eq!(
        prepare(&r.img.cloud_camera(), None, &bad)
            .unwrap_err()
            .kind(),
        ErrorKind::Mismatch
    );
    // A non-finite camera pose.
    let mut pose = r.cam.pose;
    pose.t.z = f64::INFINITY;
    assert_eq!(
        prepare(&r.img.cloud_camera(), Some(pose), &p)
            .unwrap_err()
            .kind(),
        ErrorKind::NonFinite
    );
    // A camera pose whose up is far from the table normal: no plane within the tilt limit.
    let sideways = r
        .cam
        .pose
        .mul_pose(&Pose::new(DQuat::from_rotation_z(1.2), DVec3::ZERO));
    let e = prepare(&r.img.cloud_camera(), Some(sideways), &p).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NoConvergence, "{e}");
    // Absurd parameters.
    for bad in [
        PrepareParams { voxel: 0.0, ..p },
        PrepareParams {
            voxel: f64::NAN,
            ..p
        },
        PrepareParams {
            cluster_tolerance: -1.0,
            ..p
        },
        PrepareParams {
            max_distance: f64::INFINITY,
            ..p
        },
        PrepareParams {
            plane: PlaneParams {
                confidence: 1.0,
                ..p.plane
            },
            ..p
        },
        PrepareParams {
            plane: PlaneParams {
                max_iterations: 0,
                ..p.plane
            },
            ..p
        },
    ] {
        assert_eq!(
            prepare(&r.img.cloud_camera(), None, &bad)
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidParameter
        );
    }
    // A tiny voxel over a huge extent is refused, not allocated.
    let far = PointCloud::from_points(vec![
        DVec3::new(0.0, 0.0, 0.5),
        DVec3::new(3.0, 2.0, 3.9),
        DVec3::new(-2.0, 0.0, 1.0),
    ]);
    let tiny = PrepareParams { voxel: 1e-7, ..p };
    assert_eq!(
        prepare(&far, None, &tiny).unwrap_err().kind(),
        ErrorKind::InvalidParameter
    );
}
