//! The shipped training meshes give outward normals when sampled (the fit's global proposals
//! and visibility test rely on it).

use protograsp::io::read_mesh_file;
use std::path::PathBuf;

#[test]
fn sampled_normals_point_outward_on_every_training_mesh() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/meshes/ycb");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().and_then(|x| x.to_str()) != Some("obj") {
            continue;
        }
        let m = read_mesh_file(&p).unwrap();
        let c = m.sample_surface(5000, 1).unwrap();
        let centre = c.centroid().unwrap();
        let nr = c.normals.as_ref().unwrap();
        let out = c
            .points
            .iter()
            .zip(nr)
            .filter(|(x, v)| (**x - centre).dot(**v) > 0.0)
            .count();
        let frac = out as f64 / c.len() as f64;
        // Convex-ish objects: nearly every normal points away from the centroid.
        assert!(
            frac > 0.9,
            "{}: only {:.0} % of normals point outward",
            p.display(),
            frac * 100.0
        );
        n += 1;
    }
    assert_eq!(n, 8);
}
