//! Loads every cloud and mesh file of the shared third-party data (`<repo>/../shared/data`)
//! and checks facts known about them. Skips, with a message, when the folder is absent.
//!
//! Run with `--nocapture` (ideally `--release`) to see per-file load times.

use protograsp::io::{self, Format, Geometry};
use std::path::PathBuf;
use std::time::Instant;

fn data_dir() -> Option<PathBuf> {
    protograsp_tests::shared_data("")
}

/// `WIDTH` and `HEIGHT` read straight from a PCD header's text.
fn header_size(bytes: &[u8]) -> (usize, usize) {
    let end = bytes.windows(5).position(|w| w == b"DATA ").unwrap();
    let head = String::from_utf8_lossy(&bytes[..end]);
    let get = |k: &str| -> usize {
        head.lines()
            .find_map(|l| l.strip_prefix(k))
            .map(|v| v.trim().parse().unwrap())
            .unwrap()
    };
    (get("WIDTH "), get("HEIGHT "))
}

#[test]
fn every_shared_file_loads() {
    let Some(root) = data_dir() else {
        eprintln!("skipping: no shared data folder at <repo>/../shared/data");
        return;
    };
    let files = protograsp_tests::files_below(&root, &|p| {
        Format::from_path(&p.to_string_lossy()).is_some()
    });
    assert!(
        files.len() > 200,
        "only {} files found under {}",
        files.len(),
        root.display()
    );
    let (mut clouds, mut meshes) = (0, 0);
    let mut slowest: Vec<(f64, u64, String)> = Vec::new();
    for path in &files {
        let rel = path
            .strip_prefix(&root)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let bytes = std::fs::read(path).unwrap();
        let t0 = Instant::now();
        let g = io::read_geometry(&bytes, &rel).unwrap_or_else(|e| panic!("{rel}: {e}"));
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        slowest.push((ms, bytes.len() as u64, rel.clone()));
        match g {
            Geometry::Cloud(c) => {
                clouds += 1;
                assert!(rel.ends_with(".pcd"), "{rel} read as a cloud");
                let (w, h) = header_size(&bytes);
                assert_eq!((c.width, c.height), (w, h), "{rel}");
                assert_eq!(c.len(), w * h, "{rel}");
                assert!(c.finite_count() > 0, "{rel}");
                let name = rel.rsplit('/').next().unwrap();
                match name {
                    "milk.pcd" => {
                        assert_eq!(c.len(), 13_704);
                        assert!(c.colors.is_none());
                        assert_eq!(c.finite_count(), 13_704);
                    }
                    "milk_color.pcd" => {
                        assert_eq!(c.len(), 13_704);
                        assert!(c.colors.is_some());
                    }
                    "milk_cartoon_all_small_clorox.pcd" => {
                        assert!(c.is_organized());
                        assert_eq!((c.width, c.height), (640, 480));
                        let f = c.finite_count();
                        assert!((240_000..243_000).contains(&f), "{rel}: {f} finite");
                    }
                    "table_scene_mug_stereo_textured.pcd" => {
                        assert_eq!((c.width, c.height), (640, 480));
                        // Its header's VIEWPOINT is 0 0 0 0 1 0 0: half a turn about x.
                        let vp = c.viewpoint.expect("non-identity viewpoint");
                        assert!((vp.r.x.abs() - 1.0).abs() < 1e-9);
                    }
                    _ => {}
                }
                if rel.starts_with("clouds/mosd/") {
                    assert!(c.colors.is_some(), "{rel}: rgba");
                    assert_eq!(c.viewpoint, None, "{rel}");
                    if h > 1 {
                        assert_eq!((w, h), (640, 480), "{rel}");
                        assert!(c.is_organized());
                    }
                    // Kinect range: finite points lie within 10 m.
                    let b = c.bounds();
                    assert!(b.size().max_element() < 10.0, "{rel}: {:?}", b.size());
                }
                println!(
                    "{rel}: {}x{} cloud, {} finite, {ms:.1} ms",
                    c.width,
                    c.height,
                    c.finite_count()
                );
            }
            Geometry::Mesh(m) => {
                meshes += 1;
                m.validate().unwrap();
                assert!(!m.faces.is_empty(), "{rel}");
                assert!(m.vertices.iter().all(|v| v.is_finite()), "{rel}");
                assert!(m.area() > 0.0, "{rel}");
                let size = m.bounds().size();
                if rel.starts_with("meshes/ycb-") {
                    let e = size.max_element();
                    assert!((0.02..0.40).contains(&e), "{rel}: extent {size:?} m");
                }
                if let Some(n) = &m.normals {
                    assert_eq!(n.len(), m.vertices.len());
                    let unit = n.iter().filter(|v| (v.length() - 1.0).abs() < 1e-9).count();
                    assert!(unit * 10 >= n.len() * 9, "{rel}: {unit} unit normals");
                }
                println!(
                    "{rel}: {} vertices, {} faces, normals {}, size {:.3} x {:.3} x {:.3}, {ms:.1} ms",
                    m.vertices.len(),
                    m.faces.len(),
                    m.normals.is_some(),
                    size.x,
                    size.y,
                    size.z
                );
            }
        }
    }
    // The ocrtoc textured.obj files list `vn` before each `v`, faces without normal indices:
    // they must come with per-vertex normals.
    for obj in files.iter().filter(|p| p.ends_with("textured.obj")) {
        let m = io::read_mesh_file(obj).unwrap();
        assert!(m.normals.is_some(), "{}", obj.display());
    }
    slowest.sort_by(|a, b| b.0.total_cmp(&a.0));
    println!("{clouds} clouds, {meshes} meshes; slowest loads:");
    for (ms, len, rel) in slowest.iter().take(8) {
        println!("  {ms:7.1} ms  {:7.2} MB  {rel}", *len as f64 / 1e6);
    }
    assert!(
        clouds >= 14 && meshes >= 200,
        "{clouds} clouds, {meshes} meshes"
    );
}
