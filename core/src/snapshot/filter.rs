//! Dropping invalid points and voxel-grid downsampling.

// `!(x > 0.0)` is meant: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{Aabb, DVec3};
use alloc::vec::Vec;

/// The finite points of `cloud` and, for each, its index in `cloud.points` (for an organised
/// cloud, the pixel `row * width + column`).
pub fn finite_points(cloud: &PointCloud) -> (Vec<DVec3>, Vec<u32>) {
    let mut pts = Vec::with_capacity(cloud.len());
    let mut pix = Vec::with_capacity(cloud.len());
    for (i, p) in cloud.points.iter().enumerate() {
        if p.is_finite() {
            pts.push(*p);
            pix.push(i as u32);
        }
    }
    (pts, pix)
}

/// Voxel-grid downsampling: one point per occupied cubic voxel of side `voxel` (anchored at
/// the lower corner of the points' bounding box), the centroid of the points in it.
///
/// The output is in voxel order (`z`, then `y`, then `x` index increasing), and each centroid
/// sums its points in input order, so the result depends only on the input.
/// Also returns, for every input point, the index of its output point.
///
/// Errors: [`ErrorKind::InvalidParameter`] for a bad voxel size or one that makes more than
/// 2^21 voxels along an axis, [`ErrorKind::NonFinite`] for a non-finite point.
pub fn voxel_downsample(points: &[DVec3], voxel: f64) -> Result<(Vec<DVec3>, Vec<u32>)> {
    crate::error::positive("voxel size", voxel)?;
    if let Some(i) = points.iter().position(|p| !p.is_finite()) {
        return Err(Error::new(
            ErrorKind::NonFinite,
            alloc::format!("voxel grid: point {i} is not finite"),
        ));
    }
    if points.len() >= u32::MAX as usize {
        return Err(Error::param("voxel grid: too many points"));
    }
    if points.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let b = Aabb::from_points(points.iter());
    let inv = 1.0 / voxel;
    let mut dims = [0u64; 3];
    for (k, e) in ((b.max - b.min) * inv).to_array().into_iter().enumerate() {
        let d = libm::floor(e) + 1.0;
        if !(d <= (1u64 << 21) as f64) {
            return Err(Error::param(alloc::format!(
                "voxel size {voxel} is too small for an extent of {} m",
                e * voxel
            )));
        }
        dims[k] = d as u64;
    }
    let key = |p: DVec3| -> u64 {
        let q = (p - b.min) * inv;
        let c = |v: f64, d: u64| (libm::floor(v).max(0.0) as u64).min(d - 1);
        let (x, y, z) = (c(q.x, dims[0]), c(q.y, dims[1]), c(q.z, dims[2]));
        x + dims[0] * (y + dims[1] * z)
    };
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (key(*p), i as u32))
        .collect();
    crate::spatial::sort_keyed(&mut keyed, dims[0] * dims[1] * dims[2]);
    let mut out = Vec::new();
    let mut of = alloc::vec![0u32; points.len()];
    let mut j = 0;
    while j < keyed.len() {
        let k = keyed[j].0;
        let mut s = DVec3::ZERO;
        let mut e = j;
        while e < keyed.len() && keyed[e].0 == k {
            s += points[keyed[e].1 as usize];
            of[keyed[e].1 as usize] = out.len() as u32;
            e += 1;
        }
        out.push(s / (e - j) as f64);
        j = e;
    }
    Ok((out, of))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxel_centroids() {
        let pts = [
            DVec3::new(0.001, 0.001, 0.0),
            DVec3::new(0.003, 0.001, 0.0),
            DVec3::new(0.012, 0.0, 0.0),
        ];
        let (v, of) = voxel_downsample(&pts, 0.005).unwrap();
        assert_eq!(v.len(), 2);
        assert!((v[0] - DVec3::new(0.002, 0.001, 0.0)).length() < 1e-15);
        assert_eq!(of, [0, 0, 1]);
        assert!(voxel_downsample(&pts, -1.0).is_err());
        assert!(voxel_downsample(&[DVec3::NAN], 0.1).is_err());
    }
}
