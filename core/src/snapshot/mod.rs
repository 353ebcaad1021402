//! Depth-snapshot preprocessing: from one depth-camera cloud to a [`Scene`] in the robot base
//! frame (points, normals, table plane, segmented objects, and the depth image for
//! visibility tests).
//!
//! [`prepare`] runs, in order (each step is also public):
//!
//! 1. **Camera frame.** The cloud's points are in a frame `C`; `cloud.viewpoint` (when set)
//!    is the camera pose in `C`, otherwise `C` is the camera's optical frame (`x` right, `y`
//!    down, `z` forward: a Kinect PCD). Points go to the camera frame. A viewpoint that has
//!    most points behind it while the cloud frame's origin has them in front is taken for a
//!    display convention and ignored ([`Scene::viewpoint_ignored`]).
//! 2. **Invalid points.** NaN points are dropped ([`finite_points`], which keeps the pixel of
//!    each point), and so are points farther than [`PrepareParams::max_distance`].
//! 3. **Depth image.** For an organised cloud the camera-frame depth `z` of every pixel is kept
//!    in a [`DepthMap`] with the intrinsics (given, or fitted to the cloud by
//!    [`Intrinsics::estimate`]); an unorganised cloud (height 1), or one whose fitted
//!    intrinsics reproject worse than [`PrepareParams::max_reprojection_rms`], has none, and
//!    [`Scene::visibility`] then answers [`Visibility::Unknown`].
//! 4. **Downsampling** by a voxel grid ([`voxel_downsample`], centroid per voxel).
//! 5. **Table plane** by seeded RANSAC on the voxel centroids then least squares on the
//!    full-resolution inliers ([`fit_plane_ransac`], [`refine_plane`]); the normal points to
//!    the camera's side. With a known camera pose, hypotheses must lie within
//!    [`PlaneParams::max_tilt`] of [`PrepareParams::table_normal_hint`] (base frame);
//!    without, their normal must not point down in the image
//!    ([`PrepareParams::camera_upright`]).
//! 6. **Normals**: table points (within [`PrepareParams::table_margin`] of the plane) get the
//!    plane's normal, the others PCA over their neighbours ([`estimate_normals_at`]), facing
//!    the camera.
//! 7. **Table removal**: points more than [`PrepareParams::table_margin`] above the plane that
//!    project inside the table's convex hull ([`TableHull`], grown by
//!    [`PrepareParams::table_hull_margin`]) remain ([`above_table`]).
//! 8. **Segmentation** by Euclidean clustering ([`euclidean_clusters`]), keeping clusters of
//!    a size within the configured range, largest first.
//! 9. **Base frame.** With `camera_pose` (camera-to-base) given it is used; otherwise the base
//!    frame is placed by [`default_camera_pose_from_table`] with the largest object's centroid
//!    as focus: table top `z = 0`, `z` up, objects `reach` (0.6 m) ahead along `+x`.
//!
//! ```
//! use protograsp::render::{render, Camera, Placed, RenderOptions, Table};
//! use protograsp::snapshot::{prepare, PrepareParams, Visibility};
//! use protograsp::{TriMesh, Pose, geometry::DVec3};
//! // A 10 cm cube on a table, seen from 1 m.
//! let v: Vec<DVec3> = (0..8).map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, (i >> 2) as f64) * 0.1).collect();
//! let f = vec![[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
//!              [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]];
//! let cube = TriMesh::try_new(v, f).unwrap();
//! let cam = Camera::look_at(DVec3::new(-0.7, 0.0, 0.7), DVec3::ZERO, DVec3::Z).unwrap();
//! let img = render(&cam, &[Placed::new(&cube, Pose::from_translation(DVec3::new(-0.05, -0.05, 0.0)))],
//!                  &Table::rect(0.0, 0.0, 1.2, 0.8), &RenderOptions::default()).unwrap();
//! let scene = prepare(&img.cloud_world(), Some(cam.pose), &PrepareParams::default()).unwrap();
//! assert!(scene.table.n.dot(DVec3::Z) > 0.9999 && scene.table.d.abs() < 0.002);
//! assert_eq!(scene.objects.len(), 1);
//! // The cube's top centre was seen; a point above it is free space.
//! assert!(matches!(scene.visibility(DVec3::new(0.0, 0.0, 0.1)), Visibility::Seen(_)));
//! assert!(matches!(scene.visibility(DVec3::new(0.0, 0.0, 0.2)), Visibility::FreeSpace(_)));
//! ```

// `!(x > 0.0)` is meant: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod complete;
mod filter;
pub mod normals;
mod plane;
mod segment;

pub use filter::{finite_points, voxel_downsample};
pub use normals::{estimate_normals, estimate_normals_at, NormalParams};
pub use plane::{
    default_camera_pose_from_table, fit_plane_least_squares, fit_plane_ransac, refine_plane, Plane,
    PlaneFit, PlaneParams,
};
pub use segment::{above_table, euclidean_clusters, ObjectCluster, TableHull};

use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{DVec3, Pose};
use crate::render::{Intrinsics, LABEL_NONE, LABEL_OBJECT0, LABEL_TABLE};
use alloc::vec;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// Options of [`prepare`]; the defaults suit a Kinect-class camera 0.5 to 2 m from a table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PrepareParams {
    /// Points farther than this from the camera are ignored, metres (4.0, the Kinect range).
    pub max_distance: f64,
    /// Voxel side of the downsampling, metres (0.005).
    pub voxel: f64,
    /// Normal estimation (radius 0.015 m, at most 32 neighbours).
    pub normals: NormalParams,
    /// Table-plane RANSAC (1 cm inliers, up to 1000 hypotheses, seed 0).
    pub plane: PlaneParams,
    /// Expected table normal in the base frame, used only when the camera pose is given
    /// (`+z`), with [`PlaneParams::max_tilt`].
    pub table_normal_hint: DVec3,
    /// With the camera pose unknown, assume an upright camera (rolled less than about 80
    /// degrees): table hypotheses whose normal, toward the camera, points down in the image by
    /// more than 10 degrees (`n . (-y) < -sin 10 deg`) are rejected (true). This keeps
    /// the table when a larger background plane (a wall, a far floor) fills the image.
    pub camera_upright: bool,
    /// Points at most this high above the table plane are table (and removed), metres (0.01).
    pub table_margin: f64,
    /// Keep only points that project inside the table's convex hull (true).
    pub crop_to_table: bool,
    /// Growth of the table hull for that test, metres (0.03: objects at the table's far
    /// edge hide the table behind them).
    pub table_hull_margin: f64,
    /// Euclidean clustering link distance, metres (0.02).
    pub cluster_tolerance: f64,
    /// Smallest object, in voxels (30).
    pub min_cluster_points: usize,
    /// Largest object, in voxels (100 000).
    pub max_cluster_points: usize,
    /// Largest object bounding-box side, metres (1.0); larger clusters are dropped.
    pub max_cluster_extent: f64,
    /// Intrinsics of an organised cloud (None: fit them to the cloud).
    pub intrinsics: Option<Intrinsics>,
    /// Fitted intrinsics reprojecting worse than this (pixels RMS) are not used (0.5).
    pub max_reprojection_rms: f64,
    /// Depth agreement for [`Visibility::Seen`], metres (0.01).
    pub visibility_tolerance: f64,
    /// Distance from the default base origin to the objects, metres (0.6); see
    /// [`default_camera_pose_from_table`].
    pub reach: f64,
}

impl Default for PrepareParams {
    fn default() -> Self {
        PrepareParams {
            max_distance: 4.0,
            voxel: 0.005,
            normals: NormalParams::default(),
            plane: PlaneParams::default(),
            table_normal_hint: DVec3::Z,
            camera_upright: true,
            table_margin: 0.01,
            crop_to_table: true,
            table_hull_margin: 0.03,
            cluster_tolerance: 0.02,
            min_cluster_points: 30,
            max_cluster_points: 100_000,
            max_cluster_extent: 1.0,
            intrinsics: None,
            max_reprojection_rms: 0.5,
            visibility_tolerance: 0.01,
            reach: 0.6,
        }
    }
}

impl PrepareParams {
    /// Check every field.
    pub fn validate(&self) -> Result<()> {
        use crate::error::positive;
        positive("max_distance", self.max_distance)?;
        positive("voxel", self.voxel)?;
        positive("normal radius", self.normals.radius)?;
        self.plane.validate()?;
        if !self.table_normal_hint.is_finite() || !(self.table_normal_hint.length() > 1e-12) {
            return Err(Error::param(
                "table_normal_hint must be finite and non-zero",
            ));
        }
        for (name, v) in [
            ("table_margin", self.table_margin),
            ("table_hull_margin", self.table_hull_margin),
            ("reach", self.reach),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::param(alloc::format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        positive("cluster_tolerance", self.cluster_tolerance)?;
        positive("max_cluster_extent", self.max_cluster_extent)?;
        positive("max_reprojection_rms", self.max_reprojection_rms)?;
        positive("visibility_tolerance", self.visibility_tolerance)?;
        if self.min_cluster_points == 0 || self.min_cluster_points > self.max_cluster_points {
            return Err(Error::param(alloc::format!(
                "cluster size range {}..={} must be non-empty and start at 1 or more",
                self.min_cluster_points,
                self.max_cluster_points
            )));
        }
        if self.normals.max_neighbours < 3 {
            return Err(Error::param("normal max_neighbours must be >= 3"));
        }
        if let Some(k) = &self.intrinsics {
            k.validate()?;
        }
        Ok(())
    }
}

/// What the camera saw at a 3-D point (see [`Scene::visibility`]). The payload is
/// `z(x) - z(measured)`, camera-frame depths along the pixel's ray, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Visibility {
    /// The measured surface is at the point (within the tolerance).
    Seen(f64),
    /// The camera saw something farther along the ray: the point is in space it saw through.
    FreeSpace(f64),
    /// The camera saw something nearer: the point is hidden.
    Occluded(f64),
    /// The pixel holds no measurement (NaN: no return, shadow, or cropped).
    NoReturn,
    /// The point is behind the camera or projects outside the image.
    OutOfView,
    /// No depth image (unorganised cloud, or intrinsics unavailable).
    Unknown,
}

/// The organised depth of a snapshot: the camera-frame `z` of every pixel and the intrinsics
/// that project camera-frame points onto pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DepthMap {
    /// Pinhole intrinsics (width and height are the image's).
    pub intrinsics: Intrinsics,
    /// Row-major depth per pixel, metres (NaN where nothing was measured).
    pub depth: Vec<f32>,
    /// RMS reprojection error of the cloud's points with fitted intrinsics, pixels (NaN when
    /// the intrinsics were given).
    pub reprojection_rms: f64,
}

impl DepthMap {
    /// The depth map of an organised cloud expressed in its camera frame, with `intrinsics`
    /// (checked against the image size) or intrinsics fitted to the cloud.
    ///
    /// Errors: [`ErrorKind::Unsupported`] for an unorganised cloud, [`ErrorKind::Mismatch`]
    /// when the given intrinsics' size differs from the cloud's, errors of
    /// [`Intrinsics::estimate`].
    pub fn from_camera_cloud(
        cloud: &PointCloud,
        intrinsics: Option<Intrinsics>,
    ) -> Result<DepthMap> {
        if !cloud.is_organized() {
            return Err(Error::new(
                ErrorKind::Unsupported,
                alloc::format!(
                    "depth map needs an organised cloud, got {} x {}",
                    cloud.width,
                    cloud.height
                ),
            ));
        }
        let (intrinsics, rms) = match intrinsics {
            Some(k) => {
                k.validate()?;
                if (k.width, k.height) != (cloud.width, cloud.height) {
                    return Err(Error::new(
                        ErrorKind::Mismatch,
                        alloc::format!(
                            "intrinsics are {} x {} but the cloud is {} x {}",
                            k.width,
                            k.height,
                            cloud.width,
                            cloud.height
                        ),
                    ));
                }
                (k, f64::NAN)
            }
            None => Intrinsics::estimate(cloud)?,
        };
        let depth = cloud
            .points
            .iter()
            .map(|p| {
                if p.is_finite() && p.z > 0.0 {
                    p.z as f32
                } else {
                    f32::NAN
                }
            })
            .collect();
        Ok(DepthMap {
            intrinsics,
            depth,
            reprojection_rms: rms,
        })
    }

    /// Depth at column `u`, row `v` (NaN outside the image or where nothing was measured).
    pub fn depth_at(&self, u: usize, v: usize) -> f64 {
        if u < self.intrinsics.width && v < self.intrinsics.height {
            self.depth[v * self.intrinsics.width + u] as f64
        } else {
            f64::NAN
        }
    }

    /// Visibility of a camera-frame point, comparing its depth with the depth measured at its
    /// nearest pixel.
    pub fn visibility(&self, p_cam: DVec3, tolerance: f64) -> Visibility {
        let Some((u, v)) = self.intrinsics.pixel(p_cam) else {
            return Visibility::OutOfView;
        };
        let m = self.depth_at(u, v);
        if !m.is_finite() {
            return Visibility::NoReturn;
        }
        let diff = p_cam.z - m;
        if diff.abs() <= tolerance {
            Visibility::Seen(diff)
        } else if diff < 0.0 {
            Visibility::FreeSpace(diff)
        } else {
            Visibility::Occluded(diff)
        }
    }
}

/// A prepared snapshot, in the robot base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Downsampled points (voxel centroids), base frame.
    pub points: Vec<DVec3>,
    /// Unit normals of `points`, facing the camera.
    pub normals: Vec<DVec3>,
    /// Per point: [`LABEL_TABLE`] for the table (within `table_margin` of the plane),
    /// `LABEL_OBJECT0 + k` for `objects[k]`, [`LABEL_NONE`] for the rest (below the table,
    /// off the table's footprint, or in a cluster outside the size range).
    pub labels: Vec<u32>,
    /// Table plane, base frame, normal up (toward the camera's side).
    pub table: Plane,
    /// Full-resolution points within the RANSAC threshold of the table plane.
    pub table_inliers: usize,
    /// RMS distance of those inliers to the plane, metres.
    pub table_rms: f64,
    /// Corners of the table's convex hull on the plane, base frame.
    pub table_outline: Vec<DVec3>,
    /// Camera-to-base transform.
    pub camera_pose: Pose,
    /// Whether `camera_pose` is the default placement (the caller gave none).
    pub camera_pose_estimated: bool,
    /// Whether the cloud's `viewpoint` was ignored because most points lay behind it while
    /// they lie in front of the cloud frame's origin (see [`prepare`], step 1).
    pub viewpoint_ignored: bool,
    /// Segmented objects, largest first.
    pub objects: Vec<ObjectCluster>,
    /// Organised depth for visibility tests (None for unorganised clouds).
    pub depth: Option<DepthMap>,
    /// Depth agreement for [`Visibility::Seen`], metres.
    pub visibility_tolerance: f64,
}

/// Where the camera is relative to the table: what a user passes back as `--camera-pose`,
/// and the two figures that describe it independently of the base frame's placement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraPlacement {
    /// Camera-to-base transform.
    pub pose: Pose,
    /// Whether `pose` was placed by the default rule (none was given).
    pub estimated: bool,
    /// Height of the camera's optical centre above the table plane, metres.
    pub height: f64,
    /// Tilt: angle of the optical axis below the table plane, degrees (90 looks straight
    /// down, 0 along the table).
    pub tilt_deg: f64,
}

impl Scene {
    /// The segmented object with the scene point nearest `x` (base frame), or None without
    /// objects: which object a grasp (its part frame) or a pointed-at target belongs to.
    pub fn object_nearest(&self, x: DVec3) -> Option<usize> {
        let mut best: Option<(f64, usize)> = None;
        for (k, o) in self.objects.iter().enumerate() {
            for &i in &o.indices {
                let d = (self.points[i] - x).length_squared();
                if best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, k));
                }
            }
        }
        best.map(|(_, k)| k)
    }

    /// The camera's placement over the table (see [`CameraPlacement`]).
    pub fn camera_placement(&self) -> CameraPlacement {
        let axis = self.camera_pose.transform_vector(DVec3::Z);
        let down = (-axis.dot(self.table.n)).clamp(-1.0, 1.0);
        CameraPlacement {
            pose: self.camera_pose,
            estimated: self.camera_pose_estimated,
            height: self.table.signed_distance(self.camera_pose.t),
            tilt_deg: libm::asin(down).to_degrees(),
        }
    }

    /// Camera position in the base frame.
    pub fn camera_position(&self) -> DVec3 {
        self.camera_pose.t
    }

    /// What the camera saw at base-frame point `x`: the point is moved to the camera frame,
    /// projected to its nearest pixel, and its depth `z` compared with the measured depth
    /// there: [`Visibility::Seen`] within [`visibility_tolerance`](Self::visibility_tolerance),
    /// [`Visibility::FreeSpace`] when the measured surface is farther (the camera saw through
    /// `x`), [`Visibility::Occluded`] when it is nearer. Without a depth image (unorganised
    /// cloud) the answer is [`Visibility::Unknown`].
    pub fn visibility(&self, x: DVec3) -> Visibility {
        self.visibility_with_tolerance(x, self.visibility_tolerance)
    }

    /// [`visibility`](Self::visibility) with another tolerance.
    pub fn visibility_with_tolerance(&self, x: DVec3, tolerance: f64) -> Visibility {
        match &self.depth {
            None => Visibility::Unknown,
            Some(d) => d.visibility(self.camera_pose.inverse().transform_point(x), tolerance),
        }
    }

    /// The points of object `k`, base frame.
    pub fn object_points(&self, k: usize) -> Vec<DVec3> {
        self.objects
            .get(k)
            .map(|o| o.indices.iter().map(|&i| self.points[i]).collect())
            .unwrap_or_default()
    }
}

/// Prepare a depth snapshot (see the [module docs](self) for the steps): `camera_pose` is the
/// camera-to-base transform when known.
///
/// Errors: [`ErrorKind::InvalidParameter`] for bad parameters, [`ErrorKind::Empty`] for a
/// cloud without a finite point within range, [`ErrorKind::NonFinite`] for a non-finite
/// viewpoint or camera pose, [`ErrorKind::Mismatch`] for intrinsics whose size differs from
/// the cloud's, [`ErrorKind::NoConvergence`] when no table plane is found.
pub fn prepare(
    cloud: &PointCloud,
    camera_pose: Option<Pose>,
    params: &PrepareParams,
) -> Result<Scene> {
    params.validate()?;
    cloud.require_finite("snapshot")?;
    let vp = cloud.viewpoint.unwrap_or(Pose::IDENTITY);
    if !vp.is_finite() {
        return Err(Error::new(
            ErrorKind::NonFinite,
            "snapshot: cloud viewpoint is not finite",
        ));
    }
    if let Some(p) = &camera_pose {
        if !p.is_finite() {
            return Err(Error::new(
                ErrorKind::NonFinite,
                "snapshot: camera pose is not finite",
            ));
        }
    }
    // A viewpoint with most points behind it, when the cloud's own frame has them in front, is
    // a display convention (PCL's stereo test cloud has a half turn about x): ignore it.
    let in_front = |t: &Pose| {
        cloud
            .points
            .iter()
            .filter(|p| p.is_finite() && t.transform_point(**p).z > 0.0)
            .count()
    };
    let mut viewpoint_ignored = false;
    let vp = if vp != Pose::IDENTITY {
        let n = cloud.finite_count();
        if 2 * in_front(&vp.inverse()) < n && 2 * in_front(&Pose::IDENTITY) >= n {
            viewpoint_ignored = true;
            Pose::IDENTITY
        } else {
            vp
        }
    } else {
        vp
    };
    let to_cam = vp.inverse();
    let cam_cloud = if vp == Pose::IDENTITY {
        None
    } else {
        Some(cloud.transformed(&to_cam))
    };
    let cam_cloud_ref = cam_cloud.as_ref().unwrap_or(cloud);

    // Depth image.
    let depth = if cloud.is_organized() {
        match DepthMap::from_camera_cloud(cam_cloud_ref, params.intrinsics) {
            Ok(d)
                if params.intrinsics.is_some()
                    || d.reprojection_rms <= params.max_reprojection_rms =>
            {
                Some(d)
            }
            Ok(_) => None,
            Err(e) if e.kind() == ErrorKind::Mismatch && params.intrinsics.is_some() => {
                return Err(e.context("snapshot"))
            }
            Err(_) => None,
        }
    } else {
        None
    };

    // Finite points within range, camera frame.
    let (mut raw, _) = finite_points(cam_cloud_ref);
    let md2 = params.max_distance * params.max_distance;
    raw.retain(|p| p.length_squared() <= md2);
    if raw.is_empty() {
        return Err(Error::new(
            ErrorKind::Empty,
            alloc::format!(
                "snapshot: no finite point within {} m of the camera ({} finite in all)",
                params.max_distance,
                cloud.finite_count()
            ),
        ));
    }
    let (pts, _) = voxel_downsample(&raw, params.voxel)?;

    // Table plane.
    let mut pp = params.plane;
    pp.up_hint = match camera_pose {
        Some(cp) => Some(cp.r.conjugate() * params.table_normal_hint.normalize()),
        None => pp.up_hint,
    };
    if camera_pose.is_none() && params.camera_upright && pp.half_space.is_none() {
        pp.half_space = Some((DVec3::NEG_Y, -libm::sin(10f64.to_radians())));
    }
    let coarse = fit_plane_ransac(&pts, DVec3::ZERO, &pp).map_err(|e| e.context("table plane"))?;
    let fine = refine_plane(
        &raw,
        &coarse.plane,
        pp.threshold,
        pp.refine_iterations.max(1),
        DVec3::ZERO,
    )
    .map_err(|e| e.context("table plane"))?;
    let table_cam = fine.plane;

    // Normals: the plane's for table points, PCA for the others.
    let is_table: Vec<bool> = pts
        .iter()
        .map(|p| table_cam.signed_distance(*p).abs() <= params.table_margin)
        .collect();
    let others: Vec<usize> = (0..pts.len()).filter(|&i| !is_table[i]).collect();
    let other_normals = estimate_normals_at(&pts, &others, DVec3::ZERO, &params.normals)?;
    let mut normals_cam = vec![table_cam.n; pts.len()];
    for (&i, n) in others.iter().zip(other_normals) {
        normals_cam[i] = n;
    }

    // Table removal and segmentation.
    let hull = TableHull::new(&pts, &table_cam, pp.threshold).ok();
    let hull_ref = if params.crop_to_table {
        hull.as_ref().map(|h| (h, params.table_hull_margin))
    } else {
        None
    };
    let above = above_table(&pts, &table_cam, params.table_margin, hull_ref);
    let mut clusters = euclidean_clusters(
        &pts,
        &above,
        params.cluster_tolerance,
        params.min_cluster_points,
        params.max_cluster_points,
    )?;
    clusters.retain(|c| {
        let b = crate::geometry::Aabb::from_points(c.iter().map(|&i| &pts[i]));
        b.size().max_element() <= params.max_cluster_extent
    });

    // Base frame.
    let (camera_pose, estimated) = match camera_pose {
        Some(p) => (p, false),
        None => {
            let focus = clusters
                .first()
                .map(|c| c.iter().map(|&i| pts[i]).sum::<DVec3>() / c.len() as f64);
            (
                default_camera_pose_from_table(&table_cam, focus, params.reach)?,
                true,
            )
        }
    };
    let points: Vec<DVec3> = pts
        .iter()
        .map(|p| camera_pose.transform_point(*p))
        .collect();
    let normals: Vec<DVec3> = normals_cam
        .iter()
        .map(|n| camera_pose.transform_vector(*n))
        .collect();
    let table = table_cam.transformed(&camera_pose);
    let mut labels = vec![LABEL_NONE; points.len()];
    for (l, &t) in labels.iter_mut().zip(&is_table) {
        if t {
            *l = LABEL_TABLE;
        }
    }
    let mut objects = Vec::with_capacity(clusters.len());
    for (k, c) in clusters.into_iter().enumerate() {
        for &i in &c {
            labels[i] = LABEL_OBJECT0 + k as u32;
        }
        objects.push(ObjectCluster::new(&points, c, &table));
    }
    let table_outline = hull
        .map(|h| {
            h.vertices()
                .into_iter()
                .map(|v| camera_pose.transform_point(v))
                .collect()
        })
        .unwrap_or_default();

    Ok(Scene {
        points,
        normals,
        labels,
        table,
        table_inliers: fine.inliers,
        table_rms: fine.rms,
        table_outline,
        camera_pose,
        camera_pose_estimated: estimated,
        viewpoint_ignored,
        objects,
        depth,
        visibility_tolerance: params.visibility_tolerance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_clouds_give_typed_errors() {
        let p = PrepareParams::default();
        assert_eq!(
            prepare(&PointCloud::default(), None, &p)
                .unwrap_err()
                .kind(),
            ErrorKind::Empty
        );
        let nan = PointCloud::from_points(vec![DVec3::NAN; 10]);
        assert_eq!(
            prepare(&nan, None, &p).unwrap_err().kind(),
            ErrorKind::Empty
        );
        let line = PointCloud::from_points(
            (0..500)
                .map(|i| DVec3::new(0.0, 0.0, 1.0 + i as f64 * 1e-3))
                .collect(),
        );
        assert_eq!(
            prepare(&line, None, &p).unwrap_err().kind(),
            ErrorKind::NoConvergence
        );
        let far = PointCloud::from_points(vec![DVec3::new(0.0, 0.0, 100.0); 10]);
        assert_eq!(
            prepare(&far, None, &p).unwrap_err().kind(),
            ErrorKind::Empty
        );
        let bad = PrepareParams { voxel: -1.0, ..p };
        assert_eq!(
            prepare(&far, None, &bad).unwrap_err().kind(),
            ErrorKind::InvalidParameter
        );
        let bad = PrepareParams {
            min_cluster_points: 10,
            max_cluster_points: 5,
            ..p
        };
        assert_eq!(
            prepare(&far, None, &bad).unwrap_err().kind(),
            ErrorKind::InvalidParameter
        );
        let mut vp = PointCloud::from_points(vec![DVec3::Z; 10]);
        vp.viewpoint = Some(Pose::from_translation(DVec3::splat(f64::NAN)));
        assert_eq!(
            prepare(&vp, None, &p).unwrap_err().kind(),
            ErrorKind::NonFinite
        );
    }
}
