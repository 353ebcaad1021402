//! Which planned grasp to execute: a preview of every candidate on the *perceived* object.
//!
//! The fit ranks poses by how well a prototype matches the visible surface, and its `R`
//! checks the grasp pose against the points the camera saw. Neither knows the back of the
//! object, the path the arm takes to get there, or whether the fingers will find opposing
//! surfaces when they close. Before moving the robot the planner therefore previews each
//! candidate (every distinct feasible pose of every prototype, best fit score first, see
//! [`crate::fit::FitReport::plans`]) on an estimate of the object built from the snapshot
//! alone:
//!
//! 1. **Perceived object** ([`Perceived::from_scene`]): the full-resolution depth pixels of the
//!    segmented object, with normals estimated from the pixels themselves (6 mm
//!    neighbourhoods), completed by mirror symmetry (Bohg et al., "Mind the gap", ICRA 2011)
//!    through the prior plane, as the fit's `R` is, or through the plane checked against the
//!    space the camera saw through ([`Priors::back`], [`crate::snapshot::complete::Completion`]).
//!    Without a depth image, the prepared scene's points and normals. Centre of mass:
//!    the centroid of the completed points. Mass and friction are the planner's priors
//!    ([`Priors`]), not the object's.
//! 2. **Motion**: [`super::motion::plan_motion`] against the completed points, from the robot's joints. A
//!    candidate whose motion cannot be planned, whose path is not clear, or whose lift is not
//!    reachable is refused.
//! 3. **Approach**: the open hand along the planned moves (joint-space interpolation, the way
//!    the controller moves) must not touch the perceived object or the table.
//! 4. **Closing and statics**: the fingers close on the perceived object and the same
//!    friction-cone statics the simulator uses ([`crate::physics::judge`]) classify the
//!    grasp as firm, loose or failure under the priors.
//! 5. **Opening**: steps 2-4 run with the fingers opened as the prototype's demos were (30
//!    degrees, the standard; 75 for the wide pinch, [`GraspPlan::opening`]), then at each wider
//!    one of 45, 60 and 75 ([`OPENINGS`]) until one previews firm; the best of them
//!    (`Preview::rank`) is the candidate's preview, and the execution sends its opening with
//!    the preshape (protocol 2, `SetPreshapeOpening`). A wider opening lets the fingers pass
//!    around an object larger than the training objects, the paper's kettle case (Sec. IV-B),
//!    without scaling the prototype: the closed hand is the same.
//!
//! Of the candidates previewed firm or loose, the one with the least open-hand volume in space
//! the camera could not see ([`Preview::unseen`], in steps of [`UNSEEN_STEP`]: the perceived
//! back is a guess), then the largest load factor (the priors are guesses too, so the most
//! margin is the best bet), is executed; when that is only loose once every fit has been
//! tried, the best-scoring one of the same unseen step is ([`super::choose::settle_loose`]: a
//! loose preview's margin is no guide); else the one that would hold at the least friction of
//! [`FRICTION_STEPS`] ([`Preview::friction_needed`]: the prior friction is a guess as well);
//! else the best-scoring one that closed with two fingers on the perceived object (executed as
//! an attempt, [`super::Verdict::Attempt`]; once every fit has been tried, an attempt takes a
//! fingertip pinch of the standard opening only when nothing else closed, and ranks the
//! candidates that hold at no friction by [`super::attempt::AttemptScore`] rather than the fit
//! score, [`super::choose::pick_attempt`]); else the best-scoring one whose motion plans (not
//! executed: [`super::Verdict::NoGrasp`]); else the best-scoring one. The preview sees
//! only the snapshot: the true mesh, mass and friction stay with the simulated robot's judge.
//!
//! `grasp` and `evaluate` anneal [`super::choose::Search::chains`] chains per prototype ([`super::choose::candidate_params`])
//! and polish every chain's best into a candidate; at most [`MAX_PREVIEWS`] are previewed.
//! When none of them previews as holding, the planner ([`super::plan_start`], [`super::choose::fallback_fit`]) fits the dictionary again with
//! its fingers at [`super::choose::WIDE_OPENING`] (the fit then keeps those wider fingers out of the
//! snapshot, which finds poses around a large object that the standard fingers would go
//! through) and chooses among those candidates the same way; when those fail too, it searches
//! once more at the demonstrated opening with another seed. When the standard fit's pick is
//! only loose, it runs that second search first, then the wide fit if the pick is still not
//! firm, and picks among every fit's candidates: on a fresh dev draw, a grasp previewed firm
//! held 98 % of the time in the engine, a loose one 80 % (BENCHMARKS.md, session 16).

use super::motion::{plan_motion_with, IkMemo, MotionOptions, MotionPlan, SceneCheck};
use super::Robot;
use crate::fit::GraspPlan;
use crate::geometry::Obb;
use crate::geometry::{DQuat, DVec3, Pose};
use crate::kinematics::arm_shapes::hand_capsule;
use crate::kinematics::FLANGE_TO_PALM;
use crate::physics::contact::{hand_boxes, hand_joints, open_hand_collision, Closing, ObjectModel};
use crate::physics::judge::{JudgeParams, StaticsJudge};
use crate::snapshot::Scene;
use crate::spatial::SpatialGrid;
use crate::wire::{GraspOutcome, DOF};
use crate::{Error, ErrorKind};
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// What the planner assumes of an object it has only seen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Priors {
    /// Mass, kg (0.5: a full bottle; lighter objects only gain margin).
    pub mass: f64,
    /// Friction coefficient between the pads and the object (0.4: cardboard, plastic).
    pub friction: f64,
    /// The unseen back: which mirror plane completes the visible surface.
    #[serde(default)]
    pub back: crate::snapshot::complete::Completion,
}

impl Default for Priors {
    fn default() -> Self {
        Priors {
            mass: 0.5,
            friction: 0.4,
            back: crate::snapshot::complete::Completion::Prior,
        }
    }
}

/// Height above the table below which depth pixels are left to the table, metres.
const ABOVE_TABLE: f64 = 0.004;
/// How far off the planned wrist pose the grasp must still hold in the preview, metres
/// (about the fit's pose error on novel objects).
pub const ROBUST_OFFSET: f64 = 0.005;
/// How far behind the measured surface a point must be to count as unseen, metres.
pub const UNSEEN_TOLERANCE: f64 = 0.01;
/// Steps of [`Preview::unseen`] that rank candidates before their load factor.
pub const UNSEEN_STEP: f64 = 0.02;
/// Normals of the perceived object's full-resolution pixels: 6 mm neighbourhoods (a few
/// pixels at a metre).
const PIXEL_NORMALS: crate::snapshot::normals::NormalParams =
    crate::snapshot::normals::NormalParams {
        radius: 0.006,
        max_neighbours: 24,
    };
/// Friction coefficients tried when a grasp does not hold at the prior's, ascending (rubber
/// pads on plastic, wood or rubber reach about 1).
pub const FRICTION_STEPS: [f64; 5] = [0.5, 0.6, 0.7, 0.8, 1.0];
/// Candidates previewed at most.
pub const MAX_PREVIEWS: usize = 48;
/// Finger openings the preview tries for each candidate, radians: the standard 30 degrees of
/// the demonstrations, then wider (45, 60, 75) so the fingers can pass around an object larger
/// than the training objects (the paper's Sec. IV-B: a kettle a can-sized prototype matched).
pub const OPENINGS: [f64; 4] = [
    crate::kinematics::sdh::DEFAULT_OPENING,
    45.0 * core::f64::consts::PI / 180.0,
    60.0 * core::f64::consts::PI / 180.0,
    75.0 * core::f64::consts::PI / 180.0,
];

/// The perceived object (module docs, step 1).
pub struct Perceived {
    /// Base frame to the table frame (table plane `z = 0`, normal `+z`), where the physics
    /// works.
    pub to_table: Pose,
    /// The object model in the table frame.
    pub model: ObjectModel,
}

impl Perceived {
    /// The perceived object of the scene's segmented object `k` (module docs, step 1).
    pub fn from_scene(scene: &Scene, k: usize, priors: &Priors) -> Result<Perceived, Error> {
        let obj = scene.objects.get(k).ok_or_else(|| {
            Error::new(
                ErrorKind::InvalidParameter,
                format!("scene has {} objects, asked for #{k}", scene.objects.len()),
            )
        })?;
        let (n_up, d_up) = (scene.table.n, scene.table.d);
        let seen: Vec<DVec3> = obj.indices.iter().map(|&i| scene.points[i]).collect();
        let seen_n: Vec<DVec3> = obj.indices.iter().map(|&i| scene.normals[i]).collect();
        // Full-resolution pixels in the object's box (grown by 1 cm), above the table, within
        // 1 cm of the segmented object's points.
        let mut pixels = Vec::new();
        if let Some(d) = &scene.depth {
            let grid = SpatialGrid::build(&seen, 0.01)?;
            let mut grown = obj.obb;
            grown.half += DVec3::splat(0.01);
            let k = &d.intrinsics;
            let (us, vs) = pixel_window(k, &scene.camera_pose, &grown);
            for v in vs {
                for u in us.clone() {
                    let z = d.depth_at(u, v);
                    if z.is_nan() || z <= 0.0 {
                        continue;
                    }
                    let p = scene
                        .camera_pose
                        .transform_point(k.ray(u as f64, v as f64) * z);
                    if !grown.contains(p) || n_up.dot(p) - d_up < ABOVE_TABLE {
                        continue;
                    }
                    if grid.nearest(p, 0.01).is_some() {
                        pixels.push(p);
                    }
                }
            }
        }
        let (mut pts, mut nrm) = if pixels.len() >= 10 {
            // Normals of the full-resolution pixels themselves: the prepared scene's come
            // from 15 mm neighbourhoods of 5 mm voxels, which flatten curved surfaces such as
            // a drill's barrel near its top, and the statics turn on the contact normals
            // (BENCHMARKS.md: over seeds 0-2, 69 % mean success with these, 61 % with the voxels').
            let n = crate::snapshot::normals::estimate_normals(
                &pixels,
                scene.camera_position(),
                &PIXEL_NORMALS,
            )?;
            (pixels, n)
        } else {
            (seen, seen_n)
        };
        let (m, mn) = priors.back.complete(scene, &pts, &nrm);
        pts.extend(m);
        nrm.extend(mn);
        let com = pts.iter().sum::<DVec3>() / pts.len() as f64;
        let to_table = Pose::new(DQuat::from_rotation_arc(n_up, DVec3::Z), -DVec3::Z * d_up);
        let model = ObjectModel::from_samples(
            pts.iter().map(|p| to_table.transform_point(*p)).collect(),
            nrm.iter().map(|n| to_table.transform_vector(*n)).collect(),
            to_table.transform_point(com),
            priors.mass,
            priors.friction,
        )
        .map_err(|e| {
            Error::new(
                ErrorKind::InvalidParameter,
                format!("perceived object: {e}"),
            )
        })?;
        Ok(Perceived { to_table, model })
    }
}

/// The columns and rows of the image of intrinsics `k`, seen from `camera` (camera-to-base),
/// outside which no pixel's point lies in `obb`: the box's projection, one pixel wider for
/// rounding (a point of a convex box projects inside its corners' projections when every
/// corner is in front of the camera); the whole image otherwise. The scan of the full-resolution
/// pixels keeps their raster order, so it finds the same pixels in the same order.
fn pixel_window(
    k: &crate::render::Intrinsics,
    camera: &Pose,
    obb: &crate::geometry::Obb,
) -> (core::ops::Range<usize>, core::ops::Range<usize>) {
    let whole = (0..k.width, 0..k.height);
    let to_camera = camera.inverse();
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for c in obb.corners() {
        let Some((u, v)) = k.project(to_camera.transform_point(c)) else {
            return whole;
        };
        lo = (lo.0.min(u), lo.1.min(v));
        hi = (hi.0.max(u), hi.1.max(v));
    }
    let span = |a: f64, b: f64, n: usize| {
        let a = libm::floor(a) - 1.0;
        let b = libm::ceil(b) + 1.0;
        if !(a.is_finite() && b.is_finite()) || b < 0.0 || a >= n as f64 {
            return 0..0;
        }
        (a.max(0.0) as usize)..((b + 1.0).min(n as f64) as usize)
    };
    (span(lo.0, hi.0, k.width), span(lo.1, hi.1, k.height))
}

/// What the preview expects of one candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Preview {
    /// The candidate.
    pub plan: GraspPlan,
    /// Expected outcome.
    pub outcome: GraspOutcome,
    /// Why, in words.
    pub reason: String,
    /// The motion, when it could be planned.
    pub motion: Option<MotionPlan>,
    /// Load factor the closed hand resists under the priors (full force and torque balance),
    /// when the closing was analysed.
    pub lambda: Option<f64>,
    /// Fraction of the open hand's volume at the grasp that lies in space the camera could not
    /// see (behind a measured surface, above the table): where the perceived object is a
    /// guess.
    pub unseen: f64,
    /// The least friction coefficient (of the prior and [`FRICTION_STEPS`]) at which the
    /// grasp previews as holding, when the fingers close on the object without a collision.
    pub friction_needed: Option<f64>,
    /// The finger opening this preview is for, radians (one of [`OPENINGS`]): the execution
    /// sets it with the preshape.
    pub opening: f64,
    /// Whether the preview got as far as closing the fingers (motion, approach and arm
    /// clear) with at least two of them on the perceived object: only such failures are asked
    /// for the friction they would need, and only such a best bet is an attempt
    /// ([`super::Verdict::Attempt`]).
    #[serde(skip)]
    pub(crate) closed: bool,
    /// What the closing at the planned pose looked like ([`Cues`]), when it was made: for
    /// studies of the candidates (`evaluate --grade-candidates`), not part of a plan.
    #[serde(skip)]
    pub(crate) cues: Option<Cues>,
}

/// Geometry of the closing at the planned wrist pose on the perceived object, table frame:
/// what a study of the candidates' engine outcomes can relate them to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cues {
    /// Fingers whose closing stopped on the object.
    pub fingers: usize,
    /// Finger closures (finger 1, finger 2, thumb), 0..1.
    pub closures: [f64; 3],
    /// The contacts' centroid (each finger's patches averaged first) less the perceived
    /// centre of mass, metres.
    pub contact_offset: [f64; 3],
    /// The contacts' centroid's height over the perceived object's top.
    pub height_fraction: f64,
    /// The perceived object's height, metres.
    pub object_height: f64,
    /// The most opposed pair of touching fingers: minus the dot product of their mean
    /// normals (1 squeezes straight across, 0 at right angles).
    pub opposition: f64,
    /// The table's up direction in the palm frame.
    pub up_in_palm: [f64; 3],
    /// The perceived centre of mass in the palm frame, metres.
    pub com_in_palm: [f64; 3],
}

impl Cues {
    fn of(c: &Closing, object: &ObjectModel) -> Cues {
        // Per touching finger: its patches' points averaged, and their normals weighted by
        // the samples each patch holds.
        let mut centroids = [DVec3::ZERO; 3];
        let mut normals = [DVec3::ZERO; 3];
        let mut n = 0;
        for f in &c.fingers {
            let (sum, count) = f
                .patches
                .iter()
                .flat_map(|p| &p.points)
                .fold((DVec3::ZERO, 0usize), |(s, k), q| (s + *q, k + 1));
            if count == 0 {
                continue;
            }
            centroids[n] = sum / count as f64;
            normals[n] = f
                .patches
                .iter()
                .map(|p| p.normal * p.samples as f64)
                .sum::<DVec3>()
                .normalize_or_zero();
            n += 1;
        }
        let (centroids, normals) = (&centroids[..n], &normals[..n]);
        let centroid = if n == 0 {
            object.com
        } else {
            centroids.iter().sum::<DVec3>() / n as f64
        };
        let mut opposition = -1.0f64;
        for i in 0..normals.len() {
            for j in i + 1..normals.len() {
                opposition = opposition.max(-normals[i].dot(normals[j]));
            }
        }
        let top = object.bounds.max.z.max(0.0);
        let off = centroid - object.com;
        let inv = c.wrist.inverse();
        let up = inv.transform_vector(DVec3::Z);
        let com = inv.transform_point(object.com);
        Cues {
            fingers: c.fingers_in_contact(),
            closures: [
                c.fingers[0].closure,
                c.fingers[1].closure,
                c.fingers[2].closure,
            ],
            contact_offset: [off.x, off.y, off.z],
            height_fraction: if top > 0.0 { centroid.z / top } else { 0.0 },
            object_height: top,
            opposition,
            up_in_palm: [up.x, up.y, up.z],
            com_in_palm: [com.x, com.y, com.z],
        }
    }
}

impl Preview {
    /// Whether the preview got as far as closing the fingers with at least two of them on the
    /// perceived object (see the field `closed`): a failure that could be an attempt.
    pub fn closed(&self) -> bool {
        self.closed
    }

    /// The closing's geometry at the planned pose ([`Cues`]), when the preview closed the
    /// hand.
    pub fn cues(&self) -> Option<&Cues> {
        self.cues.as_ref()
    }

    /// Order of previews of one candidate at different openings: holding before not, firm
    /// before loose, then less hand in unseen space (in [`UNSEEN_STEP`]s), then the larger load
    /// factor, then the lower friction needed.
    fn rank(&self) -> (u8, f64, f64, f64) {
        let o = match self.outcome {
            GraspOutcome::Firm => 2,
            GraspOutcome::Loose => 1,
            GraspOutcome::Failure => 0,
        };
        (
            o,
            -libm::floor(self.unseen / UNSEEN_STEP),
            self.lambda.unwrap_or(0.0),
            -self.friction_needed.unwrap_or(f64::INFINITY),
        )
    }
}

/// Per segmented object of a scene: its table frame and a judge of its perceived object
/// ([`Perceived::from_scene`]), or why there is none. Shared, so that every preview of one
/// plan judges on the objects built once ([`Previewer::perceived`]).
pub type PerceivedObjects = alloc::sync::Arc<Vec<Result<(Pose, StaticsJudge), String>>>;

/// The perceived objects of every segmented object of `scene` under `priors`, what
/// [`Previewer::new`] judges on. Parallel over the objects with std; the same objects on any
/// thread count.
pub fn perceive(scene: &Scene, priors: &Priors) -> PerceivedObjects {
    let one = |k: usize| -> Result<(Pose, StaticsJudge), String> {
        let per = Perceived::from_scene(scene, k, priors).map_err(|e| e.to_string())?;
        let judge = StaticsJudge::new(per.model, JudgeParams::default())?;
        Ok((per.to_table, judge))
    };
    #[cfg(feature = "std")]
    let objects = {
        use rayon::prelude::*;
        (0..scene.objects.len()).into_par_iter().map(one).collect()
    };
    #[cfg(not(feature = "std"))]
    let objects = (0..scene.objects.len()).map(one).collect();
    alloc::sync::Arc::new(objects)
}

/// The hand's preview machinery for one scene.
pub struct Previewer<'a> {
    scene: &'a Scene,
    /// Per segmented object: its table frame and a judge of the perceived object (built once),
    /// or why there is none.
    objects: PerceivedObjects,
    check: &'a SceneCheck,
    robot: &'a Robot,
}

impl<'a> Previewer<'a> {
    /// A previewer of `scene` with `priors`, planning paths against `check`
    /// ([`super::choose::path_check`]).
    pub fn new(
        robot: &'a Robot,
        scene: &'a Scene,
        check: &'a SceneCheck,
        priors: &Priors,
    ) -> Result<Previewer<'a>, Error> {
        Ok(Self::with_perceived(
            robot,
            scene,
            check,
            perceive(scene, priors),
        ))
    }

    /// A previewer of `scene` judging on `perceived`, the [`Previewer::perceived`] of a
    /// previewer of the same `scene` and priors: the same previews as that previewer's.
    pub fn with_perceived(
        robot: &'a Robot,
        scene: &'a Scene,
        check: &'a SceneCheck,
        perceived: PerceivedObjects,
    ) -> Previewer<'a> {
        Previewer {
            scene,
            objects: perceived,
            check,
            robot,
        }
    }

    /// The perceived objects this previewer judges on (shared, not copied).
    pub fn perceived(&self) -> PerceivedObjects {
        self.objects.clone()
    }

    /// The object the plan grasps: the one with the scene point nearest the part frame.
    fn object_of(&self, plan: &GraspPlan) -> Option<usize> {
        self.scene.object_nearest(plan.part_pose.t)
    }

    /// [`Preview::unseen`] of the palm-frame `boxes` at base-frame wrist pose `w`.
    fn unseen(&self, boxes: &[crate::geometry::Obb], w: &Pose) -> f64 {
        const K: usize = 3;
        let (mut hidden, mut all) = (0usize, 0usize);
        for b in boxes {
            let g = b.transformed(w);
            for i in 0..K {
                for j in 0..K {
                    for k in 0..K {
                        let f = |n: usize| (n as f64 + 0.5) / K as f64 * 2.0 - 1.0;
                        let x = g
                            .pose
                            .transform_point(DVec3::new(f(i), f(j), f(k)) * g.half);
                        if self.scene.table.n.dot(x) - self.scene.table.d < 0.0 {
                            continue;
                        }
                        all += 1;
                        if let crate::snapshot::Visibility::Occluded(_) =
                            self.scene.visibility_with_tolerance(x, UNSEEN_TOLERANCE)
                        {
                            hidden += 1;
                        }
                    }
                }
            }
        }
        if all == 0 {
            0.0
        } else {
            hidden as f64 / all as f64
        }
    }

    /// Preview `plan` from joints `start` at its own opening ([`GraspPlan::opening`]), then
    /// at every wider opening of [`OPENINGS`], and keep the best (`Preview::rank`; ties keep
    /// the narrower opening). The narrowest opening that previews firm ends the search.
    pub fn preview(&self, plan: &GraspPlan, start: &[f64; DOF], exec: &MotionOptions) -> Preview {
        self.preview_keeping(plan, start, exec).0
    }

    /// [`Previewer::preview`] and the closings that preview made (at its opening, in
    /// [`OFFSETS`] order as far as it went), which [`Previewer::fill_friction_needed_with`]
    /// takes instead of closing the hand again.
    pub(crate) fn preview_keeping(
        &self,
        plan: &GraspPlan,
        start: &[f64; DOF],
        exec: &MotionOptions,
    ) -> (Preview, Vec<Closing>) {
        // Most of a motion's inverse kinematics is the same at every opening.
        let memo = IkMemo::default();
        let at = |opening: f64| {
            let mut made = Vec::new();
            let o = MotionOptions { opening, ..*exec };
            (self.preview_with(plan, start, &o, &memo, &mut made), made)
        };
        // Narrower than the demo's would put the fingers where the demo had none.
        let own = plan.opening;
        let mut best = at(own);
        for &opening in OPENINGS.iter().filter(|&&o| o > own + 1e-9) {
            if best.0.outcome == GraspOutcome::Firm {
                break;
            }
            let p = at(opening);
            if p.0.rank() > best.0.rank() {
                best = p;
            }
        }
        best
    }

    /// Preview `plan` from joints `start` with the opening of `exec` (module docs, steps 2-4).
    pub fn preview_at(
        &self,
        plan: &GraspPlan,
        start: &[f64; DOF],
        exec: &MotionOptions,
    ) -> Preview {
        self.preview_with(plan, start, exec, &IkMemo::default(), &mut Vec::new())
    }

    /// [`Previewer::preview_at`] with the motion's inverse kinematics answers kept in `memo`
    /// and the closings it made left in `made`.
    fn preview_with(
        &self,
        plan: &GraspPlan,
        start: &[f64; DOF],
        exec: &MotionOptions,
        memo: &IkMemo,
        made: &mut Vec<Closing>,
    ) -> Preview {
        let fail = |reason: String, motion: Option<MotionPlan>| Preview {
            plan: plan.clone(),
            outcome: GraspOutcome::Failure,
            reason,
            motion,
            lambda: None,
            unseen: 1.0,
            friction_needed: None,
            opening: exec.opening,
            closed: false,
            cues: None,
        };
        let (to_table, judge) = match self.object_of(plan).map(|k| &self.objects[k]) {
            Some(Ok((t, j))) => (t, j),
            Some(Err(e)) => return fail(format!("no perceived object: {e}"), None),
            None => return fail("no object in the scene".into(), None),
        };
        let motion = match plan_motion_with(self.robot, plan, Some(self.check), start, exec, memo) {
            Ok(m) => m,
            Err(e) => return fail(format!("motion: {e}"), None),
        };
        if let Some(n) = motion.notes.iter().find(|n| {
            n.starts_with("no pre-grasp path clear")
                || n.starts_with("transfer is not clear")
                || n.starts_with("no configuration reaches the lift")
                || n.starts_with("closing fingers may touch the table")
        }) {
            return fail(format!("motion: {n}"), Some(motion));
        }
        // The open hand along the moves.
        let open = match hand_boxes(
            &self.robot.hand,
            &hand_joints(
                plan.preshape,
                plan.preshape.knuckle(),
                [0.0; 3],
                exec.opening,
            ),
        ) {
            Ok(b) => b,
            Err(e) => return fail(format!("hand model: {e}"), Some(motion)),
        };
        let mut prev = *start;
        for m in &motion.moves {
            let dq = prev
                .iter()
                .zip(&m.q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let n = (libm::ceil(dq / 0.02) as usize).clamp(1, 200);
            for s in 1..=n {
                let f = s as f64 / n as f64;
                let q: Vec<f64> = prev
                    .iter()
                    .zip(&m.q)
                    .map(|(a, b)| a + f * (b - a))
                    .collect();
                let Ok(fl) = self.robot.arm.forward(&q) else {
                    return fail("forward kinematics failed on the path".into(), Some(motion));
                };
                let w = to_table.mul_pose(&fl.mul_pose(&FLANGE_TO_PALM));
                if let Some(c) = open_hand_collision(judge.object(), &open, &w) {
                    let what = if c.table { "the table" } else { "the object" };
                    return fail(
                        format!("approach: {} would hit {what}", c.link),
                        Some(motion),
                    );
                }
            }
            prev = m.q;
        }
        // The arm's links along the moves and the lift (the open hand with them for the
        // self-collision test).
        let in_flange: Vec<Obb> = open
            .iter()
            .map(|b| b.transformed(&FLANGE_TO_PALM))
            .collect();
        let hand = hand_capsule(&in_flange);
        let path: Vec<[f64; DOF]> = motion
            .moves
            .iter()
            .map(|m| m.q)
            .chain(motion.lift_path.iter().copied())
            .collect();
        if let Some((k, hit)) = self
            .check
            .arm_path_hit(&self.robot.arm, start, &path, Some(&hand))
        {
            let at = if k < motion.moves.len() {
                format!("move {k}")
            } else {
                "the lift".into()
            };
            return fail(format!("arm: {hit} ({at})"), Some(motion));
        }
        // Close and judge on the perceived object.
        let wrist = match self.robot.arm.forward(&motion.grasp) {
            Ok(f) => to_table.mul_pose(&f.mul_pose(&FLANGE_TO_PALM)),
            Err(e) => return fail(format!("forward kinematics: {e}"), Some(motion)),
        };
        // The grasp must hold at the planned wrist pose and at the pose off by the snapshot's
        // uncertainty (ROBUST_OFFSET along the palm's x and y): the worst of the five counts.
        // Closings are made as they are needed: the first failure decides.
        let mut closings = Closings::new(judge, &wrist, plan.preshape, exec.opening);
        let prior = judge.object().friction;
        let (outcome, reason, lambda) = match closings.worst(exec.force, prior) {
            Ok(w) => w,
            Err(e) => return fail(format!("closing: {e}"), Some(motion)),
        };
        // What the grasp needs of the surface: the prior when it holds; else it is found only
        // when no candidate holds ([`Previewer::fill_friction_needed`]).
        let friction_needed = (outcome != GraspOutcome::Failure).then_some(prior);
        let unseen = self.unseen(&open, &to_table.inverse().mul_pose(&wrist));
        // At the planned pose at least two fingers on the perceived object: otherwise the
        // grasp cannot hold whatever the surface's friction or the object's back (on the dev
        // scenes none of the eight such attempts held in the engine, BENCHMARKS.md).
        let on_object = closings
            .made
            .first()
            .is_some_and(|c| c.fingers_in_contact() >= 2);
        let cues = closings.made.first().map(|c| Cues::of(c, judge.object()));
        *made = closings.made;
        Preview {
            plan: plan.clone(),
            outcome,
            reason,
            motion: Some(motion),
            lambda,
            unseen,
            friction_needed,
            opening: exec.opening,
            closed: on_object,
            cues,
        }
    }
}

/// The closings of one grasp at the planned wrist pose and at the four poses off by
/// [`ROBUST_OFFSET`], made on demand and kept.
struct Closings<'j> {
    judge: &'j StaticsJudge,
    wrist: Pose,
    preshape: crate::kinematics::Preshape,
    opening: f64,
    made: Vec<crate::physics::contact::Closing>,
}

/// The wrist offsets the preview closes at, palm frame: the planned pose first.
const OFFSETS: [DVec3; 5] = [
    DVec3::ZERO,
    DVec3::new(ROBUST_OFFSET, 0.0, 0.0),
    DVec3::new(-ROBUST_OFFSET, 0.0, 0.0),
    DVec3::new(0.0, ROBUST_OFFSET, 0.0),
    DVec3::new(0.0, -ROBUST_OFFSET, 0.0),
];

impl<'j> Closings<'j> {
    fn new(
        judge: &'j StaticsJudge,
        wrist: &Pose,
        preshape: crate::kinematics::Preshape,
        opening: f64,
    ) -> Self {
        Closings {
            judge,
            wrist: *wrist,
            preshape,
            opening,
            made: Vec::with_capacity(OFFSETS.len()),
        }
    }

    /// The closing at offset `k` of [`OFFSETS`].
    fn get(&mut self, k: usize) -> Result<&crate::physics::contact::Closing, String> {
        while self.made.len() <= k {
            let off = OFFSETS[self.made.len()];
            let w = Pose::new(
                self.wrist.r,
                self.wrist.t + self.wrist.transform_vector(off),
            );
            let c = self
                .judge
                .close_at_opening(&w, self.preshape, self.opening)?;
            self.made.push(c);
        }
        Ok(&self.made[k])
    }

    /// The worst outcome over the offsets at grip `force` and `friction` (a failure ends the
    /// search), its reason and load factor.
    fn worst(
        &mut self,
        force: f64,
        friction: f64,
    ) -> Result<(GraspOutcome, String, Option<f64>), String> {
        let rank = |o: GraspOutcome, l: Option<f64>| {
            let o = match o {
                GraspOutcome::Firm => 2,
                GraspOutcome::Loose => 1,
                _ => 0,
            };
            (o, l.unwrap_or(0.0))
        };
        let mut worst: Option<(GraspOutcome, String, Option<f64>)> = None;
        for k in 0..OFFSETS.len() {
            let judge = self.judge;
            let (outcome, reason, lambda) = judge.assess_outcome(self.get(k)?, force, friction);
            let worse = worst.as_ref().is_none_or(|(wo, _, wl)| {
                let (a, b) = (rank(outcome, lambda), rank(*wo, *wl));
                a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
            });
            if worse {
                let reason = if k > 0 {
                    format!(
                        "{reason} (with the wrist {:.0} mm off)",
                        ROBUST_OFFSET * 1e3
                    )
                } else {
                    reason
                };
                worst = Some((outcome, reason, lambda));
            }
            if outcome == GraspOutcome::Failure {
                break;
            }
        }
        Ok(worst.unwrap_or((GraspOutcome::Failure, "no closing".into(), None)))
    }

    /// The least friction of [`FRICTION_STEPS`] above `prior` at which the worst closing
    /// holds (never, when a closing has fewer than two fingers on the object).
    ///
    /// Holding is monotone in the friction (a wider cone only adds wrenches the contacts can
    /// apply), so the largest step decides whether any does, and the least is found by
    /// bisection. The largest step is tried first, closing at the offsets only as far as they
    /// hold: most failures here are "no opposing contacts" that no step mends, settled on the
    /// planned pose's closing alone.
    fn friction_needed(&mut self, force: f64, prior: f64) -> Option<f64> {
        // The steps above the prior (FRICTION_STEPS ascends).
        let first = FRICTION_STEPS.iter().position(|&mu| mu > prior)?;
        let steps = &FRICTION_STEPS[first..];
        let top = *steps.last()?;
        let holds = |c: &mut Self, mu: f64| {
            c.worst(force, mu)
                .is_ok_and(|w| w.0 != GraspOutcome::Failure)
        };
        // A closing with fewer than two fingers on the object fails at any friction.
        if !holds(self, top) {
            return None;
        }
        // The least step that holds: steps[hi] holds, every step below lo fails.
        let (mut lo, mut hi) = (0, steps.len() - 1);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if holds(self, steps[mid]) {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        Some(steps[hi])
    }
}

impl Previewer<'_> {
    /// Fill [`Preview::friction_needed`] of the failed previews whose motion was planned (at
    /// their own opening): the fallback of the pick when no candidate holds at the prior
    /// friction. Parallel with std, the same result on any thread count.
    pub fn fill_friction_needed(&self, previews: &mut [Preview], force: f64) {
        self.fill_friction_needed_with(previews, &[], force);
    }

    /// [`Previewer::fill_friction_needed`], starting preview `i`'s closings from `made[i]`
    /// (those its preview made, [`Previewer::preview_keeping`]; none when `made` is short):
    /// the same closings, not made twice.
    pub(crate) fn fill_friction_needed_with(
        &self,
        previews: &mut [Preview],
        made: &[Vec<Closing>],
        force: f64,
    ) {
        let need = |(i, p): (usize, &Preview)| -> Option<f64> {
            if p.outcome != GraspOutcome::Failure || p.friction_needed.is_some() || !p.closed {
                return p.friction_needed;
            }
            let m = p.motion.as_ref()?;
            let (to_table, judge) = match self.object_of(&p.plan).map(|k| &self.objects[k]) {
                Some(Ok((t, j))) => (t, j),
                _ => return None,
            };
            let wrist = to_table.mul_pose(
                &self
                    .robot
                    .arm
                    .forward(&m.grasp)
                    .ok()?
                    .mul_pose(&FLANGE_TO_PALM),
            );
            let mut closings = Closings::new(judge, &wrist, p.plan.preshape, p.opening);
            closings.made = made.get(i).cloned().unwrap_or_default();
            closings.friction_needed(force, judge.object().friction)
        };
        #[cfg(feature = "std")]
        let found: Vec<Option<f64>> = {
            use rayon::prelude::*;
            previews.par_iter().enumerate().map(need).collect()
        };
        #[cfg(not(feature = "std"))]
        let found: Vec<Option<f64>> = previews.iter().enumerate().map(need).collect();
        for (p, f) in previews.iter_mut().zip(found) {
            p.friction_needed = f;
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::kinematics::Chain;
    use crate::render::{render, Camera, Placed, RenderOptions, Table};
    use crate::snapshot::{prepare, PrepareParams};
    use crate::TriMesh;

    fn repo_root() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    /// The cues of a closing on a tall box. A real parallel closing from above squeezes two
    /// faces straight across (opposition 1) with the table's up along the palm's -z. With
    /// the contacts set by hand, every cue is the closed form: the fingers' centroids
    /// averaged, less the centre of mass; their height over the box's; the most opposed
    /// pair's normals.
    #[test]
    fn the_cues_of_a_closing_on_a_box_are_its_geometry() {
        use crate::geometry::DMat3;
        use crate::kinematics::{sdh, Preshape, Sdh};
        use crate::physics::contact::{close_hand, Patch};
        let sdh = Sdh::new().unwrap();
        let (h, top) = (0.03, 0.2);
        let cube = crate::TriMesh::cuboid(DVec3::new(h, h, top / 2.0));
        let pose = Pose::new(DQuat::IDENTITY, DVec3::new(0.6, 0.0, top / 2.0));
        let obj = ObjectModel::new(&cube, &pose, 0.3, 0.6).unwrap();
        let down = DQuat::from_mat3(&DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z));
        let wrist = Pose::new(down, DVec3::new(0.6, 0.0, 0.37));
        let mut c =
            close_hand(&obj, &sdh, &wrist, Preshape::Parallel, sdh::DEFAULT_OPENING).unwrap();
        let real = Cues::of(&c, &obj);
        assert_eq!(real.fingers, 3, "{real:?}");
        assert!(real.opposition > 0.995, "{real:?}");
        assert!((real.object_height - top).abs() < 1e-3, "{real:?}");
        let up = DVec3::from_array(real.up_in_palm);
        assert!(
            (up - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-9,
            "{real:?}"
        );
        // The palm is over the centre of mass, 0.27 m above it.
        let com = DVec3::from_array(real.com_in_palm);
        assert!(
            (com - DVec3::new(0.0, 0.0, 0.27)).length() < 1e-9,
            "{real:?}"
        );
        // Contacts by hand: two fingers on the +x face, the thumb on the -x face higher up.
        let patch = |p: DVec3, n: DVec3| Patch {
            link: "test",
            samples: 1,
            normal: n,
            points: alloc::vec![p],
        };
        c.fingers[0].patches = alloc::vec![patch(DVec3::new(0.63, 0.03, 0.10), -DVec3::X)];
        c.fingers[1].patches = alloc::vec![patch(DVec3::new(0.63, -0.03, 0.10), -DVec3::X)];
        c.fingers[2].patches = alloc::vec![patch(DVec3::new(0.57, 0.0, 0.16), DVec3::X)];
        let q = Cues::of(&c, &obj);
        let off = DVec3::from_array(q.contact_offset);
        assert!((off - DVec3::new(0.01, 0.0, 0.02)).length() < 1e-9, "{q:?}");
        assert!((q.height_fraction - 0.12 / top).abs() < 1e-6, "{q:?}");
        assert!((q.opposition - 1.0).abs() < 1e-12, "{q:?}");
        // Finger 2 off, the thumb's normal 60 degrees off the axis.
        c.fingers[1].patches.clear();
        let tilted = DVec3::new(0.5, 0.0, 0.75f64.sqrt());
        c.fingers[2].patches = alloc::vec![patch(DVec3::new(0.57, 0.0, 0.16), tilted)];
        let q = Cues::of(&c, &obj);
        assert_eq!(q.fingers, 2);
        let off = DVec3::from_array(q.contact_offset);
        assert!(
            (off - DVec3::new(0.0, 0.015, 0.03)).length() < 1e-9,
            "{q:?}"
        );
        assert!((q.height_fraction - 0.13 / top).abs() < 1e-6, "{q:?}");
        assert!((q.opposition - 0.5).abs() < 1e-12, "{q:?}");
    }

    /// The pixel window of a box holds every pixel whose point, at any depth, lies in the
    /// box (a brute-force scan of the whole image is the truth); it is much smaller than the
    /// image for a box on the table; a box behind the camera gets the whole image.
    #[test]
    fn the_pixel_window_holds_every_pixel_whose_point_is_in_the_box() {
        use crate::geometry::{DMat3, DQuat, Obb};
        use crate::render::Intrinsics;
        let k = Intrinsics::KINECT;
        // Camera 1.5 m off, looking down at the table at an angle (camera z forward).
        let eye = DVec3::new(-0.9, 0.3, 1.0);
        let target = DVec3::new(0.55, -0.05, 0.05);
        let z = (target - eye).normalize();
        let x = z.cross(DVec3::Z).normalize();
        let y = z.cross(x);
        let camera = Pose::new(DQuat::from_mat3(&DMat3::from_cols(x, y, z)), eye);
        let obb = Obb::new(
            Pose::new(DQuat::from_rotation_z(0.4), target),
            DVec3::new(0.06, 0.03, 0.09),
        );
        let (us, vs) = pixel_window(&k, &camera, &obb);
        assert!(
            us.len() * vs.len() * 20 < k.width * k.height,
            "{us:?} x {vs:?}"
        );
        let mut inside = 0;
        for v in 0..k.height {
            for u in 0..k.width {
                for d in [1.0, 1.4, 1.55, 1.6, 1.65, 1.7, 1.8, 2.2] {
                    let p = camera.transform_point(k.ray(u as f64, v as f64) * d);
                    if obb.contains(p) {
                        inside += 1;
                        assert!(us.contains(&u) && vs.contains(&v), "pixel ({u}, {v})");
                    }
                }
            }
        }
        assert!(inside > 100, "{inside} pixels in the box");
        // Behind the camera: no projection, the whole image.
        let behind = Obb::new(Pose::new(DQuat::IDENTITY, eye - z * 0.5), DVec3::splat(0.1));
        assert_eq!(
            pixel_window(&k, &camera, &behind),
            (0..k.width, 0..k.height)
        );
    }

    /// The shipped default dictionary (`www/assets/dictionary.json`).
    pub(in crate::plan) fn shipped_dictionary() -> crate::dictionary::Dictionary {
        let path = repo_root().join("www/assets/dictionary.json");
        crate::dictionary::Dictionary::from_json(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    /// The quasi-static judge of the *true* mesh `m` at `truth` (mass `mass`, friction 0.5) on
    /// `plan`'s hand closed at `wrist` from `opening` under the default grip force.
    fn on_truth(
        m: &TriMesh,
        truth: &Pose,
        mass: f64,
        wrist: &Pose,
        plan: &GraspPlan,
        opening: f64,
    ) -> (GraspOutcome, String) {
        let judge = StaticsJudge::new(
            ObjectModel::new(m, truth, mass, 0.5).unwrap(),
            JudgeParams::default(),
        )
        .unwrap();
        let closing = judge
            .close_at_opening(wrist, plan.preshape, opening)
            .unwrap();
        let (outcome, reason, _) = judge.assess(&closing, MotionOptions::default().force);
        (outcome, reason)
    }

    /// The prepared snapshot of `m` at `truth` on the table, by a Kinect 0.9 m above the base.
    fn snapshot(m: &TriMesh, truth: Pose) -> (Camera, Scene) {
        snapshot_from(DVec3::new(0.0, 0.0, 0.9), m, truth)
    }

    /// The prepared snapshot of `m` at `truth` on the table, by a Kinect at `eye`.
    fn snapshot_from(eye: DVec3, m: &TriMesh, truth: Pose) -> (Camera, Scene) {
        let cam = Camera::look_at(eye, DVec3::new(0.6, 0.0, 0.05), DVec3::Z).unwrap();
        let img = render(
            &cam,
            &[Placed::new(m, truth)],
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
        (cam, scene)
    }

    /// A 6 x 6 x 12 cm box standing on the table, turned 30 degrees, seen by a Kinect from
    /// 0.9 m up: the completed points lie on the box, and they cover its unseen back.
    #[test]
    fn the_perceived_box_is_on_the_true_box_and_has_a_back() {
        let half = DVec3::new(0.03, 0.03, 0.06);
        let m = TriMesh::cuboid(half);
        let truth = Pose::new(DQuat::from_rotation_z(0.5), DVec3::new(0.6, 0.0, half.z));
        let (cam, scene) = snapshot(&m, truth);
        let per = Perceived::from_scene(&scene, 0, &Priors::default()).unwrap();
        let from_table = per.to_table.inverse();
        let points: Vec<DVec3> = per
            .model
            .samples
            .iter()
            .map(|p| from_table.transform_point(*p))
            .collect();
        let inv = truth.inverse();
        // Distance of a point to the box surface, in the box frame.
        let off = |p: DVec3| {
            let q = inv.transform_point(p).abs() - half;
            let outside = q.max(DVec3::ZERO).length();
            outside + q.max_element().min(0.0).abs()
        };
        let mut d: Vec<f64> = points.iter().map(|p| off(*p)).collect();
        d.sort_by(f64::total_cmp);
        let n = d.len();
        assert!(n > 500, "{n} points");
        assert!(
            d[n / 2] < 0.003 && d[n * 9 / 10] < 0.008,
            "median {} p90 {}",
            d[n / 2],
            d[n * 9 / 10]
        );
        // Points on the side faces turned away from the camera, which it cannot see.
        let eye = cam.position();
        let back = points
            .iter()
            .filter(|p| {
                let q = inv.transform_point(**p);
                let r = q / half;
                let (ax, ay) = (r.x.abs(), r.y.abs());
                if r.z.abs() > 0.9 || ax.max(ay) < 0.9 {
                    return false;
                }
                let local = if ax > ay {
                    DVec3::X * r.x.signum()
                } else {
                    DVec3::Y * r.y.signum()
                };
                truth.transform_vector(local).dot(eye - **p) < 0.0
            })
            .count();
        assert!(back > 100, "{back} points on the unseen faces");
        // Normals: for most points, near the outward normal of the face the point is nearest
        // (edges, where the nearest face is ambiguous, make the tail).
        let face_normal = |p: DVec3| {
            let r = inv.transform_point(p) / half;
            let a = r.abs();
            let local = if a.x >= a.y && a.x >= a.z {
                DVec3::X * r.x.signum()
            } else if a.y >= a.z {
                DVec3::Y * r.y.signum()
            } else {
                DVec3::Z * r.z.signum()
            };
            truth.transform_vector(local)
        };
        let mut cos: Vec<f64> = points
            .iter()
            .zip(&per.model.normals)
            .map(|(p, n)| from_table.transform_vector(*n).dot(face_normal(*p)))
            .collect();
        cos.sort_by(f64::total_cmp);
        let pct = |q: usize| cos[cos.len() * q / 100];
        assert!(
            pct(50) > 15f64.to_radians().cos() && pct(25) > 35f64.to_radians().cos(),
            "cosines: median {} 25th percentile {}",
            pct(50),
            pct(25)
        );
        // The model is in the table frame: the table at z = 0 (within the plane fit's error).
        let low = per
            .model
            .samples
            .iter()
            .map(|p| p.z)
            .fold(f64::INFINITY, f64::min);
        assert!(low > -0.003 && low < 0.01, "{low}");
        assert!(Perceived::from_scene(&scene, 5, &Priors::default()).is_err());
    }

    /// The shipped tomato can standing on the table, its snapshot, and the shipped
    /// dictionary's plans on it (a short fit).
    fn can_plans() -> (TriMesh, Pose, Scene, Vec<GraspPlan>, Chain) {
        use crate::fit::{fit, FitParams, SnapshotView};
        use crate::progress::Silent;
        let root = repo_root();
        let dict = shipped_dictionary();
        let m =
            crate::io::read_mesh_file(&root.join("data/meshes/ycb/tomato_soup_can.obj")).unwrap();
        let lo = m.vertices.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
        let truth = Pose::new(DQuat::IDENTITY, DVec3::new(0.6, 0.05, -lo));
        let (_, scene) = snapshot(&m, truth);
        let mut params = FitParams {
            seed: 3,
            polish_top: 8,
            ..Default::default()
        };
        params.anneal.chains = 8;
        let arm = Chain::iiwa7().unwrap();
        let report = fit(&dict, &SnapshotView::new(&scene), &arm, &params, &Silent).unwrap();
        let plans = report.plans().unwrap();
        assert!(!plans.is_empty());
        assert_eq!(Some(&plans[0]), report.best.as_ref());
        assert!(plans.windows(2).all(|w| w[0].score >= w[1].score));
        (m, truth, scene, plans, arm)
    }

    /// The friction a grasp needs, found by bisection after the planned pose's closing at
    /// the largest step, is the definition's: None when a closing has fewer than two fingers
    /// on the object or the worst closing fails at every step, else the least step at which
    /// it holds (checked step by step). Over the can's plans at weak grips both answers occur.
    #[test]
    fn the_friction_needed_is_the_least_step_at_which_the_worst_closing_holds() {
        assert!(FRICTION_STEPS.windows(2).all(|w| w[0] < w[1]));
        let (_, _, scene, plans, _) = can_plans();
        let robot = Robot::iiwa7_sdh().unwrap();
        let check = super::super::path_check(&scene).unwrap();
        let pv = Previewer::new(&robot, &scene, &check, &Priors::default()).unwrap();
        let Ok((to_table, judge)) = &pv.objects[0] else {
            panic!("no perceived can")
        };
        let (mut some, mut none) = (0, 0);
        for plan in plans.iter().take(12) {
            let wrist = to_table.mul_pose(&plan.wrist_pose);
            for force in [1.0, 3.0, 20.0] {
                let mut c = Closings::new(judge, &wrist, plan.preshape, plan.opening);
                let found = c.friction_needed(force, 0.0);
                let mut r = Closings::new(judge, &wrist, plan.preshape, plan.opening);
                let two = (0..OFFSETS.len()).all(|k| r.get(k).unwrap().fingers_in_contact() >= 2);
                let expected = two
                    .then(|| {
                        FRICTION_STEPS
                            .into_iter()
                            .find(|&mu| r.worst(force, mu).unwrap().0 != GraspOutcome::Failure)
                    })
                    .flatten();
                assert_eq!(found, expected, "force {force}, plan {:?}", plan.prototype);
                if found.is_some() {
                    some += 1;
                } else {
                    none += 1;
                }
            }
        }
        assert!(some > 0 && none > 0, "{some} found, {none} none");
    }

    /// A tomato soup can (a training object) standing on the table: the shipped dictionary
    /// fitted to its rendered snapshot gives candidates; the one `choose` picks previews firm,
    /// and the judge on the *true* mesh (mass and friction of the can) agrees it holds.
    #[test]
    fn the_chosen_grasp_holds_on_the_true_object() {
        let (m, truth, scene, plans, arm) = can_plans();
        let robot = Robot::iiwa7_sdh().unwrap();
        let start = super::super::ready_joints(&robot.arm).unwrap();
        let exec = MotionOptions::default();
        let check = super::super::path_check(&scene).unwrap();
        let (previews, pick) = Previewer::new(&robot, &scene, &check, &Priors::default())
            .unwrap()
            .choose(&plans, &start, &exec);
        let i = pick.unwrap();
        let chosen = &previews[i];
        assert_eq!(chosen.outcome, GraspOutcome::Firm, "{}", chosen.reason);
        let motion = chosen.motion.as_ref().unwrap();
        let wrist = arm
            .forward(&motion.grasp)
            .unwrap()
            .mul_pose(&FLANGE_TO_PALM);
        assert!(
            (wrist.t - chosen.plan.wrist_pose.t).length() < 0.031,
            "the motion grasps where the plan said"
        );
        // The judge on the true can (349 g, friction 0.5).
        let (outcome, reason) = on_truth(&m, &truth, 0.349, &wrist, &chosen.plan, chosen.opening);
        assert_ne!(outcome, GraspOutcome::Failure, "{reason}");
    }

    /// A box lying flat that is wider than the standard fingers span both ways (17 x 13 x
    /// 4.5 cm, about a coffee-filter box), seen by the paper's Kinect 1.5 m from the robot:
    /// the planner's choice is the pinch of the prototype demonstrated at 75 degrees. Every
    /// plan carries its prototype's opening, no preview opens one narrower, and the chosen
    /// pinch holds on the true box.
    #[test]
    fn a_wide_pinch_is_previewed_at_its_own_opening_and_holds() {
        use crate::progress::Silent;
        let dict = shipped_dictionary();
        let wide = 75f64.to_radians();
        let id = dict
            .prototypes
            .iter()
            .position(|p| p.opening == wide)
            .unwrap();
        let half = DVec3::new(0.085, 0.065, 0.0225);
        let m = TriMesh::cuboid(half);
        let truth = Pose::new(DQuat::from_rotation_z(0.3), DVec3::new(0.6, 0.0, half.z));
        let (_, scene) = snapshot_from(DVec3::new(1.15, -1.3, 1.08), &m, truth);
        let robot = Robot::iiwa7_sdh().unwrap();
        let start = super::super::ready_joints(&robot.arm).unwrap();
        let opts = super::super::PlanOptions::default();
        let choice = super::super::plan(&scene, &dict, &robot, &start, &opts, &Silent).unwrap();
        for c in &choice.candidates {
            let own = dict.prototypes[c.preview.plan.prototype].opening;
            assert_eq!(c.preview.plan.opening, own);
            let proximal = c.preview.plan.hand_joints["sdh_finger_12_joint"];
            assert!((proximal + own).abs() < 1e-12, "{proximal} at {own}");
            assert!(c.preview.opening >= own, "{} < {own}", c.preview.opening);
        }
        let (grasp, motion) = choice.executable().unwrap();
        assert_eq!(
            choice.verdict,
            super::super::Verdict::Grasp,
            "{:?}",
            choice.reasons
        );
        assert_eq!(grasp.prototype, id);
        assert!(motion.opening >= wide);
        // The executed plan says the opening the robot is told, its joints that opening's.
        assert_eq!(grasp.opening, motion.opening);
        let proximal = grasp.hand_joints["sdh_finger_12_joint"];
        assert!((proximal + motion.opening).abs() < 1e-12);
        // The judge on the true box (150 g, friction 0.5) at the chosen opening.
        let wrist = robot
            .arm
            .forward(&motion.grasp)
            .unwrap()
            .mul_pose(&FLANGE_TO_PALM);
        let (outcome, reason) = on_truth(&m, &truth, 0.15, &wrist, grasp, motion.opening);
        assert_ne!(outcome, GraspOutcome::Failure, "{reason}");
        // One grasp's motions at every opening, planned through one shared IK memo (as the
        // preview does), are the motions planned afresh; the memo answered some of them.
        let check = super::super::path_check(&scene).unwrap();
        let memo = IkMemo::default();
        for &opening in &OPENINGS {
            let o = MotionOptions {
                opening,
                ..MotionOptions::default()
            };
            let fresh = super::super::plan_motion(&robot, grasp, Some(&check), &start, &o);
            let kept = plan_motion_with(&robot, grasp, Some(&check), &start, &o, &memo);
            assert_eq!(fresh.is_ok(), kept.is_ok());
            if let (Ok(a), Ok(b)) = (fresh, kept) {
                assert_eq!(a, b, "at {} deg", opening.to_degrees());
            }
        }
        assert!(memo.answered() > 0);
    }
}
