//! The object as the engine simulates it: convex parts in the object frame, pose, mass,
//! friction, and the centre of mass of the uniform solid.

use protograsp::geometry::Pose;
use protograsp::{Error, Result, TriMesh};
use serde::{Deserialize, Serialize};
use std::vec::Vec;

/// The object to grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectSpec {
    /// Convex parts (each the point set whose hull is one collider), object frame, metres.
    pub parts: Vec<Vec<[f64; 3]>>,
    /// Pose of the object frame in the robot base frame (the table is `z = 0`).
    pub pose: Pose,
    /// Mass, kg.
    pub mass: f64,
    /// Coulomb friction coefficient against the finger pads.
    pub friction: f64,
    /// Centre of mass in the object frame (the uniform solid bounded by the visual mesh);
    /// `None`: the centre of mass of the parts at uniform density.
    #[serde(default)]
    pub com: Option<[f64; 3]>,
}

impl ObjectSpec {
    /// The object `mesh` at `pose` with its `mass` and `friction`: its convex parts from the
    /// shipped `collision` decomposition (one hull per connected component, [`convex_parts`])
    /// when given and not empty, else parry's decomposition of the mesh itself
    /// ([`decomposition`]); the centre of mass of the uniform solid ([`solid_centroid`]). Not
    /// validated ([`ObjectSpec::validate`]).
    pub fn from_mesh(
        mesh: &TriMesh,
        collision: Option<&TriMesh>,
        pose: &Pose,
        mass: f64,
        friction: f64,
    ) -> ObjectSpec {
        let parts = match collision.map(convex_parts) {
            Some(p) if !p.is_empty() => p,
            _ => decomposition(mesh),
        };
        ObjectSpec {
            parts,
            pose: *pose,
            mass,
            friction,
            com: Some(solid_centroid(mesh)),
        }
    }

    /// Check the numbers: positive finite mass, finite non-negative friction, at least one
    /// part of four or more finite points.
    pub fn validate(&self) -> Result<()> {
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return Err(Error::param(format!(
                "object mass must be > 0 kg, got {}",
                self.mass
            )));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(Error::param(format!(
                "object friction must be finite and >= 0, got {}",
                self.friction
            )));
        }
        if self.parts.is_empty() {
            return Err(Error::param("object has no convex parts"));
        }
        for (i, p) in self.parts.iter().enumerate() {
            if p.len() < 4 {
                return Err(Error::param(format!(
                    "object part {i} has {} points, need 4",
                    p.len()
                )));
            }
            if p.iter().flatten().any(|x| !x.is_finite()) {
                return Err(Error::param(format!(
                    "object part {i} has a non-finite point"
                )));
            }
        }
        if let Some(c) = self.com {
            if c.iter().any(|x| !x.is_finite()) {
                return Err(Error::param("object centre of mass is not finite"));
            }
        }
        if !self.pose.is_finite() {
            return Err(Error::param("object pose is not finite"));
        }
        Ok(())
    }
}

/// Concavity bound of [`decomposition`] (parry's `VHACDParameters::concavity`, relative to
/// the mesh's size; parry's default, its range for robotics being 0.001-0.01).
pub const CONCAVITY: f32 = 0.01;

/// A mesh whose solid volume is within this fraction of its hull's is convex: one part.
pub const CONVEX_SLACK: f64 = 0.02;

/// Convex parts of a visual mesh that comes without a convex decomposition: parry's VHACD
/// (voxel resolution 64, concavity [`CONCAVITY`]), the parts' hull points. Until session 12
/// such a mesh was one part, its convex hull: a pitcher's handle or a bowl's inside was solid,
/// and the hand was pushed by what was not there (PHYSICS.md, "The decomposition, session
/// 12"). A convex mesh (solid volume within [`CONVEX_SLACK`] of its hull's) stays one part,
/// its hull. A mesh VHACD cannot decompose (no volume, a few points) stays its hull; flat
/// parts are dropped. About 0.3-0.8 s for a 400-vertex KIT scan.
pub fn decomposition(mesh: &TriMesh) -> Vec<Vec<[f64; 3]>> {
    use rapier3d::parry::math::Vector;
    use rapier3d::parry::transformation::vhacd::{VHACDParameters, VHACD};
    let hull = || vec![mesh.vertices.iter().map(|v| v.to_array()).collect()];
    let n = mesh.vertices.len() as u32;
    if mesh.vertices.len() < 4
        || mesh.faces.is_empty()
        || mesh.faces.iter().flatten().any(|&i| i >= n)
        || mesh.vertices.iter().any(|v| !v.is_finite())
    {
        return hull();
    }
    // A convex mesh (a box, a can) is its hull: one part, no seams across its faces.
    let hull_volume =
        protograsp::scene::ConvexHull::new(&mesh.vertices).map_or(0.0, |h| h.volume());
    let solid: f64 = (0..mesh.faces.len())
        .map(|i| {
            let [a, b, c] = mesh.triangle(i);
            a.dot(b.cross(c)) / 6.0
        })
        .sum();
    if hull_volume > 0.0 && (libm::fabs(solid) / hull_volume - 1.0).abs() <= CONVEX_SLACK {
        return hull();
    }
    let pts: Vec<Vector> = mesh
        .vertices
        .iter()
        .map(|v| Vector::new(v.x as f32, v.y as f32, v.z as f32))
        .collect();
    let params = VHACDParameters {
        concavity: CONCAVITY,
        ..Default::default()
    };
    let parts: Vec<Vec<[f64; 3]>> = VHACD::decompose(&params, &pts, &mesh.faces, false)
        .compute_convex_hulls(params.convex_hull_downsampling)
        .into_iter()
        .map(|(p, _)| {
            p.iter()
                .map(|q| [f64::from(q.x), f64::from(q.y), f64::from(q.z)])
                .collect::<Vec<_>>()
        })
        // Flat parts enclose nothing: rapier builds no collider from them (the same
        // construction as the scene's object colliders).
        .filter(|p| {
            let v: Vec<Vector> = p
                .iter()
                .map(|q| Vector::new(q[0] as f32, q[1] as f32, q[2] as f32))
                .collect();
            rapier3d::prelude::ColliderBuilder::convex_hull(&v).is_some()
        })
        .collect();
    if parts.is_empty() {
        hull()
    } else {
        parts
    }
}

/// Convex parts of a mesh: its connected components (the shipped `*_collision.obj` files are
/// convex decompositions stored as disjoint hulls, one component each). A mesh of one
/// component gives one part, its convex hull.
pub fn convex_parts(mesh: &TriMesh) -> Vec<Vec<[f64; 3]>> {
    let n = mesh.vertices.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for f in &mesh.faces {
        let a = find(&mut parent, f[0] as usize);
        for &v in &f[1..] {
            let b = find(&mut parent, v as usize);
            if a != b {
                // Join under the smaller root so the labelling does not depend on face order.
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                parent[hi] = lo;
            }
        }
    }
    let mut parts: Vec<(usize, Vec<[f64; 3]>)> = Vec::new();
    let used: Vec<bool> = {
        let mut u = vec![false; n];
        for f in &mesh.faces {
            for &v in f {
                u[v as usize] = true;
            }
        }
        u
    };
    for (i, _) in used.iter().enumerate().filter(|(_, u)| **u) {
        let r = find(&mut parent, i);
        let v = mesh.vertices[i];
        match parts.iter_mut().find(|(k, _)| *k == r) {
            Some((_, p)) => p.push([v.x, v.y, v.z]),
            None => parts.push((r, vec![[v.x, v.y, v.z]])),
        }
    }
    parts
        .into_iter()
        .map(|(_, p)| p)
        .filter(|p| p.len() >= 4)
        .collect()
}

/// At most `max` of `points`, spread over them by farthest-point sampling (from the point of
/// largest `x`, ties to the first; each next the one farthest from those kept, ties to the
/// first): their hull stays within the sampling radius of the hull of all. Finely faceted
/// hulls (hundreds of vertices from a scan) lying on the table rock between facets in the
/// engine and walk across it by themselves; a few dozen well-spread vertices rest, but grasps
/// on them agree less with pybullet, so the grading does not use it: the `rest` example's
/// `--max-points` does (PHYSICS.md, "The objects that walk on the table by themselves").
/// Fewer than `max` points are returned unchanged.
pub fn simplified(points: &[[f64; 3]], max: usize) -> Vec<[f64; 3]> {
    if points.len() <= max || max == 0 {
        return points.to_vec();
    }
    let d2 = |a: &[f64; 3], b: &[f64; 3]| {
        (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
    };
    let first = points.iter().enumerate().fold(
        0,
        |best, (i, p)| if p[0] > points[best][0] { i } else { best },
    );
    let mut near: Vec<f64> = points.iter().map(|p| d2(p, &points[first])).collect();
    let mut out = Vec::with_capacity(max);
    out.push(points[first]);
    while out.len() < max {
        let (far, _) =
            near.iter().enumerate().fold(
                (0, f64::NEG_INFINITY),
                |b, (i, &d)| if d > b.1 { (i, d) } else { b },
            );
        out.push(points[far]);
        for (n, p) in near.iter_mut().zip(points) {
            *n = n.min(d2(p, &points[far]));
        }
    }
    out
}

/// The centre of mass of the uniform solid bounded by a closed mesh (signed tetrahedra from
/// the origin); the vertex mean when it encloses no volume.
pub fn solid_centroid(mesh: &TriMesh) -> [f64; 3] {
    let mut vol = 0.0;
    let mut c = glam::DVec3::ZERO;
    for i in 0..mesh.faces.len() {
        let [a, b, d] = mesh.triangle(i);
        let v = a.dot(b.cross(d)) / 6.0;
        vol += v;
        c += v * (a + b + d) / 4.0;
    }
    if vol.abs() > 1e-12 {
        (c / vol).to_array()
    } else {
        let n = mesh.vertices.len().max(1) as f64;
        (mesh.vertices.iter().copied().sum::<glam::DVec3>() / n).to_array()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn parts_are_the_connected_components() {
        let mut a = TriMesh::cuboid(DVec3::splat(0.01));
        let b = TriMesh::cuboid(DVec3::splat(0.02));
        let off = a.vertices.len() as u32;
        a.vertices.extend(b.vertices.iter().map(|v| *v + DVec3::X));
        a.faces
            .extend(b.faces.iter().map(|f| [f[0] + off, f[1] + off, f[2] + off]));
        let p = convex_parts(&a);
        assert_eq!(p.len(), 2);
        assert_eq!((p[0].len(), p[1].len()), (8, 8));
        assert!(p[1].iter().all(|v| (v[0] - 1.0).abs() <= 0.02 + 1e-12));
        // A box's solid centroid is its centre.
        let c = solid_centroid(&TriMesh::cuboid(DVec3::new(0.1, 0.2, 0.3)));
        assert!(c.iter().all(|x| x.abs() < 1e-12), "{c:?}");
    }

    /// Farthest-point sampling of 2000 points on a sphere of radius 5 cm keeps 48 of them,
    /// among them the point of largest x, with no point of the sphere farther than 2.9 cm
    /// from a kept one (48 equal caps cover its 314 cm^2 at a radius of about 1.45 cm, and
    /// farthest-point sampling is within twice the best covering radius); the
    /// same input gives the same points, and a part of 48 or fewer points is kept whole.
    #[test]
    fn simplified_keeps_well_spread_points() {
        let pts: Vec<[f64; 3]> = (0..2000)
            .map(|i| {
                // A Fibonacci sphere.
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / 2000.0;
                let r = (1.0 - z * z).sqrt();
                let a = i as f64 * 2.399_963_229_728_653;
                [0.05 * r * a.cos(), 0.05 * r * a.sin(), 0.05 * z]
            })
            .collect();
        let s = simplified(&pts, 48);
        assert_eq!(s.len(), 48);
        assert!(s.iter().all(|p| pts.contains(p)));
        let xmax = pts.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max);
        assert!(s.iter().any(|p| p[0] == xmax));
        let worst = pts
            .iter()
            .map(|p| {
                s.iter()
                    .map(|q| {
                        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
                            .sqrt()
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        assert!(worst < 0.029, "a point is {worst} m from the kept ones");
        assert_eq!(s, simplified(&pts, 48));
        assert_eq!(simplified(&pts[..40], 48), pts[..40].to_vec());
    }

    /// A U of three 2 cm bars (a cup's section): its hull fills the gap between the arms,
    /// the decomposition does not. Every part's points lie within the U's box, the gap's
    /// centre lies outside every part (in no part's bounding box after a 2 mm margin), and
    /// the arms' tips are covered.
    #[test]
    fn the_decomposition_leaves_a_concavity_empty() {
        let bar = |lo: DVec3, hi: DVec3| {
            let mut m = TriMesh::cuboid((hi - lo) / 2.0);
            for v in &mut m.vertices {
                *v += (lo + hi) / 2.0;
            }
            m
        };
        let mut u = bar(DVec3::new(-0.05, -0.01, 0.0), DVec3::new(0.05, 0.01, 0.02));
        for m in [
            bar(
                DVec3::new(-0.05, -0.01, 0.02),
                DVec3::new(-0.03, 0.01, 0.08),
            ),
            bar(DVec3::new(0.03, -0.01, 0.02), DVec3::new(0.05, 0.01, 0.08)),
        ] {
            let k = u.vertices.len() as u32;
            u.vertices.extend(m.vertices);
            u.faces
                .extend(m.faces.iter().map(|f| [f[0] + k, f[1] + k, f[2] + k]));
        }
        let parts = decomposition(&u);
        assert!(parts.len() >= 2, "{} parts", parts.len());
        let gap = [0.0, 0.0, 0.05];
        for p in &parts {
            let lo = p.iter().fold([f64::MAX; 3], |a, q| {
                [a[0].min(q[0]), a[1].min(q[1]), a[2].min(q[2])]
            });
            let hi = p.iter().fold([f64::MIN; 3], |a, q| {
                [a[0].max(q[0]), a[1].max(q[1]), a[2].max(q[2])]
            });
            for k in 0..3 {
                assert!(
                    lo[k] > [-0.05, -0.01, 0.0][k] - 0.003 && hi[k] < [0.05, 0.01, 0.08][k] + 0.003
                );
            }
            assert!(
                (0..3).any(|k| gap[k] < lo[k] - 0.002 || gap[k] > hi[k] + 0.002),
                "a part spans the gap: {lo:?}..{hi:?}"
            );
        }
        for tip in [[-0.04, 0.0, 0.079], [0.04, 0.0, 0.079]] {
            assert!(parts.iter().any(|p| p
                .iter()
                .any(|q| (0..3).all(|k| (q[k] - tip[k]).abs() < 0.012))));
        }
        // A box is convex: one part. A flat mesh cannot be decomposed: it stays its hull.
        assert_eq!(
            decomposition(&TriMesh::cuboid(DVec3::new(0.03, 0.03, 0.05))).len(),
            1
        );
        let flat = TriMesh {
            vertices: vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            normals: None,
            faces: vec![[0, 1, 2]],
        };
        assert_eq!(decomposition(&flat).len(), 1);
    }
}
