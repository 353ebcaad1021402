//! Planning a grasp as a library: which candidate to execute and the whole motion that
//! executes it, from one prepared snapshot, in one call ([`plan`]). The CLI's robot commands,
//! the browser and a robot-side host all call it and send only what it returns.
//!
//! * [`preview`]: each candidate of the fit previewed on the object as perceived from the
//!   snapshot (motion, approach sweep, closing and friction-cone statics at several finger
//!   openings).
//! * [`choose`]: the pick among the previews, the fallback fits when none holds, the plan the
//!   robot is told.
//! * [`attempt`]: the score that ranks the candidates of an attempt, when none holds at any
//!   friction.
//! * [`motion`]: pre-grasp, hover, transfer, approach, closing and lift as joint targets; the
//!   inverse kinematics along lines; the open hand's path checks; the robot's limits.
//!
//! Deterministic: the same scene, dictionary, start joints and seed give the same
//! [`GraspChoice`] on every target, with or without `std`, on any number of threads
//! (candidates are previewed in parallel and collected in order).
//!
//! # Example
//!
//! ```no_run
//! use protograsp::plan::{plan, PlanOptions, Robot};
//! use protograsp::progress::Silent;
//! # fn main() -> protograsp::Result<()> {
//! # let (cloud, camera, dict): (protograsp::PointCloud, Option<protograsp::Pose>, protograsp::dictionary::Dictionary) = todo!();
//! let scene = protograsp::fit::prepare_snapshot(&cloud, camera, &Default::default())?;
//! let robot = Robot::iiwa7_sdh()?;
//! let start = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0]; // the robot's joints now
//! let choice = plan(&scene, &dict, &robot, &start, &PlanOptions::default(), &Silent)?;
//! match choice.executable() {
//!     Ok((grasp, motion)) => { /* send motion.moves, close with motion.force, lift */ }
//!     Err(e) => println!("{e}"), // no grasp: the robot is not moved
//! }
//! println!("{}", serde_json::to_string(&choice).unwrap()); // what `grasp --json` prints
//! # Ok(()) }
//! ```

pub mod attempt;
pub mod choose;
pub mod motion;
pub mod preview;

pub use choose::{candidate_params, executed_plan, fallback_fit, path_check, Search};
pub use motion::{
    plan_motion, plan_motion_with, IkMemo, MotionOptions, MotionPlan, Move, SceneCheck,
};
pub use preview::{Preview, Previewer, Priors};

use crate::dictionary::Dictionary;
use crate::fit::GraspPlan;
use crate::kinematics::{Chain, Sdh};
use crate::limits::Limits;
use crate::progress::Progress;
use crate::snapshot::Scene;
use crate::wire::{GraspOutcome, DOF};
use crate::Result;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// The robot model the planner plans for: the arm's kinematic chain, the hand, and the limits
/// the robot checks every command against (one table, [`crate::limits`], for both sides).
#[derive(Debug, Clone)]
pub struct Robot {
    /// The arm (KUKA LBR iiwa 7 R800).
    pub arm: Chain,
    /// The hand (Schunk SDH).
    pub hand: Sdh,
    /// The limits every sent command must satisfy.
    pub limits: Limits,
}

impl Robot {
    /// The iiwa 7 with the SDH and the URDF limits ([`Limits::urdf`]).
    pub fn iiwa7_sdh() -> Result<Robot> {
        Ok(Robot {
            arm: Chain::iiwa7()?,
            hand: Sdh::new()?,
            limits: Limits::urdf(),
        })
    }
}

/// The arm's joints at the ready pose the evaluation starts from: the hand pointing down
/// with its palm 65 cm above the table at (0.4, 0), clear of every object (solved near
/// [`crate::kinematics::HOME`], whose fingers are 11 cm above the table at x = 0.6).
pub fn ready_joints(arm: &Chain) -> Result<[f64; DOF]> {
    use crate::geometry::{DMat3, DQuat, DVec3, Pose};
    let r = DQuat::from_mat3(&DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z));
    let wrist = Pose::new(r, DVec3::new(0.4, 0.0, 0.65));
    let flange = wrist.mul_pose(&crate::kinematics::FLANGE_TO_PALM.inverse());
    let q = arm
        .inverse(
            &flange,
            Some(&crate::kinematics::HOME),
            &crate::kinematics::IkOptions::default(),
        )?
        .q;
    let mut out = [0.0; DOF];
    out.copy_from_slice(&q);
    Ok(out)
}

/// The joints a plan starts from: `q` checked ([`DOF`] finite numbers), or without it the
/// simulator's start pose [`crate::kinematics::HOME`] (what a fresh simulator reports, so the
/// page and `protograsp plan` plan as `protograsp grasp` against it).
pub fn start_joints(q: Option<&[f64]>) -> Result<[f64; DOF]> {
    let Some(v) = q else {
        return Ok(crate::kinematics::HOME);
    };
    let a: [f64; DOF] = v.try_into().map_err(|_| {
        crate::Error::param(format!(
            "start joints: expected {DOF} numbers, got {}",
            v.len()
        ))
    })?;
    if a.iter().any(|x| !x.is_finite()) {
        return Err(crate::Error::param("start joints: not finite"));
    }
    Ok(a)
}

/// Which candidate to execute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Selection {
    /// The one the preview on the perceived object ranks first ([`preview`]).
    #[default]
    Preview,
    /// The fit's best score (the paper's rule, for comparison): no preview.
    BestScore,
}

/// Options of [`plan`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanOptions {
    /// Seed of the fit and of the inverse kinematics restarts (overrides `motion.seed`).
    pub seed: u64,
    /// How the motion is planned and executed (its `opening` is the preview's choice).
    pub motion: MotionOptions,
    /// What the planner assumes of the unseen object.
    pub priors: Priors,
    /// Which candidate to execute.
    pub select: Selection,
    /// How hard the fit searches for candidates.
    #[serde(default)]
    pub search: Search,
    /// The object to grasp when the snapshot shows several: a point on or near it, base frame
    /// (what a user points at; `evaluate` gives the target's centre). Only candidates on the
    /// segmented object nearest it are considered; the others stay obstacles. None: any.
    #[serde(default)]
    pub target: Option<[f64; 3]>,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            seed: 0,
            motion: MotionOptions::default(),
            priors: Priors::default(),
            select: Selection::Preview,
            search: Search::DEFAULT,
            target: None,
        }
    }
}

/// Whether the robot should move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Execute [`GraspChoice::grasp`] with [`GraspChoice::motion`]: it previews as holding
    /// (or was selected by [`Selection::BestScore`]).
    Grasp,
    /// No candidate previews as holding, but the best bet's motion, approach and arm are
    /// clear of everything the camera saw and at least two fingers close on the perceived
    /// object: it fails only in the statics on the perceived object, whose back and mass are guesses (on the dev scenes such grasps held more often
    /// than not, BENCHMARKS.md). Executed; [`GraspChoice::reasons`] say what the preview
    /// expects.
    Attempt,
    /// No candidate can work (no motion is clear of the snapshot, or nothing was planned):
    /// send nothing ([`GraspChoice::reasons`] say why).
    NoGrasp,
}

/// Which fit a candidate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitKind {
    /// The dictionary at its demonstrated finger opening.
    Standard,
    /// The refit with the fingers at [`choose::WIDE_OPENING`].
    Wide,
    /// The second search at the demonstrated opening, when no pick so far is firm: the same
    /// search with another seed ([`choose::RETRY_SEED`]).
    Retry,
}

/// One candidate the planner considered, and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// The fit it came from.
    pub fit: FitKind,
    /// The preview (its `reason` says why it was rejected, when it was).
    pub preview: Preview,
}

/// What [`plan`] decided: the chosen grasp with its full motion, every candidate considered
/// and why each was rejected; or a no-grasp verdict with the reasons.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspChoice {
    /// Execute or not.
    pub verdict: Verdict,
    /// Why there is no grasp, or why it is only an attempt (empty with [`Verdict::Grasp`]).
    pub reasons: Vec<String>,
    /// Index of the chosen candidate in `candidates`: the best bet, also under
    /// [`Verdict::NoGrasp`] when there were candidates.
    pub chosen: Option<usize>,
    /// What the preview expects of the chosen candidate.
    pub expected: Option<GraspOutcome>,
    /// The chosen grasp, its hand joints at the chosen finger opening (what the robot is told).
    pub grasp: Option<GraspPlan>,
    /// Its motion: every move, the closing's force and opening, the lift.
    pub motion: Option<MotionPlan>,
    /// Every candidate previewed, the standard fit's first.
    pub candidates: Vec<Candidate>,
    /// Plans the fit found (the preview sees at most [`preview::MAX_PREVIEWS`] of each fit).
    pub planned: usize,
}

impl GraspChoice {
    /// What the robot is to execute: the chosen grasp and its motion, only under
    /// [`Verdict::Grasp`] and [`Verdict::Attempt`]. Under [`Verdict::NoGrasp`] (the preview expects every candidate to
    /// fail, or nothing could be planned) the error says why and nothing is to be sent: a
    /// predicted failure is never executed (the best bet stays in [`GraspChoice::grasp`] for
    /// inspection).
    pub fn executable(&self) -> Result<(&GraspPlan, &MotionPlan)> {
        match (self.verdict, &self.grasp, &self.motion) {
            (Verdict::Grasp | Verdict::Attempt, Some(p), Some(m)) => Ok((p, m)),
            _ => Err(crate::Error::new(
                crate::ErrorKind::NoConvergence,
                format!(
                    "no grasp: {}",
                    if self.reasons.is_empty() {
                        "no motion was planned".to_string()
                    } else {
                        self.reasons.join("; ")
                    }
                ),
            )),
        }
    }
}

/// Plan a grasp on the prepared snapshot `scene` with dictionary `dict` for `robot`, whose
/// joints are now `start` ([module docs](self)): fit the dictionary ([`candidate_params`]),
/// preview the candidates and choose one; while the pick is not firm, refit with the other
/// fits ([`choose::fallback_fit`]: wider, then once more with another seed, when none holds;
/// the other seed first when the pick is loose), and pick among every fit's candidates; return
/// it with its motion ([`plan_motion`];
/// every command within `robot.limits`). With [`Selection::BestScore`] the fit's best-scoring
/// plan is executed without a preview.
///
/// This is [`plan_start`], then [`Pending::resume`] with each [`fallback_plans`] it asks for;
/// a front end that computes those fits elsewhere (the page's second worker) gets the same
/// [`GraspChoice`].
pub fn plan(
    scene: &Scene,
    dict: &Dictionary,
    robot: &Robot,
    start: &[f64; DOF],
    opts: &PlanOptions,
    progress: &dyn Progress,
) -> Result<GraspChoice> {
    let mut step = plan_start(scene, dict, robot, start, opts, progress)?;
    loop {
        match step {
            Step::Done(choice) => return Ok(choice),
            Step::Needs(pending) => {
                let kind = pending.needs();
                let plans = pending.fallback_plans(scene, dict, robot, opts, progress)?;
                step = pending.resume(scene, robot, start, opts, kind, plans)?;
            }
        }
    }
}

/// Where a plan stands: decided, or waiting for the plans of a fallback fit.
// Both variants are large and a plan makes at most three: boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Step {
    /// The plan is decided.
    Done(GraspChoice),
    /// No candidate so far previews firm, and a fit is left to try: the plan needs the fit
    /// [`Pending::needs`].
    Needs(Pending),
}

/// A plan waiting for the plans of its next fallback fit ([`fallback_plans`]): the
/// candidates previewed so far and what they were previewed against.
#[derive(Debug, Clone)]
pub struct Pending {
    needs: FitKind,
    /// The standard fit's plans (the best bet without any pick).
    plans: Vec<GraspPlan>,
    previews: Vec<Preview>,
    /// The fit each of `previews` came from.
    fits: Vec<FitKind>,
    /// The fits previewed so far, in order (a fit may have planned nothing).
    tried: Vec<FitKind>,
    /// The closings each preview made, where this worker made it (empty otherwise): the
    /// friction fallback starts from them instead of closing the hand again.
    made: Vec<Vec<crate::physics::contact::Closing>>,
    check: SceneCheck,
    out: GraspChoice,
    /// What every fit and preview of this plan shares, built once by [`plan_start`].
    shared: Shared,
    /// How an attempt is ranked ([`choose::pick_attempt`]).
    attempt: attempt::AttemptScore,
}

/// What a plan builds of the snapshot once and every fit and preview of it shares: the fit's
/// scene fields ([`crate::fit::SceneFields`]) of the plan's view (its target object, or every
/// object), and the perceived objects the preview judges on ([`preview::perceive`]).
/// [`plan_start`] builds one and the rest of the plan reuses it ([`Pending::shared`]); a
/// front end that makes a plan's fallback fits or previews elsewhere (the page's second
/// worker) builds one there ([`Shared::new`]) for all of them. The same plans and previews as
/// building them anew each time: on a real Kinect cloud with three objects, building them was
/// about a sixth of a three-fit plan's time (BENCHMARKS.md, session 21).
#[derive(Debug, Clone)]
pub struct Shared {
    /// The target object of the fits (None: every object).
    target: Option<usize>,
    fields: alloc::sync::Arc<crate::fit::SceneFields>,
    perceived: preview::PerceivedObjects,
}

impl Shared {
    /// What a plan with `opts` builds of `scene`: the two built side by side with std (each
    /// is mostly one thread's work).
    pub fn new(scene: &Scene, opts: &PlanOptions) -> Result<Shared> {
        let target = target_object(scene, opts)?.flatten();
        let view = choose::fit_view(scene, target);
        let sigma = candidate_params(opts.seed, &opts.search).sigma;
        let (fields, perceived) = crate::join(
            || crate::fit::SceneFields::new(&view, sigma),
            || preview::perceive(scene, &opts.priors),
        );
        Ok(Shared {
            target,
            fields: alloc::sync::Arc::new(fields?),
            perceived,
        })
    }

    /// [`fallback_plans`] on these fields (built for the same `scene` and `opts`): the same
    /// plans.
    pub fn fallback_plans(
        &self,
        scene: &Scene,
        dict: &Dictionary,
        robot: &Robot,
        opts: &PlanOptions,
        kind: FitKind,
        progress: &dyn Progress,
    ) -> Result<Vec<GraspPlan>> {
        choose::fallback_fit_with(
            robot,
            dict,
            scene,
            Some(&self.fields),
            opts.seed,
            &opts.search,
            self.target,
            kind,
            progress,
        )
    }

    /// [`preview_plans`] on these perceived objects (built for the same `scene` and `opts`):
    /// the same previews.
    pub fn preview_plans(
        &self,
        scene: &Scene,
        robot: &Robot,
        start: &[f64; DOF],
        opts: &PlanOptions,
        kind: FitKind,
        plans: &[GraspPlan],
    ) -> Result<Previewed> {
        let check = path_check(scene)?;
        let pv = self.previewer(robot, scene, &check);
        Ok(Previewed::of(&pv, start, opts, kind, plans))
    }

    /// A previewer of these perceived objects on `scene`, checking paths against `check`.
    fn previewer<'a>(
        &self,
        robot: &'a Robot,
        scene: &'a Scene,
        check: &'a SceneCheck,
    ) -> Previewer<'a> {
        Previewer::with_perceived(robot, scene, check, self.perceived.clone())
    }
}

impl Pending {
    /// The fit whose plans [`Pending::resume`] needs.
    pub fn needs(&self) -> FitKind {
        self.needs
    }

    /// The plans of the fit this plan needs ([`Pending::needs`]): [`fallback_plans`] with the
    /// same `scene`, `dict`, `robot` and `opts` as [`plan_start`], on the scene fields the
    /// standard fit built (the same plans, without building them again).
    pub fn fallback_plans(
        &self,
        scene: &Scene,
        dict: &Dictionary,
        robot: &Robot,
        opts: &PlanOptions,
        progress: &dyn Progress,
    ) -> Result<Vec<GraspPlan>> {
        self.shared
            .fallback_plans(scene, dict, robot, opts, self.needs, progress)
    }

    /// What this plan built of the snapshot ([`Shared`]), for previews made beside it.
    pub fn shared(&self) -> &Shared {
        &self.shared
    }

    /// A previewer of the plan's perceived objects (built once, by [`plan_start`]).
    fn previewer<'a>(&'a self, robot: &'a Robot, scene: &'a Scene) -> Previewer<'a> {
        self.shared.previewer(robot, scene, &self.check)
    }

    /// Preview `plans`, the plans of fit `kind` ([`fallback_plans`] with the same `scene`,
    /// `robot` and `opts` as [`plan_start`]), and decide, or ask for the next fit. Refuses
    /// plans of another fit than [`Pending::needs`].
    pub fn resume(
        self,
        scene: &Scene,
        robot: &Robot,
        start: &[f64; DOF],
        opts: &PlanOptions,
        kind: FitKind,
        plans: Vec<GraspPlan>,
    ) -> Result<Step> {
        self.check_kind(kind)?;
        let (previews, made) =
            self.previewer(robot, scene)
                .choose_keeping(&plans, start, &motion_options(opts));
        self.resume_with(scene, robot, opts, kind, previews, made)
    }

    /// [`Pending::resume`] with the plans already previewed ([`preview_plans`], with the
    /// same arguments, on another worker).
    pub fn resume_previewed(
        self,
        scene: &Scene,
        robot: &Robot,
        opts: &PlanOptions,
        previewed: Previewed,
    ) -> Result<Step> {
        let kind = previewed.fit;
        self.check_kind(kind)?;
        let previews = previewed.into_previews()?;
        let made = alloc::vec![Vec::new(); previews.len()];
        self.resume_with(scene, robot, opts, kind, previews, made)
    }

    /// Decide with the previews of fit `kind` added (and the closings each made), or ask for
    /// the next fit.
    fn resume_with(
        mut self,
        scene: &Scene,
        robot: &Robot,
        opts: &PlanOptions,
        kind: FitKind,
        previews: Vec<Preview>,
        made: Vec<Vec<crate::physics::contact::Closing>>,
    ) -> Result<Step> {
        let m = self.previews.len();
        self.previews.extend(previews);
        self.made.resize(m, Vec::new());
        self.made.extend(made);
        self.fits.resize(self.previews.len(), kind);
        self.tried.push(kind);
        // The pick among every preview so far, from every fit tried.
        let pick = choose::pick(&self.previews);
        let firm = choose::firm(&self.previews, pick);
        // A pick short of firm is settled for only once every fit has been tried.
        let next = [FitKind::Wide, FitKind::Retry]
            .into_iter()
            .find(|k| !self.tried.contains(k));
        if let (false, Some(next)) = (firm, next) {
            self.needs = next;
            return Ok(Step::Needs(self));
        }
        if choose::holds(&self.previews, pick) {
            // No fit left: a loose pick goes by the best score, not the load factor.
            let pick = choose::settle(&self.previews, pick);
            return Ok(Step::Done(self.decide(robot, pick)?));
        }
        // Nothing holds at the prior friction: the pick falls back to the grasp that needs the
        // least friction of the surface, found now (it costs a statics run per friction step).
        let pv = self.shared.previewer(robot, scene, &self.check);
        pv.fill_friction_needed_with(&mut self.previews, &self.made, motion_options(opts).force);
        let pick = choose::pick_attempt(&self.previews, &self.attempt);
        Ok(Step::Done(self.decide(robot, pick)?))
    }

    fn check_kind(&self, kind: FitKind) -> Result<()> {
        if kind == self.needs {
            return Ok(());
        }
        Err(crate::Error::new(
            crate::ErrorKind::Mismatch,
            format!(
                "the plan waits for the {:?} fit's plans, got the {kind:?} fit's",
                self.needs
            ),
        ))
    }

    /// The choice with `pick` among the previews.
    fn decide(self, robot: &Robot, pick: Option<usize>) -> Result<GraspChoice> {
        let Pending {
            plans,
            previews,
            fits,
            mut out,
            ..
        } = self;
        let (grasp, _) = executed_plan(&robot.hand, &previews, pick, &plans)?;
        out.chosen = pick;
        out.grasp = Some(grasp);
        if let Some(p) = pick.and_then(|i| previews.get(i)) {
            out.expected = Some(p.outcome);
            out.motion = p.motion.clone();
            if p.outcome != GraspOutcome::Failure && p.motion.is_some() {
                out.verdict = Verdict::Grasp;
            } else {
                if p.closed && p.motion.is_some() {
                    out.verdict = Verdict::Attempt;
                }
                out.reasons = previews
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        format!(
                            "candidate {i} (prototype #{} {}, opened {:.0} deg): {}",
                            p.plan.prototype,
                            p.plan.preshape.name(),
                            p.opening.to_degrees(),
                            p.reason
                        )
                    })
                    .collect();
            }
        }
        out.candidates = previews
            .into_iter()
            .zip(fits)
            .map(|(preview, fit)| Candidate { fit, preview })
            .collect();
        Ok(out)
    }
}

/// The previews of a fallback fit's plans ([`preview_plans`]), as one worker hands them to
/// another ([`Pending::resume_previewed`]): serialisable, with what a preview keeps to itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Previewed {
    /// The fit the plans came from.
    pub fit: FitKind,
    previews: Vec<Preview>,
    /// [`Preview::closed`] of each (not part of a preview's JSON).
    closed: Vec<bool>,
    /// [`Preview::cues`] of each (not part of a preview's JSON either).
    cues: Vec<Option<preview::Cues>>,
}

impl Previewed {
    fn of(
        pv: &Previewer<'_>,
        start: &[f64; DOF],
        opts: &PlanOptions,
        fit: FitKind,
        plans: &[GraspPlan],
    ) -> Previewed {
        let (mut previews, _) = pv.choose(plans, start, &motion_options(opts));
        let closed = previews.iter().map(|p| p.closed).collect();
        let cues = previews.iter().map(|p| p.cues).collect();
        // The flags and cues travel in `closed` and `cues` only, so a decoded copy equals
        // the original.
        for p in &mut previews {
            p.closed = false;
            p.cues = None;
        }
        Previewed {
            fit,
            previews,
            closed,
            cues,
        }
    }

    /// The previews of the parts of one fit's plans ([`preview_share`]), in order, as one:
    /// what [`preview_plans`] of the whole gives.
    pub fn join(parts: Vec<Previewed>) -> Result<Previewed> {
        let mut it = parts.into_iter();
        let mut out = it
            .next()
            .ok_or_else(|| crate::Error::new(crate::ErrorKind::Empty, "no previews to join"))?;
        for p in it {
            if p.fit != out.fit {
                return Err(crate::Error::new(
                    crate::ErrorKind::Mismatch,
                    format!(
                        "previews of the {:?} and the {:?} fit joined",
                        out.fit, p.fit
                    ),
                ));
            }
            out.previews.extend(p.previews);
            out.closed.extend(p.closed);
            out.cues.extend(p.cues);
        }
        Ok(out)
    }

    /// The previews, every one with its `closed` flag back.
    fn into_previews(self) -> Result<Vec<Preview>> {
        if self.closed.len() != self.previews.len() || self.cues.len() != self.previews.len() {
            return Err(crate::Error::format(format!(
                "previews of the {:?} fit: {} previews but {} closing flags and {} cues",
                self.fit,
                self.previews.len(),
                self.closed.len(),
                self.cues.len()
            )));
        }
        let mut out = self.previews;
        for ((p, c), q) in out.iter_mut().zip(self.closed).zip(self.cues) {
            p.closed = c;
            p.cues = q;
        }
        Ok(out)
    }
}

/// The previews of `plans`, the plans of fallback fit `kind` ([`fallback_plans`]), as
/// [`Pending::resume`] would make them for [`plan`] with these arguments: a second worker
/// makes them while the first previews another fit.
pub fn preview_plans(
    scene: &Scene,
    robot: &Robot,
    start: &[f64; DOF],
    opts: &PlanOptions,
    kind: FitKind,
    plans: &[GraspPlan],
) -> Result<Previewed> {
    let check = path_check(scene)?;
    let pv = Previewer::new(robot, scene, &check, &opts.priors)?;
    Ok(Previewed::of(&pv, start, opts, kind, plans))
}

/// Share `index` of `of` of `n` plans (in order, sizes within one) among those a preview
/// looks at (the first [`preview::MAX_PREVIEWS`]): [`preview_plans`] of each share, joined
/// ([`Previewed::join`]), is [`preview_plans`] of them all, so two workers can preview one
/// fit's plans.
pub fn preview_share(n: usize, index: usize, of: usize) -> Result<core::ops::Range<usize>> {
    if of == 0 || index >= of {
        return Err(crate::Error::param(format!(
            "preview share {index} of {of}: expected an index below a positive count"
        )));
    }
    let n = n.min(preview::MAX_PREVIEWS);
    Ok(n * index / of..n * (index + 1) / of)
}

/// The motion options of a plan: `opts.motion` with the plan's seed.
fn motion_options(opts: &PlanOptions) -> MotionOptions {
    MotionOptions {
        seed: opts.seed,
        ..opts.motion
    }
}

/// The object `opts.target` names: None without a target, `Some(None)` when no segmented
/// object is near it.
fn target_object(scene: &Scene, opts: &PlanOptions) -> Result<Option<Option<usize>>> {
    match opts.target {
        Some(t) => {
            let x = crate::geometry::DVec3::from_array(t);
            if !x.is_finite() {
                return Err(crate::Error::param(format!(
                    "target must be a finite point, got {t:?}"
                )));
            }
            Ok(Some(scene.object_nearest(x)))
        }
        None => Ok(None),
    }
}

/// The plans of the fallback fit `kind` ([`FitKind::Wide`] or [`FitKind::Retry`]) for
/// [`plan`] with these arguments ([`choose::fallback_fit`] on the target object of
/// `opts`). They depend neither on the start joints nor on the standard fit, so they can be
/// computed beside [`plan_start`], on another thread or worker.
pub fn fallback_plans(
    scene: &Scene,
    dict: &Dictionary,
    robot: &Robot,
    opts: &PlanOptions,
    kind: FitKind,
    progress: &dyn Progress,
) -> Result<Vec<GraspPlan>> {
    let target = target_object(scene, opts)?.flatten();
    choose::fallback_fit(
        robot,
        dict,
        scene,
        opts.seed,
        &opts.search,
        target,
        kind,
        progress,
    )
}

/// The first step of [`plan`]: the standard fit and its previews. Done when the pick
/// previews firm (or nothing was planned, or with [`Selection::BestScore`]); else it needs
/// the retry's plans when the pick is loose, the wide fit's when nothing holds
/// ([`Pending::resume`]); a pick still short of firm then asks for the other fit.
pub fn plan_start(
    scene: &Scene,
    dict: &Dictionary,
    robot: &Robot,
    start: &[f64; DOF],
    opts: &PlanOptions,
    progress: &dyn Progress,
) -> Result<Step> {
    let motion_opts = motion_options(opts);
    let target = target_object(scene, opts)?;
    // With a target, every chain searches the target object (the others stay obstacles).
    let params = candidate_params(opts.seed, &opts.search);
    crate::fit::check_params(dict, &params)?;
    let shared = Shared::new(scene, opts)?;
    let view = choose::fit_view(scene, shared.target);
    let report = crate::fit::fit_with(dict, &view, &shared.fields, &robot.arm, &params, progress)?;
    let all = report.plans()?;
    let n_all = all.len();
    let plans: Vec<GraspPlan> = match target {
        Some(k) => all
            .into_iter()
            .filter(|p| k.is_some() && scene.object_nearest(p.part_pose.t) == k)
            .collect(),
        None => all,
    };
    let mut out = GraspChoice {
        verdict: Verdict::NoGrasp,
        reasons: Vec::new(),
        chosen: None,
        expected: None,
        grasp: None,
        motion: None,
        candidates: Vec::new(),
        planned: plans.len(),
    };
    if plans.is_empty() {
        let why = match target {
            Some(None) => "no object segmented near the target".to_string(),
            Some(Some(k)) if n_all > 0 => {
                format!("none of the {n_all} planned grasps is on the target (object {k})")
            }
            _ => report.reason.unwrap_or_else(|| "no feasible grasp".into()),
        };
        out.reasons.push(format!("no grasp planned: {why}"));
        return Ok(Step::Done(out));
    }
    let check = path_check(scene)?;
    if opts.select == Selection::BestScore {
        let best = plans[0].clone();
        let at_own = MotionOptions {
            opening: best.opening,
            ..motion_opts
        };
        match plan_motion(robot, &best, Some(&check), start, &at_own) {
            Ok(m) => {
                out.verdict = Verdict::Grasp;
                out.motion = Some(m);
            }
            Err(e) => out.reasons.push(e.to_string()),
        }
        out.grasp = Some(best);
        return Ok(Step::Done(out));
    }
    let pv = shared.previewer(robot, scene, &check);
    let (previews, made) = pv.choose_keeping(&plans, start, &motion_opts);
    let pick = choose::pick(&previews);
    // A loose pick is only a fallback: the retry (the standard search with another seed)
    // looks for a firm grasp first, then the wide fit. Nothing holding: the wide fit, then
    // the retry.
    let firm = choose::firm(&previews, pick);
    let held = choose::holds(&previews, pick);
    let fits = alloc::vec![FitKind::Standard; previews.len()];
    // The previewer borrows `check`, which the pending plan takes.
    drop(pv);
    let pending = Pending {
        needs: if held { FitKind::Retry } else { FitKind::Wide },
        plans,
        previews,
        fits,
        tried: alloc::vec![FitKind::Standard],
        made,
        check,
        out,
        shared,
        attempt: attempt::AttemptScore::of(dict),
    };
    if firm {
        return Ok(Step::Done(pending.decide(robot, pick)?));
    }
    Ok(Step::Needs(pending))
}
