//! Fitting prototypes to a snapshot (paper III-E, Eq. 6-7), and pose estimation of a known
//! model ([`align`]).
//!
//! For every prototype, `argmax_T score(T) R_T` ([`score()`], [`feasibility`]) is searched by
//! simulated annealing on independent Metropolis-Hastings chains ([`anneal`]) mixing local steps
//! and global proposals that align a random prototype point and normal with a random scene point
//! and normal; the best chain state is polished with more model points. The best-scoring
//! feasible prototype gives the grasp. Chains and prototypes run in parallel on the host; every
//! chain is seeded by (seed, prototype, chain), so the result is the same on any thread count.
//!
//! [`align`] runs the same chains on the whole cropped scene with the model in place of a
//! prototype, polishes at `sigma` and `sigma / 2`, and ends with point-to-plane ICP against the
//! full-resolution depth pixels ([`icp`]) from the polished pose and every chain's best.

pub mod anneal;
pub mod feasibility;
pub mod icp;
pub mod score;

use crate::cloud::PointCloud;
use crate::dictionary::Dictionary;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{DQuat, DVec3, Obb, Pose};
use crate::grasp::Preshape;
use crate::kinematics::{Chain, IkOptions, Sdh, FLANGE_TO_PALM};
use crate::progress::Progress;
use crate::render::LABEL_OBJECT0;
use crate::rng::Rng;
use crate::snapshot::{prepare, PrepareParams, Scene};
use crate::spatial::SpatialGrid;
use alloc::collections::BTreeMap;
use alloc::string::String;
use alloc::vec::Vec;
use anneal::{polish, run_chains, AnnealParams};
use core::sync::atomic::{AtomicUsize, Ordering};
use feasibility::{feasible, Refusal, Refusals, World};
use score::{score, Model, SceneView, ScoreParams, SurfaceField};
use serde::{Deserialize, Serialize};

/// Object points farther than this from the robot base are out of the arm's reach (iiwa 7
/// R800: 0.8 m to the wrist, plus the hand and the part) and ignored by the fit.
pub const WORKSPACE_RADIUS: f64 = 1.2;

/// Everything that controls a fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitParams {
    /// Kernel bandwidth of the scene surface field (m).
    pub sigma: f64,
    /// Chains and cooling.
    pub anneal: AnnealParams,
    /// Score terms.
    pub score: ScoreParams,
    /// Model points per evaluation in the chains.
    pub chain_points: usize,
    /// Model points per evaluation in the polish.
    pub polish_points: usize,
    /// Polish steps.
    pub polish_steps: usize,
    /// How many of the best chain results are polished (the best polished one wins).
    pub polish_top: usize,
    /// Clearance kept between hand boxes and the table (m).
    pub table_clearance: f64,
    /// Seed (overrides the annealing seed).
    pub seed: u64,
    /// The final point-to-plane ICP of [`align`].
    #[serde(default)]
    pub icp: icp::IcpParams,
}

impl Default for FitParams {
    fn default() -> Self {
        FitParams {
            sigma: crate::density::DEFAULT_SIGMA,
            anneal: AnnealParams::default(),
            score: ScoreParams::default(),
            chain_points: 120,
            polish_points: 1000,
            polish_steps: 150,
            polish_top: 3,
            table_clearance: 0.0,
            seed: 0,
            icp: icp::IcpParams::default(),
        }
    }
}

/// A planned grasp (the JSON `best` of `protograsp fit --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspPlan {
    /// Prototype id.
    pub prototype: usize,
    /// Preshape.
    pub preshape: Preshape,
    /// Fit score.
    pub score: f64,
    /// Pose of `sdh_palm_link` in the robot base frame.
    pub wrist_pose: Pose,
    /// Arm joints (URDF order, radians).
    pub joints: Vec<f64>,
    /// Mount `iiwa_link_ee` to `sdh_palm_link`.
    pub flange_to_palm: Pose,
    /// SDH joint name to angle at the preshape (before closing), opened [`GraspPlan::opening`].
    pub hand_joints: BTreeMap<String, f64>,
    /// How far the fingers open at the preshape, radians: the prototype's opening in the
    /// fit's plans; in the executed plan the preview's, which may be wider, never narrower.
    #[serde(default = "crate::grasp::default_opening")]
    pub opening: f64,
    /// Pose of the prototype's part frame in the base frame.
    pub part_pose: Pose,
}

/// The result for one prototype.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrototypeFit {
    /// Prototype id.
    pub prototype: usize,
    /// Preshape.
    pub preshape: Preshape,
    /// Best feasible score (None when no feasible pose was found).
    pub score: Option<f64>,
    /// Best pose of the part frame (base frame), when feasible.
    pub part_pose: Option<Pose>,
    /// Wrist pose at it.
    pub wrist_pose: Option<Pose>,
    /// Arm joints at it.
    pub joints: Option<Vec<f64>>,
    /// Proposals refused by `R`, by reason.
    pub refusals: Refusals,
    /// Objective evaluations spent.
    pub evaluations: u64,
    /// Terms of the score at the best pose (fine model).
    pub terms: Option<score::ScoreTerms>,
    /// Every distinct feasible pose found (one per polished chain), best first; the first is
    /// the one above.
    #[serde(default)]
    pub candidates: Vec<Candidate>,
    /// Preshape opening of the prototype, radians ([`crate::dictionary::Prototype::opening`]).
    #[serde(default = "crate::grasp::default_opening")]
    pub opening: f64,
}

/// One feasible pose of a prototype.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Pose of the part frame, base frame.
    pub part: Pose,
    /// Wrist (`sdh_palm_link`) pose, base frame.
    pub wrist: Pose,
    /// Fit score.
    pub score: f64,
    /// Arm joints.
    pub joints: Vec<f64>,
}

/// Summary of the scene a fit ran on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneSummary {
    /// Points above the table.
    pub object_points: usize,
    /// All points.
    pub points: usize,
    /// Table plane normal (base frame).
    pub table_normal: [f64; 3],
    /// Table plane offset.
    pub table_offset: f64,
    /// Camera centre (base frame), when known.
    pub camera: Option<[f64; 3]>,
}

/// The result of fitting a dictionary (`protograsp fit --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The best feasible grasp, or None.
    pub best: Option<GraspPlan>,
    /// Why `best` is None.
    pub reason: Option<String>,
    /// Every prototype's result, in dictionary order.
    pub prototypes: Vec<PrototypeFit>,
    /// The scene.
    pub scene: SceneSummary,
}

impl FitReport {
    /// Every candidate of every prototype as a plan, best score first (ties: lower
    /// prototype id first); the first is `best`.
    pub fn plans(&self) -> Result<Vec<GraspPlan>> {
        Ok(ranked_plans(&self.prototypes, &Sdh::new()?))
    }
}

/// The candidates of `prototypes` as plans, best score first (ties: lower prototype id; a
/// prototype's own candidates keep their order).
fn ranked_plans(prototypes: &[PrototypeFit], sdh: &Sdh) -> Vec<GraspPlan> {
    let mut out: Vec<GraspPlan> = prototypes
        .iter()
        .flat_map(|p| {
            let hj = hand_joints(sdh, p.preshape, p.opening);
            p.candidates.iter().map(move |c| GraspPlan {
                prototype: p.prototype,
                preshape: p.preshape,
                score: c.score,
                wrist_pose: c.wrist,
                joints: c.joints.clone(),
                flange_to_palm: FLANGE_TO_PALM,
                hand_joints: hj.clone(),
                opening: p.opening,
                part_pose: c.part,
            })
        })
        .collect();
    out.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then(a.prototype.cmp(&b.prototype))
    });
    out
}

/// Global proposal: a random model point and normal onto a random scene point and normal, with
/// a random turn about the normal.
fn global_proposal(model: &Model, pts: &[DVec3], nrm: &[DVec3], rng: &mut Rng) -> Option<Pose> {
    if pts.is_empty() || model.points.is_empty() {
        return None;
    }
    let i = rng.below(model.points.len());
    let j = rng.below(pts.len());
    let (mp, mn) = (model.points[i].as_dvec3(), model.normals[i].as_dvec3());
    let (sp, sn) = (pts[j], nrm.get(j).copied().unwrap_or(DVec3::ZERO));
    let spin = DQuat::from_axis_angle(
        if sn == DVec3::ZERO { DVec3::Z } else { sn },
        rng.uniform() * core::f64::consts::TAU,
    );
    let r = if mn == DVec3::ZERO || sn == DVec3::ZERO {
        rng.uniform_rotation()
    } else {
        spin * DQuat::from_rotation_arc(mn.normalize(), sn.normalize())
    };
    Some(Pose { r, t: sp - r * mp })
}

/// The hand joints of a preshape opened `opening` radians as a name -> angle map.
pub fn hand_joints(sdh: &Sdh, p: Preshape, opening: f64) -> BTreeMap<String, f64> {
    sdh.opened_joints(p, opening)
        .into_iter()
        .map(|(n, a)| (String::from(n), a))
        .collect()
}

/// What a fit evaluates of one view of a snapshot, whatever the dictionary and seed: the
/// object points in the arm's reach with their normals (the global proposals), the surface
/// field `psi` at `sigma` (the polish) and at twice `sigma` (the chains), and the grid of
/// `R`'s obstacle points. Built once ([`SceneFields::new`]), it serves every fit of that view
/// at that `sigma` ([`fit_with`]): the planner's fallback fits reuse the standard fit's, which
/// on a real Kinect cloud saves most of a fit's set-up (BENCHMARKS.md, session 21).
///
/// ```no_run
/// use protograsp::fit::{fit, fit_with, FitParams, SceneFields, SnapshotView};
/// use protograsp::progress::Silent;
/// # fn main() -> protograsp::Result<()> {
/// # let (scene, dict, wide, arm): (protograsp::snapshot::Scene, protograsp::dictionary::Dictionary, protograsp::dictionary::Dictionary, protograsp::kinematics::Chain) = todo!();
/// let view = SnapshotView::new(&scene);
/// let params = FitParams::default();
/// let fields = SceneFields::new(&view, params.sigma)?;
/// // Two dictionaries fitted to one snapshot on fields built once: each is `fit`'s report.
/// for d in [&dict, &wide] {
///     let shared = fit_with(d, &view, &fields, &arm, &params, &Silent)?;
///     assert_eq!(shared, fit(d, &view, &arm, &params, &Silent)?);
/// }
/// # Ok(()) }
/// ```
#[derive(Debug, Clone)]
pub struct SceneFields {
    sigma: f64,
    /// The view's object points (all, in reach or not): a view with another count is not the
    /// one the fields were built of.
    in_view: usize,
    /// Why the fit finds nothing, when no object point is in reach.
    reach: core::result::Result<Reach, String>,
}

/// The parts of [`SceneFields`] that exist when an object point is in reach.
#[derive(Debug, Clone)]
struct Reach {
    points: Vec<DVec3>,
    normals: Vec<DVec3>,
    surface: SurfaceField,
    broad: SurfaceField,
    obstacles: SpatialGrid,
}

impl SceneFields {
    /// The fields of `scene` at bandwidth `sigma` (metres).
    pub fn new(scene: &dyn SceneView, sigma: f64) -> Result<SceneFields> {
        crate::error::positive("sigma", sigma)?;
        let in_view = scene.object_points().len();
        if in_view == 0 {
            return Ok(SceneFields {
                sigma,
                in_view,
                reach: Err(String::from("no object above the table in the snapshot")),
            });
        }
        // Only what the hand can reach matters: object points within WORKSPACE_RADIUS of the base.
        let reachable: Vec<usize> = (0..scene.object_points().len())
            .filter(|&i| scene.object_points()[i].length() <= WORKSPACE_RADIUS)
            .collect();
        if reachable.is_empty() {
            return Ok(SceneFields {
                sigma,
                in_view,
                reach: Err(alloc::format!(
                    "no object within {WORKSPACE_RADIUS} m of the robot base (the arm's reach with the hand)"
                )),
            });
        }
        let points: Vec<DVec3> = reachable
            .iter()
            .map(|&i| scene.object_points()[i])
            .collect();
        let normals: Vec<DVec3> = reachable
            .iter()
            .map(|&i| scene.object_normals()[i])
            .collect();
        // The chains search a smoother landscape (twice the bandwidth); the polish uses sigma.
        // Each field is built on one thread: the two side by side.
        let (surface, (broad, obstacles)) = crate::join(
            || SurfaceField::build(&points, sigma),
            || {
                (
                    SurfaceField::build(&points, sigma * 2.0),
                    SpatialGrid::build(scene.obstacle_points(), 0.02)
                        .map(SpatialGrid::with_block_counts),
                )
            },
        );
        let (surface, broad, obstacles) = (surface?, broad?, obstacles?);
        Ok(SceneFields {
            sigma,
            in_view,
            reach: Ok(Reach {
                points,
                normals,
                surface,
                broad,
                obstacles,
            }),
        })
    }
}

/// Fit every prototype of `dict` to `scene` with the arm `arm`: [`fit_with`] on the
/// [`SceneFields`] of `scene` at `params.sigma`.
pub fn fit(
    dict: &Dictionary,
    scene: &dyn SceneView,
    arm: &Chain,
    params: &FitParams,
    progress: &dyn Progress,
) -> Result<FitReport> {
    check_params(dict, params)?;
    let fields = SceneFields::new(scene, params.sigma)?;
    fit_with(dict, scene, &fields, arm, params, progress)
}

/// The checks of a fit's inputs.
pub(crate) fn check_params(dict: &Dictionary, params: &FitParams) -> Result<()> {
    dict.validate()?;
    crate::error::positive("sigma", params.sigma)?;
    params.anneal.validate()?;
    if params.chain_points == 0 || params.polish_points == 0 {
        return Err(Error::param("chain_points and polish_points must be > 0"));
    }
    Ok(())
}

/// [`fit`] with the fields of `scene` already built ([`SceneFields::new`] of the same `scene`
/// at `params.sigma`): the same report. Fields of another bandwidth, or of a view with another
/// number of object points, are refused ([`ErrorKind::Mismatch`]).
pub fn fit_with(
    dict: &Dictionary,
    scene: &dyn SceneView,
    fields: &SceneFields,
    arm: &Chain,
    params: &FitParams,
    progress: &dyn Progress,
) -> Result<FitReport> {
    check_params(dict, params)?;
    if fields.sigma.to_bits() != params.sigma.to_bits() {
        return Err(Error::new(
            ErrorKind::Mismatch,
            alloc::format!(
                "the scene's fields were built at sigma {} m, the fit asks for {} m",
                fields.sigma,
                params.sigma
            ),
        ));
    }
    if fields.in_view != scene.object_points().len() {
        return Err(Error::new(
            ErrorKind::Mismatch,
            alloc::format!(
                "the scene's fields were built of a view of {} object points, this one has {}",
                fields.in_view,
                scene.object_points().len()
            ),
        ));
    }
    let ap = params.anneal;
    let (tn, td) = scene.table();
    let summary = SceneSummary {
        object_points: scene.object_points().len(),
        points: scene.all_points().len(),
        table_normal: tn.to_array(),
        table_offset: td,
        camera: scene.camera_position().map(|c| c.to_array()),
    };
    let reach = match &fields.reach {
        Ok(r) => r,
        Err(why) => {
            return Ok(FitReport {
                best: None,
                reason: Some(why.clone()),
                prototypes: Vec::new(),
                scene: summary,
            })
        }
    };
    let (obj, obj_n) = (&reach.points, &reach.normals);
    let (surface, broad, obstacles) = (&reach.surface, &reach.broad, &reach.obstacles);
    let world = World {
        obstacles,
        table: scene.table(),
        arm,
        ik: IkOptions {
            seed: params.seed,
            ..IkOptions::default()
        },
        table_clearance: params.table_clearance,
    };
    let sdh = Sdh::new()?;
    progress.begin("fitting prototypes", dict.prototypes.len() as u64);
    let one = |k: usize| -> Result<PrototypeFit> {
        if progress.cancelled() {
            return Err(Error::cancelled());
        }
        let proto = &dict.prototypes[k];
        let coarse = Model::new(&proto.points, &proto.normals, params.chain_points);
        let fine = Model::new(&proto.points, &proto.normals, params.polish_points);
        let pivot = coarse.centroid();
        let evals = AtomicUsize::new(0);
        let refused = [
            AtomicUsize::new(0),
            AtomicUsize::new(0),
            AtomicUsize::new(0),
            AtomicUsize::new(0),
        ];
        let boxes: &[Obb] = &proto.finger_boxes;
        let gap = (proto.grip == crate::grasp::Grip::Tips).then_some(feasibility::PINCH_TABLE_GAP);
        let check = |t: &Pose| match feasible(&world, boxes, &proto.grasp.wrist_in_part, t, gap) {
            Ok(_) => true,
            Err(r) => {
                refused[r as usize].fetch_add(1, Ordering::Relaxed);
                false
            }
        };
        let f_coarse = |t: &Pose| {
            evals.fetch_add(1, Ordering::Relaxed);
            score(&coarse, t, broad, scene, &params.score)
        };
        let f_fine = |t: &Pose| {
            evals.fetch_add(1, Ordering::Relaxed);
            score(&fine, t, surface, scene, &params.score)
        };
        let g = |r: &mut Rng| global_proposal(&coarse, obj, obj_n, r);
        let mut p = ap;
        // Keyed by the prototype's id, so fitting any subset (one Web Worker per few prototypes)
        // reproduces the whole-dictionary result for those prototypes.
        p.seed = Rng::stream(params.seed, &[proto.id as u64]).next_u64();
        let chains = run_chains(&f_coarse, &check, &g, pivot, &p)?;
        let mut ranked: Vec<&anneal::ChainResult> =
            chains.iter().filter(|c| c.value.is_finite()).collect();
        ranked.sort_by(|a, b| b.value.total_cmp(&a.value));
        let mut out = PrototypeFit {
            prototype: proto.id,
            preshape: proto.preshape,
            score: None,
            part_pose: None,
            wrist_pose: None,
            joints: None,
            refusals: Refusals::default(),
            evaluations: 0,
            terms: None,
            candidates: Vec::new(),
            opening: proto.opening,
        };
        // Each polish draws from its own stream (anneal::polish), so polishing them in
        // parallel gives the same poses in the same order.
        let top = &ranked[..ranked.len().min(params.polish_top.max(1))];
        let polish_one = |c: &&anneal::ChainResult| {
            polish(&f_fine, &check, c.pose, pivot, &p, params.polish_steps)
        };
        #[cfg(feature = "std")]
        let polished: Vec<(Pose, f64)> = {
            use rayon::prelude::*;
            top.par_iter().map(polish_one).collect()
        };
        #[cfg(not(feature = "std"))]
        let polished: Vec<(Pose, f64)> = top.iter().map(polish_one).collect();
        // Every feasible polished pose is a candidate (best first, near-duplicates dropped);
        // the best is the prototype's result.
        let mut cands: Vec<Candidate> = Vec::new();
        let mut order: Vec<&(Pose, f64)> = polished.iter().collect();
        order.sort_by(|a, b| b.1.total_cmp(&a.1));
        for (pose, val) in order {
            let wrist = pose.mul_pose(&proto.grasp.wrist_in_part);
            if cands
                .iter()
                .any(|c| (c.wrist.t - wrist.t).length() < 0.01 && c.wrist.angle_to(&wrist) < 0.17)
            {
                continue;
            }
            if let Ok(q) = feasible(&world, boxes, &proto.grasp.wrist_in_part, pose, gap) {
                cands.push(Candidate {
                    part: *pose,
                    wrist,
                    score: *val,
                    joints: q,
                });
            }
        }
        if let Some(c) = cands.first() {
            out.score = Some(c.score);
            out.part_pose = Some(c.part);
            out.wrist_pose = Some(c.wrist);
            out.joints = Some(c.joints.clone());
            out.terms = Some(score::score_terms(
                &fine,
                &c.part,
                surface,
                scene,
                &params.score,
            ));
        }
        out.candidates = cands;
        out.refusals = Refusals {
            table: refused[Refusal::Table as usize].load(Ordering::Relaxed) as u64,
            collision: refused[Refusal::Collision as usize].load(Ordering::Relaxed) as u64,
            unreachable: refused[Refusal::Unreachable as usize].load(Ordering::Relaxed) as u64,
            arm: refused[Refusal::Arm as usize].load(Ordering::Relaxed) as u64,
        };
        out.evaluations = evals.load(Ordering::Relaxed) as u64;
        progress.advance(1);
        Ok(out)
    };
    // Prototypes one after another; each runs its chains in parallel (the chains are the
    // expensive, evenly sized unit of work).
    let prototypes: Vec<PrototypeFit> =
        (0..dict.prototypes.len()).map(one).collect::<Result<_>>()?;
    let (best, reason) = match ranked_plans(&prototypes, &sdh).into_iter().next() {
        Some(b) => (Some(b), None),
        None => {
            let r = prototypes
                .iter()
                .fold(Refusals::default(), |a, p| a.merged(p.refusals));
            (
                None,
                Some(alloc::format!(
                    "no feasible grasp: every pose found was refused ({} by the table: below it, or a pinch too far above it; {} in collision with the scene, {} out of the arm's reach)",
                    r.table, r.collision, r.unreachable
                )),
            )
        }
    };
    Ok(FitReport {
        best,
        reason,
        prototypes,
        scene: summary,
    })
}

/// A [`Scene`] as the fit sees it: the points of the segmented objects for the surface
/// field, collisions and global proposals; the whole scene for [`align`]. The obstacles of
/// `R` are the object points and each object's back completed by mirror symmetry
/// ([`crate::snapshot::complete`]): the fingers must not be planned through the unseen half.
/// The prior plane, not the one checked against free space, which is shallower: here the
/// completion keeps the fingers away, and a back guessed too thin lets them hit the true
/// one.
pub struct SnapshotView<'a> {
    scene: &'a Scene,
    objects: Vec<DVec3>,
    normals: Vec<DVec3>,
    obstacles: Vec<DVec3>,
    camera_inverse: Pose,
}

impl<'a> SnapshotView<'a> {
    /// The view of a prepared scene.
    pub fn new(scene: &'a Scene) -> Self {
        Self::build(scene, None)
    }

    /// The view of a prepared scene for grasping its segmented object `k` only: the surface
    /// field and the global proposals are that object's points, so every chain searches it;
    /// every object (and its completed back) stays an obstacle of `R`. An index out of range
    /// gives a view without object points (the fit then reports that nothing is there).
    pub fn of_object(scene: &'a Scene, k: usize) -> Self {
        Self::build(scene, Some(k))
    }

    fn build(scene: &'a Scene, only: Option<usize>) -> Self {
        let idx: Vec<usize> = match only {
            None => (0..scene.points.len())
                .filter(|&i| scene.labels.get(i).is_some_and(|&l| l >= LABEL_OBJECT0))
                .collect(),
            Some(k) => scene
                .objects
                .get(k)
                .map_or_else(Vec::new, |o| o.indices.clone()),
        };
        let all: Vec<DVec3> = (0..scene.points.len())
            .filter(|&i| scene.labels.get(i).is_some_and(|&l| l >= LABEL_OBJECT0))
            .map(|i| scene.points[i])
            .collect();
        let objects: Vec<DVec3> = idx.iter().map(|&i| scene.points[i]).collect();
        let mut obstacles = all;
        for o in &scene.objects {
            let p: Vec<DVec3> = o.indices.iter().map(|&i| scene.points[i]).collect();
            let n: Vec<DVec3> = o.indices.iter().map(|&i| scene.normals[i]).collect();
            let (m, _) = crate::snapshot::complete::mirror_completion(
                &p,
                &n,
                scene.camera_position(),
                scene.table.n,
            );
            obstacles.extend(m);
        }
        SnapshotView {
            scene,
            objects,
            normals: idx.iter().map(|&i| scene.normals[i]).collect(),
            obstacles,
            camera_inverse: scene.camera_pose.inverse(),
        }
    }
}

impl SceneView for SnapshotView<'_> {
    fn object_points(&self) -> &[DVec3] {
        &self.objects
    }
    fn object_normals(&self) -> &[DVec3] {
        &self.normals
    }
    fn all_points(&self) -> &[DVec3] {
        &self.scene.points
    }
    fn obstacle_points(&self) -> &[DVec3] {
        &self.obstacles
    }
    fn table(&self) -> (DVec3, f64) {
        (self.scene.table.n, self.scene.table.d)
    }
    fn camera_position(&self) -> Option<DVec3> {
        Some(self.scene.camera_position())
    }
    fn visibility(&self, x: DVec3, tolerance: f64) -> score::Visibility {
        match &self.scene.depth {
            None => score::Visibility::Unknown,
            Some(d) => d.visibility(self.camera_inverse.transform_point(x), tolerance),
        }
    }
    fn depth_map(&self) -> Option<(&crate::snapshot::DepthMap, Pose)> {
        self.scene.depth.as_ref().map(|d| (d, self.camera_inverse))
    }
}

/// Prepare a snapshot by the rules `fit` and `align` share: `camera_pose` is the
/// camera-to-base transform when known; otherwise a non-identity PCD `VIEWPOINT` means the
/// points are in the base frame and the viewpoint is the camera pose there (when the table is
/// not below that camera, the viewpoint is a sensor convention and the next rule applies);
/// with neither (an identity `VIEWPOINT` is none: it means the camera frame),
/// [`crate::snapshot::prepare`] finds the table as the dominant plane facing the camera and
/// places the base frame by its default rule, whatever the camera's orientation.
pub fn prepare_snapshot(
    cloud: &PointCloud,
    camera_pose: Option<Pose>,
    params: &PrepareParams,
) -> Result<Scene> {
    match (camera_pose, cloud.viewpoint) {
        (Some(c), _) => prepare(cloud, Some(c), params),
        (None, Some(v)) if v != Pose::IDENTITY => match prepare(cloud, Some(v), params) {
            Ok(s) => Ok(s),
            // The viewpoint did not describe a base frame with the table below (PCL writes
            // sensor conventions there too): place the robot by the default rule instead.
            Err(e) if e.kind() == ErrorKind::NoConvergence => prepare(cloud, None, params),
            Err(e) => Err(e),
        },
        (None, _) => prepare(cloud, None, params),
    }
}

/// The transform from a prepared scene's base frame to the coordinates of the cloud it was
/// prepared from (the camera frame, or the cloud's own frame when its viewpoint was used).
pub fn base_to_cloud(cloud: &PointCloud, scene: &Scene) -> Pose {
    let vp = match cloud.viewpoint {
        Some(v) if !scene.viewpoint_ignored => v,
        _ => Pose::IDENTITY,
    };
    vp.mul_pose(&scene.camera_pose.inverse())
}

/// Prepare a snapshot and fit the dictionary with the default arm (KUKA LBR iiwa 7 R800);
/// the snapshot is prepared by [`prepare_snapshot`].
pub fn fit_snapshot(
    dict: &Dictionary,
    cloud: &PointCloud,
    camera_pose: Option<Pose>,
    params: &FitParams,
    progress: &dyn Progress,
) -> Result<(FitReport, Scene)> {
    let scene = prepare_snapshot(cloud, camera_pose, &PrepareParams::default())?;
    let arm = Chain::iiwa7()?;
    let report = fit(dict, &SnapshotView::new(&scene), &arm, params, progress)?;
    Ok((report, scene))
}

/// Prepare a snapshot by [`prepare_snapshot`] and [`align`] a model (points, normals) in it.
/// The returned pose maps model coordinates to the cloud's own coordinates (see
/// [`base_to_cloud`]), so it does not depend on whether or how the camera pose was known.
pub fn align_snapshot(
    model_points: &[DVec3],
    model_normals: &[DVec3],
    cloud: &PointCloud,
    camera_pose: Option<Pose>,
    params: &FitParams,
) -> Result<(Alignment, Scene)> {
    let scene = prepare_snapshot(cloud, camera_pose, &PrepareParams::default())?;
    let a = align(
        model_points,
        model_normals,
        &SnapshotView::new(&scene),
        params,
    )?;
    let pose = base_to_cloud(cloud, &scene).mul_pose(&a.pose);
    Ok((Alignment { pose, ..a }, scene))
}

/// Result of [`align`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Alignment {
    /// Model coordinates to snapshot coordinates.
    pub pose: Pose,
    /// Score of the pose.
    pub score: f64,
}

/// Pose estimation of a known model (points and normals) in a snapshot, table included (like
/// Nuklei's `pe`): no hand, no feasibility.
pub fn align(
    model_points: &[DVec3],
    model_normals: &[DVec3],
    scene: &dyn SceneView,
    params: &FitParams,
) -> Result<Alignment> {
    if model_points.is_empty() {
        return Err(Error::new(ErrorKind::Empty, "model has no point"));
    }
    let mut ap = params.anneal;
    ap.seed = params.seed;
    ap.validate()?;
    // The scene near the segmented objects (table included), so the field stays small.
    let region = if scene.object_points().is_empty() {
        crate::geometry::Aabb::from_points(scene.all_points().iter())
    } else {
        crate::geometry::Aabb::from_points(scene.object_points().iter()).expanded(0.1)
    };
    let near: Vec<DVec3> = scene
        .all_points()
        .iter()
        .copied()
        .filter(|p| region.contains(*p))
        .collect();
    let surface = SurfaceField::build(&near, params.sigma)?;
    let coarse = Model::new(model_points, model_normals, params.chain_points);
    let fine = Model::new(model_points, model_normals, params.polish_points);
    let pivot = coarse.centroid();
    let any = |_: &Pose| true;
    let fc = |t: &Pose| score(&coarse, t, &surface, scene, &params.score);
    let ff = |t: &Pose| score(&fine, t, &surface, scene, &params.score);
    let g =
        |r: &mut Rng| global_proposal(&coarse, scene.object_points(), scene.object_normals(), r);
    let chains = run_chains(&fc, &any, &g, pivot, &ap)?;
    let b = chains
        .iter()
        .max_by(|a, b| a.value.total_cmp(&b.value))
        .ok_or_else(|| Error::new(ErrorKind::Empty, "no chain"))?;
    let (pose, _) = polish(&ff, &any, b.pose, pivot, &ap, params.polish_steps);
    // Final polish on a field of half the bandwidth: sharper peak, finer pose.
    let sharp = SurfaceField::build(&near, params.sigma * 0.5)?;
    let fs = |t: &Pose| score(&fine, t, &sharp, scene, &params.score);
    let (pose, _) = polish(&fs, &any, pose, pivot, &ap, params.polish_steps);
    // Point-to-plane ICP on the full-resolution measurements, below the field's bandwidth,
    // from the polished pose and from every chain's best: near-symmetric models leave modes
    // the field cannot tell apart and the measurements can.
    let starts: Vec<Pose> = core::iter::once(pose)
        .chain(chains.iter().map(|c| c.pose))
        .collect();
    let pose = match scene.camera_position() {
        _ if params.icp.iterations == 0 => pose,
        None => pose,
        Some(c) => {
            let grid;
            let target = match scene.depth_map() {
                Some((d, b2c)) => icp::Target::Depth(d, b2c),
                None => {
                    grid = SpatialGrid::build(&near, params.icp.max_distance_start)?;
                    icp::Target::Points(&grid, &near)
                }
            };
            let one =
                |s: &Pose| icp::refine(model_points, model_normals, *s, &target, c, &params.icp);
            #[cfg(feature = "std")]
            let refined: Vec<icp::IcpResult> = {
                use rayon::prelude::*;
                starts.par_iter().map(one).collect()
            };
            #[cfg(not(feature = "std"))]
            let refined: Vec<icp::IcpResult> = starts.iter().map(one).collect();
            // In start order, first best wins: the same on every thread count.
            refined
                .into_iter()
                .fold(None::<icp::IcpResult>, |best, r| match best {
                    Some(b) if b.fitness >= r.fitness => Some(b),
                    _ => Some(r),
                })
                .map_or(pose, |r| r.pose)
        }
    };
    Ok(Alignment {
        pose,
        score: ff(&pose),
    })
}

/// ADD-S: the mean distance from each model point under `est` to the nearest model point under
/// `truth` (symmetry-aware pose error).
pub fn add_s(model: &[DVec3], est: &Pose, truth: &Pose) -> f64 {
    if model.is_empty() {
        return 0.0;
    }
    let moved: Vec<DVec3> = model.iter().map(|p| truth.transform_point(*p)).collect();
    let sum: f64 = model
        .iter()
        .map(|p| {
            let x = est.transform_point(*p);
            moved
                .iter()
                .map(|q| (x - *q).length_squared())
                .fold(f64::INFINITY, f64::min)
        })
        .map(libm::sqrt)
        .sum();
    sum / model.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::TriMesh;
    use crate::snapshot::Visibility;

    struct Cloudy {
        pts: Vec<DVec3>,
        nrm: Vec<DVec3>,
    }
    impl SceneView for Cloudy {
        fn object_points(&self) -> &[DVec3] {
            &self.pts
        }
        fn object_normals(&self) -> &[DVec3] {
            &self.nrm
        }
        fn all_points(&self) -> &[DVec3] {
            &self.pts
        }
        fn table(&self) -> (DVec3, f64) {
            (DVec3::Z, -1.0)
        }
        fn camera_position(&self) -> Option<DVec3> {
            None
        }
        fn visibility(&self, _: DVec3, _: f64) -> Visibility {
            Visibility::Unknown
        }
    }

    fn slab() -> TriMesh {
        // An L-shaped, asymmetric solid: two boxes (so the pose is unique).
        let mut m = TriMesh::cuboid(DVec3::new(0.05, 0.03, 0.02));
        let mut arm = TriMesh::cuboid(DVec3::new(0.01, 0.03, 0.02));
        arm.transform(&Pose::from_translation(DVec3::new(0.04, 0.05, 0.0)));
        let o = m.vertices.len() as u32;
        m.vertices.extend(arm.vertices);
        m.faces
            .extend(arm.faces.iter().map(|f| [f[0] + o, f[1] + o, f[2] + o]));
        m
    }

    #[test]
    fn align_recovers_a_known_pose() {
        let m = slab();
        let truth = Pose::new(
            DQuat::from_rotation_z(2.1) * DQuat::from_rotation_x(0.4),
            DVec3::new(0.3, -0.1, 0.2),
        );
        let s = m.sample_surface(6000, 1).unwrap();
        let scene = Cloudy {
            pts: s.points.iter().map(|p| truth.transform_point(*p)).collect(),
            nrm: s
                .normals
                .unwrap()
                .iter()
                .map(|n| truth.transform_vector(*n))
                .collect(),
        };
        let model = m.sample_surface(1500, 2).unwrap();
        let params = FitParams::default();
        let a = align(
            &model.points,
            model.normals.as_ref().unwrap(),
            &scene,
            &params,
        )
        .unwrap();
        let err = add_s(&model.points, &a.pose, &truth);
        assert!(err < 0.003, "ADD-S {err} m, score {}", a.score);
        assert_eq!(
            a,
            align(
                &model.points,
                model.normals.as_ref().unwrap(),
                &scene,
                &params
            )
            .unwrap()
        );
    }
}
