//! Point-to-plane ICP against the full-resolution depth image: the last step of
//! [`align`](super::align).
//!
//! The annealed chains and their polish maximise a kernel correlation with a field of
//! voxel centroids, whose bandwidth `sigma` limits how finely they can place a model. This
//! step starts from their pose and minimises
//!
//! `E(T) = sum_i w_i (n_i . (T x_i - y_i))^2`
//!
//! over the model points `x_i` that face the camera under `T` (normals `n_i` rotated by `T`),
//! each paired with a measured point `y_i` by projective association (the pixel the model
//! point projects to, and its neighbours within `window` pixels, keeping the one nearest in 3D;
//! the association of KinectFusion, Newcombe et al. 2011). Pairs farther apart than a
//! threshold that shrinks over the iterations are dropped, and the rest weighted by Tukey's
//! biweight, so an occluder or the table does not pull the model. Each step solves the
//! linearised 6 x 6 normal equations (small-angle rotation) by Cholesky.
//!
//! Without a depth image (an unorganised cloud) the pairs come from the nearest scene point
//! in a spatial grid instead.

use glam::{DQuat, DVec3};
use nalgebra::{Matrix6, Vector6};

use crate::geometry::Pose;
use crate::snapshot::DepthMap;
use crate::spatial::SpatialGrid;

/// ICP parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IcpParams {
    /// Iterations (0: [`align`](super::align) skips the ICP).
    pub iterations: usize,
    /// Pair rejection distance at the first iteration, metres.
    pub max_distance_start: f64,
    /// ... and at the last (geometric interpolation in between).
    pub max_distance_end: f64,
    /// Half-width of the projective search window, pixels.
    pub window: usize,
    /// Fewest pairs for an update; below, the pose is left as it is.
    pub min_pairs: usize,
    /// How much nearer than the measured depth a model point must be to count as lying in
    /// observed free space in [`IcpResult::fitness`], metres.
    pub free_space_margin: f64,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams {
            iterations: 30,
            max_distance_start: 0.015,
            max_distance_end: 0.003,
            window: 2,
            min_pairs: 30,
            free_space_margin: 0.01,
        }
    }
}

/// Where measured points come from.
pub enum Target<'a> {
    /// An organised depth image and the base-to-camera transform.
    Depth(&'a DepthMap, Pose),
    /// Scene points in the base frame, in a grid.
    Points(&'a SpatialGrid, &'a [DVec3]),
}

/// Result of [`refine`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// Refined model-to-base pose.
    pub pose: Pose,
    /// Pairs used in the last iteration.
    pub pairs: usize,
    /// RMS point-to-plane residual of those pairs, metres.
    pub rms: f64,
    /// Camera-facing model points that landed on a measurement (within the final distance)
    /// minus those that landed in observed free space: compares refined poses.
    pub fitness: f64,
}

/// Refine `start` (model to base frame) by point-to-plane ICP; see the module docs.
/// `camera` is the camera centre in the base frame (which model points face it).
pub fn refine(
    model_points: &[DVec3],
    model_normals: &[DVec3],
    start: Pose,
    target: &Target,
    camera: DVec3,
    params: &IcpParams,
) -> IcpResult {
    let mut pose = start;
    let mut last = IcpResult {
        pose,
        pairs: 0,
        rms: f64::NAN,
        fitness: f64::NEG_INFINITY,
    };
    let cam_to_base = match target {
        Target::Depth(_, b2c) => b2c.inverse(),
        Target::Points(..) => Pose::default(),
    };
    let n_it = params.iterations.max(1);
    let ratio = params.max_distance_end / params.max_distance_start;
    for it in 0..n_it {
        let f = if n_it > 1 {
            it as f64 / (n_it - 1) as f64
        } else {
            1.0
        };
        let dmax = params.max_distance_start * libm::pow(ratio, f);
        let mut a = Matrix6::<f64>::zeros();
        let mut b = Vector6::<f64>::zeros();
        let mut pairs = 0usize;
        let mut sq = 0.0;
        for (x0, n0) in model_points.iter().zip(model_normals) {
            let x = pose.transform_point(*x0);
            let n = pose.transform_vector(*n0);
            if n.dot(camera - x) <= 0.0 {
                continue;
            }
            let Some(y) = associate(x, target, &cam_to_base, params.window, dmax) else {
                continue;
            };
            let r = n.dot(x - y);
            if r.abs() > dmax {
                continue;
            }
            // Tukey's biweight with cut-off dmax.
            let u = r / dmax;
            let w = (1.0 - u * u) * (1.0 - u * u);
            // Residual after a small motion (omega, tau) about the base origin:
            // r + (x x n) . omega + n . tau.
            let c = x.cross(n);
            let j = [c.x, c.y, c.z, n.x, n.y, n.z];
            for p in 0..6 {
                b[p] -= w * j[p] * r;
                for q in p..6 {
                    a[(p, q)] += w * j[p] * j[q];
                }
            }
            pairs += 1;
            sq += r * r;
        }
        if pairs < params.min_pairs {
            break;
        }
        for p in 0..6 {
            for q in 0..p {
                a[(p, q)] = a[(q, p)];
            }
        }
        // A touch of damping keeps directions the surface does not constrain (the axis of a
        // cylinder) where they are.
        let tr = a.trace() / 6.0;
        for p in 0..6 {
            a[(p, p)] += 1e-6 * tr;
        }
        let Some(ch) = a.cholesky() else {
            break;
        };
        let s = ch.solve(&b);
        let omega = DVec3::new(s[0], s[1], s[2]);
        let tau = DVec3::new(s[3], s[4], s[5]);
        if !omega.is_finite() || !tau.is_finite() {
            break;
        }
        let dr = DQuat::from_scaled_axis(omega);
        let step = Pose::new(dr, tau);
        pose = step.mul_pose(&pose);
        pose.r = pose.r.normalize();
        last = IcpResult {
            pose,
            pairs,
            rms: libm::sqrt(sq / pairs as f64),
            fitness: f64::NEG_INFINITY,
        };
        if omega.length() < 1e-6 && tau.length() < 1e-6 {
            break;
        }
    }
    last.fitness = fitness(
        model_points,
        model_normals,
        &last.pose,
        target,
        &cam_to_base,
        camera,
        params,
    );
    last
}

/// See [`IcpResult::fitness`].
fn fitness(
    model_points: &[DVec3],
    model_normals: &[DVec3],
    pose: &Pose,
    target: &Target,
    cam_to_base: &Pose,
    camera: DVec3,
    params: &IcpParams,
) -> f64 {
    let d = params.max_distance_end;
    let mut f = 0.0;
    for (x0, n0) in model_points.iter().zip(model_normals) {
        let x = pose.transform_point(*x0);
        if pose.transform_vector(*n0).dot(camera - x) <= 0.0 {
            continue;
        }
        if associate(x, target, cam_to_base, params.window, d).is_some() {
            f += 1.0;
        } else if let Target::Depth(depth, b2c) = target {
            let pc = b2c.transform_point(x);
            if let crate::snapshot::Visibility::FreeSpace(_) =
                depth.visibility(pc, params.free_space_margin)
            {
                f -= 1.0;
            }
        }
    }
    f
}

/// The measured point paired with base-frame `x`, within `dmax` of it.
fn associate(
    x: DVec3,
    target: &Target,
    cam_to_base: &Pose,
    window: usize,
    dmax: f64,
) -> Option<DVec3> {
    match target {
        Target::Points(grid, pts) => grid.nearest(x, dmax).map(|(i, _)| pts[i]),
        Target::Depth(depth, base_to_cam) => {
            let k = &depth.intrinsics;
            let pc = base_to_cam.transform_point(x);
            let (u, v) = k.pixel(pc)?;
            let w = window as isize;
            let mut best: Option<(f64, DVec3)> = None;
            for dv in -w..=w {
                for du in -w..=w {
                    let (uu, vv) = (u as isize + du, v as isize + dv);
                    if uu < 0 || vv < 0 {
                        continue;
                    }
                    let z = depth.depth_at(uu as usize, vv as usize);
                    if z.is_nan() || z <= 0.0 {
                        continue;
                    }
                    let y = k.ray(uu as f64, vv as f64) * z;
                    let d2 = (y - pc).length_squared();
                    if d2 <= dmax * dmax && best.is_none_or(|(b, _)| d2 < b) {
                        best = Some((d2, y));
                    }
                }
            }
            best.map(|(_, y)| cam_to_base.transform_point(y))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::TriMesh;
    use crate::render::{render, Camera, Placed, RenderOptions, Table};
    use alloc::vec::Vec;

    /// A box standing on the table, rendered without noise, and a model sample of it.
    fn scene() -> (TriMesh, Pose, Camera, DepthMap) {
        let m = TriMesh::cuboid(DVec3::new(0.04, 0.03, 0.06));
        let truth = Pose::new(DQuat::from_rotation_z(0.5), DVec3::new(0.6, 0.02, 0.06));
        let cam = Camera::look_at(
            DVec3::new(0.0, 0.0, 0.9),
            DVec3::new(0.6, 0.0, 0.05),
            DVec3::Z,
        )
        .unwrap();
        let img = render(
            &cam,
            &[Placed::new(&m, truth)],
            &Table::rect(0.6, 0.0, 1.2, 0.8),
            &RenderOptions {
                noise: false,
                ..Default::default()
            },
        )
        .unwrap();
        let depth = DepthMap {
            intrinsics: cam.intrinsics,
            depth: img.depth.iter().map(|&z| z as f32).collect(),
            reprojection_rms: f64::NAN,
        };
        (m, truth, cam, depth)
    }

    fn off(truth: Pose) -> Pose {
        // 8 mm and 4 degrees away.
        Pose::new(
            DQuat::from_rotation_x(0.07),
            DVec3::new(0.006, -0.004, 0.003),
        )
        .mul_pose(&truth)
    }

    #[test]
    fn refine_recovers_a_rendered_box_from_an_offset_start() {
        let (m, truth, cam, depth) = scene();
        let s = m.sample_surface(3000, 3).unwrap();
        let n = s.normals.unwrap();
        let r = refine(
            &s.points,
            &n,
            off(truth),
            &Target::Depth(&depth, cam.pose.inverse()),
            cam.position(),
            &IcpParams::default(),
        );
        let dt = (r.pose.t - truth.t).length();
        let da = r.pose.angle_to(&truth);
        assert!(dt < 5e-4 && da < 0.01, "dt {dt} m, angle {da} rad");
        assert!(r.pairs > 300 && r.rms < 1e-3, "{r:?}");
        // The true pose fits at least as well as any other.
        let at_truth = refine(
            &s.points,
            &n,
            truth,
            &Target::Depth(&depth, cam.pose.inverse()),
            cam.position(),
            &IcpParams::default(),
        );
        assert!(at_truth.fitness >= r.fitness - 5.0);
        let far = IcpResult {
            fitness: fitness(
                &s.points,
                &n,
                &Pose::new(truth.r, truth.t + DVec3::new(0.0, 0.0, 0.03)),
                &Target::Depth(&depth, cam.pose.inverse()),
                &cam.pose,
                cam.position(),
                &IcpParams::default(),
            ),
            ..r
        };
        assert!(
            far.fitness < r.fitness / 2.0,
            "{} vs {}",
            far.fitness,
            r.fitness
        );
    }

    #[test]
    fn refine_on_unorganised_points_matches() {
        let (m, truth, cam, depth) = scene();
        let pts: Vec<DVec3> = (0..depth.intrinsics.height)
            .flat_map(|v| (0..depth.intrinsics.width).map(move |u| (u, v)))
            .filter_map(|(u, v)| {
                let z = depth.depth_at(u, v);
                (z > 0.0).then(|| {
                    cam.pose
                        .transform_point(depth.intrinsics.ray(u as f64, v as f64) * z)
                })
            })
            .filter(|p| (p.x - 0.6).abs() < 0.15 && p.y.abs() < 0.15)
            .collect();
        let grid = SpatialGrid::build(&pts, 0.015).unwrap();
        let s = m.sample_surface(3000, 3).unwrap();
        let r = refine(
            &s.points,
            s.normals.as_ref().unwrap(),
            off(truth),
            &Target::Points(&grid, &pts),
            cam.position(),
            &IcpParams::default(),
        );
        let dt = (r.pose.t - truth.t).length();
        assert!(dt < 1e-3 && r.pose.angle_to(&truth) < 0.02, "{r:?}");
    }

    #[test]
    fn too_few_pairs_leave_the_pose_alone() {
        let (m, truth, cam, depth) = scene();
        let s = m.sample_surface(3000, 3).unwrap();
        // Beyond the table's edge and raised: nothing measured within the rejection distance.
        let start = Pose::new(truth.r, truth.t + DVec3::new(0.0, 0.6, 0.2));
        let r = refine(
            &s.points,
            s.normals.as_ref().unwrap(),
            start,
            &Target::Depth(&depth, cam.pose.inverse()),
            cam.position(),
            &IcpParams::default(),
        );
        assert_eq!(r.pose, start);
        assert_eq!(r.pairs, 0);
    }
}
