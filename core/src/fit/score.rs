//! The visibility-aware fit score (the surface term of Eq. 7, made to see the paper's Fig. 5g
//! failure).
//!
//! The scene surface is an indicator field `psi(x) = phi_S(x) / phi_S(on surface)`: the scene
//! density tabulated on a grid ([`DensityField`]) divided by its median value at the scene's own
//! points, so `psi ≈ 1` on observed surface whatever the sampling density, falling like
//! `exp(-d^2 / 2 sigma^2)` with the distance `d` from it. For a pose `T` of a prototype with
//! points `p_i` and normals `n_i`, each transformed point `x_i = T p_i` contributes
//!
//! * `min(psi(x_i), 1)` when it faces the camera and the camera saw a surface at its depth
//!   (prototype surface that should be visible must land on observed surface);
//! * `-lambda` when it faces the camera but the camera saw *through* it: the measured depth
//!   along its pixel ray is farther than `x_i` by more than `free_tolerance` (visible prototype
//!   surface in space the camera saw to be empty, the Fig. 5g case of a prototype taller than
//!   the object);
//! * 0 otherwise (occluded or outside the image); points facing away count nothing.
//!
//! The score is the sum divided by `max(facing count, N/4)`, so it reads as the fraction of the
//! visible prototype surface that is confirmed, minus the violations. Without an organised depth
//! image (an unorganised cloud) only the first term is used.

use crate::density::DensityField;
use crate::geometry::Pose;
use crate::snapshot::DepthMap;
pub use crate::snapshot::Visibility;
use alloc::vec::Vec;
use glam::{DVec3, Mat3, Vec3};

/// The snapshot as the fit sees it (base frame).
pub trait SceneView: Sync {
    /// Scene points above the table (objects and clutter).
    fn object_points(&self) -> &[DVec3];
    /// Their unit normals, oriented toward the camera.
    fn object_normals(&self) -> &[DVec3];
    /// Every scene point, table included.
    fn all_points(&self) -> &[DVec3];
    /// What the hand must not enter (`R`): the object points, and whatever the view adds
    /// for the unseen backs of objects (see [`super::SnapshotView`]).
    fn obstacle_points(&self) -> &[DVec3] {
        self.object_points()
    }
    /// Table plane `n . x = d`, `n` unit and up.
    fn table(&self) -> (DVec3, f64);
    /// Camera centre, when known.
    fn camera_position(&self) -> Option<DVec3>;
    /// What the depth image says about `x`.
    fn visibility(&self, x: DVec3, tolerance: f64) -> Visibility;
    /// The depth image and the base-to-camera transform, when there is one (lets the score
    /// project whole models at once instead of asking [`visibility`](Self::visibility) per point).
    fn depth_map(&self) -> Option<(&DepthMap, Pose)> {
        None
    }
}

/// Score parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScoreParams {
    /// Penalty per prototype point in observed free space.
    pub lambda: f64,
    /// How much farther than a point the measured depth must be to call it free space, metres.
    pub free_tolerance: f64,
}

impl Default for ScoreParams {
    fn default() -> Self {
        ScoreParams {
            lambda: 1.0,
            free_tolerance: 0.02,
        }
    }
}

/// The scene surface indicator `psi`.
#[derive(Debug, Clone)]
pub struct SurfaceField {
    field: DensityField,
    inv_norm: f32,
}

impl SurfaceField {
    /// Build from scene points (already cropped to the region of interest). The grid spacing
    /// is sigma / 2.5, coarsened (up to sigma) when the points span so much space that the grid
    /// would exceed [`crate::density::MAX_CELLS`].
    pub fn build(points: &[DVec3], sigma: f64) -> crate::Result<Self> {
        let b = crate::geometry::Aabb::from_points(points.iter())
            .expanded(crate::density::CUTOFF_SIGMAS * sigma + sigma);
        let s = b.size();
        let volume = (s.x * s.y * s.z).max(0.0);
        let max_cells = crate::density::MAX_CELLS as f64 * 0.8;
        let h_needed = libm::cbrt(volume / max_cells);
        let spacing = (h_needed / sigma).clamp(crate::density::DEFAULT_SPACING, 1.0);
        let field = DensityField::build(points, sigma, spacing)?;
        // Median of phi_S at (a deterministic subset of) the scene points.
        let step = (points.len() / 2000).max(1);
        let mut v: Vec<f32> = points
            .iter()
            .step_by(step)
            .map(|p| field.eval(p.as_vec3()))
            .collect();
        v.sort_by(f32::total_cmp);
        let med = v.get(v.len() / 2).copied().unwrap_or(0.0);
        if med.is_nan() || med <= 0.0 {
            return Err(crate::Error::new(
                crate::ErrorKind::Empty,
                "scene surface field is empty",
            ));
        }
        Ok(SurfaceField {
            field,
            inv_norm: 1.0 / med,
        })
    }

    /// `psi(x)`.
    #[inline]
    pub fn eval(&self, x: Vec3) -> f32 {
        self.field.eval(x) * self.inv_norm
    }
}

/// A model (prototype or known object) as f32 points and normals in its own frame.
#[derive(Debug, Clone)]
pub struct Model {
    /// Points.
    pub points: Vec<Vec3>,
    /// Unit normals (zero when unknown).
    pub normals: Vec<Vec3>,
}

impl Model {
    /// At most `max` points, chosen by a deterministic stride.
    pub fn new(points: &[DVec3], normals: &[DVec3], max: usize) -> Model {
        let n = points.len();
        let step = n.div_ceil(max.max(1)).max(1);
        let idx: Vec<usize> = (0..n).step_by(step).collect();
        Model {
            points: idx.iter().map(|&i| points[i].as_vec3()).collect(),
            normals: idx
                .iter()
                .map(|&i| normals.get(i).copied().unwrap_or(DVec3::ZERO).as_vec3())
                .collect(),
        }
    }

    /// Centroid (the pivot of local moves).
    pub fn centroid(&self) -> DVec3 {
        let s: Vec3 = self.points.iter().copied().sum();
        (s / self.points.len().max(1) as f32).as_dvec3()
    }
}

/// The terms of a score, for reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScoreTerms {
    /// Model points.
    pub points: usize,
    /// Points facing the camera.
    pub facing: usize,
    /// Sum of `min(psi, 1)` over facing points that are seen (or without depth information).
    pub surface: f64,
    /// Facing points in observed free space.
    pub free: usize,
    /// Facing points hidden behind nearer surface.
    pub occluded: usize,
    /// The score.
    pub score: f64,
}

/// Score of `model` at pose `t` in `scene`, with its terms.
pub fn score_terms(
    model: &Model,
    t: &Pose,
    surface: &SurfaceField,
    scene: &dyn SceneView,
    p: &ScoreParams,
) -> ScoreTerms {
    let r = Mat3::from_quat(t.r.as_quat());
    let tt = t.t.as_vec3();
    let mut terms = ScoreTerms {
        points: model.points.len(),
        ..Default::default()
    };
    if let Some((dm, base_to_cam)) = scene.depth_map() {
        // Fast path: move the model straight into the camera frame in f32 and read the
        // nearest pixel, as `DepthMap::visibility` does.
        let tc = base_to_cam.mul_pose(t);
        let rc = Mat3::from_quat(tc.r.as_quat());
        let tcc = tc.t.as_vec3();
        // The camera centre in the model's frame: a point faces the camera when its normal
        // points toward it, decided before the point is moved at all.
        let eye = -(rc.transpose() * tcc);
        let k = dm.intrinsics;
        let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
        let (w, h) = (k.width as f32, k.height as f32);
        let tol = p.free_tolerance as f32;
        for (q, n) in model.points.iter().zip(&model.normals) {
            if n.dot(eye - *q) <= 0.0 {
                continue;
            }
            terms.facing += 1;
            let xc = rc * *q + tcc;
            // The base-frame point only where the surface is read (most are).
            let x = || r * *q + tt;
            if xc.z <= 0.0 {
                terms.surface += surface.eval(x()).min(1.0) as f64;
                continue;
            }
            // Pixel coordinates plus one half: the nearest pixel is their integer part.
            let iz = 1.0 / xc.z;
            let u = fx * xc.x * iz + cx + 0.5;
            let v = fy * xc.y * iz + cy + 0.5;
            let measured = if u >= 0.0 && v >= 0.0 && u < w && v < h {
                dm.depth[v as usize * k.width + u as usize]
            } else {
                f32::NAN
            };
            let diff = xc.z - measured;
            if diff < -tol {
                terms.free += 1;
            } else if diff > tol {
                terms.occluded += 1;
            } else {
                // Seen, or no measurement (NaN compares false both ways).
                terms.surface += surface.eval(x()).min(1.0) as f64;
            }
        }
    } else {
        let cam = scene.camera_position().map(|c| c.as_vec3());
        for (q, n) in model.points.iter().zip(&model.normals) {
            let x = r * *q + tt;
            let faces = match cam {
                Some(c) => (r * *n).dot(c - x) > 0.0,
                None => true,
            };
            if !faces {
                continue;
            }
            terms.facing += 1;
            match scene.visibility(x.as_dvec3(), p.free_tolerance) {
                Visibility::FreeSpace(_) => terms.free += 1,
                Visibility::Occluded(_) => terms.occluded += 1,
                _ => terms.surface += surface.eval(x).min(1.0) as f64,
            }
        }
    }
    terms.score = (terms.surface - p.lambda * terms.free as f64)
        / (terms.facing.max(model.points.len() / 4).max(1)) as f64;
    terms
}

/// Score of `model` at pose `t` in `scene` (see the module docs).
pub fn score(
    model: &Model,
    t: &Pose,
    surface: &SurfaceField,
    scene: &dyn SceneView,
    p: &ScoreParams,
) -> f64 {
    score_terms(model, t, surface, scene, p).score
}
