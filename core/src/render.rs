//! Depth-snapshot simulator: a z-buffer rasteriser of triangle meshes standing on a table, seen
//! by a pinhole depth camera with a Kinect v1 noise model.
//!
//! # Frames
//!
//! The *world* frame has the table top in the plane `z = 0`, `z` up. A [`Camera`]'s `pose` maps
//! camera coordinates to the world. The camera frame is the optical frame: `x` right, `y` down,
//! `z` forward along the optical axis. Pixel `(u, v)` (column, row, integers at pixel centres)
//! sees the ray `z * ((u - cx) / fx, (v - cy) / fy, 1)`; its *depth* is the camera-frame `z`
//! of the nearest surface on that ray (not the distance along the ray), as a Kinect reports it.
//!
//! # Rasterisation
//!
//! Every triangle is moved to the camera frame, clipped against the plane `z = 1e-4` m,
//! projected, and its pixels (edge functions, inclusive with a 1e-6 px tolerance so that shared
//! edges leave no crack) get the exact depth of the triangle's plane along their ray:
//! `1 / z` is affine in `(u, v)` over a plane, `1 / z = (n . r) / (n . a)` with `n` the
//! triangle normal, `a` a vertex and `r = ((u - cx) / fx, (v - cy) / fy, 1)`. The nearest
//! surface wins (largest `1 / z`). Both faces of a triangle are drawn, so the winding of the
//! mesh does not matter. The table is drawn the same way, as two triangles.
//! Depths outside `[min_range, max_range]` become NaN, as on the sensor.
//!
//! # Noise model (Kinect v1)
//!
//! With [`RenderOptions::noise`] on, each measured depth `z` becomes
//!
//! 1. `z' = z + sigma_z(z) * N(0, 1)`, the axial noise of Nguyen, Izadi and Lovell, "Modeling
//!    Kinect Sensor Noise for Improved 3D Reconstruction and Tracking" (3DIMPVT 2012), for
//!    incidence angles below about 60 degrees:
//!    `sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2` metres (1.88 mm at 1 m, 3.5 mm at 1.5 m);
//! 2. then, with [`DepthNoise::quantize`], disparity quantisation: the Kinect measures the
//!    disparity `D = b f / z` (baseline `b = 0.075` m, focal length `f = fx` px) in steps of
//!    `1/8` px, so `z'' = s b f / round(s b f / z')` with `s = 8` sub-pixel steps per pixel.
//!    The depth step is `dz ~ z^2 / (s b f)` = 3.2 mm at 1 m for `f = 525`, and a
//!    disparity rounding to 0 gives NaN.
//!
//! Nguyen's `sigma_z` was measured on real (already quantised) output, so with quantisation
//! on the depth error's standard deviation is about `sqrt(sigma_z^2 + dz^2 / 12)` (2.09 mm at
//! 1 m, 11 % above `sigma_z`); turn [`DepthNoise::quantize`] off for a total that is exactly
//! `sigma_z`. Deviates are drawn pixel by pixel in row-major order from one
//! [`Rng`] seeded by [`RenderOptions::seed`]. Lateral noise, incidence-angle
//! effects and the projector's shadow are not modelled.
//!
//! ```
//! use protograsp::render::{render, Camera, Placed, RenderOptions, Table};
//! use protograsp::geometry::DVec3;
//! let cam = Camera::look_at(DVec3::new(-1.0, 0.0, 1.0), DVec3::ZERO, DVec3::Z).unwrap();
//! let opts = RenderOptions { noise: false, ..Default::default() };
//! let img = render(&cam, &[], &Table::Infinite, &opts).unwrap();
//! // The optical axis hits the table at the world origin, sqrt(2) m away.
//! let z = img.depth_at(320, 240);
//! assert!((z - 2f64.sqrt()).abs() < 0.01);
//! let world = img.cloud_world();
//! assert_eq!((world.width, world.height), (640, 480));
//! assert!(world.points.iter().filter(|p| p.is_finite()).all(|p| p.z.abs() < 1e-9));
//! ```

// `!(x > 0.0)` is meant: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![allow(clippy::needless_range_loop)]

use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{DMat3, DVec3, Pose};
use crate::mesh::TriMesh;
use crate::rng::Rng;
use alloc::vec;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// Label of a pixel that saw nothing (or whose depth was out of range).
pub const LABEL_NONE: u32 = 0;
/// Label of a pixel that saw the table.
pub const LABEL_TABLE: u32 = 1;
/// Label of a pixel that saw object `i` is `LABEL_OBJECT0 + i`.
pub const LABEL_OBJECT0: u32 = 2;

/// Face id of the table in the raster.
const TABLE_FACE: u32 = u32::MAX - 1;

/// Near clipping plane of the rasteriser (camera `z`, metres).
const NEAR_CLIP: f64 = 1e-4;

/// Pinhole intrinsics of a depth camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Focal length along `x`, pixels.
    pub fx: f64,
    /// Focal length along `y`, pixels.
    pub fy: f64,
    /// Principal point column (pixel centres are at integers).
    pub cx: f64,
    /// Principal point row.
    pub cy: f64,
}

impl Default for Intrinsics {
    fn default() -> Self {
        Self::KINECT
    }
}

impl Intrinsics {
    /// Kinect v1 depth camera at VGA: 640 x 480, `fx = fy = 525`, `cx = 319.5`, `cy = 239.5`.
    pub const KINECT: Intrinsics = Intrinsics {
        width: 640,
        height: 480,
        fx: 525.0,
        fy: 525.0,
        cx: 319.5,
        cy: 239.5,
    };

    /// Check sizes (1 to 16384 px per side) and that focal lengths are finite and positive.
    pub fn validate(&self) -> Result<()> {
        if !(1..=16384).contains(&self.width) || !(1..=16384).contains(&self.height) {
            return Err(Error::param(alloc::format!(
                "camera image size {} x {} must be 1 to 16384 px per side",
                self.width,
                self.height
            )));
        }
        crate::error::positive("camera fx", self.fx)?;
        crate::error::positive("camera fy", self.fy)?;
        if !(self.cx.is_finite() && self.cy.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                alloc::format!(
                    "camera principal point ({}, {}) is not finite",
                    self.cx,
                    self.cy
                ),
            ));
        }
        Ok(())
    }

    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// Sub-pixel image coordinates `(u, v)` of a camera-frame point in front of the camera
    /// (`z > 0`), which may fall outside the image; None behind the camera.
    #[inline]
    pub fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        if !(p.z > 0.0) || !p.is_finite() {
            return None;
        }
        Some((self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// The pixel `(column, row)` nearest to the projection of a camera-frame point, if it is
    /// inside the image.
    #[inline]
    pub fn pixel(&self, p: DVec3) -> Option<(usize, usize)> {
        let (u, v) = self.project(p)?;
        let (u, v) = (libm::round(u), libm::round(v));
        if u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64 {
            Some((u as usize, v as usize))
        } else {
            None
        }
    }

    /// The ray through image point `(u, v)`, scaled to camera `z = 1`.
    #[inline]
    pub fn ray(&self, u: f64, v: f64) -> DVec3 {
        DVec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// Estimate the intrinsics of an organised cloud expressed in its camera frame (`x` right,
    /// `y` down, `z` forward) by least squares: `u = fx x / z + cx` over every finite point
    /// at column `u` with `z > 0`, and likewise for rows. Returns the intrinsics and the RMS
    /// reprojection error in pixels (below 0.01 px for an exact pinhole cloud; large when the
    /// cloud is not in its camera frame).
    ///
    /// Errors: [`ErrorKind::Unsupported`] for an unorganised cloud, [`ErrorKind::Empty`] with
    /// fewer than 10 usable points or when they span a single row or column.
    pub fn estimate(cloud: &PointCloud) -> Result<(Intrinsics, f64)> {
        if !cloud.is_organized() {
            return Err(Error::new(
                ErrorKind::Unsupported,
                alloc::format!(
                    "intrinsics need an organised cloud, got {} x {}",
                    cloud.width,
                    cloud.height
                ),
            ));
        }
        // Sums for the two 1-D regressions pix = f * a + c.
        let mut s = [[0.0f64; 5]; 2]; // n, sum a, sum a^2, sum pix, sum a * pix
        let w = cloud.width;
        for (i, p) in cloud.points.iter().enumerate() {
            if !(p.is_finite() && p.z > 0.0) {
                continue;
            }
            let (u, v) = ((i % w) as f64, (i / w) as f64);
            for (k, (a, pix)) in [(p.x / p.z, u), (p.y / p.z, v)].into_iter().enumerate() {
                s[k][0] += 1.0;
                s[k][1] += a;
                s[k][2] += a * a;
                s[k][3] += pix;
                s[k][4] += a * pix;
            }
        }
        let n = s[0][0];
        if n < 10.0 {
            return Err(Error::new(
                ErrorKind::Empty,
                alloc::format!("intrinsics: only {n} finite points with z > 0"),
            ));
        }
        let mut fc = [(0.0, 0.0); 2];
        for k in 0..2 {
            let var = s[k][2] / n - (s[k][1] / n) * (s[k][1] / n);
            let cov = s[k][4] / n - (s[k][1] / n) * (s[k][3] / n);
            if !(var > 1e-12) {
                return Err(Error::new(
                    ErrorKind::Empty,
                    "intrinsics: the finite points span a single row or column",
                ));
            }
            let f = cov / var;
            fc[k] = (f, s[k][3] / n - f * s[k][1] / n);
        }
        let intr = Intrinsics {
            width: cloud.width,
            height: cloud.height,
            fx: fc[0].0,
            fy: fc[1].0,
            cx: fc[0].1,
            cy: fc[1].1,
        };
        let mut e2 = 0.0;
        for (i, p) in cloud.points.iter().enumerate() {
            if !(p.is_finite() && p.z > 0.0) {
                continue;
            }
            let (u, v) = ((i % w) as f64, (i / w) as f64);
            let du = intr.fx * p.x / p.z + intr.cx - u;
            let dv = intr.fy * p.y / p.z + intr.cy - v;
            e2 += du * du + dv * dv;
        }
        let rms = libm::sqrt(e2 / n);
        if !(intr.fx > 0.0 && intr.fy > 0.0) {
            return Err(Error::new(
                ErrorKind::Mismatch,
                alloc::format!(
                    "intrinsics: fitted focal lengths ({}, {}) are not positive: the cloud is \
                     not in its camera's optical frame",
                    intr.fx,
                    intr.fy
                ),
            ));
        }
        Ok((intr, rms))
    }
}

/// A depth camera: intrinsics and pose (camera optical frame to world).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera-to-world transform (`x` right, `y` down, `z` forward in the camera).
    pub pose: Pose,
}

impl Camera {
    /// A camera from intrinsics and a camera-to-world pose.
    pub fn new(intrinsics: Intrinsics, pose: Pose) -> Self {
        Camera { intrinsics, pose }
    }

    /// A Kinect camera at `eye` looking at `target`, rolled so that `up` (world) points up in
    /// the image (`-y`): the camera's `z = (target - eye) / |target - eye|`,
    /// `x = z x up / |z x up|`, `y = z x x`.
    ///
    /// Errors: [`ErrorKind::NonFinite`] for non-finite input, [`ErrorKind::InvalidParameter`]
    /// when `eye == target` or `up` is parallel to the viewing direction.
    pub fn look_at(eye: DVec3, target: DVec3, up: DVec3) -> Result<Camera> {
        Ok(Camera::new(
            Intrinsics::KINECT,
            look_at_pose(eye, target, up)?,
        ))
    }

    /// The same camera with other intrinsics.
    pub fn with_intrinsics(mut self, intrinsics: Intrinsics) -> Self {
        self.intrinsics = intrinsics;
        self
    }

    /// Optical centre in the world.
    pub fn position(&self) -> DVec3 {
        self.pose.t
    }

    /// A world point in the camera frame.
    pub fn world_to_camera(&self, p: DVec3) -> DVec3 {
        self.pose.inverse().transform_point(p)
    }
}

/// The camera-to-world pose of a camera at `eye` looking at `target` with `up` up in the image
/// (see [`Camera::look_at`]).
pub fn look_at_pose(eye: DVec3, target: DVec3, up: DVec3) -> Result<Pose> {
    if !(eye.is_finite() && target.is_finite() && up.is_finite()) {
        return Err(Error::new(
            ErrorKind::NonFinite,
            alloc::format!("look_at: non-finite input eye={eye} target={target} up={up}"),
        ));
    }
    let f = target - eye;
    let fl = f.length();
    if !(fl > 1e-12) {
        return Err(Error::param("look_at: eye and target coincide"));
    }
    let z = f / fl;
    let x = z.cross(up);
    let xl = x.length();
    if !(xl > 1e-9 * up.length()) || !(xl > 0.0) {
        return Err(Error::param(alloc::format!(
            "look_at: up {up} is zero or parallel to the viewing direction {z}"
        )));
    }
    let x = x / xl;
    let y = z.cross(x);
    Pose::try_from_matrix(DMat3::from_cols(x, y, z), eye)
}

/// The table: the plane `z = 0` of the world, seen from both sides.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Table {
    /// No table.
    None,
    /// The whole plane `z = 0`.
    #[default]
    Infinite,
    /// An axis-aligned rectangle of the plane `z = 0`.
    Rect {
        /// Centre `(x, y)`, metres.
        center: [f64; 2],
        /// Side lengths along `x` and `y`, metres (> 0).
        size: [f64; 2],
    },
}

impl Table {
    /// A `size_x` x `size_y` rectangle centred at `(cx, cy)`, e.g. `Table::rect(0.0, 0.0, 1.2, 0.8)`.
    pub fn rect(cx: f64, cy: f64, size_x: f64, size_y: f64) -> Table {
        Table::Rect {
            center: [cx, cy],
            size: [size_x, size_y],
        }
    }
}

/// A mesh placed in the world (`pose` maps mesh coordinates to the world).
#[derive(Debug, Clone, Copy)]
pub struct Placed<'a> {
    /// The mesh, in its own frame.
    pub mesh: &'a TriMesh,
    /// Mesh-to-world transform.
    pub pose: Pose,
}

impl<'a> Placed<'a> {
    /// A mesh at a pose.
    pub fn new(mesh: &'a TriMesh, pose: Pose) -> Self {
        Placed { mesh, pose }
    }
}

/// Coefficients of the Kinect v1 depth noise (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthNoise {
    /// Constant term of `sigma_z`, metres (0.0012).
    pub sigma0: f64,
    /// Quadratic coefficient of `sigma_z`, 1/metre (0.0019).
    pub sigma2: f64,
    /// Depth of the minimum of `sigma_z`, metres (0.4).
    pub z0: f64,
    /// Whether to quantise the disparity (true).
    pub quantize: bool,
    /// Projector-camera baseline, metres (0.075).
    pub baseline: f64,
    /// Disparity sub-pixel steps per pixel (8).
    pub subpixel: f64,
}

impl Default for DepthNoise {
    fn default() -> Self {
        Self::KINECT_V1
    }
}

impl DepthNoise {
    /// Nguyen et al.'s Kinect v1 axial noise with 1/8 px disparity quantisation.
    pub const KINECT_V1: DepthNoise = DepthNoise {
        sigma0: 0.0012,
        sigma2: 0.0019,
        z0: 0.4,
        quantize: true,
        baseline: 0.075,
        subpixel: 8.0,
    };

    /// `sigma_z(z) = sigma0 + sigma2 (z - z0)^2`, metres.
    #[inline]
    pub fn sigma(&self, z: f64) -> f64 {
        self.sigma0 + self.sigma2 * (z - self.z0) * (z - self.z0)
    }

    /// Depth `z` quantised in disparity for focal length `f` px:
    /// `s b f / round(s b f / z)`; NaN when the disparity rounds to zero.
    #[inline]
    pub fn quantize_depth(&self, z: f64, f: f64) -> f64 {
        let k = self.subpixel * self.baseline * f;
        let d = libm::round(k / z);
        if d >= 1.0 {
            k / d
        } else {
            f64::NAN
        }
    }

    /// The quantisation step near depth `z` for focal length `f`: `z^2 / (s b f)`.
    #[inline]
    pub fn quantization_step(&self, z: f64, f: f64) -> f64 {
        z * z / (self.subpixel * self.baseline * f)
    }

    /// Standard deviation of the simulated depth error at `z`: `sigma_z`, combined with the
    /// uniform quantisation error as `sqrt(sigma_z^2 + dz^2 / 12)` when quantising.
    pub fn total_sigma(&self, z: f64, f: f64) -> f64 {
        let s = self.sigma(z);
        if self.quantize {
            let q = self.quantization_step(z, f);
            libm::sqrt(s * s + q * q / 12.0)
        } else {
            s
        }
    }

    fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("noise sigma0", self.sigma0),
            ("noise sigma2", self.sigma2),
            ("noise z0", self.z0),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::param(alloc::format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        if self.quantize {
            crate::error::positive("noise baseline", self.baseline)?;
            crate::error::positive("noise disparity sub-pixel steps", self.subpixel)?;
        }
        Ok(())
    }
}

/// Options of [`render`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RenderOptions {
    /// Add the depth noise of [`noise_model`](Self::noise_model) (true); false gives exact
    /// depths.
    pub noise: bool,
    /// The noise model (Kinect v1 with quantisation).
    pub noise_model: DepthNoise,
    /// Seed of the noise (0).
    pub seed: u64,
    /// Nearest measurable depth, metres (0.4); nearer surfaces give NaN (and hide what is
    /// behind them).
    pub min_range: f64,
    /// Farthest measurable depth, metres (4.0).
    pub max_range: f64,
    /// Also return the unit normals of the hit surfaces, facing the camera (false).
    pub normals: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            noise: true,
            noise_model: DepthNoise::KINECT_V1,
            seed: 0,
            min_range: 0.4,
            max_range: 4.0,
            normals: false,
        }
    }
}

/// A rendered depth image.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// The camera that took it.
    pub camera: Camera,
    /// Camera-frame depth `z` per pixel, row-major; NaN where nothing was measured.
    pub depth: Vec<f64>,
    /// What each pixel saw: [`LABEL_NONE`], [`LABEL_TABLE`], or `LABEL_OBJECT0 + i` for
    /// object `i` of the [`render`] call.
    pub labels: Vec<u32>,
    /// Unit surface normals in the camera frame, facing the camera (NaN where nothing was
    /// measured), when [`RenderOptions::normals`] was set.
    pub normals: Option<Vec<DVec3>>,
}

impl DepthImage {
    /// Image width.
    pub fn width(&self) -> usize {
        self.camera.intrinsics.width
    }

    /// Image height.
    pub fn height(&self) -> usize {
        self.camera.intrinsics.height
    }

    /// Depth at column `u`, row `v` (NaN outside the image or where nothing was measured).
    pub fn depth_at(&self, u: usize, v: usize) -> f64 {
        if u < self.width() && v < self.height() {
            self.depth[v * self.width() + u]
        } else {
            f64::NAN
        }
    }

    /// The camera-frame point of pixel `(u, v)` (NaN when nothing was measured).
    pub fn point_camera(&self, u: usize, v: usize) -> DVec3 {
        let z = self.depth_at(u, v);
        if z.is_finite() {
            self.camera.intrinsics.ray(u as f64, v as f64) * z
        } else {
            DVec3::NAN
        }
    }

    /// The organised cloud in the camera frame (`viewpoint` None: the camera is the origin),
    /// NaN points where nothing was measured, with normals when rendered.
    pub fn cloud_camera(&self) -> PointCloud {
        let (w, h) = (self.width(), self.height());
        let mut points = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                points.push(self.point_camera(u, v));
            }
        }
        PointCloud {
            points,
            normals: self.normals.clone(),
            colors: None,
            width: w,
            height: h,
            viewpoint: None,
        }
    }

    /// The organised cloud in the world frame, `viewpoint` set to the camera pose.
    pub fn cloud_world(&self) -> PointCloud {
        let mut c = self.cloud_camera();
        c.transform(&self.camera.pose);
        c.viewpoint = Some(self.camera.pose);
        c
    }
}

/// Render the depth image of `objects` standing on `table` seen by `camera` (see the
/// [module docs](self) for the model).
///
/// Errors: [`ErrorKind::InvalidParameter`] for bad intrinsics, ranges, table size or noise
/// coefficients; [`ErrorKind::NonFinite`] for a non-finite pose; mesh errors from
/// [`TriMesh::validate`] (with the object's index).
pub fn render(
    camera: &Camera,
    objects: &[Placed<'_>],
    table: &Table,
    opts: &RenderOptions,
) -> Result<DepthImage> {
    let k = camera.intrinsics;
    k.validate()?;
    if !camera.pose.is_finite() {
        return Err(Error::new(
            ErrorKind::NonFinite,
            "render: camera pose is not finite",
        ));
    }
    if !(opts.min_range.is_finite()
        && opts.max_range.is_finite()
        && opts.min_range >= 0.0
        && opts.min_range < opts.max_range)
    {
        return Err(Error::param(alloc::format!(
            "render: range [{}, {}] must satisfy 0 <= min < max, finite",
            opts.min_range,
            opts.max_range
        )));
    }
    if opts.noise {
        opts.noise_model.validate()?;
    }
    if let Table::Rect { center, size } = table {
        if !(center[0].is_finite() && center[1].is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                "render: table centre is not finite",
            ));
        }
        crate::error::positive("table size x", size[0])?;
        crate::error::positive("table size y", size[1])?;
    }
    let mut total_faces = 0usize;
    for (i, o) in objects.iter().enumerate() {
        o.mesh
            .validate()
            .map_err(|e| e.context(alloc::format!("render: object {i}")))?;
        if !o.pose.is_finite() {
            return Err(Error::new(
                ErrorKind::NonFinite,
                alloc::format!("render: pose of object {i} is not finite"),
            ));
        }
        total_faces += o.mesh.faces.len();
    }
    if total_faces >= (u32::MAX - 2) as usize || objects.len() >= (u32::MAX - 2) as usize {
        return Err(Error::param("render: too many faces"));
    }

    let (w, h) = (k.width, k.height);
    let mut r = Raster {
        k,
        inv_z: vec![0.0; w * h],
        face: vec![u32::MAX; w * h],
        label: vec![LABEL_NONE; w * h],
        face_normals: Vec::new(),
    };
    let cam_inv = camera.pose.inverse();

    // Objects.
    let mut vcam: Vec<DVec3> = Vec::new();
    let mut face_id = 0u32;
    for (oi, o) in objects.iter().enumerate() {
        let t = cam_inv.mul_pose(&o.pose);
        let m = DMat3::from_quat(t.r);
        vcam.clear();
        vcam.extend(o.mesh.vertices.iter().map(|v| m * *v + t.t));
        let label = LABEL_OBJECT0 + oi as u32;
        for f in &o.mesh.faces {
            let tri = [
                vcam[f[0] as usize],
                vcam[f[1] as usize],
                vcam[f[2] as usize],
            ];
            let n = r.triangle(tri, face_id, label);
            if opts.normals {
                r.face_normals.push(n);
            }
            face_id += 1;
        }
    }

    // Table: a rectangle of the plane z = 0 drawn as two triangles (the infinite table is a
    // square around the camera larger than twice the range, so every table point within range
    // is on it).
    let table_normal_cam = cam_inv.transform_vector(DVec3::Z);
    let rect = match table {
        Table::None => None,
        Table::Infinite => {
            let h = camera.pose.t.x.abs().max(camera.pose.t.y.abs()) + 2.0 * opts.max_range + 1.0;
            Some(([0.0, 0.0], [h, h]))
        }
        Table::Rect { center, size } => Some((*center, [0.5 * size[0], 0.5 * size[1]])),
    };
    if let Some((c, h)) = rect {
        let corner = |sx: f64, sy: f64| {
            cam_inv.transform_point(DVec3::new(c[0] + sx * h[0], c[1] + sy * h[1], 0.0))
        };
        let q = [
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        ];
        r.triangle([q[0], q[1], q[2]], TABLE_FACE, LABEL_TABLE);
        r.triangle([q[0], q[2], q[3]], TABLE_FACE, LABEL_TABLE);
    }

    // Depths, range limits, noise.
    let mut rng = Rng::new(opts.seed);
    let mut depth = vec![f64::NAN; w * h];
    let nm = &opts.noise_model;
    for i in 0..w * h {
        if r.label[i] == LABEL_NONE {
            continue;
        }
        let z = 1.0 / r.inv_z[i];
        if !(z >= opts.min_range && z <= opts.max_range) {
            r.label[i] = LABEL_NONE;
            continue;
        }
        let mut zm = z;
        if opts.noise {
            zm += nm.sigma(z) * rng.normal();
            if nm.quantize {
                zm = nm.quantize_depth(zm, k.fx);
            }
            if !(zm > 0.0) {
                r.label[i] = LABEL_NONE;
                continue;
            }
        }
        depth[i] = zm;
    }

    let normals = opts.normals.then(|| {
        let tn = table_normal_cam;
        (0..w * h)
            .map(|i| {
                if r.label[i] == LABEL_NONE {
                    return DVec3::NAN;
                }
                let n = match r.face[i] {
                    TABLE_FACE => tn,
                    f => r.face_normals[f as usize],
                };
                let ray = k.ray((i % w) as f64, (i / w) as f64);
                if n.dot(ray) > 0.0 {
                    -n
                } else {
                    n
                }
            })
            .collect()
    });

    Ok(DepthImage {
        camera: *camera,
        depth,
        labels: r.label,
        normals,
    })
}

struct Raster {
    k: Intrinsics,
    inv_z: Vec<f64>,
    face: Vec<u32>,
    label: Vec<u32>,
    face_normals: Vec<DVec3>,
}

impl Raster {
    /// Rasterise one camera-frame triangle; returns its unit normal (zero if degenerate).
    fn triangle(&mut self, tri: [DVec3; 3], face: u32, label: u32) -> DVec3 {
        let nrm = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        let nl = nrm.length();
        if !(nl > 0.0) {
            return DVec3::ZERO;
        }
        let unit = nrm / nl;
        let kk = &self.k;
        // Plane: 1/z = a u + b v + c.
        let pd = unit.dot(tri[0]);
        if pd.abs() < 1e-12 {
            // Edge-on: the plane contains the optical centre.
            return unit;
        }
        let a = unit.x / (kk.fx * pd);
        let b = unit.y / (kk.fy * pd);
        let c = (unit.z - unit.x * kk.cx / kk.fx - unit.y * kk.cy / kk.fy) / pd;

        // Clip against z >= NEAR_CLIP.
        let mut poly = [DVec3::ZERO; 4];
        let mut np = 0;
        let inside = [
            tri[0].z >= NEAR_CLIP,
            tri[1].z >= NEAR_CLIP,
            tri[2].z >= NEAR_CLIP,
        ];
        if inside.iter().all(|&x| x) {
            poly[..3].copy_from_slice(&tri);
            np = 3;
        } else if inside.iter().any(|&x| x) {
            for i in 0..3 {
                let (p, q) = (tri[i], tri[(i + 1) % 3]);
                let (ip, iq) = (inside[i], inside[(i + 1) % 3]);
                if ip {
                    poly[np] = p;
                    np += 1;
                }
                if ip != iq {
                    let t = (NEAR_CLIP - p.z) / (q.z - p.z);
                    poly[np] = p + (q - p) * t;
                    np += 1;
                }
            }
        } else {
            return unit;
        }
        // Project.
        let mut px = [0.0f64; 4];
        let mut py = [0.0f64; 4];
        for i in 0..np {
            px[i] = kk.fx * poly[i].x / poly[i].z + kk.cx;
            py[i] = kk.fy * poly[i].y / poly[i].z + kk.cy;
        }
        let mut area = 0.0;
        for i in 0..np {
            let j = (i + 1) % np;
            area += px[i] * py[j] - px[j] * py[i];
        }
        if !(area.abs() > 1e-18) || !area.is_finite() {
            return unit;
        }
        let sgn = if area > 0.0 { 1.0 } else { -1.0 };
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for i in 0..np {
            x0 = x0.min(px[i]);
            x1 = x1.max(px[i]);
            y0 = y0.min(py[i]);
            y1 = y1.max(py[i]);
        }
        let tol = 1e-6;
        let (w, h) = (kk.width as f64, kk.height as f64);
        let u0 = libm::ceil(x0 - tol).max(0.0);
        let u1 = libm::floor(x1 + tol).min(w - 1.0);
        let v0 = libm::ceil(y0 - tol).max(0.0);
        let v1 = libm::floor(y1 + tol).min(h - 1.0);
        if !(u0 <= u1 && v0 <= v1) {
            return unit;
        }
        let (u0, u1, v0, v1) = (u0 as usize, u1 as usize, v0 as usize, v1 as usize);
        // Edge functions as signed distances in pixels, positive inside: e = ea u + eb v + ec.
        let mut ea = [0.0f64; 4];
        let mut eb = [0.0f64; 4];
        let mut ec = [0.0f64; 4];
        for i in 0..np {
            let j = (i + 1) % np;
            let (dx, dy) = (px[j] - px[i], py[j] - py[i]);
            let len = libm::sqrt(dx * dx + dy * dy);
            if !(len > 0.0) {
                // Repeated vertex: the edge constrains nothing.
                ea[i] = 0.0;
                eb[i] = 0.0;
                ec[i] = 1.0;
                continue;
            }
            let s = sgn / len;
            // (dx (v - py_i) - dy (u - px_i)) * s
            ea[i] = -dy * s;
            eb[i] = dx * s;
            ec[i] = (dy * px[i] - dx * py[i]) * s;
        }
        for i in np..4 {
            ea[i] = 0.0;
            eb[i] = 0.0;
            ec[i] = 1.0;
        }
        let width = kk.width;
        for v in v0..=v1 {
            let vf = v as f64;
            let row = v * width;
            let mut e = [0.0f64; 4];
            for i in 0..4 {
                e[i] = ea[i] * u0 as f64 + eb[i] * vf + ec[i];
            }
            let mut iz = a * u0 as f64 + b * vf + c;
            for u in u0..=u1 {
                if e[0] >= -tol && e[1] >= -tol && e[2] >= -tol && e[3] >= -tol {
                    let idx = row + u;
                    if iz > self.inv_z[idx] {
                        self.inv_z[idx] = iz;
                        self.face[idx] = face;
                        self.label[idx] = label;
                    }
                }
                for i in 0..4 {
                    e[i] += ea[i];
                }
                iz += a;
            }
        }
        unit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_axes() {
        let c = Camera::look_at(
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(1.0, 0.0, 1.0),
            DVec3::Z,
        )
        .unwrap();
        let r = c.pose;
        assert!((r.transform_vector(DVec3::Z) - DVec3::X).length() < 1e-12);
        assert!((r.transform_vector(DVec3::Y) + DVec3::Z).length() < 1e-12);
        assert!((r.transform_vector(DVec3::X) + DVec3::Y).length() < 1e-12);
        assert_eq!(
            Camera::look_at(DVec3::ZERO, DVec3::Z, DVec3::Z)
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidParameter
        );
        assert_eq!(
            Camera::look_at(DVec3::ZERO, DVec3::ZERO, DVec3::Z)
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidParameter
        );
    }

    #[test]
    fn quantisation_steps() {
        let n = DepthNoise::KINECT_V1;
        let q = n.quantize_depth(1.0, 525.0);
        assert!((q - 1.0).abs() <= 0.5 * n.quantization_step(1.0, 525.0) + 1e-12);
        assert!((n.quantization_step(1.0, 525.0) - 1.0 / 315.0).abs() < 1e-12);
        assert!((n.sigma(1.0) - 0.001884).abs() < 1e-9);
        assert!(n.quantize_depth(1e4, 525.0).is_nan());
    }

    #[test]
    fn estimate_intrinsics_of_a_render() {
        let cam = Camera::look_at(DVec3::new(-0.8, 0.1, 0.9), DVec3::ZERO, DVec3::Z).unwrap();
        let img = render(&cam, &[], &Table::Infinite, &RenderOptions::default()).unwrap();
        let (k, rms) = Intrinsics::estimate(&img.cloud_camera()).unwrap();
        assert!(rms < 1e-6, "{rms}");
        assert!(
            (k.fx - 525.0).abs() < 1e-6 && (k.cy - 239.5).abs() < 1e-6,
            "{k:?}"
        );
        assert_eq!(
            Intrinsics::estimate(&PointCloud::from_points(vec![DVec3::Z]))
                .unwrap_err()
                .kind(),
            ErrorKind::Unsupported
        );
    }
}
