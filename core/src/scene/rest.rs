//! Stable resting poses of a rigid object on a table.
//!
//! An object at rest on a plane touches it with a face of its convex hull. A hull face is a
//! resting face when the vertical through the centre of mass meets its support polygon, with a
//! margin: the smallest distance from the centre of mass's projection to the polygon's edges
//! is at least [`RestParams::min_margin`], and the object must turn by at least
//! [`RestParams::min_tipping_angle`] about the nearest edge before the centre of mass passes
//! over it (the tipping angle `atan(margin / height)`, height of the centre of mass above the
//! face). The angle criterion is what rules out the faceted side of a round object: a
//! cylinder tessellated with N sides has tipping angle 180°/N there (5.6° for N = 32) and
//! rolls away at the first touch, so with the default 10° it rests only on its two caps.
//!
//! Scanned hulls split one physical face into many near-coplanar triangles; triangles whose
//! normals lie within [`RestParams::merge_angle`] of a face's first (largest) triangle form
//! one face, and its support polygon is the 2-D hull of those triangles' corners (a distance
//! tolerance to the plane instead would take in the neighbouring facets of a finely faceted
//! round side and make it look steady).

use alloc::vec::Vec;
use glam::{DQuat, DVec3};

use super::hull::ConvexHull;
use crate::{Error, Result};

/// Settings of [`resting_faces`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestParams {
    /// Triangles within this angle of a face's normal belong to the face, radians (3°).
    pub merge_angle: f64,
    /// Smallest distance from the centre of mass's projection to the support polygon's
    /// boundary, m (5 mm).
    pub min_margin: f64,
    /// Smallest tipping angle, radians (10°).
    pub min_tipping_angle: f64,
}

impl Default for RestParams {
    fn default() -> Self {
        RestParams {
            merge_angle: 3f64.to_radians(),
            min_margin: 0.005,
            min_tipping_angle: 10f64.to_radians(),
        }
    }
}

/// One stable resting face.
#[derive(Debug, Clone, PartialEq)]
pub struct RestingFace {
    /// Outward unit normal of the face in the object frame (it points down, into the table,
    /// when the object rests on it).
    pub normal: DVec3,
    /// Area of the hull triangles merged into the face, m².
    pub area: f64,
    /// Distance from the centre of mass's projection to the support polygon's boundary, m.
    pub margin: f64,
    /// Height of the centre of mass above the face, m.
    pub height: f64,
    /// `atan(margin / height)`, radians.
    pub tipping_angle: f64,
}

impl RestingFace {
    /// The rotation (object to world) that puts this face down, before any yaw: it turns
    /// `normal` to `-z`.
    pub fn rotation(&self) -> DQuat {
        DQuat::from_rotation_arc(self.normal, DVec3::NEG_Z)
    }
}

/// The stable resting faces of an object with convex hull `hull` and centre of mass `com`
/// (object frame), largest tipping angle first (ties by area, then normal, so the order is
/// deterministic).
///
/// Errors: [`crate::ErrorKind::InvalidParameter`] for bad settings or a non-finite centre of
/// mass.
pub fn resting_faces(hull: &ConvexHull, com: DVec3, p: &RestParams) -> Result<Vec<RestingFace>> {
    for (name, v) in [
        ("merge_angle", p.merge_angle),
        ("min_tipping_angle", p.min_tipping_angle),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::param(alloc::format!(
                "RestParams::{name} must be finite and >= 0, got {v}"
            )));
        }
    }
    if !p.min_margin.is_finite() || !com.is_finite() {
        return Err(Error::param(
            "resting_faces: min_margin and the centre of mass must be finite",
        ));
    }
    // Triangles by area, largest first, with their normals.
    let mut tris: Vec<(f64, DVec3, usize)> = (0..hull.faces.len())
        .filter_map(|i| {
            let [a, b, c] = hull.triangle(i);
            let x = (b - a).cross(c - a);
            let l = x.length();
            (l > 0.0).then(|| (l / 2.0, x / l, i))
        })
        .collect();
    tris.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.2.cmp(&y.2)));
    let cos_merge = libm::cos(p.merge_angle);
    // Faces: seed normal, area-weighted normal sum, area, triangles.
    let mut groups: Vec<(DVec3, DVec3, f64, Vec<usize>)> = Vec::new();
    for &(area, n, i) in &tris {
        match groups.iter_mut().find(|g| g.0.dot(n) >= cos_merge) {
            Some(g) => {
                g.1 += n * area;
                g.2 += area;
                g.3.push(i);
            }
            None => groups.push((n, n * area, area, alloc::vec![i])),
        }
    }
    let mut out: Vec<RestingFace> = Vec::new();
    for (_, sum, area, members) in groups {
        let n = sum.normalize_or_zero();
        if n == DVec3::ZERO {
            continue;
        }
        let h = hull
            .vertices
            .iter()
            .map(|v| v.dot(n))
            .fold(f64::NEG_INFINITY, f64::max);
        // A basis of the face's plane.
        let u = n.any_orthonormal_vector();
        let w = n.cross(u);
        let poly: Vec<[f64; 2]> = members
            .iter()
            .flat_map(|&i| hull.triangle(i))
            .map(|v| [v.dot(u), v.dot(w)])
            .collect();
        let poly = hull_2d(poly);
        if poly.len() < 3 {
            continue;
        }
        let c = [com.dot(u), com.dot(w)];
        let margin = inside_margin(&poly, c);
        let height = h - com.dot(n);
        if height.is_nan() || height <= 0.0 {
            continue;
        }
        let tipping_angle = libm::atan2(margin, height);
        if margin >= p.min_margin && tipping_angle >= p.min_tipping_angle {
            out.push(RestingFace {
                normal: n,
                area,
                margin,
                height,
                tipping_angle,
            });
        }
    }
    out.sort_by(|a, b| {
        b.tipping_angle
            .total_cmp(&a.tipping_angle)
            .then(b.area.total_cmp(&a.area))
            .then(a.normal.x.total_cmp(&b.normal.x))
            .then(a.normal.y.total_cmp(&b.normal.y))
            .then(a.normal.z.total_cmp(&b.normal.z))
    });
    // One physical face can come out as two neighbouring groups: keep the steadier.
    let mut kept: Vec<RestingFace> = Vec::new();
    let cos_dup = libm::cos(2.0 * p.merge_angle);
    for f in out {
        if kept.iter().all(|k| k.normal.dot(f.normal) < cos_dup) {
            kept.push(f);
        }
    }
    Ok(kept)
}

/// Counter-clockwise convex hull of 2-D points (Andrew's monotone chain), collinear points
/// dropped.
fn hull_2d(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut h: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = h.len();
        let it: Vec<[f64; 2]> = if pass == 0 {
            pts.clone()
        } else {
            pts.iter().rev().copied().collect()
        };
        for q in it {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

/// Signed distance from `c` to the boundary of the convex counter-clockwise polygon `poly`:
/// positive inside.
fn inside_margin(poly: &[[f64; 2]], c: [f64; 2]) -> f64 {
    let mut m = f64::INFINITY;
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let l = libm::sqrt(ex * ex + ey * ey);
        if l == 0.0 {
            continue;
        }
        // Left of a counter-clockwise edge is inside.
        let d = (ex * (c[1] - a[1]) - ey * (c[0] - a[0])) / l;
        m = m.min(d);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TriMesh;

    fn faces_of(mesh: &TriMesh, com: DVec3) -> Vec<RestingFace> {
        let h = ConvexHull::new(&mesh.vertices).unwrap();
        resting_faces(&h, com, &RestParams::default()).unwrap()
    }

    /// A closed cylinder of radius `r`, height `h` along z, `n` sides.
    pub(crate) fn cylinder(r: f64, h: f64, n: usize) -> TriMesh {
        let mut v = Vec::new();
        for k in 0..n {
            let a = 2.0 * core::f64::consts::PI * k as f64 / n as f64;
            v.push(DVec3::new(r * libm::cos(a), r * libm::sin(a), -h / 2.0));
            v.push(DVec3::new(r * libm::cos(a), r * libm::sin(a), h / 2.0));
        }
        let mut f = Vec::new();
        for k in 0..n as u32 {
            let (a, b) = (2 * k, 2 * ((k + 1) % n as u32));
            f.push([a, b, b + 1]);
            f.push([a, b + 1, a + 1]);
        }
        TriMesh::try_new(v, f).unwrap()
    }

    #[test]
    fn a_box_rests_on_its_six_faces_with_closed_form_margins() {
        let half = DVec3::new(0.03, 0.05, 0.1);
        let faces = faces_of(&TriMesh::cuboid(half), DVec3::ZERO);
        assert_eq!(faces.len(), 6, "{faces:?}");
        for f in &faces {
            // The normal is an axis; the margin is the smaller half-extent in the face's
            // plane, the height the half-extent along the normal.
            let a = f.normal.abs();
            let axis = if a.x > 0.999 {
                0
            } else if a.y > 0.999 {
                1
            } else {
                assert!(a.z > 0.999, "{f:?}");
                2
            };
            let h = [half.x, half.y, half.z];
            let m = (0..3)
                .filter(|&i| i != axis)
                .map(|i| h[i])
                .fold(1.0, f64::min);
            assert!((f.margin - m).abs() < 1e-9, "{f:?}");
            assert!((f.height - h[axis]).abs() < 1e-9, "{f:?}");
            let area = 4.0 * (0..3).filter(|&i| i != axis).map(|i| h[i]).product::<f64>();
            assert!((f.area - area).abs() < 1e-9, "{f:?}");
        }
        // The steadiest first: lying flat on the largest face (the y-z face, normal along x:
        // tipping angle atan(5/3) against atan(3/10) standing up).
        assert!(faces[0].normal.x.abs() > 0.999);
        assert!(faces[5].normal.z.abs() > 0.999);
    }

    #[test]
    fn an_off_centre_mass_removes_the_faces_it_tips_over() {
        // COM 2.8 cm along +x of a 6x10x20 cm box: on the four faces whose polygons contain
        // the x axis the projection is 2 mm from an edge (< 5 mm): only the faces with normal
        // +-x remain, margin 5 cm (the y half-extent), heights 2 mm and 5.8 cm.
        let half = DVec3::new(0.03, 0.05, 0.1);
        let f = faces_of(&TriMesh::cuboid(half), DVec3::new(0.028, 0.0, 0.0));
        assert_eq!(f.len(), 2, "{f:?}");
        assert!(f.iter().all(|x| x.normal.x.abs() > 0.999));
        assert!(f.iter().all(|x| (x.margin - 0.05).abs() < 1e-9));
        let mut h: Vec<f64> = f.iter().map(|x| x.height).collect();
        h.sort_by(f64::total_cmp);
        assert!(
            (h[0] - 0.002).abs() < 1e-9 && (h[1] - 0.058).abs() < 1e-9,
            "{h:?}"
        );
    }

    #[test]
    fn a_cylinder_rests_on_its_two_caps_only() {
        let f = faces_of(&cylinder(0.03, 0.12, 32), DVec3::ZERO);
        assert_eq!(f.len(), 2, "{f:?}");
        for x in &f {
            assert!(x.normal.z.abs() > 0.999);
            // The cap's polygon is the inscribed 32-gon: margin r cos(pi/32).
            let m = 0.03 * libm::cos(core::f64::consts::PI / 32.0);
            assert!((x.margin - m).abs() < 1e-9, "{x:?}");
        }
        // A coarse 6-sided prism is a hexagonal box: it also rests on its six sides
        // (tipping angle 30°).
        assert_eq!(faces_of(&cylinder(0.03, 0.12, 6), DVec3::ZERO).len(), 8);
    }

    #[test]
    fn rotation_puts_the_face_down() {
        let f = faces_of(&TriMesh::cuboid(DVec3::new(0.03, 0.05, 0.1)), DVec3::ZERO);
        for x in &f {
            let d = x.rotation() * x.normal;
            assert!((d - DVec3::NEG_Z).length() < 1e-12);
        }
    }

    #[test]
    fn bad_parameters_are_errors() {
        let h = ConvexHull::new(&TriMesh::cuboid(DVec3::ONE).vertices).unwrap();
        let p = RestParams {
            merge_angle: f64::NAN,
            ..Default::default()
        };
        assert!(resting_faces(&h, DVec3::ZERO, &p).is_err());
        assert!(resting_faces(&h, DVec3::NAN, &RestParams::default()).is_err());
    }
}
