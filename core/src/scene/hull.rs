//! The convex hull of a point set (incremental construction with horizon edges).
//!
//! Points are added one at a time to a hull started from four affinely independent extreme
//! points; each new point outside the hull removes the faces it sees and closes the hole with
//! a fan of triangles over the horizon. Visibility uses a tolerance relative to the size of
//! the set, so near-coplanar scan points (a box's face) do not split into slivers. When
//! rounding makes the faces a point sees anything but a disc (their horizon not one loop), the
//! region is grown over shared edges instead, and a point that still tangles it is skipped:
//! the mesh stays a closed surface (before session 12 a noisy perceived scan tangled it and
//! the face list grew until memory ran out; the CLI test
//! `the_perceived_oil_bottle_has_a_closed_convex_hull` keeps that scan). Meshes whose horizons
//! are all loops get the same hull as before. O(n f) for n points and f hull faces:
//! milliseconds for the ~16k-vertex YCB scans.

use alloc::collections::BTreeMap;
use alloc::vec::Vec;
use glam::DVec3;

use crate::{Error, ErrorKind, Result};

/// A closed convex polyhedron: triangles counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexHull {
    /// The hull's vertices (a subset of the input points).
    pub vertices: Vec<DVec3>,
    /// Triangles as indices into `vertices`, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
}

#[derive(Clone, Copy)]
struct Face {
    v: [u32; 3],
    n: DVec3,
    d: f64,
    alive: bool,
}

fn face(p: &[DVec3], v: [u32; 3]) -> Face {
    let (a, b, c) = (p[v[0] as usize], p[v[1] as usize], p[v[2] as usize]);
    let n = (b - a).cross(c - a).normalize_or_zero();
    Face {
        v,
        n,
        d: n.dot(a),
        alive: true,
    }
}

impl ConvexHull {
    /// The hull of `points` (non-finite points are ignored).
    ///
    /// Errors: [`ErrorKind::Empty`] for fewer than four finite points,
    /// [`ErrorKind::InvalidParameter`] when the points are (nearly) coplanar.
    pub fn new(points: &[DVec3]) -> Result<ConvexHull> {
        let p: Vec<DVec3> = points.iter().copied().filter(|q| q.is_finite()).collect();
        if p.len() < 4 {
            return Err(Error::new(
                ErrorKind::Empty,
                alloc::format!("convex hull: {} finite points, need 4", p.len()),
            ));
        }
        let (mut lo, mut hi) = (p[0], p[0]);
        for q in &p {
            lo = lo.min(*q);
            hi = hi.max(*q);
        }
        let size = (hi - lo).length();
        let eps = 1e-9 * size.max(1e-300);
        let slack = 1e-6 * size.max(1e-300);
        // Initial tetrahedron from extreme points.
        let i0 = (0..p.len())
            .min_by(|&a, &b| p[a].x.total_cmp(&p[b].x))
            .unwrap_or(0);
        let i1 = far(&p, |q| (q - p[i0]).length_squared());
        let dir = (p[i1] - p[i0]).normalize_or_zero();
        let i2 = far(&p, |q| {
            let r = q - p[i0];
            (r - dir * r.dot(dir)).length_squared()
        });
        let n = (p[i1] - p[i0]).cross(p[i2] - p[i0]).normalize_or_zero();
        let i3 = far(&p, |q| libm::fabs((q - p[i0]).dot(n)));
        let flat = libm::fabs((p[i3] - p[i0]).dot(n));
        if n == DVec3::ZERO || flat.is_nan() || flat <= 1e-6 * size {
            return Err(Error::param(
                "convex hull: the points are coplanar (or collinear); no volume to enclose",
            ));
        }
        let inside = (p[i0] + p[i1] + p[i2] + p[i3]) / 4.0;
        let mut faces: Vec<Face> = Vec::new();
        let (a, b, c, d) = (i0 as u32, i1 as u32, i2 as u32, i3 as u32);
        for v in [[a, b, c], [a, b, d], [a, c, d], [b, c, d]] {
            let mut f = face(&p, v);
            if f.n.dot(inside) - f.d > 0.0 {
                f = face(&p, [v[0], v[2], v[1]]);
            }
            faces.push(f);
        }
        // Directed edge -> face owning it.
        let mut edges: BTreeMap<(u32, u32), usize> = BTreeMap::new();
        for (k, f) in faces.iter().enumerate() {
            for e in 0..3 {
                edges.insert((f.v[e], f.v[(e + 1) % 3]), k);
            }
        }
        // Far points first: they remove the most volume, so later points are mostly inside.
        let mut order: Vec<usize> = (0..p.len()).collect();
        order.sort_by(|&x, &y| {
            (p[y] - inside)
                .length_squared()
                .total_cmp(&(p[x] - inside).length_squared())
                .then(x.cmp(&y))
        });
        let mut visible: Vec<usize> = Vec::new();
        let mut seen = alloc::vec![false; faces.len()];
        for &i in &order {
            if [i0, i1, i2, i3].contains(&i) {
                continue;
            }
            let q = p[i];
            visible.clear();
            // The faces q sees. In exact arithmetic they form a disc whose boundary (the
            // horizon) is one loop. In rounding, faces tested one by one can leave holes or
            // pinches whose boundaries tangle the mesh (a noisy perceived scan did, and the
            // face list grew until memory ran out); then the region is grown instead from the
            // face q sees most, over shared edges, first over the faces it sees, then also
            // over those it is within `slack` of.
            let dist = |f: &Face| f.n.dot(q) - f.d;
            for (k, f) in faces.iter().enumerate() {
                if f.alive && dist(f) > eps {
                    visible.push(k);
                }
            }
            if visible.is_empty() {
                continue;
            }
            seen.resize(faces.len(), false);
            for &k in &visible {
                seen[k] = true;
            }
            let mut horizon = horizon_of(&faces, &visible, &seen, &edges);
            let mut ok = single_loop(&horizon);
            let start = visible
                .iter()
                .copied()
                .max_by(|&a, &b| dist(&faces[a]).total_cmp(&dist(&faces[b])))
                .unwrap_or(visible[0]);
            for reach in [eps, -slack] {
                if ok {
                    break;
                }
                for &k in &visible {
                    seen[k] = false;
                }
                visible.clear();
                seen[start] = true;
                visible.push(start);
                let mut next = 0;
                while next < visible.len() {
                    let v = faces[visible[next]].v;
                    next += 1;
                    for e in 0..3 {
                        if let Some(&o) = edges.get(&(v[(e + 1) % 3], v[e])) {
                            if !seen[o] && faces[o].alive && dist(&faces[o]) > reach {
                                seen[o] = true;
                                visible.push(o);
                            }
                        }
                    }
                }
                horizon = horizon_of(&faces, &visible, &seen, &edges);
                ok = single_loop(&horizon);
            }
            if !ok {
                // Still tangled: skip q (on the scan that showed this, every point still ends
                // within 1e-9 m of the hull).
                for &k in &visible {
                    seen[k] = false;
                }
                continue;
            }
            for &k in &visible {
                let v = faces[k].v;
                for e in 0..3 {
                    let key = (v[e], v[(e + 1) % 3]);
                    if edges.get(&key) == Some(&k) {
                        edges.remove(&key);
                    }
                }
                faces[k].alive = false;
                seen[k] = false;
            }
            for (s, t) in horizon {
                let k = faces.len();
                faces.push(face(&p, [s, t, i as u32]));
                edges.insert((s, t), k);
                edges.insert((t, i as u32), k);
                edges.insert((i as u32, s), k);
            }
            // Drop dead faces now and then so the visibility scan stays short.
            let dead = faces.iter().filter(|f| !f.alive).count();
            if dead > 64 && dead * 2 > faces.len() {
                faces.retain(|f| f.alive);
                seen = alloc::vec![false; faces.len()];
                edges.clear();
                for (k, f) in faces.iter().enumerate() {
                    for e in 0..3 {
                        edges.insert((f.v[e], f.v[(e + 1) % 3]), k);
                    }
                }
            }
        }
        // Keep only used vertices.
        let mut map = alloc::vec![u32::MAX; p.len()];
        let mut vertices = Vec::new();
        let mut out = Vec::new();
        for f in faces.iter().filter(|f| f.alive) {
            let mut t = [0u32; 3];
            for (j, &v) in f.v.iter().enumerate() {
                if map[v as usize] == u32::MAX {
                    map[v as usize] = vertices.len() as u32;
                    vertices.push(p[v as usize]);
                }
                t[j] = map[v as usize];
            }
            out.push(t);
        }
        Ok(ConvexHull {
            vertices,
            faces: out,
        })
    }

    /// Triangle `i`'s corners.
    pub fn triangle(&self, i: usize) -> [DVec3; 3] {
        let f = self.faces[i];
        [
            self.vertices[f[0] as usize],
            self.vertices[f[1] as usize],
            self.vertices[f[2] as usize],
        ]
    }

    /// Enclosed volume, m³.
    pub fn volume(&self) -> f64 {
        self.volume_centroid().0
    }

    /// Volume and centroid of the solid (a uniform-density body's centre of mass).
    pub fn volume_centroid(&self) -> (f64, DVec3) {
        let o = self.vertices.first().copied().unwrap_or(DVec3::ZERO);
        let (mut v, mut c) = (0.0, DVec3::ZERO);
        for i in 0..self.faces.len() {
            let [a, b, d] = self.triangle(i);
            let t = (a - o).dot((b - o).cross(d - o)) / 6.0;
            v += t;
            c += (o + a + b + d) * (t / 4.0);
        }
        if v > 0.0 {
            (v, c / v)
        } else {
            (0.0, o)
        }
    }
}

/// The edges of the `visible` faces (marked in `seen`) whose other face is not visible.
fn horizon_of(
    faces: &[Face],
    visible: &[usize],
    seen: &[bool],
    edges: &BTreeMap<(u32, u32), usize>,
) -> Vec<(u32, u32)> {
    let mut horizon = Vec::new();
    for &k in visible {
        let v = faces[k].v;
        for e in 0..3 {
            let (s, t) = (v[e], v[(e + 1) % 3]);
            match edges.get(&(t, s)) {
                Some(&o) if seen[o] => {}
                _ => horizon.push((s, t)),
            }
        }
    }
    horizon
}

/// Whether directed `edges` form exactly one closed loop through distinct vertices.
fn single_loop(edges: &[(u32, u32)]) -> bool {
    if edges.len() < 3 {
        return false;
    }
    let mut next: BTreeMap<u32, u32> = BTreeMap::new();
    for &(s, t) in edges {
        if next.insert(s, t).is_some() {
            return false;
        }
    }
    // From the first edge's end, the loop must come back to its start in exactly len steps.
    let first = edges[0].0;
    let mut v = edges[0].1;
    for steps in 1..=edges.len() {
        if v == first {
            return steps == edges.len();
        }
        match next.get(&v) {
            Some(&t) => v = t,
            None => return false,
        }
    }
    false
}

fn far(p: &[DVec3], f: impl Fn(DVec3) -> f64) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for (i, q) in p.iter().enumerate() {
        let v = f(*q);
        if v > best.1 {
            best = (i, v);
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn cube_with_inner_points_is_twelve_triangles() {
        let mut pts = Vec::new();
        for i in 0..8 {
            pts.push(DVec3::new(
                (i & 1) as f64 * 2.0 - 1.0,
                ((i >> 1) & 1) as f64 * 2.0 - 1.0,
                ((i >> 2) & 1) as f64 * 2.0 - 1.0,
            ));
        }
        let mut rng = Rng::new(1);
        for _ in 0..500 {
            pts.push(
                DVec3::new(
                    rng.uniform() * 2.0 - 1.0,
                    rng.uniform() * 2.0 - 1.0,
                    rng.uniform() * 2.0 - 1.0,
                ) * 0.999,
            );
        }
        let h = ConvexHull::new(&pts).unwrap();
        assert_eq!(h.vertices.len(), 8);
        assert_eq!(h.faces.len(), 12);
        let (v, c) = h.volume_centroid();
        assert!((v - 8.0).abs() < 1e-9 && c.length() < 1e-9, "{v} {c}");
    }

    #[test]
    fn sphere_points_all_on_hull_and_every_point_inside() {
        let mut rng = Rng::new(7);
        let pts: Vec<DVec3> = (0..400).map(|_| rng.unit_vec3()).collect();
        let h = ConvexHull::new(&pts).unwrap();
        assert_eq!(h.vertices.len(), 400);
        // Euler: a triangulated sphere has 2V - 4 faces.
        assert_eq!(h.faces.len(), 2 * 400 - 4);
        for i in 0..h.faces.len() {
            let [a, b, c] = h.triangle(i);
            let n = (b - a).cross(c - a).normalize();
            for q in &pts {
                assert!(n.dot(*q - a) < 1e-9);
            }
        }
        // Volume approaches 4/3 pi from below.
        let v = h.volume();
        assert!(v < 4.0 / 3.0 * core::f64::consts::PI && v > 3.9, "{v}");
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        assert_eq!(
            ConvexHull::new(&[DVec3::ZERO; 3]).unwrap_err().kind(),
            ErrorKind::Empty
        );
        let flat: Vec<DVec3> = (0..10)
            .map(|i| DVec3::new(i as f64, (i * i) as f64, 0.0))
            .collect();
        assert_eq!(
            ConvexHull::new(&flat).unwrap_err().kind(),
            ErrorKind::InvalidParameter
        );
    }
}
