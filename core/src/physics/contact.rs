//! Contacts between the SDH's links and the object: the object model (a dense sample of the
//! mesh surface in a spatial grid, its centre of mass), the hand's link boxes at any knuckle
//! angle and finger closure, collision tests against the object and the table, and the
//! closing of each finger until it touches.
//!
//! # Geometry
//!
//! * The object's surface is sampled uniformly by area at [`SAMPLE_DENSITY`] points per
//!   square metre (about one point per 1.6 mm), between [`MIN_SAMPLES`] and [`MAX_SAMPLES`]
//!   points, with a fixed seed; normals are the face normals, flipped as a whole when the
//!   mesh's signed volume is negative (inward winding). A hand link *touches* the object when
//!   at least [`CONTACT_SAMPLES`] samples lie inside its box (robust to one stray sample; the
//!   same rule as the teaching tool), which is a penetration of about a millimetre.
//! * Hand links are the boxes of [`crate::kinematics::sdh`] (bounds of the link meshes):
//!   the palm, and per finger the knuckle, proximal and distal links.
//! * The table is the plane `z = 0` of the base frame; a box whose lowest corner is more than
//!   [`TABLE_TOLERANCE`] below it is in the table.
//! * Centre of mass: the centroid of the solid bounded by the mesh (signed tetrahedra from the
//!   origin), uniform density; the area-weighted surface centroid when the mesh encloses no
//!   volume.
//!
//! # Closing
//!
//! Each finger closes on its own along the SDH closing motion (joint-space line from the
//! preshape opened by the commanded opening, [`crate::kinematics::Sdh::closing_joints_from`]), the object held in place:
//! quasi-static, the object does not move until every finger has stalled. The closure `s`
//! steps by 1 / [`CLOSING_STEPS`] until the finger's proximal or distal box touches the object
//! or enters the table, then the first touching closure is refined by [`BISECTIONS`]
//! bisections. Runs of up to `MAX_FREE_RUN` steps are passed over with one query when
//! the finger provably sweeps them in free space: each link's box at the run's middle closure,
//! grown by the farthest any of its points can turn over the run (its distance from the
//! joint's axis times the joint's turn), holds fewer than [`CONTACT_SAMPLES`] samples and
//! stays out of the table. The steps that are tested, and so every closing, are those of
//! stepping one by one (on the slow dev scenes of BENCHMARKS.md, session 20, the sample
//! grid's box queries took about a third less time).
//!
//! A fingertip that meets the table does not stop there: the table backdrives the distal joint
//! while the proximal closes on, so the tip slides along the table top (what the rigid-body
//! grading shows, and what a pinch of a low object on a table needs). Such a finger's distal
//! joint is turned off the closing line by the offset nearest the previous one (in steps of
//! [`SLIDE_STEP`], up to [`MAX_SLIDE`]) that keeps both its links out of the table; it stalls on
//! the table only when no offset does (the proximal link itself is in the table).
//!
//! The finger's contact patch on each of its two links is the set of samples
//! within [`PAD_COMPLIANCE`] of the link box (the rubber pads give that much under the grip
//! force), summarised by up to five points (centroid and the extremes along the patch's two
//! principal tangent directions) sharing one normal: for a mesh, the mean of the samples'
//! normals, each turned toward the link; for a perceived object ([`ObjectModel::from_samples`])
//! the normal of the plane fitted to the samples within [`PATCH_NORMAL_RADIUS`] of the patch's
//! centroid (within [`SPARSE_PATCH_NORMAL_RADIUS`] where the samples are sparse), on the side
//! against the link's motion as it closed onto it (the link presses into the surface from
//! outside; the finger's box a little earlier in the closing, [`MOTION_STEP`]), or where that
//! motion runs along the surface, the side the samples' own normals face (outward: toward the
//! camera, mirrored on the completed back). Turned toward the link's centre, as a mesh's are,
//! a link that has closed a millimetre past a grazing surface faced into the object; by the
//! samples' normals alone, the far wall of an open cup, seen from inside, faced the finger
//! outside it the wrong way. On a dev draw, executed patch normals more than 90 degrees off
//! the true surface's went from 55 of 713 to 23 of 690, then 11 of 680 (BENCHMARKS.md,
//! session 17). The perceived object's normals
//! come from single depth pixels' 6 mm neighbourhoods, and near an edge or a mirrored back
//! they scatter by tens of degrees, or are the estimator's fallback toward the camera where
//! pixels lie far apart: on the dev scenes the preview then found "no opposing contacts" in
//! grasps the rigid-body grading held (BENCHMARKS.md, sessions 11 and 13).

use super::statics::Contact;
use crate::geometry::{Obb, Pose};
use crate::kinematics::sdh::{self, Preshape, Sdh, FINGER_LINKS};
use crate::spatial::SpatialGrid;
use crate::TriMesh;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec;
use alloc::vec::Vec;
use glam::DVec3;

/// Surface samples per square metre of object surface.
pub const SAMPLE_DENSITY: f64 = 400_000.0;
/// Fewest surface samples.
pub const MIN_SAMPLES: usize = 5_000;
/// Most surface samples.
pub const MAX_SAMPLES: usize = 400_000;
/// Samples inside a box that make a contact or a collision.
pub const CONTACT_SAMPLES: usize = 3;
/// How far below the table plane a box may reach before it counts as in the table, metres
/// (the compliance of the finger pads and of the table top, and the 1-2 mm by which the
/// table plane estimated from a snapshot may differ from the true one).
pub const TABLE_TOLERANCE: f64 = 0.002;
/// Thickness of the contact patch around a touching link box, metres (pad compliance).
pub const PAD_COMPLIANCE: f64 = 0.0015;
/// Coarse closing steps over the whole closing motion.
pub const CLOSING_STEPS: usize = 100;
/// Most closing steps [`close_hand`] passes over at once when the finger's sweep over them is
/// clear (a pass is one query of a grown box; 16 steps turn the proximal joint at most 16
/// degrees, where the grown box is still a few centimetres).
const MAX_FREE_RUN: usize = 16;
/// Bisections refining the first touching closure (1e-2 / 2^10 = 1e-5 of the motion).
pub const BISECTIONS: usize = 10;
/// Seed of the surface sampling.
pub const SAMPLE_SEED: u64 = 0x006a_7564_6765;
/// Step of the distal offsets tried when a fingertip meets the table, radians (about 3 degrees).
pub const SLIDE_STEP: f64 = 0.05;
/// Largest distal offset off the closing line, radians (about 23 degrees).
pub const MAX_SLIDE: f64 = 0.4;
/// Radius of the plane fitted to a perceived object's samples for a patch normal, metres (a
/// finger pad is 28 mm wide; 8 mm keeps a box's neighbouring face out of most patches).
pub const PATCH_NORMAL_RADIUS: f64 = 0.008;
/// Radius of that plane where fewer than [`PATCH_NORMAL_SAMPLES`] samples lie within
/// [`PATCH_NORMAL_RADIUS`], metres. A side the camera sees at a grazing angle, and its mirror
/// on the completed back, has its depth pixels several millimetres apart: their own normals
/// are then the estimator's fallback, the direction to the camera, and their mean turned the
/// two sides of a box into surfaces facing the same way (dev, session 13: "no opposing
/// contacts" on grasps the engine held firm).
pub const SPARSE_PATCH_NORMAL_RADIUS: f64 = 0.016;
/// Closure by which a link is stepped back to see which way it moved into the surface
/// (2 % of the closing motion, about 2 degrees of the proximal joint).
pub const MOTION_STEP: f64 = 0.02;
/// Smallest cosine between that motion and a perceived patch's plane normal for the motion
/// to set the patch's side (the motion is then at least 6 degrees off the plane).
pub const MOTION_SIDE: f64 = 0.1;
/// Fewest samples a patch-normal plane is fitted to.
pub const PATCH_NORMAL_SAMPLES: usize = 8;
/// Grid cell of the sample index, metres. Every query is exact whatever the cell; at 1 cm a
/// finger link's box scans a few dozen rows of cells (at 5 mm, four times as many, which made
/// the closing search a quarter of a plan's time).
const GRID_CELL: f64 = 0.01;

/// Names of the three fingers, in the SDH's order.
pub const FINGER_NAMES: [&str; 3] = ["finger 1", "finger 2", "thumb"];

/// The object as the physics sees it, in the robot base frame.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    /// Surface samples, base frame.
    pub samples: Vec<DVec3>,
    /// Outward unit normals of the samples.
    pub normals: Vec<DVec3>,
    grid: SpatialGrid,
    /// Centre of mass, base frame.
    pub com: DVec3,
    /// Centre of the bounding sphere, base frame.
    pub centre: DVec3,
    /// Radius of the bounding sphere, metres.
    pub radius: f64,
    /// Axis-aligned bounds, base frame (of the placed mesh, or of the samples).
    pub bounds: crate::geometry::Aabb,
    /// Mass, kg.
    pub mass: f64,
    /// Coulomb friction coefficient between the finger pads and the object.
    pub friction: f64,
    /// Whether a contact patch's normal is the plane fitted to the samples around it rather
    /// than the mean of their normals: for a perceived object, whose normals are estimated
    /// from noisy depth pixels.
    pub fitted_patch_normals: bool,
}

/// Why an object model cannot be built.
pub type ModelError = String;

impl ObjectModel {
    /// The object `mesh` (its own frame) placed at `pose` in the base frame.
    pub fn new(mesh: &TriMesh, pose: &Pose, mass: f64, friction: f64) -> Result<Self, ModelError> {
        if !(mass.is_finite() && mass > 0.0) {
            return Err(format!("object mass must be finite and > 0 kg, got {mass}"));
        }
        if !(friction.is_finite() && friction >= 0.0) {
            return Err(format!(
                "friction coefficient must be finite and >= 0, got {friction}"
            ));
        }
        if !pose.is_finite() {
            return Err("object pose is not finite".into());
        }
        mesh.validate().map_err(|e| e.to_string())?;
        let m = mesh.transformed(pose);
        let area = m.area();
        if !(area.is_finite() && area > 0.0) {
            return Err(format!("object mesh has no area ({} faces)", m.faces.len()));
        }
        let n = ((area * SAMPLE_DENSITY) as usize).clamp(MIN_SAMPLES, MAX_SAMPLES);
        let cloud = m
            .sample_surface(n, SAMPLE_SEED)
            .map_err(|e| e.to_string())?;
        // Signed volume and solid centroid.
        let (mut vol, mut acc) = (0.0, DVec3::ZERO);
        let (mut sarea, mut sacc) = (0.0, DVec3::ZERO);
        for i in 0..m.faces.len() {
            let [a, b, c] = m.triangle(i);
            let v = a.dot(b.cross(c)) / 6.0;
            vol += v;
            acc += v * (a + b + c) / 4.0;
            let ar = 0.5 * (b - a).cross(c - a).length();
            sarea += ar;
            sacc += ar * (a + b + c) / 3.0;
        }
        let bounds = m.bounds();
        let diag = bounds.size().length();
        let com = if vol.abs() > 1e-3 * diag * diag * diag {
            acc / vol
        } else {
            sacc / sarea
        };
        let flip = if vol < 0.0 { -1.0 } else { 1.0 };
        let normals: Vec<DVec3> = cloud
            .normals
            .unwrap_or_default()
            .into_iter()
            .map(|v| v * flip)
            .collect();
        let grid = SpatialGrid::build(&cloud.points, GRID_CELL)
            .map_err(|e| e.to_string())?
            .with_block_counts();
        let centre = bounds.center();
        let radius = cloud
            .points
            .iter()
            .map(|p| (*p - centre).length())
            .fold(0.0, f64::max);
        Ok(ObjectModel {
            samples: cloud.points,
            normals,
            grid,
            com,
            centre,
            radius,
            bounds,
            mass,
            friction,
            fitted_patch_normals: false,
        })
    }

    /// An object given by surface samples and outward normals (base frame) and a centre of
    /// mass: a perceived object (a planner's estimate from a snapshot) rather than a mesh.
    pub fn from_samples(
        samples: Vec<DVec3>,
        normals: Vec<DVec3>,
        com: DVec3,
        mass: f64,
        friction: f64,
    ) -> Result<Self, ModelError> {
        if samples.len() < CONTACT_SAMPLES || normals.len() != samples.len() {
            return Err(format!(
                "object needs at least {CONTACT_SAMPLES} samples with one normal each, got {} and {}",
                samples.len(),
                normals.len()
            ));
        }
        if !(mass.is_finite() && mass > 0.0) {
            return Err(format!("object mass must be finite and > 0 kg, got {mass}"));
        }
        if !(friction.is_finite() && friction >= 0.0) {
            return Err(format!(
                "friction coefficient must be finite and >= 0, got {friction}"
            ));
        }
        if !com.is_finite() || samples.iter().chain(&normals).any(|p| !p.is_finite()) {
            return Err("object samples, normals and centre of mass must be finite".into());
        }
        let grid = SpatialGrid::build(&samples, GRID_CELL)
            .map_err(|e| e.to_string())?
            .with_block_counts();
        let bounds = crate::geometry::Aabb::from_points(samples.iter());
        let centre = bounds.center();
        let radius = samples
            .iter()
            .map(|p| (*p - centre).length())
            .fold(0.0, f64::max);
        Ok(ObjectModel {
            samples,
            normals,
            grid,
            com,
            centre,
            radius,
            bounds,
            mass,
            friction,
            fitted_patch_normals: true,
        })
    }

    /// The surface samples' spatial grid (for collision queries of other shapes, such as the
    /// arm's links).
    pub fn grid(&self) -> &SpatialGrid {
        &self.grid
    }

    /// Samples inside box `b` (at least `min` of them), stopping early.
    pub fn touches(&self, b: &Obb, min: usize) -> bool {
        if (b.pose.t - self.centre).length() > self.radius + b.half.length() {
            return false;
        }
        self.grid.at_least_in_obb(b, min.max(1))
    }

    /// Indices of the samples inside `b`.
    pub fn inside(&self, b: &Obb) -> Vec<usize> {
        if (b.pose.t - self.centre).length() > self.radius + b.half.length() {
            return Vec::new();
        }
        self.grid.in_obb(b)
    }
}

/// Whether box `b` reaches more than [`TABLE_TOLERANCE`] below the table plane `z = 0`.
pub fn in_table(b: &Obb) -> bool {
    b.min_signed_distance_to_plane(DVec3::Z, 0.0) < -TABLE_TOLERANCE
}

/// Closure parameters of the three fingers to joint values: the knuckle and, per finger, the
/// proximal and distal flexion on the closing line of `preshape` opened `opening` radians
/// ([`Sdh::closing_joints_from`]; knuckle overridden by `knuckle`).
pub fn hand_joints(
    preshape: Preshape,
    knuckle: f64,
    s: [f64; 3],
    opening: f64,
) -> Vec<(&'static str, f64)> {
    sdh::HAND_INPUTS
        .into_iter()
        .zip(hand_inputs(preshape, knuckle, s, opening))
        .collect()
}

/// [`hand_joints`] as positions in [`sdh::HAND_INPUTS`] order.
pub fn hand_inputs(preshape: Preshape, knuckle: f64, s: [f64; 3], opening: f64) -> [f64; 7] {
    let [f1, f2, th] = s.map(|s| sdh::closing_flexion(preshape, opening, s));
    [knuckle, f1.0, f1.1, f2.0, f2.1, th.0, th.1]
}

/// The hand's boxes: palm, then the nine finger links in [`FINGER_LINKS`] order, in the palm
/// frame, at `joints`.
pub fn hand_boxes(sdh: &Sdh, joints: &[(&str, f64)]) -> Result<[Obb; 10], String> {
    let poses = sdh.link_poses(joints).map_err(|e| e.to_string())?;
    let mut out = [sdh.palm_box(); 10];
    for (i, name) in FINGER_LINKS.iter().enumerate() {
        let pose = poses
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, p)| *p)
            .ok_or_else(|| format!("SDH model has no link {name}"))?;
        let mesh = sdh::link_mesh_box(i);
        out[i + 1] = Obb::from_aabb(&mesh).transformed(&pose);
    }
    Ok(out)
}

/// Name of box `i` of [`hand_boxes`].
pub fn box_name(i: usize) -> &'static str {
    if i == 0 {
        sdh::PALM_LINK
    } else {
        FINGER_LINKS.get(i - 1).copied().unwrap_or("?")
    }
}

/// What a finger stopped on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stall {
    /// It touched the object.
    Object,
    /// It pressed into the table first.
    Table,
    /// It closed fully on nothing.
    Nothing,
}

/// One link's contact patch.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    /// Link name.
    pub link: &'static str,
    /// Samples in the patch.
    pub samples: usize,
    /// Mean unit normal into the object (direction of the force on it).
    pub normal: DVec3,
    /// Representative points (centroid first), base frame.
    pub points: Vec<DVec3>,
}

/// How one finger closed.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerClosing {
    /// Closure where it stopped, 0..1.
    pub closure: f64,
    /// What stopped it.
    pub stall: Stall,
    /// How far the table turned the distal joint off the closing line, radians (0 unless the
    /// fingertip slid along the table).
    pub distal_offset: f64,
    /// Contact patches on the object (empty unless `stall` is `Object`).
    pub patches: Vec<Patch>,
}

/// The closing of the whole hand at one wrist pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Closing {
    /// Wrist (`sdh_palm_link`) pose, base frame.
    pub wrist: Pose,
    /// Preshape.
    pub preshape: Preshape,
    /// Finger opening the hand closed from, radians.
    pub opening: f64,
    /// Finger 1, finger 2, thumb.
    pub fingers: [FingerClosing; 3],
    /// The hand's boxes at the stall closures (palm first, base frame).
    pub boxes: [Obb; 10],
}

impl Closing {
    /// The contacts for the statics.
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out = Vec::new();
        for (k, f) in self.fingers.iter().enumerate() {
            for p in &f.patches {
                for pt in &p.points {
                    out.push(Contact {
                        finger: k,
                        point: *pt,
                        normal: p.normal,
                    });
                }
            }
        }
        out
    }

    /// Fingers that touch the object.
    pub fn fingers_in_contact(&self) -> usize {
        self.fingers
            .iter()
            .filter(|f| !f.patches.is_empty())
            .count()
    }

    /// The closure the hand reports: the largest finger closure.
    pub fn hand_closure(&self) -> f64 {
        self.fingers.iter().map(|f| f.closure).fold(0.0, f64::max)
    }
}

/// The hand's joints with the fingers at `closures` ([`hand_joints`]) and their distal joints
/// turned `offsets` off the closing line.
fn closing_joints(
    preshape: Preshape,
    opening: f64,
    closures: [f64; 3],
    offsets: [f64; 3],
) -> [f64; 7] {
    let mut j = hand_inputs(preshape, preshape.knuckle(), closures, opening);
    for (k, d) in offsets.iter().enumerate() {
        j[2 + 2 * k] += d;
    }
    j
}

/// [`hand_boxes`] at joints `q` ([`sdh::HAND_INPUTS`] order).
fn hand_boxes_at(sdh: &Sdh, q: &[f64; 7]) -> Result<[Obb; 10], String> {
    let mut out = [sdh.palm_box(); 10];
    for (i, b) in out.iter_mut().skip(1).enumerate() {
        *b = sdh.finger_link_box(i, q).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// One finger closing at one wrist pose: what its links meet.
struct Finger<'a> {
    obj: &'a ObjectModel,
    sdh: &'a Sdh,
    wrist: &'a Pose,
    preshape: Preshape,
    opening: f64,
    /// Finger index (finger 1, finger 2, thumb).
    k: usize,
}

/// How far a finger's links reach from its joints' axes, metres: what bounds their sweep
/// over a run of closing steps ([`Finger::swept`]).
struct Reach {
    /// The proximal link's farthest corner from the proximal axis point `P`.
    proximal: f64,
    /// The distal link's farthest corner from the distal axis point `D`.
    distal: f64,
    /// `|D - P|`.
    between: f64,
}

impl Finger<'_> {
    /// What the finger's proximal or distal link meets at closure `s` with its distal joint
    /// `delta` off the closing line: the object first, else the table, else nothing.
    fn blocked(&self, s: f64, delta: f64) -> Result<Option<Stall>, String> {
        let k = self.k;
        let (mut closures, mut offsets) = ([0.0; 3], [0.0; 3]);
        closures[k] = s;
        offsets[k] = delta;
        let joints = closing_joints(self.preshape, self.opening, closures, offsets);
        let mut table = false;
        // Boxes 3k + 2 and 3k + 3 of `hand_boxes`: the finger's proximal and distal links.
        for i in [3 * k + 1, 3 * k + 2] {
            let b = self
                .sdh
                .finger_link_box(i, &joints)
                .map_err(|e| e.to_string())?
                .transformed(self.wrist);
            if self.obj.touches(&b, CONTACT_SAMPLES) {
                return Ok(Some(Stall::Object));
            }
            table |= in_table(&b);
        }
        Ok(if table { Some(Stall::Table) } else { None })
    }

    /// Close the finger from the open preshape: its closure where it stalls, what stalled it
    /// and the distal offset the table turned it by (module docs). With `pass_free`, runs of
    /// steps the finger provably sweeps through free space ([`Finger::clear_between`]) are
    /// passed over; the steps it does test, and so the result, are those of stepping one by
    /// one (`pass_free` false).
    fn close(&self, pass_free: bool) -> Result<(f64, Stall, f64), String> {
        // No bound known (not the SDH's finger joints): every step is tested.
        let reach = if pass_free { self.reach()? } else { None };
        let mut found = None;
        let mut prev = 0.0;
        let mut delta = 0.0;
        // The run doubles while clear and halves when not.
        let mut run = 1;
        let mut step = 0;
        while step <= CLOSING_STEPS {
            let last = (step + run - 1).min(CLOSING_STEPS);
            if let (Some(reach), true) = (&reach, last > step) {
                let at = |j: usize| j as f64 / CLOSING_STEPS as f64;
                if self.clear_between(reach, at(step), at(last), delta)? {
                    prev = at(last);
                    step = last + 1;
                    run = (2 * run).min(MAX_FREE_RUN);
                } else {
                    run /= 2;
                }
                continue;
            }
            run = 2;
            let s = step as f64 / CLOSING_STEPS as f64;
            let mut st = self.blocked(s, delta)?;
            if st == Some(Stall::Table) {
                // The fingertip slides along the table: the table turns the distal joint off
                // the closing line while the proximal closes on (module docs).
                if let Some((d, what)) = self.slide(s, delta)? {
                    delta = d;
                    st = what;
                }
            }
            if let Some(st) = st {
                let (mut lo, mut hi) = (prev, s);
                let mut what = st;
                if step > 0 {
                    for _ in 0..BISECTIONS {
                        let mid = 0.5 * (lo + hi);
                        match self.blocked(mid, delta)? {
                            Some(w) => {
                                hi = mid;
                                what = w;
                            }
                            None => lo = mid,
                        }
                    }
                }
                found = Some((hi, what));
                break;
            }
            prev = s;
            step += 1;
        }
        let (s, stall) = found.unwrap_or((1.0, Stall::Nothing));
        Ok((s, stall, delta))
    }

    /// Whether neither of the finger's links can touch the object or enter the table at any
    /// closure in `[a, b]` with the distal joint `delta` off the closing line: the boxes of
    /// [`Finger::swept`] hold fewer than [`CONTACT_SAMPLES`] samples each and stay out of the
    /// table, so no step in the interval is blocked.
    fn clear_between(&self, reach: &Reach, a: f64, b: f64, delta: f64) -> Result<bool, String> {
        for b in &self.swept(reach, a, b, delta)? {
            let b = b.transformed(self.wrist);
            if !(b.half.is_finite() && b.pose.is_finite())
                || self.obj.touches(&b, CONTACT_SAMPLES)
                || in_table(&b)
            {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// How far the finger's links reach from its joints' axes ([`Reach`]), the same at every
    /// closure and distal offset (each a distance within one rigid link, or between two points
    /// on the proximal link); None when the hand's finger joints are not the SDH's revolute
    /// pair, where no such bound holds.
    fn reach(&self) -> Result<Option<Reach>, String> {
        let k = self.k;
        let q = closing_joints(self.preshape, self.opening, [0.0; 3], [0.0; 3]);
        let axis = |i: usize, input: usize| self.sdh.input_axis_point(i, input, &q).ok();
        let (pi, di) = (3 * k + 1, 3 * k + 2);
        // The proximal and distal joints' inputs ([`sdh::HAND_INPUTS`]).
        let (prox, dist) = (1 + 2 * k, 2 + 2 * k);
        let (Some(Some(p)), Some(None), Some(Some(p2)), Some(Some(d))) = (
            axis(pi, prox),
            axis(pi, dist),
            axis(di, prox),
            axis(di, dist),
        ) else {
            return Ok(None);
        };
        let far = |i: usize, x: DVec3| -> Result<f64, String> {
            let b = self.sdh.finger_link_box(i, &q).map_err(|e| e.to_string())?;
            Ok(b.corners()
                .iter()
                .map(|c| (*c - x).length())
                .fold(0.0, f64::max))
        };
        Ok(Some(Reach {
            proximal: far(pi, p)?,
            distal: far(di, d)?,
            between: (d - p2).length(),
        }))
    }

    /// Boxes (palm frame) holding the finger's proximal and distal links at every closure in
    /// `[a, b]` with the distal joint `delta` off the closing line.
    ///
    /// A point at distance `r` from a joint's axis moves at most `r` times the joint's turn.
    /// Over the interval the proximal joint turns at most `tp` and the distal `td` either
    /// side of the middle closure, so each link's box there, grown by `rp * tp` (proximal) or
    /// `(|D - P| + rd) * tp + rd * td` (distal; [`Reach`]), holds the link's box at every
    /// closure of the interval.
    fn swept(&self, reach: &Reach, a: f64, b: f64, delta: f64) -> Result<[Obb; 2], String> {
        let k = self.k;
        let (mut closures, mut offsets) = ([0.0; 3], [0.0; 3]);
        closures[k] = 0.5 * (a + b);
        offsets[k] = delta;
        let joints = closing_joints(self.preshape, self.opening, closures, offsets);
        let (pa, da) = sdh::closing_flexion(self.preshape, self.opening, a);
        let (pb, db) = sdh::closing_flexion(self.preshape, self.opening, b);
        let (tp, td) = (0.5 * (pb - pa).abs(), 0.5 * (db - da).abs());
        let grow = [
            reach.proximal * tp,
            (reach.between + reach.distal) * tp + reach.distal * td,
        ];
        let mut out = [Obb::new(Pose::IDENTITY, DVec3::ZERO); 2];
        for ((o, i), g) in out.iter_mut().zip([3 * k + 1, 3 * k + 2]).zip(grow) {
            let b = self
                .sdh
                .finger_link_box(i, &joints)
                .map_err(|e| e.to_string())?;
            // A micrometre more than the bound: the boxes are made with rounding.
            *o = Obb::new(b.pose, b.half + DVec3::splat(g + 1e-6));
        }
        Ok(out)
    }

    /// The distal offset nearest `delta` (in [`SLIDE_STEP`]s, at most [`MAX_SLIDE`] from the
    /// closing line) at which the finger at closure `s` is out of the table, with what it then
    /// touches (`None`: nothing), or None when no offset frees it: the proximal link itself is
    /// in the table.
    fn slide(&self, s: f64, delta: f64) -> Result<Option<(f64, Option<Stall>)>, String> {
        let n = libm::ceil(MAX_SLIDE / SLIDE_STEP) as i32;
        for j in 1..=n {
            for sign in [1.0, -1.0] {
                let d = delta + sign * f64::from(j) * SLIDE_STEP;
                if d.abs() > MAX_SLIDE {
                    continue;
                }
                match self.blocked(s, d)? {
                    Some(Stall::Table) => {}
                    other => return Ok(Some((d, other))),
                }
            }
        }
        Ok(None)
    }
}

/// The contact patch of link box `b` on `obj` (module docs). `from` is the same link a little
/// earlier in its closing: a perceived object's patch then faces against the link's motion
/// (the link pressed into the surface from outside), where that motion is clear of the
/// surface's plane; else the side of the samples' own normals.
fn patch(obj: &ObjectModel, b: &Obb, from: Option<&Obb>, link: &'static str) -> Option<Patch> {
    let mut grown = *b;
    grown.half += DVec3::splat(PAD_COMPLIANCE);
    let idx = obj.inside(&grown);
    if idx.len() < CONTACT_SAMPLES {
        return None;
    }
    let c = b.pose.t;
    let mut nsum = DVec3::ZERO;
    let mut centroid = DVec3::ZERO;
    for &i in &idx {
        let p = obj.samples[i];
        let n = obj.normals.get(i).copied().unwrap_or(DVec3::ZERO);
        // A perceived object's normals are outward already (toward the camera, mirrored on
        // the completed back); a mesh's are turned outward toward the link.
        nsum += if obj.fitted_patch_normals || n.dot(c - p) >= 0.0 {
            n
        } else {
            -n
        };
        centroid += p;
    }
    centroid /= idx.len() as f64;
    let outward = if nsum.length() > 1e-12 {
        nsum.normalize()
    } else {
        (c - centroid).normalize_or_zero()
    };
    if outward == DVec3::ZERO {
        return None;
    }
    let outward = if obj.fitted_patch_normals {
        let side = from
            .map(|f| {
                centroid
                    - f.pose
                        .transform_point(b.pose.inverse().transform_point(centroid))
            })
            .and_then(|m| m.try_normalize());
        fitted_normal(obj, centroid).map_or(outward, |n| {
            // The link moved into the surface: the outward normal faces against that motion.
            // Else (a motion along the surface) the samples' own side.
            let toward = match side {
                Some(m) if n.dot(m).abs() > MOTION_SIDE => -m,
                _ => outward,
            };
            if n.dot(toward) >= 0.0 {
                n
            } else {
                -n
            }
        })
    } else {
        outward
    };
    // Principal tangent directions of the patch.
    let a = if outward.x.abs() < 0.9 {
        DVec3::X
    } else {
        DVec3::Y
    };
    let u0 = outward.cross(a).normalize();
    let v0 = outward.cross(u0);
    let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
    for &i in &idx {
        let d = obj.samples[i] - centroid;
        let (x, y) = (d.dot(u0), d.dot(v0));
        suu += x * x;
        suv += x * y;
        svv += y * y;
    }
    let ang = 0.5 * libm::atan2(2.0 * suv, suu - svv);
    let u = u0 * libm::cos(ang) + v0 * libm::sin(ang);
    let v = outward.cross(u);
    let mut points = vec![centroid];
    for dir in [u, -u, v, -v] {
        let best = idx.iter().map(|&i| obj.samples[i]).max_by(|p, q| {
            (*p - centroid)
                .dot(dir)
                .total_cmp(&(*q - centroid).dot(dir))
        });
        if let Some(p) = best {
            // Project onto the patch plane through the centroid.
            let d = p - centroid;
            let q = centroid + d - outward * d.dot(outward);
            if (q - centroid).length() > 5e-4 {
                points.push(q);
            }
        }
    }
    Some(Patch {
        link,
        samples: idx.len(),
        normal: -outward,
        points,
    })
}

/// Unit normal of the plane fitted to the samples within [`PATCH_NORMAL_RADIUS`] of `at`, or
/// where fewer than [`PATCH_NORMAL_SAMPLES`] lie that near, within
/// [`SPARSE_PATCH_NORMAL_RADIUS`]; `None` when even that is too few.
fn fitted_normal(obj: &ObjectModel, at: DVec3) -> Option<DVec3> {
    [PATCH_NORMAL_RADIUS, SPARSE_PATCH_NORMAL_RADIUS]
        .into_iter()
        .map(|r| obj.grid.within_radius(at, r))
        .find(|idx| idx.len() >= PATCH_NORMAL_SAMPLES)
        .and_then(|idx| {
            crate::snapshot::normals::least_variance_direction(idx.iter().map(|&i| obj.samples[i]))
        })
}

/// Close every finger of `preshape`, opened `opening` radians, at wrist pose `wrist` on `obj`
/// (module docs).
pub fn close_hand(
    obj: &ObjectModel,
    sdh: &Sdh,
    wrist: &Pose,
    preshape: Preshape,
    opening: f64,
) -> Result<Closing, String> {
    crate::kinematics::sdh::check_opening(opening).map_err(|e| e.to_string())?;
    let mut fingers: Vec<FingerClosing> = Vec::with_capacity(3);
    for k in 0..3 {
        let finger = Finger {
            obj,
            sdh,
            wrist,
            preshape,
            opening,
            k,
        };
        let (s, stall, delta) = finger.close(true)?;
        fingers.push(FingerClosing {
            closure: s,
            stall,
            distal_offset: delta,
            patches: Vec::new(),
        });
    }
    let joints = closing_joints(
        preshape,
        opening,
        core::array::from_fn(|k| fingers[k].closure),
        core::array::from_fn(|k| fingers[k].distal_offset),
    );
    let mut boxes = hand_boxes_at(sdh, &joints)?;
    for b in boxes.iter_mut() {
        *b = b.transformed(wrist);
    }
    // Each link a little earlier in its closing: which way it moved into the surface (only a
    // perceived object's patches use it).
    let earlier = if obj.fitted_patch_normals && fingers.iter().any(|f| f.stall == Stall::Object) {
        let before = closing_joints(
            preshape,
            opening,
            core::array::from_fn(|k| (fingers[k].closure - MOTION_STEP).max(0.0)),
            core::array::from_fn(|k| fingers[k].distal_offset),
        );
        let mut e = hand_boxes_at(sdh, &before)?;
        for b in e.iter_mut() {
            *b = b.transformed(wrist);
        }
        Some(e)
    } else {
        None
    };
    for (k, f) in fingers.iter_mut().enumerate() {
        if f.stall != Stall::Object {
            continue;
        }
        for i in [3 * k + 2, 3 * k + 3] {
            if let Some(p) = patch(obj, &boxes[i], earlier.as_ref().map(|e| &e[i]), box_name(i)) {
                f.patches.push(p);
            }
        }
    }
    let fingers: [FingerClosing; 3] = match fingers.try_into() {
        Ok(f) => f,
        Err(_) => return Err("internal: three fingers expected".into()),
    };
    Ok(Closing {
        wrist: *wrist,
        preshape,
        opening,
        fingers,
        boxes,
    })
}

/// A collision of the open hand with the object or the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Collision {
    /// The hand link.
    pub link: &'static str,
    /// True for the table, false for the object.
    pub table: bool,
    /// Wrist pose when it happened, base frame.
    pub wrist: Pose,
}

/// Check the open hand (knuckle angle `knuckle`, fingers at the preshape) at wrist pose
/// `wrist` against the object and the table. `boxes` are the palm-frame boxes at that
/// knuckle ([`hand_boxes`]).
pub fn open_hand_collision(
    obj: &ObjectModel,
    boxes: &[Obb; 10],
    wrist: &Pose,
) -> Option<Collision> {
    for (i, b) in boxes.iter().enumerate() {
        let w = b.transformed(wrist);
        let table = in_table(&w);
        if table || obj.touches(&w, CONTACT_SAMPLES) {
            return Some(Collision {
                link: box_name(i),
                table,
                wrist: *wrist,
            });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::DQuat;
    use glam::DMat3;

    /// Palm +z down (world -z), closing axis (palm x) along world x.
    fn down() -> DQuat {
        DQuat::from_mat3(&DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z))
    }

    /// A pinch low over the table: a 5 cm cube of 2.5 cm height (a box lying flat), the hand
    /// pointing down with its open fingertips 1 mm above the table. On the closing line the
    /// fingertips swing below the table before they reach the box; sliding along the table,
    /// they reach it, and no link ends in the table.
    #[test]
    fn a_fingertip_on_the_table_slides_to_the_object() {
        let sdh = Sdh::new().unwrap();
        let (pre, opening) = (Preshape::Parallel, sdh::DEFAULT_OPENING);
        let open = hand_boxes(&sdh, &hand_joints(pre, pre.knuckle(), [0.0; 3], opening)).unwrap();
        let at = |z: f64| Pose::new(down(), DVec3::new(0.6, 0.0, z));
        // The wrist height that puts the open hand's lowest box 1 mm above the table.
        let low =
            Obb::lowest_above_plane(open.iter().map(|b| b.transformed(&at(0.0))), DVec3::Z, 0.0);
        let wrist = at(0.001 - low);
        let cube = TriMesh::cuboid(DVec3::new(0.025, 0.025, 0.0125));
        let pose = Pose::new(DQuat::IDENTITY, DVec3::new(0.6 - 0.0095, 0.0, 0.0125));
        let obj = ObjectModel::new(&cube, &pose, 0.1, 0.6).unwrap();
        let c = close_hand(&obj, &sdh, &wrist, pre, opening).unwrap();
        assert_eq!(c.fingers_in_contact(), 3, "{c:?}");
        assert!(
            c.boxes.iter().all(|b| !in_table(b)),
            "a link in the table: {c:?}"
        );
        let mut slid = 0;
        for (k, f) in c.fingers.iter().enumerate() {
            if f.distal_offset == 0.0 {
                continue;
            }
            slid += 1;
            assert!(f.distal_offset.abs() <= MAX_SLIDE + 1e-12, "{f:?}");
            // On the closing line itself, at the same closure, the finger is in the table.
            let mut closures = [0.0; 3];
            closures[k] = f.closure;
            let line =
                hand_boxes_at(&sdh, &closing_joints(pre, opening, closures, [0.0; 3])).unwrap();
            assert!(
                [3 * k + 2, 3 * k + 3]
                    .iter()
                    .any(|&i| in_table(&line[i].transformed(&wrist))),
                "finger {k} slid without the table in its way: {f:?}"
            );
        }
        assert!(slid > 0, "no fingertip met the table: {c:?}");
        // High above the table the closing line is followed exactly.
        let high = Pose::new(down(), DVec3::new(0.6, 0.0, wrist.t.z + 0.05));
        let lifted = Pose::new(DQuat::IDENTITY, pose.t + DVec3::Z * 0.05);
        let obj = ObjectModel::new(&cube, &lifted, 0.1, 0.6).unwrap();
        let c = close_hand(&obj, &sdh, &high, pre, opening).unwrap();
        assert!(c.fingers.iter().all(|f| f.distal_offset == 0.0), "{c:?}");
    }

    /// The bound the closing search passes free steps by: each link's box at any closure of
    /// an interval lies in the box [`Finger::swept`] gives the interval, for both preshapes,
    /// several openings and distal offsets; over one step it is grown by a few millimetres.
    #[test]
    fn a_swept_box_holds_the_link_at_every_closure_of_its_interval() {
        let sdh = Sdh::new().unwrap();
        let cube = TriMesh::cuboid(DVec3::splat(0.02));
        let obj = ObjectModel::new(&cube, &Pose::IDENTITY, 0.1, 0.6).unwrap();
        let wrist = Pose::IDENTITY;
        for preshape in Preshape::ALL {
            for opening in [0.3, sdh::DEFAULT_OPENING, 1.0, sdh::MAX_OPENING] {
                for k in 0..3 {
                    let finger = Finger {
                        obj: &obj,
                        sdh: &sdh,
                        wrist: &wrist,
                        preshape,
                        opening,
                        k,
                    };
                    let reach = finger.reach().unwrap().unwrap();
                    for (a, b) in [(0.0, 0.16), (0.3, 0.34), (0.84, 1.0), (0.5, 0.51)] {
                        for delta in [0.0, 0.2, -MAX_SLIDE] {
                            let grown = finger.swept(&reach, a, b, delta).unwrap();
                            for j in 0..=40 {
                                let s = a + (b - a) * f64::from(j) / 40.0;
                                let (mut c, mut o) = ([0.0; 3], [0.0; 3]);
                                c[k] = s;
                                o[k] = delta;
                                let q = closing_joints(preshape, opening, c, o);
                                for (g, i) in grown.iter().zip([3 * k + 1, 3 * k + 2]) {
                                    let link = sdh.finger_link_box(i, &q).unwrap();
                                    for x in link.corners() {
                                        assert!(
                                            g.contains(x),
                                            "{preshape:?} {opening} finger {k} link {i} at {s} \
                                             (interval {a}..{b}, offset {delta}) leaves its box"
                                        );
                                    }
                                    if b - a <= 0.011 {
                                        let grow = (g.half - link.half).max_element();
                                        assert!(grow < 0.004, "{grow} m over one step");
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// Passing over the steps a finger provably sweeps through free space closes every finger
    /// exactly as stepping one by one does (closure, stall, distal offset, bit for bit): boxes
    /// and a thin plate around and under the hand, near and on the table.
    #[test]
    fn passing_free_steps_closes_as_stepping_one_by_one() {
        let sdh = Sdh::new().unwrap();
        let mut rng = crate::rng::Rng::new(7);
        let mut stalls = [0usize; 3];
        for trial in 0..24 {
            let half = if trial % 3 == 0 {
                // A thin plate: the coarse steps alone could pass through it.
                DVec3::new(0.002, 0.04, 0.04)
            } else {
                DVec3::new(
                    0.01 + 0.04 * rng.uniform(),
                    0.01 + 0.04 * rng.uniform(),
                    0.01 + 0.04 * rng.uniform(),
                )
            };
            let mesh = TriMesh::cuboid(half);
            let at = DVec3::new(
                0.6 + 0.06 * (rng.uniform() - 0.5),
                0.06 * (rng.uniform() - 0.5),
                half.z,
            );
            let yaw = DQuat::from_rotation_z(3.0 * rng.uniform());
            let obj = ObjectModel::new(&mesh, &Pose::new(yaw, at), 0.1, 0.6).unwrap();
            // The hand pointing down, its palm 5 to 25 cm above the table.
            let wrist = Pose::new(
                DQuat::from_rotation_z(3.0 * rng.uniform()) * down(),
                DVec3::new(0.6, 0.0, 0.05 + 0.2 * rng.uniform()),
            );
            for preshape in Preshape::ALL {
                for opening in [sdh::DEFAULT_OPENING, 75f64.to_radians()] {
                    for k in 0..3 {
                        let finger = Finger {
                            obj: &obj,
                            sdh: &sdh,
                            wrist: &wrist,
                            preshape,
                            opening,
                            k,
                        };
                        let (fast, slow) =
                            (finger.close(true).unwrap(), finger.close(false).unwrap());
                        assert_eq!(
                            (fast.0.to_bits(), fast.1, fast.2.to_bits()),
                            (slow.0.to_bits(), slow.1, slow.2.to_bits()),
                            "trial {trial}, {preshape:?} opened {opening}, finger {k}"
                        );
                        stalls[match slow.1 {
                            Stall::Object => 0,
                            Stall::Table => 1,
                            Stall::Nothing => 2,
                        }] += 1;
                    }
                }
            }
        }
        // The cases cover every way a finger ends.
        assert!(stalls.iter().all(|&n| n > 0), "{stalls:?}");
    }

    /// A perceived face whose sample normals all lean 30 degrees off (as pixel normals near an
    /// edge do): the patch normal is the face's own, from the fitted plane, while a mesh-like
    /// model averages the given normals.
    #[test]
    fn perceived_patch_normals_come_from_the_points() {
        let lean = DQuat::from_rotation_z(30f64.to_radians()) * -DVec3::X;
        let (mut pts, mut nrm) = (Vec::new(), Vec::new());
        for i in -20..=20 {
            for j in -20..=20 {
                pts.push(DVec3::new(0.0, f64::from(i) * 1e-3, f64::from(j) * 1e-3));
                nrm.push(lean);
            }
        }
        let link = Obb::new(
            Pose::new(DQuat::IDENTITY, DVec3::new(-0.0095, 0.0, 0.0)),
            DVec3::new(0.01, 0.01, 0.01),
        );
        let mut obj = ObjectModel::from_samples(pts, nrm, DVec3::X * 0.02, 0.1, 0.5).unwrap();
        assert!(obj.fitted_patch_normals);
        let p = patch(&obj, &link, None, "test").unwrap();
        // Into the object: +x.
        assert!(p.normal.dot(DVec3::X) > 0.9999, "{p:?}");
        obj.fitted_patch_normals = false;
        let p = patch(&obj, &link, None, "test").unwrap();
        assert!((p.normal.dot(-lean) - 1.0).abs() < 1e-9, "{p:?}");
    }

    /// Samples 1 mm apart on the 4 x 4 cm face x = 0, every one with normal `n`.
    fn face_x0(n: DVec3) -> (Vec<DVec3>, Vec<DVec3>) {
        let pts: Vec<DVec3> = (-20..=20)
            .flat_map(|i| {
                (-20..=20).map(move |j| DVec3::new(0.0, f64::from(i) * 1e-3, f64::from(j) * 1e-3))
            })
            .collect();
        let nrm = vec![n; pts.len()];
        (pts, nrm)
    }

    /// A link that has pressed past a perceived face (its centre 1 mm behind the plane, as a
    /// fingertip closing at a grazing angle onto the completed back does): the patch normal is
    /// the face's outward one, which the samples' normals give, not the direction to the
    /// link's centre. A mesh-like model still turns its normals toward the link.
    #[test]
    fn a_perceived_patch_faces_out_of_the_object_whatever_side_the_link_is_on() {
        // Outward: the object lies at +x.
        let (pts, nrm) = face_x0(-DVec3::X);
        // Centre at x = +1 mm: inside the object, the box still reaching the face.
        let link = Obb::new(
            Pose::new(DQuat::IDENTITY, DVec3::new(0.001, 0.0, 0.0)),
            DVec3::new(0.01, 0.01, 0.01),
        );
        let mut obj = ObjectModel::from_samples(pts, nrm, DVec3::X * 0.02, 0.1, 0.5).unwrap();
        let p = patch(&obj, &link, None, "test").unwrap();
        // The contact normal points into the object: +x.
        assert!(p.normal.dot(DVec3::X) > 0.9999, "{p:?}");
        obj.fitted_patch_normals = false;
        let p = patch(&obj, &link, None, "test").unwrap();
        assert!(p.normal.dot(DVec3::X) < -0.9999, "{p:?}");
    }

    /// The far wall of an open cup, seen from inside: its pixels' normals face the camera,
    /// into the cup. A finger closing on the wall from outside presses against that side's
    /// normal: the patch faces against the link's motion, so the contact pushes the wall
    /// inward (-x here) as it does on the true cup, not outward.
    #[test]
    fn a_thin_wall_seen_from_the_other_side_faces_the_finger_that_presses_on_it() {
        // Toward the camera, which looks from -x into the cup.
        let (pts, nrm) = face_x0(-DVec3::X);
        let at = |x: f64| {
            Obb::new(
                Pose::new(DQuat::IDENTITY, DVec3::new(x, 0.0, 0.0)),
                DVec3::new(0.01, 0.01, 0.01),
            )
        };
        // Outside the wall (+x), having moved 2 mm toward it.
        let (link, earlier) = (at(0.0095), at(0.0115));
        let obj = ObjectModel::from_samples(pts, nrm, -DVec3::X * 0.04, 0.1, 0.5).unwrap();
        let p = patch(&obj, &link, Some(&earlier), "test").unwrap();
        assert!(p.normal.dot(-DVec3::X) > 0.9999, "{p:?}");
        // Without the motion, the samples' side: the wall pushed the wrong way.
        let p = patch(&obj, &link, None, "test").unwrap();
        assert!(p.normal.dot(DVec3::X) > 0.9999, "{p:?}");
        // A motion along the wall says nothing: the samples' side again.
        let sideways = Obb::new(
            Pose::new(DQuat::IDENTITY, DVec3::new(0.0095, 0.002, 0.0)),
            DVec3::new(0.01, 0.01, 0.01),
        );
        let p = patch(&obj, &link, Some(&sideways), "test").unwrap();
        assert!(p.normal.dot(DVec3::X) > 0.9999, "{p:?}");
    }

    #[test]
    fn a_sparse_perceived_patch_takes_its_normal_from_a_wider_plane() {
        // A side seen at a grazing angle: pixels 6 mm apart on the plane x = 0, each with the
        // normal estimator's fallback (toward the camera, up and along -x).
        let camera = DVec3::new(-0.74, 0.33, 0.58).normalize();
        let (mut pts, mut nrm) = (Vec::new(), Vec::new());
        for i in -6..=6 {
            for j in -6..=6 {
                pts.push(DVec3::new(0.0, f64::from(i) * 6e-3, f64::from(j) * 6e-3));
                nrm.push(camera);
            }
        }
        let obj = ObjectModel::from_samples(pts, nrm, DVec3::X * 0.02, 0.1, 0.5).unwrap();
        // Fewer than PATCH_NORMAL_SAMPLES within PATCH_NORMAL_RADIUS of the centre (5: the
        // centre and its four neighbours at 6 mm; the diagonals are 8.5 mm away).
        assert!(
            obj.grid
                .within_radius(DVec3::ZERO, PATCH_NORMAL_RADIUS)
                .len()
                < PATCH_NORMAL_SAMPLES
        );
        let link = Obb::new(
            Pose::new(DQuat::IDENTITY, DVec3::new(-0.0095, 0.0, 0.0)),
            DVec3::new(0.01, 0.01, 0.01),
        );
        let p = patch(&obj, &link, None, "test").unwrap();
        // Into the object (+x), not against the camera ray (42 degrees off).
        assert!(p.normal.dot(DVec3::X) > 0.9999, "{p:?}");
    }
}
