//! Triangle meshes and area-uniform surface sampling.

use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{Aabb, Pose};
use crate::rng::Rng;
use alloc::vec::Vec;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A triangle mesh: vertices, optional per-vertex normals, triangles as vertex indices.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<DVec3>,
    /// Per-vertex normals, if the file gave them (used only as a hint for face orientation).
    pub normals: Option<Vec<DVec3>>,
    /// Triangles (counter-clockwise seen from outside, when the source is consistent).
    pub faces: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A mesh from vertices and faces, checking indices and finiteness.
    pub fn try_new(vertices: Vec<DVec3>, faces: Vec<[u32; 3]>) -> Result<Self> {
        let m = TriMesh {
            vertices,
            normals: None,
            faces,
        };
        m.validate()?;
        Ok(m)
    }

    /// Check that faces index existing vertices and vertices are finite.
    pub fn validate(&self) -> Result<()> {
        let n = self.vertices.len();
        if let Some(i) = self.vertices.iter().position(|v| !v.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                alloc::format!("vertex {i} is not finite"),
            ));
        }
        for (fi, f) in self.faces.iter().enumerate() {
            if f.iter().any(|&v| v as usize >= n) {
                return Err(Error::format(alloc::format!(
                    "face {fi} {f:?} indexes past the {n} vertices"
                )));
            }
        }
        if let Some(nr) = &self.normals {
            if nr.len() != n {
                return Err(Error::new(
                    ErrorKind::Mismatch,
                    alloc::format!("{} normals for {n} vertices", nr.len()),
                ));
            }
        }
        Ok(())
    }

    /// A closed box `[-half, half]` of 12 triangles wound outward (tests, examples, obstacles).
    pub fn cuboid(half: DVec3) -> TriMesh {
        let vertices: Vec<DVec3> = (0..8)
            .map(|i| {
                DVec3::new(
                    if i & 1 == 0 { -half.x } else { half.x },
                    if i & 2 == 0 { -half.y } else { half.y },
                    if i & 4 == 0 { -half.z } else { half.z },
                )
            })
            .collect();
        let faces = alloc::vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        TriMesh {
            vertices,
            normals: None,
            faces,
        }
    }

    /// Triangle `i` as three points.
    #[inline]
    pub fn triangle(&self, i: usize) -> [DVec3; 3] {
        let f = self.faces[i];
        [
            self.vertices[f[0] as usize],
            self.vertices[f[1] as usize],
            self.vertices[f[2] as usize],
        ]
    }

    /// Unit normal of face `i` from its winding (zero for degenerate faces).
    pub fn face_normal(&self, i: usize) -> DVec3 {
        let [a, b, c] = self.triangle(i);
        (b - a).cross(c - a).normalize_or_zero()
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        (0..self.faces.len())
            .map(|i| {
                let [a, b, c] = self.triangle(i);
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }

    /// Bounding box of the vertices.
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(self.vertices.iter())
    }

    /// Apply a rigid transform.
    pub fn transform(&mut self, t: &Pose) {
        for v in &mut self.vertices {
            *v = t.transform_point(*v);
        }
        if let Some(n) = &mut self.normals {
            for v in n {
                *v = t.transform_vector(*v);
            }
        }
    }

    /// A transformed copy.
    pub fn transformed(&self, t: &Pose) -> TriMesh {
        let mut m = self.clone();
        m.transform(t);
        m
    }

    /// Multiply every coordinate by `s` (> 0).
    pub fn scale(&mut self, s: f64) {
        for v in &mut self.vertices {
            *v *= s;
        }
    }

    /// Area-weighted face normals flipped, if needed, to agree with the file's vertex normals
    /// (scans often have inconsistent winding but good vertex normals).
    fn oriented_face_normal(&self, i: usize) -> DVec3 {
        let n = self.face_normal(i);
        if let Some(vn) = &self.normals {
            let f = self.faces[i];
            let s = vn[f[0] as usize] + vn[f[1] as usize] + vn[f[2] as usize];
            if s.dot(n) < 0.0 {
                return -n;
            }
        }
        n
    }

    /// Sample `n` points uniformly by area over the surface, with the face normals, from `seed`.
    ///
    /// Faces are chosen by inverse CDF over cumulative areas, points inside a face by the
    /// square-root barycentric rule, so the density is exactly uniform per unit area.
    ///
    /// ```
    /// use protograsp::{TriMesh, geometry::DVec3};
    /// // A unit square in z = 0 made of two triangles.
    /// let m = TriMesh::try_new(
    ///     vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y],
    ///     vec![[0, 1, 2], [0, 2, 3]],
    /// ).unwrap();
    /// let c = m.sample_surface(1000, 1).unwrap();
    /// assert_eq!(c.len(), 1000);
    /// assert!(c.normals.unwrap().iter().all(|n| (*n - DVec3::Z).length() < 1e-12));
    /// ```
    pub fn sample_surface(&self, n: usize, seed: u64) -> Result<PointCloud> {
        self.validate()?;
        if n == 0 {
            return Err(Error::param("sample count must be > 0"));
        }
        let mut cdf = Vec::with_capacity(self.faces.len());
        let mut acc = 0.0;
        for i in 0..self.faces.len() {
            let [a, b, c] = self.triangle(i);
            acc += 0.5 * (b - a).cross(c - a).length();
            cdf.push(acc);
        }
        if acc.is_nan() || acc <= 0.0 {
            return Err(Error::new(
                ErrorKind::Empty,
                alloc::format!("mesh has no area ({} faces)", self.faces.len()),
            ));
        }
        let mut rng = Rng::new(seed);
        let mut pts = Vec::with_capacity(n);
        let mut nrm = Vec::with_capacity(n);
        for _ in 0..n {
            let u = rng.uniform() * acc;
            let fi = cdf.partition_point(|&c| c <= u).min(cdf.len() - 1);
            let [a, b, c] = self.triangle(fi);
            let r1 = libm::sqrt(rng.uniform());
            let r2 = rng.uniform();
            pts.push(a * (1.0 - r1) + b * (r1 * (1.0 - r2)) + c * (r1 * r2));
            nrm.push(self.oriented_face_normal(fi));
        }
        PointCloud::with_normals(pts, nrm)
    }

    /// Sample with a given density (points per square metre), at least one point.
    pub fn sample_surface_density(&self, per_m2: f64, seed: u64) -> Result<PointCloud> {
        crate::error::positive("sampling density", per_m2)?;
        let n = libm::ceil(self.area() * per_m2).max(1.0);
        if n > 5.0e7 {
            return Err(Error::param(alloc::format!(
                "sampling density {per_m2}/m2 asks for {n} points; at most 5e7"
            )));
        }
        self.sample_surface(n as usize, seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_uniform_on_box() {
        // Box 2 x 1 x 1: faces x=+-1 have area 1 each, the four others 2 each (total 10).
        let m = TriMesh::cuboid(DVec3::new(1.0, 0.5, 0.5));
        assert!((m.area() - 10.0).abs() < 1e-12);
        let c = m.sample_surface(100_000, 5).unwrap();
        let on_x = c
            .points
            .iter()
            .filter(|p| (p.x.abs() - 1.0).abs() < 1e-9)
            .count();
        let frac = on_x as f64 / 1e5;
        assert!((frac - 0.2).abs() < 0.005, "{frac}");
        // Normals point outward on a consistently wound closed box.
        let nr = c.normals.as_ref().unwrap();
        assert!(c.points.iter().zip(nr).all(|(p, n)| p.dot(*n) > 0.0));
        // Same seed, same samples.
        assert_eq!(c, m.sample_surface(100_000, 5).unwrap());
    }

    #[test]
    fn bad_meshes() {
        assert_eq!(
            TriMesh::try_new(vec![DVec3::ZERO], vec![[0, 1, 2]])
                .unwrap_err()
                .kind(),
            ErrorKind::Format
        );
        let flat =
            TriMesh::try_new(vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0], vec![[0, 1, 2]]).unwrap();
        assert_eq!(
            flat.sample_surface(10, 1).unwrap_err().kind(),
            ErrorKind::Empty
        );
    }
}
