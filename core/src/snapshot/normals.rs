//! Surface normals by principal component analysis over neighbourhoods, oriented toward the
//! viewpoint.

// `!(x > 0.0)` is meant: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::DVec3;
use crate::spatial::SpatialGrid;
use alloc::vec::Vec;

/// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations: eigenvalues and
/// the matching unit eigenvectors (unordered).
pub(crate) fn sym3_eigen(m: [[f64; 3]; 3]) -> ([f64; 3], [DVec3; 3]) {
    let mut a = m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
    for _ in 0..50 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if !(off > 1e-30 * scale * scale) {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            let t = {
                let s = if theta >= 0.0 { 1.0 } else { -1.0 };
                let at = theta.abs();
                if at > 1e150 {
                    s * 0.5 / at
                } else {
                    s / (at + libm::sqrt(at * at + 1.0))
                }
            };
            let c = 1.0 / libm::sqrt(t * t + 1.0);
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in v.iter_mut() {
                let (vkp, vkq) = (row[p], row[q]);
                row[p] = c * vkp - s * vkq;
                row[q] = s * vkp + c * vkq;
            }
        }
    }
    let col = |j: usize| DVec3::new(v[0][j], v[1][j], v[2][j]);
    ([a[0][0], a[1][1], a[2][2]], [col(0), col(1), col(2)])
}

/// Unit eigenvector of the smallest eigenvalue of a symmetric 3x3 matrix, and the
/// eigenvalues sorted increasingly.
pub(crate) fn smallest_eigenvector(m: [[f64; 3]; 3]) -> (DVec3, [f64; 3]) {
    let (vals, vecs) = sym3_eigen(m);
    let mut o = [0usize, 1, 2];
    o.sort_by(|&a, &b| vals[a].total_cmp(&vals[b]));
    (vecs[o[0]], [vals[o[0]], vals[o[1]], vals[o[2]]])
}

/// The centroid of `points` and their scatter matrix about it (sum of the outer products of
/// the offsets), or None for fewer than three points.
pub(crate) fn centred_scatter(
    points: impl Iterator<Item = DVec3> + Clone,
) -> Option<(DVec3, [[f64; 3]; 3])> {
    let (mut c, mut n) = (DVec3::ZERO, 0usize);
    for p in points.clone() {
        c += p;
        n += 1;
    }
    if n < 3 {
        return None;
    }
    c /= n as f64;
    let mut m = [[0.0f64; 3]; 3];
    for p in points {
        let d = (p - c).to_array();
        for a in 0..3 {
            for b in a..3 {
                m[a][b] += d[a] * d[b];
            }
        }
    }
    m[1][0] = m[0][1];
    m[2][0] = m[0][2];
    m[2][1] = m[1][2];
    Some((c, m))
}

/// The direction of least variance of `points` (the unoriented normal of the plane fitted to
/// them), or None for fewer than three points, points on a line, or a non-finite result.
pub(crate) fn least_variance_direction(
    points: impl Iterator<Item = DVec3> + Clone,
) -> Option<DVec3> {
    let (_, m) = centred_scatter(points)?;
    let (v, vals) = smallest_eigenvector(m);
    (vals[1] > 1e-12 * vals[2] && v.is_finite()).then_some(v)
}

/// Options of [`estimate_normals`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NormalParams {
    /// Neighbourhood radius, metres (0.015: three 5 mm voxels).
    pub radius: f64,
    /// At most this many nearest neighbours within the radius (32).
    pub max_neighbours: usize,
}

impl Default for NormalParams {
    fn default() -> Self {
        NormalParams {
            radius: 0.015,
            max_neighbours: 32,
        }
    }
}

/// Unit normal of every point: the direction of least variance of its neighbours within
/// `params.radius` (at most `params.max_neighbours` nearest ones, the point itself included),
/// flipped to face `viewpoint` (`n . (viewpoint - p) >= 0`). A point with fewer than three
/// neighbours, or whose neighbours are collinear, gets the unit vector toward the viewpoint.
///
/// Errors: [`ErrorKind::InvalidParameter`] for a bad radius or `max_neighbours < 3`,
/// [`ErrorKind::NonFinite`] for a non-finite point or viewpoint.
pub fn estimate_normals(
    points: &[DVec3],
    viewpoint: DVec3,
    params: &NormalParams,
) -> Result<Vec<DVec3>> {
    let all: Vec<usize> = (0..points.len()).collect();
    estimate_normals_at(points, &all, viewpoint, params)
}

/// [`estimate_normals`] for the points `points[i]`, `i` in `indices` only (their neighbours
/// are taken from all of `points`); one normal per index, in order.
///
/// Errors: those of [`estimate_normals`], and [`ErrorKind::Mismatch`] for an index past
/// `points`.
pub fn estimate_normals_at(
    points: &[DVec3],
    indices: &[usize],
    viewpoint: DVec3,
    params: &NormalParams,
) -> Result<Vec<DVec3>> {
    crate::error::positive("normal radius", params.radius)?;
    if params.max_neighbours < 3 {
        return Err(Error::param(alloc::format!(
            "normal max_neighbours {} must be >= 3",
            params.max_neighbours
        )));
    }
    if !viewpoint.is_finite() {
        return Err(Error::new(
            ErrorKind::NonFinite,
            "normals: viewpoint is not finite",
        ));
    }
    if let Some(&i) = indices.iter().find(|&&i| i >= points.len()) {
        return Err(Error::new(
            ErrorKind::Mismatch,
            alloc::format!("normals: index {i} past {} points", points.len()),
        ));
    }
    let grid = SpatialGrid::build(points, params.radius)?;
    // Chunks of points are independent: the result does not depend on the thread count.
    let chunk = |ids: &[usize]| -> Vec<DVec3> {
        let mut nb: Vec<(f64, u32)> = Vec::new();
        ids.iter()
            .map(|&i| normal_at(points, &grid, i, viewpoint, params, &mut nb))
            .collect()
    };
    const CHUNK: usize = 2048;
    #[cfg(feature = "std")]
    let parts: Vec<Vec<DVec3>> = {
        use rayon::prelude::*;
        indices.par_chunks(CHUNK).map(chunk).collect()
    };
    #[cfg(not(feature = "std"))]
    let parts: Vec<Vec<DVec3>> = indices.chunks(CHUNK).map(chunk).collect();
    Ok(parts.concat())
}

fn normal_at(
    points: &[DVec3],
    grid: &SpatialGrid,
    idx: usize,
    viewpoint: DVec3,
    params: &NormalParams,
    nb: &mut Vec<(f64, u32)>,
) -> DVec3 {
    let p = points[idx];
    let k = params.max_neighbours;
    let to_view = viewpoint - p;
    let fallback = to_view.normalize_or(DVec3::Z);
    {
        nb.clear();
        grid.for_each_within_radius(p, params.radius, |i, d2| nb.push((d2, i as u32)));
        if nb.len() > k {
            nb.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            nb.truncate(k);
        }
        let Some(n) = least_variance_direction(nb.iter().map(|&(_, i)| points[i as usize])) else {
            return fallback;
        };
        let n = n.normalize_or(fallback);
        if n.dot(to_view) < 0.0 {
            -n
        } else {
            n
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn jacobi_eigen() {
        let m = [[4.0, 1.0, -2.0], [1.0, 2.0, 0.5], [-2.0, 0.5, 3.0]];
        let (vals, vecs) = sym3_eigen(m);
        for k in 0..3 {
            let v = vecs[k];
            let mv = DVec3::new(
                m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
                m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
            );
            assert!((mv - v * vals[k]).length() < 1e-12);
            assert!((v.length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn normals_of_a_noisy_plane_face_the_viewpoint() {
        let mut r = Rng::new(1);
        let pts: Vec<DVec3> = (0..4000)
            .map(|_| DVec3::new(r.uniform() * 0.3, r.uniform() * 0.3, 0.0005 * r.normal()))
            .collect();
        let n =
            estimate_normals(&pts, DVec3::new(0.0, 0.0, -1.0), &NormalParams::default()).unwrap();
        let good = n.iter().filter(|v| v.dot(DVec3::NEG_Z) > 0.98).count();
        assert!(good > 3900, "{good}");
    }
}
