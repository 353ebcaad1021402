//! The depth-snapshot simulator (`protograsp::render`): analytic depths, points on the mesh
//! surface, the Kinect noise model, determinism and speed (printed; run with `--release --
//! --nocapture` for meaningful figures).

use protograsp::geometry::{DQuat, DVec3};
use protograsp::render::{
    render, Camera, DepthNoise, Intrinsics, Placed, RenderOptions, Table, LABEL_NONE,
    LABEL_OBJECT0, LABEL_TABLE,
};
use protograsp::{io, ErrorKind, Pose, TriMesh};
use std::path::Path;
use std::time::Instant;

fn ycb(name: &str) -> TriMesh {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../data/meshes/ycb/{name}.obj"));
    io::read_mesh_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The mesh translated so that it stands on `z = 0`, centred on the z axis.
fn on_table(mut m: TriMesh) -> TriMesh {
    let b = m.bounds();
    let c = b.center();
    m.transform(&Pose::from_translation(DVec3::new(-c.x, -c.y, -b.min.z)));
    m
}

fn cube(h: f64) -> TriMesh {
    TriMesh::cuboid(DVec3::splat(h))
}

fn exact() -> RenderOptions {
    RenderOptions {
        noise: false,
        ..Default::default()
    }
}

/// Distance from `p` to triangle `abc` (Ericson, Real-Time Collision Detection, 5.1.5).
fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (p - a).length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (p - b).length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (p - c).length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).length();
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (p - (a + ab * v + ac * w)).length()
}

#[test]
fn box_depth_at_the_image_centre_is_analytic() {
    let m = cube(0.1);
    let cam = Camera::look_at(
        DVec3::new(-1.0, 0.0, 0.1),
        DVec3::new(0.0, 0.0, 0.1),
        DVec3::Z,
    )
    .unwrap();
    let obj = [Placed::new(
        &m,
        Pose::from_translation(DVec3::new(0.0, 0.0, 0.1)),
    )];
    let img = render(&cam, &obj, &Table::Infinite, &exact()).unwrap();
    // Front face x = -0.1: depth 0.9 for every pixel around the centre (fronto-parallel).
    for (u, v) in [(319, 239), (320, 240), (319, 240), (320, 239)] {
        assert!(
            (img.depth_at(u, v) - 0.9).abs() < 1e-12,
            "{}",
            img.depth_at(u, v)
        );
        assert_eq!(img.labels[v * 640 + u], LABEL_OBJECT0);
    }
    // The point of the centre pixel, in the world, is on the face.
    let p = cam.pose.transform_point(img.point_camera(320, 240));
    assert!(
        (p.x + 0.1).abs() < 1e-12 && p.y.abs() < 0.001 && (p.z - 0.1).abs() < 0.001,
        "{p}"
    );

    // Turned by 30 degrees about z, seen along the optical axis through an integer pixel:
    // the ray y = 0 meets the face whose outward normal is at 210 degrees at
    // x = -0.1 / cos 30, so the depth is 1 - 0.1 / cos 30.
    let k = Intrinsics {
        cx: 320.0,
        cy: 240.0,
        ..Intrinsics::KINECT
    };
    let cam = cam.with_intrinsics(k);
    let obj = [Placed::new(
        &m,
        Pose::new(
            DQuat::from_rotation_z(30f64.to_radians()),
            DVec3::new(0.0, 0.0, 0.1),
        ),
    )];
    let img = render(&cam, &obj, &Table::Infinite, &exact()).unwrap();
    let want = 1.0 - 0.1 / 30f64.to_radians().cos();
    assert!(
        (img.depth_at(320, 240) - want).abs() < 1e-12,
        "{} vs {want}",
        img.depth_at(320, 240)
    );

    // Table: the camera at height 0.1 looking horizontally sees the table below the centre
    // row: row v sees z = 0 at depth 0.1 * fy / (v - cy).
    let img = render(&cam, &[], &Table::Infinite, &exact()).unwrap();
    let want = 0.1 * 525.0 / (300.0 - 240.0);
    assert!(
        (img.depth_at(100, 300) - want).abs() < 1e-9,
        "{} vs {want}",
        img.depth_at(100, 300)
    );
    assert_eq!(img.labels[300 * 640 + 100], LABEL_TABLE);
    assert!(img.depth_at(100, 200).is_nan(), "above the horizon");
    assert!(img.depth_at(100, 400).is_nan(), "nearer than min_range");
    // Beyond max range (4 m): rows just below the horizon are NaN.
    assert!(img.depth_at(100, 250).is_nan());
}

#[test]
fn rendered_points_lie_on_the_mesh_surface() {
    let m = on_table(ycb("mustard_bottle"));
    let pose = Pose::new(DQuat::from_rotation_z(0.7), DVec3::new(0.05, -0.02, 0.0));
    let world_mesh = m.transformed(&pose);
    let cam = Camera::look_at(
        DVec3::new(-0.6, 0.3, 0.55),
        DVec3::new(0.0, 0.0, 0.08),
        DVec3::Z,
    )
    .unwrap();
    let opts = RenderOptions {
        normals: true,
        ..exact()
    };
    let img = render(
        &cam,
        &[Placed::new(&m, pose)],
        &Table::rect(0.0, 0.0, 1.2, 0.8),
        &opts,
    )
    .unwrap();
    let world = img.cloud_world();
    assert_eq!(world.viewpoint, Some(cam.pose));
    assert_eq!((world.width, world.height), (640, 480));
    let nrm = world.normals.as_ref().unwrap();
    let obj: Vec<usize> = (0..world.len())
        .filter(|&i| img.labels[i] == LABEL_OBJECT0)
        .collect();
    assert!(obj.len() > 5000, "{} object pixels", obj.len());
    let step = obj.len() / 400;
    let mut worst = 0.0f64;
    for &i in obj.iter().step_by(step) {
        let p = world.points[i];
        let d = (0..world_mesh.faces.len())
            .map(|f| {
                let [a, b, c] = world_mesh.triangle(f);
                point_triangle_distance(p, a, b, c)
            })
            .fold(f64::INFINITY, f64::min);
        worst = worst.max(d);
        // Normals face the camera.
        assert!(nrm[i].dot(cam.position() - p) > 0.0);
    }
    assert!(worst < 1e-3, "a rendered point is {worst} m off the mesh");
    println!(
        "worst point-to-mesh distance over {} samples: {worst:.2e} m",
        obj.len() / step
    );
    // Table points are on z = 0, inside the rectangle, with normal +z.
    let mut table = 0;
    #[allow(clippy::needless_range_loop)] // four parallel arrays indexed by pixel
    for i in 0..world.len() {
        match img.labels[i] {
            LABEL_TABLE => {
                table += 1;
                let p = world.points[i];
                assert!(p.z.abs() < 1e-9 && p.x.abs() <= 0.6 + 1e-9 && p.y.abs() <= 0.4 + 1e-9);
                assert!((nrm[i] - DVec3::Z).length() < 1e-9);
            }
            LABEL_NONE => assert!(world.points[i].is_nan() && img.depth[i].is_nan()),
            _ => {}
        }
    }
    assert!(table > 100_000, "{table}");
}

#[test]
fn noise_matches_the_kinect_model_at_one_metre() {
    // Looking down at the table from 1 m, tilted a little so that depths spread over
    // quantisation steps.
    let cam = Camera::look_at(
        DVec3::new(0.0, 0.0, 1.0),
        DVec3::new(0.12, 0.0, 0.0),
        DVec3::X,
    )
    .unwrap();
    let truth = render(&cam, &[], &Table::Infinite, &exact()).unwrap();
    let model = DepthNoise::KINECT_V1;
    for quantize in [false, true] {
        let opts = RenderOptions {
            noise_model: DepthNoise { quantize, ..model },
            seed: 11,
            ..Default::default()
        };
        let noisy = render(&cam, &[], &Table::Infinite, &opts).unwrap();
        let (mut n, mut s, mut s2, mut zs) = (0.0, 0.0, 0.0, 0.0);
        let (mut n1, mut r1) = (0.0, 0.0);
        for (z, zn) in truth.depth.iter().zip(&noisy.depth) {
            if !(z.is_finite() && zn.is_finite()) {
                continue;
            }
            let e = zn - z;
            let sd = opts.noise_model.total_sigma(*z, 525.0);
            n += 1.0;
            s += e / sd;
            s2 += (e / sd) * (e / sd);
            zs += z;
            if (z - 1.0).abs() < 0.01 {
                n1 += 1.0;
                r1 += e * e;
            }
        }
        let mean = s / n;
        let std = (s2 / n - mean * mean).sqrt();
        let std1 = (r1 / n1).sqrt();
        let want1 = opts.noise_model.total_sigma(1.0, 525.0);
        println!(
            "quantize {quantize}: {n} px, mean depth {:.3} m, normalised error mean {mean:.4} std {std:.4}; \
             at 1 m +- 1 cm ({n1} px): std {:.3} mm, model {:.3} mm",
            zs / n,
            std1 * 1e3,
            want1 * 1e3
        );
        assert!(mean.abs() < 0.02, "{mean}");
        assert!((std - 1.0).abs() < 0.1, "{std}");
        assert!(n1 > 5000.0);
        assert!((std1 / want1 - 1.0).abs() < 0.1, "{std1} vs {want1}");
    }
    assert!((model.sigma(1.0) - 0.001884).abs() < 1e-12);
}

#[test]
fn rendering_is_seeded_and_checks_its_input() {
    let m = cube(0.05);
    let cam = Camera::look_at(DVec3::new(-0.7, 0.2, 0.6), DVec3::ZERO, DVec3::Z).unwrap();
    let obj = [Placed::new(
        &m,
        Pose::from_translation(DVec3::new(0.0, 0.0, 0.05)),
    )];
    let t = Table::Infinite;
    let o = RenderOptions::default();
    let a = render(&cam, &obj, &t, &o).unwrap();
    assert_eq!(a, render(&cam, &obj, &t, &o).unwrap());
    let b = render(&cam, &obj, &t, &RenderOptions { seed: 1, ..o }).unwrap();
    assert_ne!(a.depth, b.depth);
    assert_eq!(a.labels, b.labels);

    let bad = |c: &Camera, o: &RenderOptions, t: &Table| render(c, &obj, t, o).unwrap_err().kind();
    let k0 = Intrinsics {
        fx: 0.0,
        ..Intrinsics::KINECT
    };
    assert_eq!(
        bad(&cam.with_intrinsics(k0), &o, &t),
        ErrorKind::InvalidParameter
    );
    let k0 = Intrinsics {
        width: 0,
        ..Intrinsics::KINECT
    };
    assert_eq!(
        bad(&cam.with_intrinsics(k0), &o, &t),
        ErrorKind::InvalidParameter
    );
    let o2 = RenderOptions {
        min_range: 2.0,
        max_range: 1.0,
        ..o
    };
    assert_eq!(bad(&cam, &o2, &t), ErrorKind::InvalidParameter);
    assert_eq!(
        bad(&cam, &o, &Table::rect(0.0, 0.0, -1.0, 1.0)),
        ErrorKind::InvalidParameter
    );
    let mut c2 = cam;
    c2.pose.t.x = f64::NAN;
    assert_eq!(bad(&c2, &o, &t), ErrorKind::NonFinite);
    let broken = TriMesh {
        vertices: vec![DVec3::ZERO],
        normals: None,
        faces: vec![[0, 1, 2]],
    };
    assert!(render(&cam, &[Placed::new(&broken, Pose::IDENTITY)], &t, &o).is_err());
    // A camera inside a box sees nothing nearer than min_range and does not panic.
    let big = cube(0.2);
    let cam_in = Camera::look_at(
        DVec3::new(0.0, 0.0, 0.1),
        DVec3::new(1.0, 0.0, 0.1),
        DVec3::Z,
    )
    .unwrap();
    let img = render(
        &cam_in,
        &[Placed::new(
            &big,
            Pose::from_translation(DVec3::new(0.0, 0.0, 0.1)),
        )],
        &t,
        &o,
    )
    .unwrap();
    assert!(img.depth.iter().all(|z| z.is_nan()));
}

#[test]
fn render_speed_16k_triangles() {
    let m = on_table(ycb("cracker_box"));
    assert!(m.faces.len() >= 16_000, "{}", m.faces.len());
    let cam = Camera::look_at(
        DVec3::new(-0.8, 0.0, 0.7),
        DVec3::new(0.0, 0.0, 0.1),
        DVec3::Z,
    )
    .unwrap();
    let obj = [Placed::new(
        &m,
        Pose::from_translation(DVec3::new(0.0, 0.0, 0.0)),
    )];
    let table = Table::rect(0.0, 0.0, 1.2, 0.8);
    let mut times = Vec::new();
    let mut pix = 0;
    for (i, noise) in [
        (0, false),
        (1, false),
        (2, false),
        (3, true),
        (4, true),
        (5, true),
    ] {
        let o = RenderOptions {
            noise,
            seed: i,
            ..Default::default()
        };
        let t0 = Instant::now();
        let img = render(&cam, &obj, &table, &o).unwrap();
        times.push((noise, t0.elapsed().as_secs_f64() * 1e3));
        pix = img.labels.iter().filter(|&&l| l == LABEL_OBJECT0).count();
    }
    // Baseline in the same run: one pass writing 640 x 480 depths.
    let t0 = Instant::now();
    let mut buf = vec![0f64; 640 * 480];
    for (i, b) in buf.iter_mut().enumerate() {
        *b = (i as f64).sqrt();
    }
    let base = t0.elapsed().as_secs_f64() * 1e3;
    let best = |n: bool| {
        times
            .iter()
            .filter(|t| t.0 == n)
            .map(|t| t.1)
            .fold(f64::INFINITY, f64::min)
    };
    println!(
        "render {} triangles + table at 640x480 ({pix} object px): exact {:.2} ms, with noise {:.2} ms \
         (baseline: one sqrt pass over the image {base:.2} ms, {:.1}x); {}",
        m.faces.len(),
        best(false),
        best(true),
        best(false) / base.max(1e-6),
        if cfg!(debug_assertions) { "debug build" } else { "release build" }
    );
    std::hint::black_box(buf);
}
