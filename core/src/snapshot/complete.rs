//! Completion of the unseen back of an object by mirror symmetry (Bohg et al., "Mind the
//! gap: robotic grasping under incomplete observation", ICRA 2011).
//!
//! A depth camera sees the front of an object; the hand must not run into its back, and the
//! fingers must find it when they close. Most household objects are roughly symmetric about
//! a vertical plane, so the visible points are reflected through a vertical plane with unit
//! normal `n` (pointing away from the camera) at offset `c`: every point `p` with `p . n < c`
//! gives `p + 2 (c - p . n) n`, its normal reflected with it.
//!
//! **The prior plane.** With `n` the camera's horizontal viewing direction `d`,
//!
//! `c0 = max(front + w / 2, (front + back) / 2)`
//!
//! where `front` and `back` are the smallest and largest visible coordinates along `n` and
//! `w` is the visible width across it: half the width behind the front (a cylinder's axis),
//! or half-way through the visible depth when that is larger (a top face seen from above
//! reaches the back already).
//!
//! **The check against free space** ([`mirror_completion_with`]). The camera also saw where
//! the object is *not*: wherever a ray ran past the object to the table or the wall behind
//! it. A mirrored point in that seen-through space contradicts the snapshot (Bohg et al.
//! score their symmetry hypotheses the same way). A thin object seen broadside (a drill, a
//! book) is much shallower than half its width, and the table seen behind its top edge
//! says so. So the plane is searched: normals `d` turned by up to [`MAX_TURN`] about the
//! vertical in steps of [`TURN_STEP`], and for each normal the offsets from its `c0` down to
//! 1 cm behind the front in [`OFFSET_STEP`] steps. Each normal keeps its deepest offset whose
//! mirrored points lie in seen-through space at most [`MAX_CONTRADICTED`] of the time (or its
//! least contradicted one). The normal with the least contradiction wins (all consistent ones
//! tie), then the one whose offset is nearest its `c0` as a fraction of `c0 - front` (a box
//! turned 30 degrees is consistent at full depth only about its own faces' normals), then the
//! smallest turn. When nothing contradicts the prior plane (a can, a bottle, or no depth image
//! at all) it is kept: the search only ever makes the completion shallower or turns it.
//!
//! **Which one the planner uses** ([`Completion`]). The fit's `R` keeps the prior plane
//! ([`crate::fit::SnapshotView`]): there a back guessed too thin lets the fingers hit the true
//! one. The preview's perceived object ([`crate::plan::preview::Perceived`]) used the checked
//! plane from session 5 to 10, where a back guessed too thick hides the faces the fingers would
//! close on (a drill seen broadside). Since the preview fits its contact normals to the points
//! around each contact, the prior plane is better there too. It was chosen on the dev split (92
//! of 120 grasps held with it, 84 with the checked plane); on the held-out test split, measured
//! once, the preview with it holds 142 of 180 against session 10's 121 (BENCHMARKS.md, session
//! 11). So [`Completion::Prior`] is the default and the checked plane an option.

use crate::geometry::DVec3;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// Which mirror plane completes an object's unseen back (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Completion {
    /// The prior plane ([`mirror_completion`]).
    #[default]
    Prior,
    /// The plane checked against the space the camera saw through ([`scene_completion`]).
    Checked,
}

impl Completion {
    /// The mirrored points and normals of `points` (with `normals`, base frame) of `scene`.
    pub fn complete(
        self,
        scene: &crate::snapshot::Scene,
        points: &[DVec3],
        normals: &[DVec3],
    ) -> (Vec<DVec3>, Vec<DVec3>) {
        match self {
            Completion::Prior => {
                mirror_completion(points, normals, scene.camera_position(), scene.table.n)
            }
            Completion::Checked => scene_completion(scene, points, normals),
        }
    }
}

/// Largest turn of the plane normal away from the viewing direction, radians (60 degrees).
pub const MAX_TURN: f64 = core::f64::consts::FRAC_PI_3;
/// Step of the turns, radians (15 degrees).
pub const TURN_STEP: f64 = core::f64::consts::PI / 12.0;
/// Step of the plane offsets, metres.
pub const OFFSET_STEP: f64 = 0.005;
/// Fraction of mirrored points in seen-through space a plane may have and still count as
/// consistent with the snapshot (noise and mixed pixels at silhouettes).
pub const MAX_CONTRADICTED: f64 = 0.05;
/// Points checked per hypothesis at most (a stride over the visible points).
const CHECKED: usize = 1500;

/// The mirrored points and normals of one object's visible `points` through the prior plane
/// only (see the module docs), seen from `camera` over a table with unit normal `up`. Empty
/// when the camera looks straight down on the object (no horizontal viewing direction) or
/// `points` is empty.
pub fn mirror_completion(
    points: &[DVec3],
    normals: &[DVec3],
    camera: DVec3,
    up: DVec3,
) -> (Vec<DVec3>, Vec<DVec3>) {
    let Some(dir) = viewing_direction(points, camera, up) else {
        return (Vec::new(), Vec::new());
    };
    let (c0, _) = prior_offset(points, dir, up);
    let plane = MirrorPlane {
        normal: dir,
        offset: c0,
        contradicted: 0.0,
    };
    reflect(points, normals, &plane)
}

/// The mirrored points and normals of one object's visible `points` through the plane that
/// best agrees with the snapshot (module docs). `seen_through(x)` tells whether the camera
/// saw past base-frame point `x` (for a [`crate::snapshot::Scene`]: its visibility is
/// [`crate::snapshot::Visibility::FreeSpace`] beyond the noise).
pub fn mirror_completion_with<F: Fn(DVec3) -> bool>(
    points: &[DVec3],
    normals: &[DVec3],
    camera: DVec3,
    up: DVec3,
    seen_through: F,
) -> (Vec<DVec3>, Vec<DVec3>) {
    let Some(plane) = completion_plane(points, camera, up, &seen_through) else {
        return (Vec::new(), Vec::new());
    };
    reflect(points, normals, &plane)
}

/// [`mirror_completion_with`] of `points` of `scene` (its camera, table and depth image):
/// a point is seen through when its [`crate::snapshot::Scene::visibility`] is
/// [`crate::snapshot::Visibility::FreeSpace`] (beyond the scene's visibility tolerance).
/// Without a depth image this is [`mirror_completion`].
pub fn scene_completion(
    scene: &crate::snapshot::Scene,
    points: &[DVec3],
    normals: &[DVec3],
) -> (Vec<DVec3>, Vec<DVec3>) {
    let Some(depth) = &scene.depth else {
        return mirror_completion(points, normals, scene.camera_position(), scene.table.n);
    };
    let inv = scene.camera_pose.inverse();
    let tol = scene.visibility_tolerance;
    mirror_completion_with(
        points,
        normals,
        scene.camera_position(),
        scene.table.n,
        |x| {
            matches!(
                depth.visibility(inv.transform_point(x), tol),
                crate::snapshot::Visibility::FreeSpace(_)
            )
        },
    )
}

/// The camera's horizontal viewing direction onto the centroid of `points` (unit), or None
/// for no points or a camera straight above them.
fn viewing_direction(points: &[DVec3], camera: DVec3, up: DVec3) -> Option<DVec3> {
    if points.is_empty() {
        return None;
    }
    let centroid = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    let view = centroid - camera;
    let dir = view - up * up.dot(view);
    if !(dir.length() > 1e-6) {
        return None;
    }
    Some(dir.normalize())
}

/// The prior plane's offset `c0` along unit normal `n` (module docs), and `front`.
fn prior_offset(points: &[DVec3], n: DVec3, up: DVec3) -> (f64, f64) {
    let side = up.cross(n);
    let (mut front, mut back) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        let a = p.dot(n);
        front = front.min(a);
        back = back.max(a);
        let s = p.dot(side);
        lo = lo.min(s);
        hi = hi.max(s);
    }
    ((front + 0.5 * (hi - lo)).max(0.5 * (front + back)), front)
}

/// A vertical mirror plane: unit normal (away from the camera) and offset along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MirrorPlane {
    /// Unit normal, horizontal, pointing away from the camera.
    pub normal: DVec3,
    /// Offset of the plane along `normal`, metres.
    pub offset: f64,
    /// Fraction of the mirrored points the camera saw through.
    pub contradicted: f64,
}

/// The plane of [`mirror_completion_with`], or None for empty points or a camera straight
/// above them.
pub fn completion_plane<F: Fn(DVec3) -> bool>(
    points: &[DVec3],
    camera: DVec3,
    up: DVec3,
    seen_through: &F,
) -> Option<MirrorPlane> {
    let dir = viewing_direction(points, camera, up)?;
    let stride = points.len().div_ceil(CHECKED).max(1);
    let contradicted = |n: DVec3, c: f64| -> f64 {
        let (mut all, mut bad) = (0usize, 0usize);
        for p in points.iter().step_by(stride) {
            let a = p.dot(n);
            if a < c {
                all += 1;
                if seen_through(*p + n * (2.0 * (c - a))) {
                    bad += 1;
                }
            }
        }
        if all == 0 {
            0.0
        } else {
            bad as f64 / all as f64
        }
    };
    let turns = libm::round(MAX_TURN / TURN_STEP) as i32;
    let mut best: Option<(MirrorPlane, f64)> = None;
    // Turn 0 first, then +-1, +-2, ...: ties keep the smaller turn.
    let order = core::iter::once(0).chain((1..=turns).flat_map(|k| [k, -k]));
    for k in order {
        let n = rotate_about(dir, up, k as f64 * TURN_STEP);
        let (c0, front) = prior_offset(points, n, up);
        let mut chosen: Option<MirrorPlane> = None;
        let mut least: Option<MirrorPlane> = None;
        let mut c = c0;
        loop {
            let f = contradicted(n, c);
            let h = MirrorPlane {
                normal: n,
                offset: c,
                contradicted: f,
            };
            if f <= MAX_CONTRADICTED {
                chosen = Some(h);
                break;
            }
            if least.is_none_or(|l| f < l.contradicted) {
                least = Some(h);
            }
            c -= OFFSET_STEP;
            if c < front + 0.01 {
                break;
            }
        }
        let Some(h) = chosen.or(least) else { continue };
        // How much of the prior depth the snapshot took away (0: the prior plane holds).
        let shrink = (c0 - h.offset) / (c0 - front).max(1e-9);
        let better = best.is_none_or(|(b, bs)| {
            // The least contradicted wins (consistent planes are equally good), then the one
            // nearest its prior depth; ties keep the smaller turn.
            let cb = b.contradicted.max(MAX_CONTRADICTED);
            let ch = h.contradicted.max(MAX_CONTRADICTED);
            ch < cb - 1e-12 || (ch <= cb + 1e-12 && shrink < bs - 1e-9)
        });
        if better {
            best = Some((h, shrink));
        }
    }
    best.map(|(b, _)| b)
}

/// `v` turned by `angle` about unit axis `axis` (Rodrigues).
fn rotate_about(v: DVec3, axis: DVec3, angle: f64) -> DVec3 {
    let (s, c) = (libm::sin(angle), libm::cos(angle));
    v * c + axis.cross(v) * s + axis * (axis.dot(v) * (1.0 - c))
}

/// The points in front of `plane` reflected through it, with their normals.
fn reflect(points: &[DVec3], normals: &[DVec3], plane: &MirrorPlane) -> (Vec<DVec3>, Vec<DVec3>) {
    let (n, c) = (plane.normal, plane.offset);
    let mut out = (Vec::new(), Vec::new());
    for (i, p) in points.iter().enumerate() {
        let a = p.dot(n);
        if a < c {
            out.0.push(*p + n * (2.0 * (c - a)));
            let m = normals.get(i).copied().unwrap_or(DVec3::ZERO);
            out.1.push(m - n * (2.0 * m.dot(n)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;

    #[test]
    fn the_front_half_of_a_cylinder_completes_to_the_whole() {
        // Radius 4 cm, axis at (0.6, 0, *), camera at the origin, 0.5 m up: the visible half
        // faces -x.
        let (r, c) = (0.04, DVec3::new(0.6, 0.0, 0.0));
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for k in 0..=36 {
            let a = core::f64::consts::FRAC_PI_2 + core::f64::consts::PI * k as f64 / 36.0;
            for h in 0..10 {
                let n = DVec3::new(a.cos(), a.sin(), 0.0);
                pts.push(c + n * r + DVec3::Z * (0.01 * h as f64));
                nrm.push(n);
            }
        }
        let (m, mn) = mirror_completion(&pts, &nrm, DVec3::new(0.0, 0.0, 0.5), DVec3::Z);
        assert!(!m.is_empty() && m.len() == mn.len());
        for (p, n) in m.iter().zip(&mn) {
            // On the same cylinder, on the far side, normals outward.
            let radial = DVec3::new(p.x - c.x, p.y - c.y, 0.0);
            assert!((radial.length() - r).abs() < 1e-9, "{p}");
            assert!(p.x >= c.x - 1e-9);
            assert!(n.dot(radial.normalize()) > 0.999);
        }
    }

    /// Distance of `p` outside the box of half extents `half` at `pose` (0 inside).
    fn outside_box(pose: &crate::geometry::Pose, half: DVec3, p: DVec3) -> f64 {
        (pose.inverse().transform_point(p).abs() - half)
            .max(DVec3::ZERO)
            .length()
    }

    /// A thin box (16 x 4 x 18 cm, a drill or a book) standing broadside, and turned 30
    /// degrees, to a Kinect 0.9 m up: the prior plane puts its back half its visible width
    /// (8 cm) behind the front; the table seen past its top edge says it is 4 cm deep, and the
    /// checked completion stays on the box.
    #[test]
    fn free_space_keeps_a_thin_box_thin() {
        use crate::geometry::{DQuat, Pose};
        use crate::render::{render, Camera, Placed, RenderOptions, Table};
        use crate::snapshot::{prepare, PrepareParams};
        let half = DVec3::new(0.02, 0.08, 0.09);
        let m = crate::TriMesh::cuboid(half);
        let cam = Camera::look_at(
            DVec3::new(0.0, 0.0, 0.9),
            DVec3::new(0.6, 0.0, 0.05),
            DVec3::Z,
        )
        .unwrap();
        for yaw in [0.0f64, 0.52] {
            let truth = Pose::new(DQuat::from_rotation_z(yaw), DVec3::new(0.6, 0.0, half.z));
            let img = render(
                &cam,
                &[Placed::new(&m, truth)],
                &Table::rect(0.6, 0.0, 1.2, 0.8),
                &RenderOptions::default(),
            )
            .unwrap();
            let scene = prepare(
                &img.cloud_camera(),
                Some(cam.pose),
                &PrepareParams::default(),
            )
            .unwrap();
            assert_eq!(scene.objects.len(), 1);
            let pts = scene.object_points(0);
            let nrm: Vec<DVec3> = scene.objects[0]
                .indices
                .iter()
                .map(|&i| scene.normals[i])
                .collect();
            let far = |m: &[DVec3]| {
                let mut d: Vec<f64> = m.iter().map(|p| outside_box(&truth, half, *p)).collect();
                d.sort_by(f64::total_cmp);
                d[d.len() * 9 / 10]
            };
            let (prior, _) = mirror_completion(&pts, &nrm, scene.camera_position(), scene.table.n);
            let (checked, cn) = scene_completion(&scene, &pts, &nrm);
            assert!(!checked.is_empty() && checked.len() == cn.len());
            // 90 % of the mirrored points within 1.5 cm of the box; the prior plane's are not.
            assert!(far(&checked) < 0.015, "yaw {yaw}: p90 {}", far(&checked));
            assert!(far(&prior) > 0.025, "yaw {yaw}: prior p90 {}", far(&prior));
        }
    }

    #[test]
    fn nothing_contradicts_a_cylinder_so_the_prior_plane_stays() {
        let (r, c) = (0.04, DVec3::new(0.6, 0.0, 0.0));
        let mut pts = Vec::new();
        for k in 0..=36 {
            let a = core::f64::consts::FRAC_PI_2 + core::f64::consts::PI * k as f64 / 36.0;
            for h in 0..10 {
                pts.push(c + DVec3::new(a.cos(), a.sin(), 0.0) * r + DVec3::Z * (0.01 * h as f64));
            }
        }
        let cam = DVec3::new(0.0, 0.0, 0.5);
        let p = completion_plane(&pts, cam, DVec3::Z, &|_| false).unwrap();
        assert!((p.normal - DVec3::X).length() < 1e-9 && (p.offset - c.x).abs() < 1e-9);
        // Everything behind x = 0.62 seen through: the plane moves to 0.61 or nearer.
        let q = completion_plane(&pts, cam, DVec3::Z, &|x: DVec3| x.x > 0.62).unwrap();
        assert!(q.contradicted <= MAX_CONTRADICTED, "{q:?}");
        assert!(q.offset < 0.6125, "{q:?}");
    }

    #[test]
    fn degenerate_views_give_nothing() {
        assert!(mirror_completion(&[], &[], DVec3::ZERO, DVec3::Z)
            .0
            .is_empty());
        let p = [DVec3::new(0.0, 0.0, 0.1)];
        assert!(
            mirror_completion(&p, &[DVec3::Z], DVec3::new(0.0, 0.0, 1.0), DVec3::Z)
                .0
                .is_empty()
        );
    }
}
