//! The uniform-grid spatial index (`protograsp::spatial`) against brute force, in all three
//! cell-table layouts, and the speed of box queries on a 50k-point scene (printed).

use protograsp::geometry::{DQuat, DVec3, Obb};
use protograsp::rng::Rng;
use protograsp::spatial::SpatialGrid;
use protograsp::Pose;
use std::time::Instant;

/// A table-top-like scene: a 1.2 x 0.8 m plane of points plus a few blobs above it.
fn scene(n: usize, seed: u64) -> Vec<DVec3> {
    let mut r = Rng::new(seed);
    (0..n)
        .map(|i| {
            if i % 3 == 0 {
                let c = DVec3::new(0.1 * (i % 5) as f64, 0.05 * (i % 7) as f64, 0.1);
                c + r.normal_vec3(0.03)
            } else {
                DVec3::new(
                    r.uniform() * 1.2 - 0.6,
                    r.uniform() * 0.8 - 0.4,
                    0.002 * r.normal(),
                )
            }
        })
        .collect()
}

fn random_box(r: &mut Rng) -> Obb {
    let c = DVec3::new(
        r.uniform() * 1.2 - 0.6,
        r.uniform() * 0.8 - 0.4,
        r.uniform() * 0.2 - 0.02,
    );
    Obb::new(
        Pose::new(r.uniform_rotation(), c),
        DVec3::new(0.01, 0.01, 0.04),
    )
}

#[test]
fn queries_match_brute_force_in_every_layout() {
    let pts = scene(6000, 1);
    // 2 cm cells: dense; 4 mm: one offset per row; 0.5 mm: sparse.
    for (cell, layout) in [(0.02, "dense"), (0.004, "rows"), (0.0005, "sparse")] {
        let g = SpatialGrid::build(&pts, cell).unwrap();
        assert_eq!(g.layout(), layout, "cell {cell}");
        assert_eq!(g.len(), pts.len());
        let mut r = Rng::new(7);
        for q in 0..60 {
            let x = DVec3::new(
                r.uniform() * 1.4 - 0.7,
                r.uniform() * 1.0 - 0.5,
                r.uniform() * 0.3 - 0.05,
            );
            let rad = [0.0, 0.005, 0.02, 0.08][q % 4];
            let brute: Vec<usize> = (0..pts.len())
                .filter(|&i| (pts[i] - x).length() <= rad)
                .collect();
            assert_eq!(
                g.within_radius(x, rad),
                brute,
                "radius {rad} at {x} (cell {cell})"
            );
            let mut nn: Vec<(f64, usize)> = (0..pts.len())
                .map(|i| ((pts[i] - x).length(), i))
                .filter(|&(d, _)| d <= rad.max(0.03))
                .collect();
            nn.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            assert_eq!(
                g.nearest(x, rad.max(0.03)).map(|v| v.0),
                nn.first().map(|v| v.1),
                "nearest (cell {cell})"
            );
            let k: Vec<usize> = g
                .k_nearest(x, 5, rad.max(0.03))
                .iter()
                .map(|v| v.0)
                .collect();
            let kb: Vec<usize> = nn.iter().take(5).map(|v| v.1).collect();
            assert_eq!(k, kb);
            let b = random_box(&mut r);
            let brute: Vec<usize> = (0..pts.len()).filter(|&i| b.contains(pts[i])).collect();
            assert_eq!(g.in_obb(&b), brute, "box {b:?} (cell {cell})");
            assert_eq!(g.count_in_obb(&b), brute.len());
            assert_eq!(g.any_in_obb(&b), !brute.is_empty());
            let a = protograsp::Aabb::new(x - DVec3::splat(0.03), x + DVec3::splat(0.05));
            let brute: Vec<usize> = (0..pts.len()).filter(|&i| a.contains(pts[i])).collect();
            assert_eq!(g.in_aabb(&a), brute);
        }
        // Queries far outside the grid, or with odd arguments, find nothing and do not panic.
        assert!(g.nearest(DVec3::splat(100.0), 1.0).is_none());
        assert!(g.nearest(DVec3::splat(-100.0), 1.0).is_none());
        assert!(g.within_radius(DVec3::ZERO, -1.0).is_empty());
        assert!(g.within_radius(DVec3::NAN, 1.0).is_empty());
        assert!(!g.any_in_obb(&Obb::new(
            Pose::from_translation(DVec3::splat(50.0)),
            DVec3::splat(0.1)
        )));
        assert!(!g.any_in_obb(&Obb::new(
            Pose::from_translation(DVec3::NAN),
            DVec3::splat(0.1)
        )));
    }
    // Nearest with a large radius from far away walks many shells but still finds the point.
    let g = SpatialGrid::build(&pts, 0.02).unwrap();
    let far = DVec3::new(1.5, 0.0, 0.0);
    let brute = (0..pts.len())
        .min_by(|&a, &b| (pts[a] - far).length().total_cmp(&(pts[b] - far).length()))
        .unwrap();
    assert_eq!(g.nearest(far, 2.0).unwrap().0, brute);
}

#[test]
fn finger_box_queries_on_a_50k_scene() {
    let pts = scene(50_000, 3);
    let mut r = Rng::new(5);
    let n_boxes = if cfg!(debug_assertions) {
        2_000
    } else {
        20_000
    };
    let boxes: Vec<Obb> = (0..n_boxes).map(|_| random_box(&mut r)).collect();
    // Baseline in the same run: the exact box test on every point, for 20 boxes.
    let t0 = Instant::now();
    let brute: usize = boxes[..20]
        .iter()
        .map(|b| pts.iter().filter(|p| b.contains(**p)).count())
        .sum();
    let brute_us = t0.elapsed().as_secs_f64() * 1e6 / 20.0;
    let mut g = None;
    for cell in [0.005, 0.01, 0.02] {
        let t0 = Instant::now();
        let grid = SpatialGrid::build(&pts, cell).unwrap();
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t0 = Instant::now();
        let hits = boxes.iter().filter(|b| grid.any_in_obb(b)).count();
        let any_us = t0.elapsed().as_secs_f64() * 1e6 / boxes.len() as f64;
        let t0 = Instant::now();
        let total: usize = boxes.iter().map(|b| grid.count_in_obb(b)).sum();
        let count_us = t0.elapsed().as_secs_f64() * 1e6 / boxes.len() as f64;
        let grid_20: usize = boxes[..20].iter().map(|b| grid.count_in_obb(b)).sum();
        assert_eq!(brute, grid_20);
        println!(
            "50k points, {:.0} mm cells ({}): build {build_ms:.2} ms; random 2x2x8 cm boxes: any_in_obb {any_us:.2} us \
             ({hits} of {} hit), count_in_obb {count_us:.2} us (avg {:.1} points); brute force {brute_us:.0} us ({:.0}x)",
            cell * 1e3,
            grid.layout(),
            boxes.len(),
            total as f64 / boxes.len() as f64,
            brute_us / count_us
        );
        g = Some(grid);
    }
    let g = g.unwrap();
    // Upright boxes resting on the table always touch it.
    let upright = Obb::new(
        Pose::new(DQuat::from_rotation_z(0.3), DVec3::new(0.2, 0.1, 0.0)),
        DVec3::new(0.01, 0.01, 0.04),
    );
    assert!(g.any_in_obb(&upright));
}
