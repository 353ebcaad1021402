//! The attempt score: how an attempt ([`super::Verdict::Attempt`]) is chosen among
//! candidates that hold at no friction of the surface.
//!
//! An attempt executes a grasp whose contacts the preview could not confirm on the perceived
//! object: almost always "no opposing contacts", a closing that the friction-cone statics
//! cannot put in equilibrium on the seen surface and its completed back. The preview's own
//! verdict cannot rank such candidates, yet the engine holds about a third of them, and in
//! nearly every such plan at least one (BENCHMARKS.md, session 26: 75 of 78 unheld dev
//! plans). [`super::choose::pick_attempt`] takes the one that holds at the least friction
//! when there is one; otherwise it ranks them by an [`AttemptScore`]: a linear score of what
//! the preview saw of each closing ([`Cues`]) and of the candidate's grip, fitted to the
//! engine's outcomes of every closed candidate of the unheld plans of two draws of the dev
//! objects ([`AttemptWeights::DEV`]).
//!
//! What it found, in the weights' signs (each the same on both draws):
//! - the fit's score counts most: a part that matches the object well is where the
//!   perceived surface is right;
//! - contacts low on the object hold better than contacts near its top (the height
//!   fraction): the fingers close on the object's body rather than on an edge or a lid;
//! - a fingertip pinch at the standard opening holds least, the pinch opened wide more
//!   ([`Pinches`]); a wider preview opening holds less;
//! - a candidate that holds at some higher friction ([`Preview::friction_needed`]) does
//!   better.
//!
//! Ranking every attempt by the score alone, the friction tier included, was tried and not
//! kept: 559 of 600 dev grasps against 556, but 3 fewer on the dev scenes that did not fit it.

use super::preview::{Cues, Preview};
use crate::dictionary::Dictionary;
use crate::grasp::Grip;
use alloc::vec::Vec;

/// The fingertip pinches of a dictionary ([`Grip::Tips`]): those demonstrated at the standard
/// opening and those demonstrated wider. Ids, not a table indexed by id, so a dictionary with
/// huge ids costs nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Pinches {
    /// Ids of the pinches at the standard opening.
    pub standard: Vec<usize>,
    /// Ids of the pinches opened wider.
    pub wide: Vec<usize>,
}

impl Pinches {
    /// The pinches of `dict`.
    ///
    /// ```
    /// use protograsp::plan::attempt::Pinches;
    /// let dict: protograsp::dictionary::Dictionary = serde_json::from_str(
    ///     include_str!("../../../www/assets/dictionary.json")).unwrap();
    /// let p = Pinches::of(&dict);
    /// assert_eq!((p.standard.len(), p.wide.len()), (1, 1));
    /// ```
    pub fn of(dict: &Dictionary) -> Pinches {
        let mut out = Pinches::default();
        for p in dict.prototypes.iter().filter(|p| p.grip == Grip::Tips) {
            if crate::grasp::is_default_opening(&p.opening) {
                out.standard.push(p.id);
            } else {
                out.wide.push(p.id);
            }
        }
        out
    }
}

/// The weights of an [`AttemptScore`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttemptWeights {
    /// Per unit of the fit's score.
    pub score: f64,
    /// When the candidate is a fingertip pinch at the standard opening.
    pub standard_pinch: f64,
    /// When it is a fingertip pinch opened wider.
    pub wide_pinch: f64,
    /// Per 75 degrees of the preview's finger opening.
    pub opening: f64,
    /// When it holds at some friction of [`super::preview::FRICTION_STEPS`].
    pub holds_at_some_friction: f64,
    /// Per unit of [`Cues::height_fraction`].
    pub height_fraction: f64,
}

impl AttemptWeights {
    /// Fitted by logistic regression, each plan's candidates centred on their plan's mean so
    /// that only the differences within a plan count, on the 78 unheld plans of the seed-7
    /// dev draw's trials 0-3 (2,878 closed candidates, each executed in the engine). Fitted on
    /// either draw alone, every weight has the same sign and about the same size
    /// (BENCHMARKS.md, session 26). `scripts/fit_attempt_weights.py` fits them again from
    /// `evaluate --grade-candidates` output.
    pub const DEV: AttemptWeights = AttemptWeights {
        score: 2.05,
        standard_pinch: -1.52,
        wide_pinch: 0.41,
        opening: -0.62,
        holds_at_some_friction: 0.46,
        height_fraction: -2.17,
    };
}

/// The attempt's ranking of closed candidates: the larger, the likelier the grasp holds.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptScore {
    /// The dictionary's pinches.
    pub pinches: Pinches,
    /// The weights.
    pub weights: AttemptWeights,
}

impl AttemptScore {
    /// The planner's: `dict`'s pinches, [`AttemptWeights::DEV`].
    pub fn of(dict: &Dictionary) -> AttemptScore {
        AttemptScore {
            pinches: Pinches::of(dict),
            weights: AttemptWeights::DEV,
        }
    }

    /// The score of `p`; None unless it could be an attempt (it closed with two fingers on
    /// the object, its motion planned, and its closing's cues are known).
    pub fn score(&self, p: &Preview) -> Option<f64> {
        if !p.closed() || p.motion.is_none() {
            return None;
        }
        let c: &Cues = p.cues()?;
        let w = &self.weights;
        let id = p.plan.prototype;
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        let s = w.score * p.plan.score
            + w.standard_pinch * flag(self.pinches.standard.contains(&id))
            + w.wide_pinch * flag(self.pinches.wide.contains(&id))
            + w.opening * p.opening / (75.0 * core::f64::consts::PI / 180.0)
            + w.holds_at_some_friction * flag(p.friction_needed.is_some())
            + w.height_fraction * c.height_fraction;
        s.is_finite().then_some(s)
    }

    /// The index of the best-scoring candidate of `out` that `keep`s (the earlier on a tie);
    /// None when none could be an attempt.
    pub fn best_among(&self, out: &[Preview], keep: &dyn Fn(&Preview) -> bool) -> Option<usize> {
        out.iter()
            .enumerate()
            .filter(|(_, p)| keep(p))
            .filter_map(|(i, p)| self.score(p).map(|s| (i, s)))
            .fold(None::<(usize, f64)>, |b, (i, s)| match b {
                Some((_, bs)) if bs >= s => b,
                _ => Some((i, s)),
            })
            .map(|(i, _)| i)
    }
}
