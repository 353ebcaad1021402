//! Regenerate the meshes shipped with the page under `www/assets/` (run from anywhere):
//!
//! ```sh
//! cargo run -p protograsp-web --example make_assets -- [IIWA_MESH_DIR]
//! ```
//!
//! * `data/meshes/ycb/*.obj` -> `www/assets/meshes/ycb/*.ply` (binary PLY, f64 vertices: the
//!   same numbers, a third of the bytes), for the Teach view and in-browser learning;
//! * `data/meshes/ycb-novel/mug.obj` -> `www/assets/meshes/ycb-novel/mug.ply` and its convex
//!   decomposition `mug_collision.obj` (copied), the true object of `mug_snapshot.pcd` for the
//!   page's simulate button;
//! * `IIWA_MESH_DIR/link_{0..7}.stl` (the iiwa7 visual meshes of IFL-CAMP/iiwa_stack, e.g.
//!   `../shared/data/robots/kuka-iiwa/iiwa_description/meshes/iiwa7/visual`) ->
//!   `www/assets/robots/iiwa7/link_N.ply`, simplified by vertex clustering on a 9 mm grid.
//!
//! The SDH meshes are copied unchanged from `data/robots/schunk-sdh/meshes/sdh/`.

use protograsp::geometry::DVec3;
use protograsp::io::{read_mesh, write_ply_mesh, PlyEncoding};
use protograsp::TriMesh;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// Vertex clustering: one vertex (the mean) per grid cell of side `h`, faces remapped,
/// collapsed and duplicate faces dropped.
fn cluster(m: &TriMesh, h: f64) -> TriMesh {
    let mut cells: HashMap<(i64, i64, i64), u32> = HashMap::new();
    let mut sums: Vec<(DVec3, f64)> = Vec::new();
    let mut map = Vec::with_capacity(m.vertices.len());
    for v in &m.vertices {
        let key = (
            (v.x / h).floor() as i64,
            (v.y / h).floor() as i64,
            (v.z / h).floor() as i64,
        );
        let id = *cells.entry(key).or_insert_with(|| {
            sums.push((DVec3::ZERO, 0.0));
            (sums.len() - 1) as u32
        });
        sums[id as usize].0 += *v;
        sums[id as usize].1 += 1.0;
        map.push(id);
    }
    let verts: Vec<DVec3> = sums.iter().map(|(s, n)| *s / *n).collect();
    let mut seen = BTreeSet::new();
    let mut faces = Vec::new();
    for f in &m.faces {
        let g = [map[f[0] as usize], map[f[1] as usize], map[f[2] as usize]];
        if g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
            continue;
        }
        let mut k = g;
        k.sort();
        if seen.insert(k) {
            faces.push(g);
        }
    }
    // Drop vertices no face uses.
    let mut used = vec![u32::MAX; verts.len()];
    let mut out_v = Vec::new();
    for f in &mut faces {
        for i in f.iter_mut() {
            if used[*i as usize] == u32::MAX {
                used[*i as usize] = out_v.len() as u32;
                out_v.push(verts[*i as usize]);
            }
            *i = used[*i as usize];
        }
    }
    TriMesh::try_new(out_v, faces).expect("clustered mesh is valid")
}

fn write(path: &Path, m: &TriMesh) {
    let bytes = write_ply_mesh(m, PlyEncoding::BinaryLittleEndian).expect("PLY");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, &bytes).unwrap();
    println!(
        "{}: {} vertices, {} faces, {} bytes",
        path.display(),
        m.vertices.len(),
        m.faces.len(),
        bytes.len()
    );
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let assets = root.join("www/assets");
    let ycb = root.join("data/meshes/ycb");
    let mut names: Vec<_> = std::fs::read_dir(&ycb)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "obj"))
        .collect();
    names.sort();
    for p in names {
        let m = read_mesh(&std::fs::read(&p).unwrap(), &p.display().to_string()).unwrap();
        let out = assets
            .join("meshes/ycb")
            .join(p.with_extension("ply").file_name().unwrap());
        write(&out, &m);
        let back = read_mesh(&std::fs::read(&out).unwrap(), "x.ply").unwrap();
        assert_eq!(back.vertices, m.vertices, "PLY keeps the vertices exactly");
        assert_eq!(back.faces, m.faces);
    }
    for f in ["LICENSE_CC-BY-4.0.txt", "README.md"] {
        std::fs::copy(ycb.join(f), assets.join("meshes/ycb").join(f)).unwrap();
    }
    // The novel mug of the rendered snapshot, for the page's simulate button (true mesh and
    // its convex decomposition).
    let novel = root.join("data/meshes/ycb-novel");
    let out = assets.join("meshes/ycb-novel");
    std::fs::create_dir_all(&out).unwrap();
    let p = novel.join("mug.obj");
    let m = read_mesh(&std::fs::read(&p).unwrap(), &p.display().to_string()).unwrap();
    write(&out.join("mug.ply"), &m);
    let back = read_mesh(&std::fs::read(out.join("mug.ply")).unwrap(), "x.ply").unwrap();
    assert_eq!(back.vertices, m.vertices, "PLY keeps the vertices exactly");
    for f in [
        "mug_collision.obj",
        "LICENSE_CC-BY-4.0.txt",
        "LICENSE_ocrtoc_repo_MIT.txt",
    ] {
        std::fs::copy(novel.join(f), out.join(f)).unwrap();
    }
    if let Some(dir) = std::env::args().nth(1) {
        for i in 0..8 {
            let p = Path::new(&dir).join(format!("link_{i}.stl"));
            let m = read_mesh(&std::fs::read(&p).unwrap(), &p.display().to_string()).unwrap();
            let c = cluster(&m, 0.009);
            write(&assets.join(format!("robots/iiwa7/link_{i}.ply")), &c);
        }
    }
    let sdh = root.join("data/robots/schunk-sdh");
    let out = assets.join("robots/sdh");
    std::fs::create_dir_all(&out).unwrap();
    for f in ["palm.stl", "knuckle.stl", "finger.stl", "finger_tip.stl"] {
        std::fs::copy(sdh.join("meshes/sdh").join(f), out.join(f)).unwrap();
    }
    std::fs::copy(sdh.join("LICENSE_Apache2"), out.join("LICENSE_Apache2")).unwrap();
}
