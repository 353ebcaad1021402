//! Planes, the table-plane fit (seeded RANSAC, then least squares on the inliers), and the
//! default robot base placement relative to the table.

// `!(x > 0.0)` is meant: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::normals::{centred_scatter, sym3_eigen};
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{DMat3, DVec3, Pose};
use crate::rng::Rng;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// The plane `n . x = d` with unit normal `n`; the signed distance of `x` is `n . x - d`
/// (the convention of [`Obb::min_signed_distance_to_plane`](crate::geometry::Obb::min_signed_distance_to_plane)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// Unit normal (for the table: pointing up, toward the camera side).
    pub n: DVec3,
    /// Offset: `n . x = d` on the plane.
    pub d: f64,
}

impl Plane {
    /// The plane `n . x = d`, normalising `n` (and `d` with it).
    ///
    /// Errors: [`ErrorKind::NonFinite`] or [`ErrorKind::InvalidParameter`] for a non-finite or
    /// zero normal.
    pub fn new(n: DVec3, d: f64) -> Result<Plane> {
        if !(n.is_finite() && d.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                alloc::format!("plane n={n} d={d} is not finite"),
            ));
        }
        let l = n.length();
        if !(l > 1e-300) {
            return Err(Error::param("plane normal is zero"));
        }
        Ok(Plane { n: n / l, d: d / l })
    }

    /// The plane through three points (None when they are collinear).
    pub fn from_points(a: DVec3, b: DVec3, c: DVec3) -> Option<Plane> {
        let n = (b - a).cross(c - a);
        let l = n.length();
        let scale = (b - a).length_squared().max((c - a).length_squared());
        if !(l > 1e-12 * scale) || !l.is_finite() {
            return None;
        }
        let n = n / l;
        Some(Plane { n, d: n.dot(a) })
    }

    /// The plane `z = 0` with `n = +z`.
    pub const XY: Plane = Plane {
        n: DVec3::Z,
        d: 0.0,
    };

    /// Signed distance `n . x - d` (positive on the side `n` points to).
    #[inline]
    pub fn signed_distance(&self, x: DVec3) -> f64 {
        self.n.dot(x) - self.d
    }

    /// Orthogonal projection of `x` onto the plane.
    pub fn project(&self, x: DVec3) -> DVec3 {
        x - self.n * self.signed_distance(x)
    }

    /// The same plane with the other normal.
    pub fn flipped(&self) -> Plane {
        Plane {
            n: -self.n,
            d: -self.d,
        }
    }

    /// The plane moved by `t` (if `x` is on `self`, `t(x)` is on the result).
    pub fn transformed(&self, t: &Pose) -> Plane {
        let n = t.transform_vector(self.n);
        Plane {
            n,
            d: self.d + n.dot(t.t),
        }
    }

    /// Angle between the two normals, radians in `[0, pi]`.
    pub fn angle_to(&self, other: &Plane) -> f64 {
        libm::atan2(self.n.cross(other.n).length(), self.n.dot(other.n))
    }
}

/// Options of [`fit_plane_ransac`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaneParams {
    /// Inlier distance, metres (0.01: about 3 sigma of Kinect noise at 1.5 m).
    pub threshold: f64,
    /// Most RANSAC hypotheses (1000).
    pub max_iterations: usize,
    /// Stop once a plane with this probability of being outlier-free has been drawn, by the
    /// standard bound `N = log(1 - p) / log(1 - w^3)` with `w` the best inlier ratio (0.999).
    pub confidence: f64,
    /// Hypotheses are scored on at most this many points drawn from the input (4000).
    pub score_points: usize,
    /// Least-squares refinements on the inliers after RANSAC (3).
    pub refine_iterations: usize,
    /// Fewest inliers of an acceptable plane (200).
    pub min_inliers: usize,
    /// Expected plane normal (either sign), in the frame of the points, or None.
    pub up_hint: Option<DVec3>,
    /// With `up_hint`, hypotheses tilted more than this from it are rejected, radians (0.5,
    /// about 29 degrees).
    pub max_tilt: f64,
    /// `(v, c)`: hypotheses whose normal, oriented toward the viewpoint, has `n . v < c` are
    /// rejected (None). [`prepare`](super::prepare) uses it for an upright camera.
    pub half_space: Option<(DVec3, f64)>,
    /// Seed of the hypotheses (0).
    pub seed: u64,
}

impl Default for PlaneParams {
    fn default() -> Self {
        PlaneParams {
            threshold: 0.01,
            max_iterations: 1000,
            confidence: 0.999,
            score_points: 4000,
            refine_iterations: 3,
            min_inliers: 200,
            up_hint: None,
            max_tilt: 0.5,
            half_space: None,
            seed: 0,
        }
    }
}

impl PlaneParams {
    /// Check every field.
    pub fn validate(&self) -> Result<()> {
        crate::error::positive("plane threshold", self.threshold)?;
        if !(1..=10_000_000).contains(&self.max_iterations) {
            return Err(Error::param(alloc::format!(
                "plane max_iterations {} must be 1 to 1e7",
                self.max_iterations
            )));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::param(alloc::format!(
                "plane confidence {} must be in (0, 1)",
                self.confidence
            )));
        }
        if self.score_points < 3 {
            return Err(Error::param("plane score_points must be >= 3"));
        }
        if self.refine_iterations > 100 {
            return Err(Error::param("plane refine_iterations must be <= 100"));
        }
        if let Some(h) = self.up_hint {
            if !h.is_finite() || !(h.length() > 1e-12) {
                return Err(Error::param(alloc::format!(
                    "plane up_hint {h} must be finite and non-zero"
                )));
            }
            if !(self.max_tilt > 0.0 && self.max_tilt <= core::f64::consts::PI) {
                return Err(Error::param(alloc::format!(
                    "plane max_tilt {} must be in (0, pi]",
                    self.max_tilt
                )));
            }
        }
        if let Some((v, c)) = self.half_space {
            if !(v.is_finite() && c.is_finite() && v.length() > 1e-12) {
                return Err(Error::param(alloc::format!(
                    "plane half_space ({v}, {c}) must be finite with a non-zero direction"
                )));
            }
        }
        Ok(())
    }
}

/// A fitted plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaneFit {
    /// The plane, normal toward the viewpoint.
    pub plane: Plane,
    /// Points within the threshold of the refined plane.
    pub inliers: usize,
    /// RMS distance of the inliers to the plane, metres.
    pub rms: f64,
}

/// Least-squares plane (centroid, and the eigenvector of the smallest eigenvalue of the
/// scatter matrix) of `points[i]` for `i` in `idx`; None with fewer than three points or when
/// they are collinear.
pub fn fit_plane_least_squares(points: &[DVec3], idx: &[usize]) -> Option<Plane> {
    let (c, m) = centred_scatter(idx.iter().map(|&i| points[i]))?;
    let (vals, vecs) = sym3_eigen(m);
    // Collinear: two vanishing eigenvalues.
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| vals[a].total_cmp(&vals[b]));
    if !(vals[order[1]] > 1e-18 * vals[order[2]].max(1e-300)) {
        return None;
    }
    let n = vecs[order[0]].normalize_or_zero();
    if n == DVec3::ZERO || !n.is_finite() {
        return None;
    }
    Some(Plane { n, d: n.dot(c) })
}

fn inliers_of(points: &[DVec3], plane: &Plane, threshold: f64, out: &mut Vec<usize>) {
    out.clear();
    out.extend((0..points.len()).filter(|&i| plane.signed_distance(points[i]).abs() <= threshold));
}

fn finish(points: &[DVec3], plane: Plane, threshold: f64, viewpoint: DVec3) -> PlaneFit {
    let plane = if plane.signed_distance(viewpoint) < 0.0 {
        plane.flipped()
    } else {
        plane
    };
    let (mut n, mut s2) = (0usize, 0.0);
    for p in points {
        let e = plane.signed_distance(*p);
        if e.abs() <= threshold {
            n += 1;
            s2 += e * e;
        }
    }
    PlaneFit {
        plane,
        inliers: n,
        rms: if n > 0 {
            libm::sqrt(s2 / n as f64)
        } else {
            0.0
        },
    }
}

/// Refine `plane` by `iterations` rounds of least squares on the points within `threshold`
/// of the current estimate, then orient the normal toward `viewpoint`.
///
/// Errors: [`ErrorKind::NoConvergence`] when fewer than three (non-collinear) inliers remain.
pub fn refine_plane(
    points: &[DVec3],
    plane: &Plane,
    threshold: f64,
    iterations: usize,
    viewpoint: DVec3,
) -> Result<PlaneFit> {
    crate::error::positive("plane threshold", threshold)?;
    let mut cur = *plane;
    let mut idx = Vec::new();
    for _ in 0..iterations {
        inliers_of(points, &cur, threshold, &mut idx);
        let mut next = fit_plane_least_squares(points, &idx).ok_or_else(|| {
            Error::new(
                ErrorKind::NoConvergence,
                alloc::format!(
                    "plane refinement: {} inliers within {threshold} m, need 3 non-collinear",
                    idx.len()
                ),
            )
        })?;
        if next.n.dot(cur.n) < 0.0 {
            next = next.flipped();
        }
        cur = next;
    }
    Ok(finish(points, cur, threshold, viewpoint))
}

/// Fit the dominant plane of `points` by seeded RANSAC followed by least-squares refinement
/// on the inliers (see [`PlaneParams`] for the defaults); the normal is oriented toward
/// `viewpoint` (the camera position in the points' frame).
///
/// Errors: [`ErrorKind::Empty`] with fewer than three points, [`ErrorKind::NonFinite`] for a
/// non-finite point, [`ErrorKind::InvalidParameter`] for bad parameters,
/// [`ErrorKind::NoConvergence`] when no hypothesis passes the tilt test or the best plane has
/// fewer than `min_inliers` inliers.
pub fn fit_plane_ransac(points: &[DVec3], viewpoint: DVec3, p: &PlaneParams) -> Result<PlaneFit> {
    p.validate()?;
    if points.len() < 3 {
        return Err(Error::new(
            ErrorKind::Empty,
            alloc::format!("plane fit: {} points, need at least 3", points.len()),
        ));
    }
    if let Some(i) = points.iter().position(|q| !q.is_finite()) {
        return Err(Error::new(
            ErrorKind::NonFinite,
            alloc::format!("plane fit: point {i} is not finite"),
        ));
    }
    if !viewpoint.is_finite() {
        return Err(Error::new(
            ErrorKind::NonFinite,
            "plane fit: viewpoint is not finite",
        ));
    }
    let mut rng = Rng::new(p.seed);
    // The scoring subset: a seeded partial Fisher-Yates shuffle.
    let score: Vec<DVec3> = if points.len() > p.score_points {
        let mut idx: Vec<u32> = (0..points.len() as u32).collect();
        for i in 0..p.score_points {
            let j = i + rng.below(idx.len() - i);
            idx.swap(i, j);
        }
        idx[..p.score_points]
            .iter()
            .map(|&i| points[i as usize])
            .collect()
    } else {
        points.to_vec()
    };
    let m = score.len();
    let cos_tilt = p.up_hint.map(|h| (h.normalize(), libm::cos(p.max_tilt)));
    let half = p.half_space.map(|(v, c)| (v.normalize(), c));
    let mut best: Option<(usize, Plane)> = None;
    let mut needed = p.max_iterations;
    let mut it = 0;
    while it < needed.min(p.max_iterations) {
        it += 1;
        let a = rng.below(m);
        let b = rng.below(m);
        let c = rng.below(m);
        if a == b || b == c || a == c {
            continue;
        }
        let Some(pl) = Plane::from_points(score[a], score[b], score[c]) else {
            continue;
        };
        if let Some((h, ct)) = cos_tilt {
            if pl.n.dot(h).abs() < ct {
                continue;
            }
        }
        if let Some((v, c)) = half {
            let toward = if pl.signed_distance(viewpoint) < 0.0 {
                -pl.n
            } else {
                pl.n
            };
            if toward.dot(v) < c {
                continue;
            }
        }
        let count = score
            .iter()
            .filter(|q| pl.signed_distance(**q).abs() <= p.threshold)
            .count();
        if best.is_none_or(|(bc, _)| count > bc) {
            best = Some((count, pl));
            let w = count as f64 / m as f64;
            let w3 = w * w * w;
            needed = if w3 >= 1.0 - 1e-12 {
                1
            } else {
                let n = libm::log(1.0 - p.confidence) / libm::log(1.0 - w3);
                if n.is_finite() && n < p.max_iterations as f64 {
                    (libm::ceil(n) as usize).max(1)
                } else {
                    p.max_iterations
                }
            };
        }
    }
    let Some((_, plane)) = best else {
        return Err(Error::new(
            ErrorKind::NoConvergence,
            alloc::format!(
                "plane fit: no valid hypothesis in {it} draws{}",
                if p.up_hint.is_some() {
                    " within the tilt limit"
                } else {
                    ""
                }
            ),
        ));
    };
    let fit = if p.refine_iterations > 0 {
        refine_plane(points, &plane, p.threshold, p.refine_iterations, viewpoint)?
    } else {
        finish(points, plane, p.threshold, viewpoint)
    };
    if let Some((h, ct)) = cos_tilt {
        if fit.plane.n.dot(h).abs() < ct {
            return Err(Error::new(
                ErrorKind::NoConvergence,
                alloc::format!(
                    "plane fit: refined normal {} is tilted more than {} rad from the hint {h}",
                    fit.plane.n,
                    p.max_tilt
                ),
            ));
        }
    }
    if let Some((v, c)) = half {
        if fit.plane.n.dot(v) < c {
            return Err(Error::new(
                ErrorKind::NoConvergence,
                alloc::format!(
                    "plane fit: refined normal {} leaves the half-space n . {v} >= {c}",
                    fit.plane.n
                ),
            ));
        }
    }
    if fit.inliers < p.min_inliers {
        return Err(Error::new(
            ErrorKind::NoConvergence,
            alloc::format!(
                "plane fit: best plane has {} inliers within {} m, need {}",
                fit.inliers,
                p.threshold,
                p.min_inliers
            ),
        ));
    }
    Ok(fit)
}

/// A default robot base frame for a camera whose pose is unknown, from the table plane
/// `table` expressed in the camera frame (`x` right, `y` down, `z` forward): returns the
/// camera pose in that base frame (camera-to-base).
///
/// The base frame is placed as for a robot standing on the camera's side of the table and
/// facing the way the camera looks (a head- or shoulder-mounted camera):
///
/// - `z` is the table normal, pointing to the camera's side, so the table top is `z = 0`;
/// - `x` (forward) is the optical axis projected onto the table (if the camera looks straight
///   down, the image's up direction `-y` projected instead); `y = z x x` (to the left);
/// - the origin is on the table plane, `reach` metres behind the *focus* along `-x`, where the
///   focus is `focus` (camera frame, e.g. the centroid of the observed objects) projected
///   onto the table, or, when None, the point where the optical axis meets the table (the foot
///   of the camera on the table if the axis does not meet it in front of the camera).
///
/// So the observed objects sit `reach` metres in front of the base (`x = reach`, `y = 0`):
/// 0.6 m is mid-workspace for 7-DOF arms such as the KUKA LWR 4+ and LBR iiwa (reach about
/// 0.8 m), with the base mounted at table height.
///
/// Errors: [`ErrorKind::NonFinite`] for non-finite input, [`ErrorKind::InvalidParameter`] for
/// a negative `reach` or a camera lying in the table plane.
pub fn default_camera_pose_from_table(
    table: &Plane,
    focus: Option<DVec3>,
    reach: f64,
) -> Result<Pose> {
    if !(table.n.is_finite() && table.d.is_finite() && focus.is_none_or(|f| f.is_finite())) {
        return Err(Error::new(
            ErrorKind::NonFinite,
            "default camera pose: non-finite table plane or focus",
        ));
    }
    if !(reach.is_finite() && reach >= 0.0) {
        return Err(Error::param(alloc::format!(
            "default camera pose: reach {reach} must be finite and >= 0"
        )));
    }
    let mut plane = Plane::new(table.n, table.d)?;
    // The camera (origin) must be on the positive side.
    let h = plane.signed_distance(DVec3::ZERO);
    if h.abs() < 1e-9 {
        return Err(Error::param(
            "default camera pose: the camera lies in the table plane",
        ));
    }
    if h < 0.0 {
        plane = plane.flipped();
    }
    let n = plane.n;
    let horiz = |v: DVec3| v - n * v.dot(n);
    let mut fwd = horiz(DVec3::Z);
    if fwd.length() < 1e-6 {
        fwd = horiz(DVec3::NEG_Y);
    }
    let x = fwd.normalize();
    let y = n.cross(x);
    let q = match focus {
        Some(f) => plane.project(f),
        None => {
            // Optical axis t * z_cam meets n . x = d at t = d / n_z.
            let t = if n.z.abs() > 1e-12 {
                plane.d / n.z
            } else {
                -1.0
            };
            if t > 0.0 {
                DVec3::Z * t
            } else {
                plane.project(DVec3::ZERO)
            }
        }
    };
    let origin = q - x * reach;
    // base -> camera has axes (x, y, n) and origin `origin` in the camera frame.
    let base_in_cam = Pose::try_from_matrix(DMat3::from_cols(x, y, n), origin)?;
    Ok(base_in_cam.inverse())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ransac_on_noisy_plane_with_clutter() {
        let mut r = Rng::new(4);
        let truth = Plane::new(DVec3::new(0.1, -0.8, -0.5), -0.9).unwrap();
        let (u, v) = (
            truth.n.any_orthonormal_pair().0,
            truth.n.any_orthonormal_pair().1,
        );
        let base = truth.n * truth.d;
        let mut pts = Vec::new();
        for _ in 0..3000 {
            pts.push(
                base + u * (r.uniform() - 0.5)
                    + v * (r.uniform() - 0.5)
                    + truth.n * (0.002 * r.normal()),
            );
        }
        for _ in 0..1500 {
            pts.push(base + r.normal_vec3(0.2));
        }
        let fit = fit_plane_ransac(&pts, DVec3::ZERO, &PlaneParams::default()).unwrap();
        assert!(fit.plane.signed_distance(DVec3::ZERO) > 0.0);
        let t = if truth.signed_distance(DVec3::ZERO) > 0.0 {
            truth
        } else {
            truth.flipped()
        };
        assert!(fit.plane.angle_to(&t) < 0.005, "{fit:?}");
        assert!((fit.plane.d - t.d).abs() < 0.001);
        // Same seed, same answer.
        assert_eq!(
            fit,
            fit_plane_ransac(&pts, DVec3::ZERO, &PlaneParams::default()).unwrap()
        );
        // A hint at right angles rejects it.
        let p = PlaneParams {
            up_hint: Some(u),
            max_tilt: 0.2,
            ..Default::default()
        };
        assert!(fit_plane_ransac(&pts, DVec3::ZERO, &p).is_err());
        assert_eq!(
            fit_plane_ransac(&pts[..2], DVec3::ZERO, &PlaneParams::default())
                .unwrap_err()
                .kind(),
            ErrorKind::Empty
        );
    }

    #[test]
    fn default_pose_puts_the_focus_ahead() {
        // Camera 0.8 m above the table, pitched down 45 degrees.
        let cam =
            crate::render::look_at_pose(DVec3::new(-0.8, 0.0, 0.8), DVec3::ZERO, DVec3::Z).unwrap();
        let table_cam = Plane::XY.transformed(&cam.inverse());
        let pose = default_camera_pose_from_table(&table_cam, None, 0.6).unwrap();
        // The optical axis hits the table at base (0.6, 0, 0); the camera is 0.8 m up.
        let hit = pose.transform_point(DVec3::Z * 0.8 * 2f64.sqrt());
        assert!((hit - DVec3::new(0.6, 0.0, 0.0)).length() < 1e-9, "{hit}");
        assert!(
            (pose.t - DVec3::new(-0.2, 0.0, 0.8)).length() < 1e-9,
            "{}",
            pose.t
        );
    }
}
