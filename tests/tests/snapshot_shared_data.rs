//! Runs `snapshot::prepare` on every real cloud of the shared third-party data
//! (`<repo>/../shared/data/clouds`) and prints what it found and how long it took. For the mOSD
//! table-top scans it asserts a table plane and at least one object. Skips, with a message,
//! when the folder is absent.
//!
//! Run with `--release -- --nocapture` to see the timings.

use protograsp::geometry::DVec3;
use protograsp::io;
use protograsp::render::LABEL_TABLE;
use protograsp::snapshot::{prepare, PrepareParams, Visibility};
use std::path::PathBuf;
use std::time::Instant;

fn clouds_dir() -> Option<PathBuf> {
    protograsp_tests::shared_data("clouds")
}

#[test]
fn prepare_every_shared_cloud() {
    let Some(root) = clouds_dir() else {
        eprintln!("skipping: no shared data folder at <repo>/../shared/data/clouds");
        return;
    };
    let files = protograsp_tests::files_below(&root, &|p| {
        p.extension().is_some_and(|e| e.eq_ignore_ascii_case("pcd"))
    });
    assert!(!files.is_empty(), "no PCD under {}", root.display());
    let params = PrepareParams::default();
    // Baseline in the same run, to compare timings across machines: sorting 1M integers.
    let mut v: Vec<u64> = (0..1_000_000u64)
        .map(|i| i.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .collect();
    let t0 = Instant::now();
    v.sort_unstable();
    let base = t0.elapsed().as_secs_f64() * 1e3;
    println!("baseline: sort of 1M u64 {base:.1} ms");
    let mut mosd_ms = Vec::new();
    let mut mosd = 0;
    for path in &files {
        let rel = path
            .strip_prefix(&root)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let cloud = io::read_cloud_file(path).unwrap_or_else(|e| panic!("{rel}: {e}"));
        let t0 = Instant::now();
        let res = prepare(&cloud, None, &params);
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let is_mosd = rel.starts_with("mosd/");
        match res {
            Ok(s) => {
                let table_pts = s.labels.iter().filter(|&&l| l == LABEL_TABLE).count();
                let cam = s.camera_position();
                // The camera looks at the table from above.
                assert!(cam.z > 0.0, "{rel}: camera below the table: {cam}");
                let sizes: Vec<String> = s
                    .objects
                    .iter()
                    .take(6)
                    .map(|o| {
                        let e = o.aabb.size();
                        format!("{}:{:.2}x{:.2}x{:.2}", o.indices.len(), e.x, e.y, e.z)
                    })
                    .collect();
                // Visibility of the objects' own points: mostly Seen.
                let mut seen = 0;
                let mut tested = 0;
                for o in &s.objects {
                    for &i in o.indices.iter().step_by(7) {
                        tested += 1;
                        if matches!(s.visibility(s.points[i]), Visibility::Seen(_)) {
                            seen += 1;
                        }
                    }
                }
                println!(
                    "{rel}: {}x{}, {} finite{} -> {} voxels ({table_pts} table), table inliers {} rms {:.1} mm, \
                     camera {:.2} m above, {} objects [{}], depth map {}, {seen}/{tested} object points Seen, {ms:.1} ms",
                    cloud.width,
                    cloud.height,
                    cloud.finite_count(),
                    if s.viewpoint_ignored { " (viewpoint ignored)" } else { "" },
                    s.points.len(),
                    s.table_inliers,
                    s.table_rms * 1e3,
                    cam.z,
                    s.objects.len(),
                    sizes.join(" "),
                    s.depth.as_ref().map_or("none".to_string(), |d| format!(
                        "fx {:.1} fy {:.1} cx {:.1} cy {:.1} rms {:.3} px",
                        d.intrinsics.fx, d.intrinsics.fy, d.intrinsics.cx, d.intrinsics.cy, d.reprojection_rms
                    )),
                );
                if rel.ends_with("table_scene_mug_stereo_textured.pcd") {
                    // Its VIEWPOINT (half a turn about x) has every point behind the camera.
                    assert!(s.viewpoint_ignored);
                    assert!(s.depth.is_some());
                }
                if is_mosd {
                    mosd += 1;
                    mosd_ms.push(ms);
                    assert!(
                        s.table_inliers > 10_000,
                        "{rel}: {} table inliers",
                        s.table_inliers
                    );
                    assert!(!s.objects.is_empty(), "{rel}: no object");
                    assert!((s.table.n - DVec3::Z).length() < 1e-9 && s.table.d.abs() < 1e-9);
                    if cloud.is_organized() {
                        assert!(s.depth.is_some(), "{rel}: no depth map");
                        assert!(seen * 10 >= tested * 9, "{rel}: {seen}/{tested} Seen");
                    }
                }
            }
            Err(e) => {
                println!(
                    "{rel}: {}x{}: no scene: {e} ({ms:.1} ms)",
                    cloud.width, cloud.height
                );
                assert!(!is_mosd, "{rel}: {e}");
            }
        }
    }
    assert!(mosd == 0 || mosd >= 10, "{mosd} mOSD scenes");
    if !mosd_ms.is_empty() {
        mosd_ms.sort_by(f64::total_cmp);
        let med = mosd_ms[mosd_ms.len() / 2];
        println!(
            "prepare on mOSD: median {med:.1} ms ({:.1}x the baseline sort), range {:.1} to {:.1} ms ({})",
            med / base,
            mosd_ms[0],
            mosd_ms[mosd_ms.len() - 1],
            if cfg!(debug_assertions) { "debug build" } else { "release build" }
        );
    }
}
