//! Schunk SDH hand model: preshape geometry, boxes against the STL meshes, grasp region, closing.

use protograsp::geometry::{Aabb, DVec3};
use protograsp::kinematics::sdh::{
    self, Preshape, Sdh, DISTAL_MESH_BOX, FINGER_LINKS, JOINTS, KNUCKLE_MESH_BOX, PALM_MESH_BOX,
    PROXIMAL_MESH_BOX,
};
use std::path::PathBuf;

fn mesh_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/robots/schunk-sdh/meshes/sdh")
}

/// Vertex bounds of a binary STL (80-byte header, u32 count, 50 bytes per triangle).
fn stl_bounds(name: &str) -> Aabb {
    let b = std::fs::read(mesh_dir().join(name)).unwrap();
    let n = u32::from_le_bytes(b[80..84].try_into().unwrap()) as usize;
    assert_eq!(b.len(), 84 + 50 * n, "{name} is not a binary STL");
    let mut bb = Aabb::EMPTY;
    for t in 0..n {
        for v in 0..3 {
            let o = 84 + 50 * t + 12 + 12 * v;
            let f = |k: usize| {
                f32::from_le_bytes(b[o + 4 * k..o + 4 * k + 4].try_into().unwrap()) as f64
            };
            bb.grow(DVec3::new(f(0), f(1), f(2)));
        }
    }
    bb
}

#[test]
fn mesh_boxes_match_the_stl_files() {
    for (c, files) in [
        (PALM_MESH_BOX, &["palm.stl", "palm_collision.stl"][..]),
        (
            KNUCKLE_MESH_BOX,
            &["knuckle.stl", "knuckle_collision.stl"][..],
        ),
        (PROXIMAL_MESH_BOX, &["finger.stl"][..]),
        (DISTAL_MESH_BOX, &["finger_tip.stl"][..]),
    ] {
        let mut u = Aabb::EMPTY;
        for f in files {
            let b = stl_bounds(f);
            u.grow(b.min);
            u.grow(b.max);
        }
        // The constant contains the meshes and is at most 0.02 mm larger on each side.
        assert!(
            c.min.cmple(u.min).all() && c.max.cmpge(u.max).all(),
            "{files:?}: {c:?} vs {u:?}"
        );
        assert!(
            (u.min - c.min).max_element() < 2e-5 && (c.max - u.max).max_element() < 2e-5,
            "{files:?}: {c:?} vs {u:?}"
        );
    }
}

fn angle_deg(v: DVec3) -> f64 {
    v.y.atan2(v.x).to_degrees()
}

#[test]
fn parallel_fingers_side_by_side_facing_the_thumb() {
    let h = Sdh::new().unwrap();
    let [f1, f2, th] = h.fingertips(&h.hand_joints(Preshape::Parallel)).unwrap();
    // Fingers 1 and 2: same x and z, mirrored in y, on the +x side; the thumb at y = 0, -x side.
    assert!((f1.x - f2.x).abs() < 1e-6 && (f1.z - f2.z).abs() < 1e-6);
    assert!((f1.y + f2.y).abs() < 1e-6 && (f1.y - f2.y).abs() > 0.05);
    assert!(th.y.abs() < 1e-9);
    assert!(f1.x > 0.04 && th.x < -0.06, "{f1} {th}");
    // The pads face each other: finger links close along -x, the thumb along +x (1e-6: the
    // URDF writes the knuckle yaw as 3.14159265).
    let poses = h.link_poses(&h.hand_joints(Preshape::Parallel)).unwrap();
    let pose = |n: &str| poses.iter().find(|(k, _)| k == n).unwrap().1;
    assert!((pose("sdh_finger_13_link").transform_vector(DVec3::X) - DVec3::NEG_X).length() < 1e-6);
    assert!((pose("sdh_finger_23_link").transform_vector(DVec3::X) - DVec3::NEG_X).length() < 1e-6);
    assert!((pose("sdh_thumb_3_link").transform_vector(DVec3::X) - DVec3::X).length() < 1e-9);
    // Distal links parallel to the approach axis at the preshape.
    assert!((pose("sdh_thumb_3_link").transform_vector(DVec3::Z) - DVec3::Z).length() < 1e-9);
}

#[test]
fn cylindric_fingers_120_degrees_apart() {
    let h = Sdh::new().unwrap();
    let joints = h.hand_joints(Preshape::Cylindric);
    let tips = h.fingertips(&joints).unwrap();
    let a: Vec<f64> = tips.iter().map(|t| angle_deg(*t)).collect();
    for (i, j) in [(0, 1), (1, 2), (2, 0)] {
        let d = (a[i] - a[j]).rem_euclid(360.0);
        let d = d.min(360.0 - d);
        assert!((d - 120.0).abs() < 0.5, "tips at {a:?}");
    }
    let r: Vec<f64> = tips.iter().map(|t| t.truncate().length()).collect();
    assert!(
        (r[0] - r[1]).abs() < 1e-4 && (r[0] - r[2]).abs() < 1e-4,
        "{r:?}"
    );
    // Each pad faces the axis.
    let poses = h.link_poses(&joints).unwrap();
    for (n, t) in sdh::DISTAL_LINKS.iter().zip(tips) {
        let p = poses.iter().find(|(k, _)| k == n).unwrap().1;
        let inward = -t.truncate().normalize().extend(0.0);
        assert!(p.transform_vector(DVec3::X).dot(inward) > 0.999, "{n}");
    }
    // Knuckle at 60 degrees and its mimic equal.
    assert!((joints[0].1 - 60f64.to_radians()).abs() < 1e-12 && joints[1].1 == joints[0].1);
}

#[test]
fn hand_joints_are_every_revolute_joint() {
    let h = Sdh::new().unwrap();
    let mut revolute: Vec<&str> = h
        .urdf()
        .joints
        .iter()
        .filter(|j| j.joint_type.is_movable())
        .map(|j| j.name.as_str())
        .collect();
    revolute.sort();
    for p in Preshape::ALL {
        let mut names: Vec<&str> = h.hand_joints(p).iter().map(|(n, _)| *n).collect();
        names.sort();
        assert_eq!(names, revolute);
    }
    assert_eq!(JOINTS.len(), 8);
}

#[test]
fn boxes_cover_the_links() {
    let h = Sdh::new().unwrap();
    for p in Preshape::ALL {
        let joints = h.hand_joints(p);
        let poses = h.link_poses(&joints).unwrap();
        let boxes = h.finger_boxes(p);
        assert_eq!(boxes.len(), FINGER_LINKS.len());
        for (name, b) in FINGER_LINKS.iter().zip(&boxes) {
            let o = poses.iter().find(|(k, _)| k == name).unwrap().1.t;
            assert!(
                b.expanded_contains(o),
                "{p:?}: {name} origin {o} not in its box"
            );
        }
        // Fingertip points are on the distal boxes' top faces.
        for (t, b) in h
            .fingertips(&joints)
            .unwrap()
            .iter()
            .zip([&boxes[2], &boxes[5], &boxes[8]])
        {
            assert!(b.expanded_contains(*t));
        }
        // Finger boxes stand on or above the palm top; the palm box covers the hand base.
        assert!(boxes
            .iter()
            .all(|b| b.min_signed_distance_to_plane(DVec3::Z, 0.07) > 0.0));
        assert!(h.palm_box().contains(DVec3::new(0.0, 0.0, 0.05)));
    }
}

trait Expanded {
    fn expanded_contains(&self, p: DVec3) -> bool;
}
impl Expanded for protograsp::geometry::Obb {
    fn expanded_contains(&self, p: DVec3) -> bool {
        let l = self.pose.inverse().transform_point(p);
        l.abs().cmple(self.half + DVec3::splat(1e-9)).all()
    }
}

#[test]
fn grasp_region_is_the_space_between_the_pads() {
    let h = Sdh::new().unwrap();
    let par = h.grasp_region(Preshape::Parallel);
    let cyl = h.grasp_region(Preshape::Cylindric);
    // Documented figures.
    let close = |a: DVec3, b: [f64; 3]| (a - DVec3::from_array(b)).abs().max_element() < 2e-4;
    assert!(close(par.min, [-0.0666, -0.0505, 0.0743]), "{par:?}");
    assert!(close(par.max, [0.0475, 0.0505, 0.2344]), "{par:?}");
    assert!(close(cyl.min, [-0.0666, -0.0666, 0.0743]), "{cyl:?}");
    assert!(close(cyl.max, [0.0666, 0.0666, 0.2344]), "{cyl:?}");
    // A 10 cm object fits between the parallel pads.
    assert!(par.size().x > 0.10 && cyl.size().x > 0.12);
    for p in Preshape::ALL {
        let r = h.grasp_region(p);
        // No distal box reaches into the region more than 0.1 mm across the pad plane: sample
        // the region's interior shrunk by 0.1 mm on a grid.
        let boxes = h.finger_boxes(p);
        let inner = Aabb::new(r.min + DVec3::splat(1e-4), r.max - DVec3::splat(1e-4));
        for i in 0..=10 {
            for j in 0..=10 {
                let z = 0.17 + 0.006 * i as f64;
                let t = j as f64 / 10.0;
                let q = DVec3::new(inner.min.x + t * inner.size().x, 0.0, z);
                for k in [2usize, 5, 8] {
                    assert!(!boxes[k].contains(q), "{p:?}: {q} in {}", FINGER_LINKS[k]);
                }
            }
        }
    }
}

#[test]
fn closing_moves_the_tips_inward() {
    let h = Sdh::new().unwrap();
    for p in Preshape::ALL {
        assert_eq!(h.closing_joints(p, 0.0).unwrap(), h.hand_joints(p));
        assert_eq!(h.closing_joints(p, 1.0).unwrap(), h.closed_joints(p));
        let mut last = [f64::INFINITY; 3];
        for k in 0..=10 {
            let j = h.closing_joints(p, k as f64 / 10.0).unwrap();
            h.check_limits(&j).unwrap();
            let tips = h.fingertips(&j).unwrap();
            let c = h.grasp_region(p).center();
            for (i, t) in tips.iter().enumerate() {
                let d = (t.x - c.x).abs().max(if p == Preshape::Cylindric {
                    t.truncate().length()
                } else {
                    0.0
                });
                assert!(
                    d < last[i] + 1e-12,
                    "{p:?} finger {i} moves out at s = {k}/10"
                );
                last[i] = d;
            }
        }
        let [f1, f2, th] = h.fingertips(&h.closed_joints(p)).unwrap();
        match p {
            // Thumb and finger tips meet (tip centres within 2 mm in x or crossed).
            Preshape::Parallel => assert!(th.x > f1.x - 0.002 && th.x > f2.x - 0.002, "{th} {f1}"),
            // Pads reach the axis: tip centres within one pad thickness of it.
            Preshape::Cylindric => {
                for t in [f1, f2, th] {
                    assert!(t.truncate().length() < 0.016, "{t}");
                }
            }
        }
        assert!(h.closing_joints(p, 1.5).is_err());
    }
}

#[test]
fn preshape_serde_names_and_limits() {
    assert_eq!(
        serde_json::to_string(&Preshape::Parallel).unwrap(),
        "\"parallel\""
    );
    assert_eq!(
        serde_json::from_str::<Preshape>("\"cylindric\"").unwrap(),
        Preshape::Cylindric
    );
    assert!(serde_json::from_str::<Preshape>("\"pinch\"").is_err());
    let h = Sdh::new().unwrap();
    let e = h.check_limits(&[("sdh_knuckle_joint", -0.1)]).unwrap_err();
    assert!(
        e.message().contains("sdh_knuckle_joint") && e.message().contains("lower"),
        "{e}"
    );
    assert!(h.link_poses(&[("sdh_nope", 0.0)]).is_err());
    // Mimic disagreement is refused.
    let mut j = h.hand_joints(Preshape::Cylindric);
    j[1].1 = 0.0;
    assert!(h.link_poses(&j).is_err());
    // Flange adapter.
    assert_eq!(
        sdh::FLANGE_TO_PALM.t,
        DVec3::new(0.0, 0.0, sdh::ADAPTER_THICKNESS)
    );
}

/// The opened closing line: the standard opening is the preshape, every opening ends at the
/// same closed hand, and a wider opening spreads the fingertips further from the palm axis by
/// the closed form of the two-link finger (proximal at `-opening`, distal parallel to the
/// approach: the tip moves out by the proximal length times the change in `sin(opening)`).
#[test]
fn wider_openings_spread_the_fingertips_and_close_to_the_same_hand() {
    let h = Sdh::new().unwrap();
    for p in Preshape::ALL {
        let std = h.closing_joints_from(p, sdh::DEFAULT_OPENING, 0.0).unwrap();
        assert_eq!(std, h.hand_joints(p));
        assert_eq!(h.opened_joints(p, sdh::DEFAULT_OPENING), h.hand_joints(p));
        for o in [0.0, 0.5, 1.0, sdh::MAX_OPENING] {
            let a = h.closing_joints_from(p, o, 1.0).unwrap();
            let c = h.closed_joints(p);
            assert!(
                a.iter()
                    .zip(&c)
                    .all(|(x, y)| x.0 == y.0 && (x.1 - y.1).abs() < 1e-12),
                "opening {o}: {a:?} vs {c:?}"
            );
        }
        let axis_distance = |o: f64| -> [f64; 3] {
            let t = h.fingertips(&h.opened_joints(p, o)).unwrap();
            t.map(|x| DVec3::new(x.x, x.y, 0.0).length())
        };
        let (a, b) = (
            axis_distance(30f64.to_radians()),
            axis_distance(60f64.to_radians()),
        );
        // Proximal link length: the distance between the proximal and distal joint axes.
        let len = {
            let u = h.urdf();
            let j = u.joint("sdh_finger_13_joint").unwrap();
            j.origin.t.length()
        };
        let want = len * (60f64.to_radians().sin() - 30f64.to_radians().sin());
        for k in 0..3 {
            assert!(
                (b[k] - a[k] - want).abs() < 0.01,
                "{p:?} finger {k}: {} -> {} (want +{want})",
                a[k],
                b[k]
            );
        }
    }
    assert!(h
        .closing_joints_from(Preshape::Parallel, -0.1, 0.5)
        .is_err());
    assert!(h
        .closing_joints_from(Preshape::Parallel, sdh::MAX_OPENING + 0.01, 0.5)
        .is_err());
    assert!(h
        .closing_joints_from(Preshape::Parallel, f64::NAN, 0.5)
        .is_err());
}
