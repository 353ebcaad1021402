//! Which candidate to execute: every candidate previewed ([`Previewer::choose`]), the pick
//! among them ([`pick`]; [`settle_loose`] once a loose one is settled for, [`pick_attempt`]
//! once nothing holds after every fit), the fallback fits
//! when none holds ([`fallback_fit`]), and the plan the robot is told ([`executed_plan`]). See
//! [`super::preview`] for what a preview checks and the rule of the pick.

use super::motion::{MotionOptions, SceneCheck};
use super::preview::{Preview, Previewer, MAX_PREVIEWS, UNSEEN_STEP};
use super::{FitKind, Robot};
use crate::fit::GraspPlan;
use crate::kinematics::Sdh;
use crate::physics::contact::Closing;
use crate::snapshot::Scene;
use crate::wire::{GraspOutcome, DOF};
use crate::{Error, ErrorKind};
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// How hard the planner's fit searches: chains per prototype (every chain's best is polished
/// into a candidate), annealing steps per chain, polish steps per candidate. The default
/// ([`Search::DEFAULT`]) is the planner's; [`Search::THOROUGH`] is the previous default, about
/// three times the work, kept as the baseline of `protograsp bench --only plan` (BENCHMARKS.md: the
/// same success on the dev scenes at half the time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Search {
    /// Chains per prototype, each polished into a candidate.
    pub chains: usize,
    /// Annealing steps per chain.
    pub steps: usize,
    /// Polish steps per candidate.
    pub polish_steps: usize,
}

impl Search {
    /// The planner's default: 8 chains of 600 steps, 50 polish steps.
    pub const DEFAULT: Search = Search {
        chains: 8,
        steps: 600,
        polish_steps: 50,
    };
    /// The previous default: 16 chains of 1500 steps, 150 polish steps.
    pub const THOROUGH: Search = Search {
        chains: 16,
        steps: 1500,
        polish_steps: 150,
    };
}

impl Default for Search {
    fn default() -> Self {
        Search::DEFAULT
    }
}

/// The fit settings of the planner for `seed` and `search`: every chain's best polished into
/// a candidate.
pub fn candidate_params(seed: u64, search: &Search) -> crate::fit::FitParams {
    let mut p = crate::fit::FitParams {
        seed,
        polish_top: search.chains,
        polish_steps: search.polish_steps,
        ..Default::default()
    };
    p.anneal.chains = search.chains;
    p.anneal.steps = search.steps;
    p
}

/// The finger opening of the wide fit ([`FitKind::Wide`]), radians (60 degrees).
pub const WIDE_OPENING: f64 = 60.0 * core::f64::consts::PI / 180.0;

/// `dict` with every prototype demonstrated narrower than `opening` radians, its hand boxes
/// (the nine finger boxes and the palm, as learning makes them) at the preshape opened
/// `opening`: the fit then keeps the fingers of that opening out of the snapshot and the table.
///
/// A prototype demonstrated at least this wide is left out: its fit would be the standard
/// fit's (the chains are seeded by the prototype's id), so its plans were previewed already.
pub fn opened_dictionary(
    sdh: &Sdh,
    dict: &crate::dictionary::Dictionary,
    opening: f64,
) -> Result<crate::dictionary::Dictionary, Error> {
    let mut out = dict.clone();
    out.prototypes.retain(|p| p.opening < opening);
    for p in &mut out.prototypes {
        p.finger_boxes = sdh
            .hand_boxes_opened(p.preshape, opening)?
            .into_iter()
            .map(|b| b.transformed(&p.grasp.wrist_in_part))
            .collect();
    }
    Ok(out)
}

/// The plans of the fallback fit `kind` of `dict` to `scene` (only those on object `target`
/// when given), best first, exactly as [`super::plan`] computes them when it needs them:
/// a front end with a second worker computes them there while the first previews
/// ([`super::Pending::resume`]). Refuses [`FitKind::Standard`], which is the plan's own.
///
/// The planner tries them in this order after the standard fit holds nothing: the wide fit
/// ([`WIDE_OPENING`], [`opened_dictionary`]: it finds poses around objects larger than the
/// training objects, where the standard fingers would go through the visible surface; the
/// fallback, not the rule, because the demonstrations were made at the standard opening),
/// then the retry: the same search with another seed ([`RETRY_SEED`]). After a loose standard
/// pick, the retry comes first and the wide fit only when the pick is still not firm.
#[allow(clippy::too_many_arguments)]
pub fn fallback_fit(
    robot: &Robot,
    dict: &crate::dictionary::Dictionary,
    scene: &Scene,
    seed: u64,
    search: &Search,
    target: Option<usize>,
    kind: FitKind,
    progress: &dyn crate::progress::Progress,
) -> Result<Vec<GraspPlan>, Error> {
    fallback_fit_with(
        robot, dict, scene, None, seed, search, target, kind, progress,
    )
}

/// The view of `scene` a plan's fits search: object `target` when given, else every object.
pub(crate) fn fit_view(scene: &Scene, target: Option<usize>) -> crate::fit::SnapshotView<'_> {
    match target {
        Some(k) => crate::fit::SnapshotView::of_object(scene, k),
        None => crate::fit::SnapshotView::new(scene),
    }
}

/// [`fallback_fit`], on `fields` when given (the [`crate::fit::SceneFields`] of
/// [`fit_view`] of the same `scene` and `target` at the planner's bandwidth, as
/// [`super::plan_start`] built them): the same plans.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fallback_fit_with(
    robot: &Robot,
    dict: &crate::dictionary::Dictionary,
    scene: &Scene,
    fields: Option<&crate::fit::SceneFields>,
    seed: u64,
    search: &Search,
    target: Option<usize>,
    kind: FitKind,
    progress: &dyn crate::progress::Progress,
) -> Result<Vec<GraspPlan>, Error> {
    let (dict, params) = match kind {
        FitKind::Standard => {
            return Err(Error::param(
                "the standard fit is not a fallback: plan_start runs it",
            ))
        }
        FitKind::Wide => (
            alloc::borrow::Cow::Owned(opened_dictionary(&robot.hand, dict, WIDE_OPENING)?),
            candidate_params(seed, search),
        ),
        FitKind::Retry => (
            alloc::borrow::Cow::Borrowed(dict),
            candidate_params(seed ^ RETRY_SEED, search),
        ),
    };
    if dict.prototypes.is_empty() {
        return Ok(Vec::new());
    }
    let view = fit_view(scene, target);
    let report = match fields {
        Some(f) => crate::fit::fit_with(&dict, &view, f, &robot.arm, &params, progress)?,
        None => crate::fit::fit(&dict, &view, &robot.arm, &params, progress)?,
    };
    Ok(report
        .plans()?
        .into_iter()
        .filter(|p| target.is_none() || scene.object_nearest(p.part_pose.t) == target)
        .collect())
}

/// Whether the pick among `previews` previews as holding.
pub fn holds(previews: &[Preview], pick: Option<usize>) -> bool {
    pick.is_some_and(|i| previews[i].outcome != GraspOutcome::Failure)
}

/// Whether the pick among `previews` previews firm: the plan settles for nothing less while a
/// fit is left to try.
pub fn firm(previews: &[Preview], pick: Option<usize>) -> bool {
    pick.is_some_and(|i| previews[i].outcome == GraspOutcome::Firm)
}

/// Mixed into the seed of the retry fit ([`FitKind::Retry`]; any constant: it only has to
/// differ from the first fit's).
pub const RETRY_SEED: u64 = 0x9e37_79b9_7f4a_7c15;

/// What to execute after the choice: the picked preview's plan with its hand joints and its
/// opening at the preview's (what the robot is told), and that opening; without a pick, the
/// best-scoring plan at its own opening. `plans` must not be empty.
pub fn executed_plan(
    sdh: &Sdh,
    previews: &[Preview],
    pick: Option<usize>,
    plans: &[GraspPlan],
) -> Result<(GraspPlan, f64), Error> {
    let Some(p) = pick.and_then(|i| previews.get(i)) else {
        let plan = plans
            .first()
            .ok_or_else(|| Error::new(ErrorKind::Empty, "no grasp planned"))?;
        return Ok((plan.clone(), plan.opening));
    };
    let mut plan = p.plan.clone();
    plan.hand_joints = crate::fit::hand_joints(sdh, plan.preshape, p.opening);
    plan.opening = p.opening;
    Ok((plan, p.opening))
}

/// What the motion planner checks the open hand's path against, in the preview and in the
/// execution alike (so the executed motion is the previewed one): the fit's obstacles, that
/// is the object points and their mirrored backs ([`crate::fit::SnapshotView`]). The
/// preview's sweep of the open hand then tests the planned moves against the dense perceived
/// object.
pub fn path_check(scene: &Scene) -> Result<SceneCheck, Error> {
    use crate::fit::score::SceneView;
    let view = crate::fit::SnapshotView::new(scene);
    SceneCheck::new(view.obstacle_points(), (scene.table.n, scene.table.d))
}
impl Previewer<'_> {
    /// Previews of up to [`MAX_PREVIEWS`] of `plans` (best first) and the index of the one to
    /// execute (module docs), or None when `plans` is empty. The perceived objects are the
    /// ones [`Previewer::new`] built, so several lists of plans can be previewed on them.
    pub fn choose(
        &self,
        plans: &[GraspPlan],
        start: &[f64; DOF],
        exec: &MotionOptions,
    ) -> (Vec<Preview>, Option<usize>) {
        let (out, _) = self.choose_keeping(plans, start, exec);
        let pick = pick(&out);
        (out, pick)
    }

    /// The previews of [`Previewer::choose`] and the closings each made
    /// ([`Previewer::preview_keeping`]).
    pub(crate) fn choose_keeping(
        &self,
        plans: &[GraspPlan],
        start: &[f64; DOF],
        exec: &MotionOptions,
    ) -> (Vec<Preview>, Vec<Vec<Closing>>) {
        let plans = &plans[..plans.len().min(MAX_PREVIEWS)];
        // Candidates are independent: preview them in parallel with std, collected in order
        // (the same previews on any thread count and without std).
        #[cfg(feature = "std")]
        let out: Vec<(Preview, Vec<Closing>)> = {
            use rayon::prelude::*;
            plans
                .par_iter()
                .map(|p| self.preview_keeping(p, start, exec))
                .collect()
        };
        #[cfg(not(feature = "std"))]
        let out: Vec<(Preview, Vec<Closing>)> = plans
            .iter()
            .map(|p| self.preview_keeping(p, start, exec))
            .collect();
        out.into_iter().unzip()
    }
}

/// The preview to execute once no fit is left to try, given the [`pick`] among `previews`:
/// [`settle_loose`]'s when the pick holds only loosely, else the pick itself.
pub fn settle(previews: &[Preview], pick: Option<usize>) -> Option<usize> {
    if holds(previews, pick) && !firm(previews, pick) {
        settle_loose(previews)
    } else {
        pick
    }
}

/// The preview to execute once every fit has been tried and the [`pick`] among `out` holds
/// only loosely: among the grasps that preview as holding, the least hand volume in unseen
/// space (in steps of [`UNSEEN_STEP`], as the pick), then the best fit score. None when
/// nothing holds.
///
/// The pick's second key, the load factor, is the margin of the perceived object's statics;
/// a loose preview already says they fail at some pose, and there the margin is no guide.
/// On the seed-7 dev draw (BENCHMARKS.md, session 19) the 46 loose picks held 37 times in the
/// engine. The other holding candidates of those plans, executed one by one, held 90 %.
/// The largest load factor among them would have held 35 times, this rule 40. On the test
/// split, run once, it gave 161 of 180 (unchanged) and 143 firm (one more).
///
/// ```
/// use protograsp::plan::choose::settle_loose;
/// assert_eq!(settle_loose(&[]), None);
/// ```
pub fn settle_loose(out: &[Preview]) -> Option<usize> {
    best_holding(out, |p| p.plan.score)
}

/// The holding preview (firm or loose) of the least unseen step ([`UNSEEN_STEP`]), then the
/// largest `second`; ties keep the earlier (the better fit score within a fit).
fn best_holding(out: &[Preview], second: impl Fn(&Preview) -> f64) -> Option<usize> {
    out.iter()
        .enumerate()
        .filter(|(_, p)| p.outcome != GraspOutcome::Failure)
        .fold(None::<(usize, (f64, f64))>, |b, (i, p)| {
            let k = (-libm::floor(p.unseen / UNSEEN_STEP), second(p));
            match b {
                Some((_, bk)) if bk.0 > k.0 || (bk.0 == k.0 && bk.1 >= k.1) => b,
                _ => Some((i, k)),
            }
        })
        .map(|(i, _)| i)
}

/// The preview to execute among `out` (module docs).
pub fn pick(out: &[Preview]) -> Option<usize> {
    // Among the grasps that preview as holding: the least hand volume in unseen space (in
    // steps of UNSEEN_STEP: the perceived back is a guess), then the largest load factor (the
    // priors are guesses too: the most margin is the best bet); ties keep the better fit score.
    let holding = best_holding(out, |p| p.lambda.unwrap_or(0.0));
    // Else the grasp that needs the least friction of the surface (then the best score).
    // Else the best-scoring grasp that closed with two fingers on the object (an attempt),
    // before one that fails short of closing (which is declined).
    holding
        .or_else(|| pick_among_closed(out))
        .or_else(|| out.iter().position(|p| p.motion.is_some()))
        .or(if out.is_empty() { None } else { Some(0) })
}

/// [`pick`] once every fit has been tried, when nothing previews as holding: the attempt.
///
/// Among the candidates that are not a fingertip pinch demonstrated at the standard opening
/// first ([`super::attempt::Pinches`]), and among all of them only when none of those closed
/// on the object: the one that would hold at the least friction of the surface (then the
/// earlier, the better score), else the one of the best attempt score
/// ([`super::attempt::AttemptScore`]). [`pick`]'s own choice when none qualifies.
///
/// Why: an attempt executes a grasp whose contacts the preview could not confirm on the
/// perceived object. The fingertips of a pinch at the standard opening touch on a few
/// millimetres of the object's edge, where an error in the perceived surface decides the
/// grasp: in the unheld plans of two draws of the dev objects (78 plans, 2,878 closed
/// candidates each executed in the engine), those pinches held 26 % of the time, the others
/// 46 % (BENCHMARKS.md, session 25). A candidate that holds at a higher friction held 59 %,
/// the others 37 % (session 26). Where no candidate holds at any friction, the attempt score
/// ranks what is left, in place of the fit's score alone: on the test split 162 of 180
/// grasps held against 161, over 600 dev grasps (tuned on) 559 against 556 (session 26). There, the score's friction term is zero for every candidate,
/// and its standard-pinch term the same for all; they stay because the weights were fitted
/// with them.
///
/// ```
/// use protograsp::plan::attempt::{AttemptScore, AttemptWeights, Pinches};
/// use protograsp::plan::choose::pick_attempt;
/// let rank = AttemptScore { pinches: Pinches::default(), weights: AttemptWeights::DEV };
/// assert_eq!(pick_attempt(&[], &rank), None);
/// ```
pub fn pick_attempt(out: &[Preview], rank: &super::attempt::AttemptScore) -> Option<usize> {
    let pick = pick(out);
    if holds(out, pick) {
        return pick;
    }
    let among = |keep: &dyn Fn(&Preview) -> bool| {
        least_friction(out, keep).or_else(|| rank.best_among(out, keep))
    };
    among(&|p| !rank.pinches.standard.contains(&p.plan.prototype))
        .or_else(|| among(&|_| true))
        .or(pick)
}

/// The attempt tiers of [`pick`]: the preview that would hold at the least friction of the
/// surface (then the earlier, the better score), else the first (best-scoring) that closed
/// with two fingers on the object and whose motion planned. None when none qualifies.
fn pick_among_closed(out: &[Preview]) -> Option<usize> {
    least_friction(out, &|_| true)
        .or_else(|| out.iter().position(|p| p.closed && p.motion.is_some()))
}

/// The preview that `keep`s and would hold at the least friction of the surface (the
/// earlier on a tie), when one would at any.
fn least_friction(out: &[Preview], keep: &dyn Fn(&Preview) -> bool) -> Option<usize> {
    out.iter()
        .enumerate()
        .filter(|(_, p)| keep(p))
        .filter_map(|(i, p)| p.friction_needed.map(|mu| (i, mu)))
        .fold(None::<(usize, f64)>, |b, (i, mu)| match b {
            Some((_, bm)) if bm <= mu => b,
            _ => Some((i, mu)),
        })
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::kinematics::Preshape;
    use crate::plan::MotionPlan;

    /// A preview of a plan of score `score` with `outcome`, a planned motion when `motion`,
    /// closed on the object when `closed`, needing `friction` when given.
    fn preview(
        score: f64,
        outcome: GraspOutcome,
        motion: bool,
        closed: bool,
        friction: Option<f64>,
    ) -> Preview {
        let plan = GraspPlan {
            prototype: 0,
            preshape: Preshape::Parallel,
            score,
            wrist_pose: Pose::IDENTITY,
            joints: alloc::vec![0.0; DOF],
            flange_to_palm: Pose::IDENTITY,
            hand_joints: Default::default(),
            opening: 0.5,
            part_pose: Pose::IDENTITY,
        };
        let motion = motion.then(|| MotionPlan {
            grasp: [0.0; DOF],
            pregrasp: [0.0; DOF],
            pregrasp_distance: 0.1,
            pregrasp_direction: "above".into(),
            closing_lift: 0.0,
            moves: Vec::new(),
            force: 20.0,
            opening: 0.5,
            lift: 0.1,
            lift_path: Vec::new(),
            notes: Vec::new(),
        });
        Preview {
            plan,
            outcome,
            reason: "test".into(),
            motion,
            lambda: (outcome != GraspOutcome::Failure).then_some(1.2),
            unseen: 0.0,
            friction_needed: friction,
            opening: 0.5,
            closed,
            cues: None,
        }
    }

    /// The pick's order when nothing else decides: a holding grasp, else the least friction
    /// needed, else the best-scoring grasp that closed on the object (an attempt) before a
    /// better-scoring one whose approach already failed, else any with a motion.
    #[test]
    fn the_pick_prefers_holding_then_friction_then_a_closed_grasp_then_any_motion() {
        use GraspOutcome::{Failure, Loose};
        // Scores descend as a fit's plans do.
        let approach_fails = preview(0.9, Failure, true, false, None);
        let closed_a = preview(0.8, Failure, true, true, None);
        let closed_b = preview(0.7, Failure, true, true, None);
        let no_motion = preview(0.95, Failure, false, false, None);
        assert_eq!(pick(&[]), None);
        assert_eq!(pick(core::slice::from_ref(&no_motion)), Some(0));
        assert_eq!(pick(&[no_motion.clone(), approach_fails.clone()]), Some(1));
        assert_eq!(
            pick(&[
                no_motion.clone(),
                approach_fails.clone(),
                closed_a.clone(),
                closed_b.clone()
            ]),
            Some(2)
        );
        let needs = preview(0.6, Failure, true, true, Some(0.8));
        let needs_less = preview(0.5, Failure, true, true, Some(0.6));
        let all = [approach_fails.clone(), closed_a.clone(), needs, needs_less];
        assert_eq!(pick(&all), Some(3));
        let mut with_hold = all.to_vec();
        with_hold.push(preview(0.1, Loose, true, true, Some(0.5)));
        assert_eq!(pick(&with_hold), Some(4));
        assert!(holds(&with_hold, Some(4)) && !firm(&with_hold, Some(4)));
    }

    /// The attempt score is the weighted sum of its terms, and none for a candidate that did
    /// not close, has no motion, no cues or a height that is not finite.
    #[test]
    fn the_attempt_score_is_its_weighted_terms() {
        use super::super::attempt::{AttemptScore, AttemptWeights, Pinches};
        use GraspOutcome::Failure;
        let w = AttemptWeights::DEV;
        let rank = AttemptScore {
            pinches: Pinches {
                standard: alloc::vec![1],
                wide: alloc::vec![2],
            },
            weights: w,
        };
        let pinch = attempt_candidate(1, 0.5, preview(0.9, Failure, true, true, None));
        let pads = attempt_candidate(0, 0.5, preview(0.7, Failure, true, true, None));
        let wide = attempt_candidate(2, 0.5, preview(0.7, Failure, true, true, Some(0.8)));
        // The terms by hand: 0.5 rad of a 75-degree opening is 0.382 of it.
        let open = w.opening * 0.5 / (75.0f64).to_radians();
        let expect = w.score * 0.9 + w.standard_pinch + open + w.height_fraction * 0.5;
        let got = rank.score(&pinch).unwrap();
        assert!((got - expect).abs() < 1e-12, "{got} against {expect}");
        let gain = rank.score(&wide).unwrap() - rank.score(&pads).unwrap();
        assert!((gain - w.wide_pinch - w.holds_at_some_friction).abs() < 1e-12);
        let mut no_cues = pads.clone();
        no_cues.cues = None;
        let mut nan = pads.clone();
        nan.cues.as_mut().unwrap().height_fraction = f64::NAN;
        let open_hand = attempt_candidate(0, 0.5, preview(0.7, Failure, true, false, None));
        let no_motion = attempt_candidate(0, 0.5, preview(0.7, Failure, false, true, None));
        for p in [&no_cues, &nan, &open_hand, &no_motion] {
            assert_eq!(rank.score(p), None, "{p:?}");
        }
        // The best among several, the earlier on a tie.
        let out = [no_cues, pads.clone(), wide.clone(), wide, pads];
        assert_eq!(rank.best_among(&out, &|_| true), Some(2));
        assert_eq!(rank.best_among(&out, &|p| p.plan.prototype == 0), Some(1));
    }

    /// A candidate of prototype `proto` whose contacts lie at `height` of the object.
    fn attempt_candidate(proto: usize, height: f64, mut p: Preview) -> Preview {
        p.plan.prototype = proto;
        p.cues = Some(super::super::preview::Cues {
            fingers: 2,
            closures: [0.3, 0.3, 0.0],
            contact_offset: [0.0; 3],
            height_fraction: height,
            object_height: 0.1,
            opposition: 0.5,
            up_in_palm: [0.0, 0.0, -1.0],
            com_in_palm: [0.0, 0.0, 0.2],
        });
        p
    }

    /// An attempt goes, among the candidates that are not a standard pinch when one of them
    /// closed, to the least friction needed, else to the best attempt score (not the best
    /// fit score); to a pinch only when nothing else closed; a holding pick is kept.
    #[test]
    fn an_attempt_takes_the_least_friction_then_the_best_attempt_score_pinches_last() {
        use super::super::attempt::{AttemptScore, AttemptWeights, Pinches};
        use GraspOutcome::{Failure, Firm};
        let rank = AttemptScore {
            pinches: Pinches {
                standard: alloc::vec![1],
                wide: alloc::vec![2],
            },
            weights: AttemptWeights::DEV,
        };
        let c = attempt_candidate;
        let pinch = c(1, 0.5, preview(0.9, Failure, true, true, None));
        let pinch_friction = c(1, 0.5, preview(0.85, Failure, true, true, Some(0.6)));
        let pads = c(0, 0.5, preview(0.7, Failure, true, true, None));
        // Lower contacts outweigh 0.1 of fit score.
        let pads_low = c(0, 0.2, preview(0.6, Failure, true, true, None));
        let pads_friction = c(0, 0.8, preview(0.3, Failure, true, true, Some(1.0)));
        let pads_less = c(0, 0.8, preview(0.2, Failure, true, true, Some(0.7)));
        // No friction helps the others: the best attempt score, where the pick takes the
        // pinch that needs less friction.
        let out = [
            pinch.clone(),
            pinch_friction.clone(),
            pads.clone(),
            pads_low.clone(),
        ];
        assert_eq!(pick(&out), Some(1));
        assert_eq!(pick_attempt(&out, &rank), Some(3));
        // The least friction first, whatever the scores.
        let out = [pads_low.clone(), pads_friction.clone(), pads_less.clone()];
        assert_eq!(pick_attempt(&out, &rank), Some(2));
        // Only pinches closed: the one that needs a finite friction.
        let open_hand = c(0, 0.2, preview(0.95, Failure, true, false, None));
        let out = [open_hand.clone(), pinch.clone(), pinch_friction.clone()];
        assert_eq!(pick_attempt(&out, &rank), Some(2));
        // Nothing closed: the pick's own choice.
        let out = [
            open_hand.clone(),
            c(0, 0.2, preview(0.5, Failure, false, false, None)),
        ];
        assert_eq!(pick_attempt(&out, &rank), pick(&out));
        // A holding pick is executed, whatever scores better as an attempt.
        let out = [
            pads_low,
            c(1, 0.9, preview(0.1, Firm, true, true, Some(0.4))),
        ];
        assert_eq!(pick_attempt(&out, &rank), Some(1));
    }

    /// A loose pick, once settled for, gives way to the best-scoring holding grasp of the
    /// least unseen volume, whatever its load factor; a worse unseen step still loses.
    #[test]
    fn a_settled_loose_pick_goes_to_the_best_score_at_the_least_unseen_volume() {
        use GraspOutcome::{Failure, Firm, Loose};
        let with = |score: f64, outcome, lambda: f64, unseen: f64| Preview {
            lambda: Some(lambda),
            unseen,
            ..preview(score, outcome, true, true, Some(0.5))
        };
        let out = [
            with(0.9, Failure, 0.0, 0.0),
            with(0.2, Loose, 3.0, 0.0),
            with(0.6, Loose, 0.7, 0.01),
            with(0.8, Firm, 1.5, UNSEEN_STEP * 1.5),
            with(0.5, Loose, 0.9, 0.0),
        ];
        // The pick: the largest load factor at the least unseen step.
        assert_eq!(pick(&out), Some(1));
        assert!(holds(&out, Some(1)) && !firm(&out, Some(1)));
        // Settled: the best score in that step (0.6, unseen 0.01, is in step 0 too).
        assert_eq!(settle_loose(&out), Some(2));
        assert_eq!(settle(&out, pick(&out)), Some(2));
        // A firm pick stays (and so does a pick that does not hold).
        assert_eq!(settle(&out, Some(3)), Some(3));
        assert_eq!(settle(&out, Some(0)), Some(0));
        // Equal scores keep the earlier candidate, as the pick does.
        let tie = [with(0.4, Loose, 1.0, 0.0), with(0.4, Loose, 2.0, 0.0)];
        assert_eq!(settle_loose(&tie), Some(0));
        assert_eq!(settle_loose(&out[..1]), None);
        assert_eq!(settle_loose(&[]), None);
    }

    #[test]
    fn the_wide_dictionary_opens_every_narrower_prototype_palm_included_and_leaves_out_the_rest() {
        let dict = super::super::preview::tests::shipped_dictionary();
        let sdh = Sdh::new().unwrap();
        let wide = opened_dictionary(&sdh, &dict, WIDE_OPENING).unwrap();
        let narrow: Vec<usize> = dict
            .prototypes
            .iter()
            .filter(|p| p.opening < WIDE_OPENING)
            .map(|p| p.id)
            .collect();
        // The shipped dictionary has both kinds (the 75-degree pinch is left out).
        assert!(!narrow.is_empty() && narrow.len() < dict.prototypes.len());
        assert_eq!(
            wide.prototypes.iter().map(|p| p.id).collect::<Vec<_>>(),
            narrow
        );
        for w in &wide.prototypes {
            let p = &dict.prototypes[w.id];
            // The whole hand as learning makes it: nine finger boxes and the palm.
            assert_eq!(w.finger_boxes.len(), 10, "prototype {}", w.id);
            assert_eq!(w.finger_boxes.len(), p.finger_boxes.len());
            // The palm does not move with the opening; the outer finger links do.
            let (wp, pp) = (&w.finger_boxes[9], &p.finger_boxes[9]);
            assert!(
                (wp.pose.t - pp.pose.t).length() < 1e-12,
                "prototype {}",
                w.id
            );
            let moved = w.finger_boxes[..9]
                .iter()
                .zip(&p.finger_boxes[..9])
                .filter(|(a, b)| (a.pose.t - b.pose.t).length() > 1e-3)
                .count();
            assert!(moved >= 6, "prototype {}: {moved} finger boxes moved", w.id);
        }
    }
}
