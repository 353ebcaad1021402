//! End to end on the shipped data: demos -> candidates -> matrix -> embedding -> clusters ->
//! dictionary, with the paper's counts, determinism across thread counts, and serialisation.

use protograsp::dictionary::Dictionary;
use protograsp::grasp::{DemoSet, Grip, Preshape};
use protograsp::io::read_mesh_file;
use protograsp::kinematics::sdh::Sdh;
use protograsp::learn::{learn, LearnParams};
use protograsp::progress::Silent;
use protograsp::teach::check;
use protograsp::{ErrorKind, TriMesh};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data")
}

fn load() -> (DemoSet, BTreeMap<String, TriMesh>) {
    let text = std::fs::read_to_string(data().join("demos.json")).unwrap();
    let set = DemoSet::from_json(&text).unwrap();
    let mut meshes = BTreeMap::new();
    for d in &set.demos {
        meshes
            .entry(d.object.clone())
            .or_insert_with(|| read_mesh_file(&data().join(&d.object)).unwrap());
    }
    (set, meshes)
}

fn quick_params() -> LearnParams {
    let mut p = LearnParams::default();
    p.dissimilarity.perturbations = 10;
    p.dissimilarity.samples = 300;
    p.candidates.max_points = 1500;
    p
}

fn run(set: &DemoSet, meshes: &BTreeMap<String, TriMesh>, params: &LearnParams) -> Dictionary {
    let refs: Vec<&TriMesh> = set.demos.iter().map(|d| &meshes[&d.object]).collect();
    let sdh = Sdh::new().unwrap();
    let boxes = |p, o| sdh.finger_boxes_opened(p, o);
    learn(&set.demos, &refs, &boxes, params, &Silent).unwrap().0
}

#[test]
fn shipped_demos_pass_the_geometric_checks() {
    let (set, meshes) = load();
    assert_eq!(set.demos.len(), 38);
    let sdh = Sdh::new().unwrap();
    for d in &set.demos {
        let c = check(d, &meshes[&d.object], &sdh).unwrap();
        assert!(c.ok, "{}: {:?}", d.id, c.problems);
        assert_eq!(c.penetrating, 0);
    }
    // The fingertip pinches were placed with the table (z = 0, where every demo object
    // rests): the open hand stays above it, where a real hand would have to be.
    let tips: Vec<_> = set.demos.iter().filter(|d| d.grip == Grip::Tips).collect();
    assert_eq!(tips.len(), 6);
    for d in tips {
        let fingers = sdh.finger_boxes_opened(d.preshape, d.opening).unwrap();
        let hand = std::iter::once(sdh.palm_box()).chain(fingers);
        let lowest = protograsp::geometry::Obb::lowest_above_plane(
            hand.map(|b| b.transformed(&d.wrist_pose)),
            protograsp::geometry::DVec3::Z,
            0.0,
        );
        assert!(
            (protograsp::teach::MARGIN - 1e-9..0.01).contains(&lowest),
            "{}: the open hand's lowest point is {lowest} m above the table",
            d.id
        );
    }
    // The novel test objects are never trained on.
    for d in &set.demos {
        for novel in ["mug", "pitcher", "power_drill", "blue_cup"] {
            assert!(!d.object.contains(novel), "{} trains on {novel}", d.id);
        }
    }
}

#[test]
fn learns_the_papers_counts_deterministically_on_any_thread_count() {
    let (set, meshes) = load();
    let params = quick_params();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| run(&set, &meshes, &params));
    let b = two.install(|| run(&set, &meshes, &params));
    assert!(a == b, "thread count changed the dictionary");
    assert_eq!(a.candidates.len(), 114);
    let per = |p, g| {
        a.candidates
            .iter()
            .filter(|c| c.preshape == p && c.grip == g)
            .count()
    };
    assert_eq!(per(Preshape::Parallel, Grip::Pads), 81);
    assert_eq!(per(Preshape::Cylindric, Grip::Pads), 15);
    assert_eq!(per(Preshape::Parallel, Grip::Tips), 18);
    // The paper's 3 and 2 clusters of the wrapping grasps, and one of the pinches at each
    // demonstrated opening: the standard one, and the two 75-degree demos' own.
    let protos = |p, g| a.of(p).filter(|q| q.grip == g).count();
    assert_eq!(protos(Preshape::Parallel, Grip::Pads), 3);
    assert_eq!(protos(Preshape::Cylindric, Grip::Pads), 2);
    assert_eq!(protos(Preshape::Parallel, Grip::Tips), 2);
    assert_eq!(a.embeddings.len(), 4);
    let wide = 75f64.to_radians();
    let e = &a.embeddings[3];
    assert_eq!(
        (e.grip, e.opening, e.candidates.len()),
        (Grip::Tips, wide, 6)
    );
    assert!(e.group().ends_with("opened 75 deg"), "{}", e.group());
    // Every prototype keeps its demo's opening, and its finger boxes are that opening's.
    for p in &a.prototypes {
        let demo = set
            .demos
            .iter()
            .find(|d| d.id == p.provenance.demo)
            .unwrap();
        assert_eq!(p.opening, demo.opening, "prototype {}", p.id);
    }
    assert_eq!(a.prototypes.iter().filter(|p| p.opening == wide).count(), 1);
    // Each prototype is a member of its own cluster, and clusters partition the candidates.
    for e in &a.embeddings {
        let mut all: Vec<usize> = a
            .prototypes
            .iter()
            .filter(|p| p.preshape == e.preshape && p.grip == e.grip && p.opening == e.opening)
            .flat_map(|p| p.provenance.members.clone())
            .collect();
        all.sort();
        let mut expect = e.candidates.clone();
        expect.sort();
        assert_eq!(all, expect);
        // The matrix is symmetric with a zero diagonal and entries in [0, 1].
        let n = e.candidates.len();
        for i in 0..n {
            assert_eq!(e.dissimilarities[i * n + i], 0.0);
            for j in 0..n {
                let v = e.dissimilarities[i * n + j];
                assert!((0.0..=1.0).contains(&v));
                assert_eq!(v, e.dissimilarities[j * n + i]);
            }
        }
    }
    for p in &a.prototypes {
        assert!(p.provenance.members.contains(&p.provenance.candidate));
        assert_eq!(p.points.len(), p.normals.len());
        // Part frame: origin at the centroid of the points.
        let c = p
            .points
            .iter()
            .copied()
            .sum::<protograsp::geometry::DVec3>()
            / p.points.len() as f64;
        assert!(c.length() < 1e-9);
        // The wrist maps the part back to the hand frame: the part lies in front of the palm.
        let inv = p.grasp.wrist_in_part.inverse();
        let z = p
            .points
            .iter()
            .map(|q| inv.transform_point(*q).z)
            .sum::<f64>()
            / p.points.len() as f64;
        assert!(
            (0.06..0.29).contains(&z),
            "prototype {} centroid at hand z = {z}",
            p.id
        );
    }
}

/// A grip's count applies to its demonstrated opening; every wider opening's group takes the
/// `wide` count instead: two pinch clusters leave the two 75-degree demos one prototype, and
/// `wide=2` splits those.
#[test]
fn the_wide_count_clusters_the_wider_openings_apart_from_their_grips() {
    let (set, meshes) = load();
    let wide = 75f64.to_radians();
    let count = |d: &Dictionary, opening: f64| {
        d.prototypes
            .iter()
            .filter(|p| p.grip == Grip::Tips && p.opening == opening)
            .count()
    };
    let standard = protograsp::kinematics::sdh::DEFAULT_OPENING;
    for (clusters, at_standard, at_wide) in [("tips=2", 2, 1), ("tips=2,wide=2", 2, 2)] {
        let mut params = quick_params();
        params.set_clusters(clusters).unwrap();
        let d = run(&set, &meshes, &params);
        assert_eq!(count(&d, standard), at_standard, "{clusters}");
        assert_eq!(count(&d, wide), at_wide, "{clusters}");
        // The pads keep the paper's counts.
        assert_eq!(
            d.of(Preshape::Parallel)
                .filter(|p| p.grip == Grip::Pads)
                .count(),
            3
        );
    }
}

#[test]
fn dictionary_round_trips_and_refuses_other_versions() {
    let (set, meshes) = load();
    let d = run(&set, &meshes, &quick_params());
    let json = d.to_json();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let protos = v["prototypes"].as_array().unwrap();
    assert_eq!(protos.len(), 7);
    assert!(protos
        .iter()
        .all(|p| p["preshape"] == "parallel" || p["preshape"] == "cylindric"));
    assert_eq!(protos.iter().filter(|p| p["grip"] == "tips").count(), 2);
    assert_eq!(protos[5]["grip"], "tips");
    assert_eq!(protos[6]["grip"], "tips");
    assert!(
        Dictionary::from_json(&json).unwrap() == d,
        "JSON round trip changed the dictionary"
    );
    assert!(
        Dictionary::from_postcard(&d.to_postcard().unwrap()).unwrap() == d,
        "postcard round trip changed the dictionary"
    );
    let old = json.replacen("\"version\":1", "\"version\":0", 1);
    assert_eq!(
        Dictionary::from_json(&old).unwrap_err().kind(),
        ErrorKind::Version
    );
    let mut other = d.clone();
    // A JSON dictionary written before grips existed (no "grip" anywhere) still loads: every
    // prototype, candidate and embedding is a pads grasp, the rest unchanged.
    let mut v = v.clone();
    let strip = |a: &mut serde_json::Value| {
        for x in a.as_array_mut().unwrap() {
            x.as_object_mut().unwrap().remove("grip").unwrap();
        }
    };
    for key in ["prototypes", "candidates", "embeddings"] {
        strip(&mut v[key]);
    }
    let before = Dictionary::from_json(&v.to_string()).unwrap();
    let mut expect = d.clone();
    expect
        .prototypes
        .iter_mut()
        .for_each(|p| p.grip = Grip::Pads);
    expect
        .candidates
        .iter_mut()
        .for_each(|c| c.grip = Grip::Pads);
    expect
        .embeddings
        .iter_mut()
        .for_each(|e| e.grip = Grip::Pads);
    assert!(
        before == expect,
        "a dictionary without grips did not load as pads"
    );
    // One written before openings were demonstrated (no "opening") loads at the standard
    // opening; an opening the hand cannot reach is refused, naming the prototype.
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    for key in ["prototypes", "embeddings"] {
        for x in v[key].as_array_mut().unwrap() {
            x.as_object_mut().unwrap().remove("opening").unwrap();
        }
    }
    let standard = Dictionary::from_json(&v.to_string()).unwrap();
    assert!(standard
        .prototypes
        .iter()
        .all(|p| p.opening == protograsp::kinematics::sdh::DEFAULT_OPENING));
    assert_eq!(standard.prototypes[..6], d.prototypes[..6]);
    v["prototypes"][6]["opening"] = serde_json::json!(2.0);
    let e = Dictionary::from_json(&v.to_string()).unwrap_err();
    assert!(e.to_string().contains("prototype 6"), "{e}");
    other.version = 7;
    assert_eq!(
        Dictionary::from_postcard(&other.to_postcard().unwrap())
            .unwrap_err()
            .kind(),
        ErrorKind::Version
    );
    assert_eq!(
        Dictionary::from_json("{\"format\":\"x\"}")
            .unwrap_err()
            .kind(),
        ErrorKind::Format
    );
    assert!(Dictionary::from_json("not json").is_err());
}
