//! Table removal and object segmentation (Euclidean clustering of the points above the table).

// `!(x > 0.0)` is meant: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::plane::Plane;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{Aabb, DMat3, DVec3, Obb, Pose};
use crate::spatial::SpatialGrid;
use alloc::vec;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// The convex hull of the table points projected onto the table plane: the table's
/// footprint, used to keep only what stands on the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableHull {
    plane: Plane,
    e1: DVec3,
    e2: DVec3,
    /// Counter-clockwise hull vertices in plane coordinates `(x . e1, x . e2)`.
    hull: Vec<[f64; 2]>,
    /// Per edge `i -> i + 1`: inward unit normal `(a, b)` and offset `c`, so that the signed
    /// distance inside is `a x + b y + c`.
    edges: Vec<[f64; 3]>,
}

fn cross2(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

impl TableHull {
    /// Hull of the points within `threshold` of `plane`.
    ///
    /// Errors: [`ErrorKind::Empty`] when those points span no area (fewer than three hull
    /// vertices).
    pub fn new(points: &[DVec3], plane: &Plane, threshold: f64) -> Result<TableHull> {
        let (e1, e2) = plane.n.any_orthonormal_pair();
        let mut p2: Vec<[f64; 2]> = points
            .iter()
            .filter(|p| p.is_finite() && plane.signed_distance(**p).abs() <= threshold)
            .map(|p| [p.dot(e1), p.dot(e2)])
            .collect();
        p2.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        p2.dedup();
        // Andrew's monotone chain.
        let mut hull: Vec<[f64; 2]> = Vec::with_capacity(64);
        for pass in 0..2 {
            let start = hull.len();
            let iter: &mut dyn Iterator<Item = &[f64; 2]> = if pass == 0 {
                &mut p2.iter()
            } else {
                &mut p2.iter().rev()
            };
            for &p in iter {
                while hull.len() >= start + 2
                    && cross2(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
                {
                    hull.pop();
                }
                hull.push(p);
            }
            hull.pop();
        }
        if hull.len() < 3 {
            return Err(Error::new(
                ErrorKind::Empty,
                alloc::format!(
                    "table hull: {} points near the plane span no area",
                    p2.len()
                ),
            ));
        }
        let n = hull.len();
        let edges = (0..n)
            .map(|i| {
                let (a, b) = (hull[i], hull[(i + 1) % n]);
                let len = libm::hypot(b[0] - a[0], b[1] - a[1]);
                let (nx, ny) = (-(b[1] - a[1]) / len, (b[0] - a[0]) / len);
                [nx, ny, -(nx * a[0] + ny * a[1])]
            })
            .collect();
        Ok(TableHull {
            plane: *plane,
            e1,
            e2,
            hull,
            edges,
        })
    }

    /// Whether `x` projects onto the table plane inside the hull grown by `margin` metres
    /// (each edge moved outward by `margin`).
    pub fn contains(&self, x: DVec3, margin: f64) -> bool {
        let (px, py) = (x.dot(self.e1), x.dot(self.e2));
        self.edges
            .iter()
            .all(|e| e[0] * px + e[1] * py + e[2] >= -margin)
    }

    /// Hull corners on the plane, counter-clockwise about the normal.
    pub fn vertices(&self) -> Vec<DVec3> {
        let o = self.plane.n * self.plane.d;
        self.hull
            .iter()
            .map(|h| o + self.e1 * h[0] + self.e2 * h[1])
            .collect()
    }

    /// Area, square metres.
    pub fn area(&self) -> f64 {
        let n = self.hull.len();
        0.5 * (0..n)
            .map(|i| {
                let (a, b) = (self.hull[i], self.hull[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
    }
}

/// Indices (increasing) of the points more than `margin` above `table` (on the side of its
/// normal): what remains once the table and everything below it are removed; with `hull`,
/// only those that also project inside the footprint grown by `hull_margin`.
pub fn above_table(
    points: &[DVec3],
    table: &Plane,
    margin: f64,
    hull: Option<(&TableHull, f64)>,
) -> Vec<usize> {
    (0..points.len())
        .filter(|&i| {
            let p = points[i];
            table.signed_distance(p) > margin && hull.is_none_or(|(h, m)| h.contains(p, m))
        })
        .collect()
}

/// Euclidean clustering: the connected components of `subset` (indices into `points`) where
/// two points are linked when at most `tolerance` apart, keeping the components of
/// `min_points..=max_points` points.
///
/// Each cluster lists its indices increasingly; clusters are sorted by size (largest first),
/// ties by smallest index.
///
/// Errors: [`ErrorKind::InvalidParameter`] for a bad tolerance or `min_points >
/// max_points`, [`ErrorKind::Mismatch`] for an index past `points`, errors of
/// [`SpatialGrid::build`].
pub fn euclidean_clusters(
    points: &[DVec3],
    subset: &[usize],
    tolerance: f64,
    min_points: usize,
    max_points: usize,
) -> Result<Vec<Vec<usize>>> {
    crate::error::positive("cluster tolerance", tolerance)?;
    if min_points > max_points {
        return Err(Error::param(alloc::format!(
            "cluster size range {min_points}..={max_points} is empty"
        )));
    }
    if let Some(&i) = subset.iter().find(|&&i| i >= points.len()) {
        return Err(Error::new(
            ErrorKind::Mismatch,
            alloc::format!("cluster subset index {i} past {} points", points.len()),
        ));
    }
    let sub: Vec<DVec3> = subset.iter().map(|&i| points[i]).collect();
    let grid = SpatialGrid::build(&sub, tolerance)?;
    let mut seen = vec![false; sub.len()];
    let mut out = Vec::new();
    let mut queue = Vec::new();
    for s in 0..sub.len() {
        if seen[s] {
            continue;
        }
        seen[s] = true;
        queue.clear();
        queue.push(s);
        let mut head = 0;
        while head < queue.len() {
            let j = queue[head];
            head += 1;
            grid.for_each_within_radius(sub[j], tolerance, |k, _| {
                if !seen[k] {
                    seen[k] = true;
                    queue.push(k);
                }
            });
        }
        if (min_points..=max_points).contains(&queue.len()) {
            let mut c: Vec<usize> = queue.iter().map(|&j| subset[j]).collect();
            c.sort_unstable();
            out.push(c);
        }
    }
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    Ok(out)
}

/// One segmented object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectCluster {
    /// Indices into the scene's points, increasing.
    pub indices: Vec<usize>,
    /// Centroid of the points.
    pub centroid: DVec3,
    /// Axis-aligned bounding box of the points.
    pub aabb: Aabb,
    /// Tight box of the points with its `z` axis along the table normal and its `x` axis
    /// along the main direction of the points projected onto the table (2-D PCA).
    pub obb: Obb,
    /// Largest height of a point above the table, metres.
    pub height: f64,
}

impl ObjectCluster {
    /// Centroid, boxes and height of `points[i]` for `i` in `indices` (non-empty) over `table`.
    pub fn new(points: &[DVec3], indices: Vec<usize>, table: &Plane) -> ObjectCluster {
        let n = indices.len().max(1) as f64;
        let centroid = indices.iter().map(|&i| points[i]).sum::<DVec3>() / n;
        let aabb = Aabb::from_points(indices.iter().map(|&i| &points[i]));
        let z = table.n;
        let (e1, e2) = z.any_orthonormal_pair();
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for &i in &indices {
            let d = points[i] - centroid;
            let (a, b) = (d.dot(e1), d.dot(e2));
            sxx += a * a;
            sxy += a * b;
            syy += b * b;
        }
        let ang = 0.5 * libm::atan2(2.0 * sxy, sxx - syy);
        let (s, c) = libm::sincos(ang);
        let x = e1 * c + e2 * s;
        let y = z.cross(x);
        let rot = DMat3::from_cols(x, y, z);
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        let mut height = f64::NEG_INFINITY;
        for &i in &indices {
            let d = points[i] - centroid;
            let l = DVec3::new(d.dot(x), d.dot(y), d.dot(z));
            lo = lo.min(l);
            hi = hi.max(l);
            height = height.max(table.signed_distance(points[i]));
        }
        let (obb, height) = if indices.is_empty() {
            (Obb::new(Pose::IDENTITY, DVec3::ZERO), 0.0)
        } else {
            let mid = (lo + hi) * 0.5;
            let pose = Pose::try_from_matrix(rot, centroid + rot * mid)
                .unwrap_or_else(|_| Pose::from_translation(centroid + rot * mid));
            (Obb::new(pose, (hi - lo) * 0.5), height)
        };
        ObjectCluster {
            indices,
            centroid,
            aabb,
            obb,
            height,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_blobs_and_a_speck() {
        let mut pts = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                pts.push(DVec3::new(i as f64 * 0.005, j as f64 * 0.005, 0.05));
                pts.push(DVec3::new(0.3 + i as f64 * 0.005, j as f64 * 0.004, 0.05));
            }
        }
        pts.push(DVec3::new(1.0, 1.0, 0.05));
        let all: Vec<usize> = (0..pts.len()).collect();
        let c = euclidean_clusters(&pts, &all, 0.01, 5, 1000).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c[0][0], 0);
        assert_eq!(c[1][0], 1);
        let o = ObjectCluster::new(&pts, c[0].clone(), &Plane::XY);
        assert!((o.height - 0.05).abs() < 1e-12);
        assert!(c[0].iter().all(|&i| o.obb.expanded_contains(pts[i])));
        let hull = TableHull::new(
            &pts,
            &Plane {
                n: DVec3::Z,
                d: 0.05,
            },
            1e-6,
        )
        .unwrap();
        assert!(hull.contains(DVec3::new(0.2, 0.02, 0.0), 0.0));
        assert!(!hull.contains(DVec3::new(0.2, 0.5, 0.0), 0.0));
    }

    trait Grow {
        fn expanded_contains(&self, p: DVec3) -> bool;
    }
    impl Grow for Obb {
        fn expanded_contains(&self, p: DVec3) -> bool {
            Obb::new(self.pose, self.half + DVec3::splat(1e-9)).contains(p)
        }
    }
}
