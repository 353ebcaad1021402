//! The outcome of a closed hand on an object model, from the statics of its contacts: the
//! quasi-static judge shared by the planner's preview and the simulator's grading.
//!
//! | outcome | when |
//! |---|---|
//! | failure | fewer than two fingers on the object; no equilibrium squeeze (`squeeze <` [`JudgeParams::min_squeeze`]: no opposing contacts); or the contacts cannot carry the load even if the object turns (`lambda_force < 1`) |
//! | loose | the load is carried but without the margin (`1 <= lambda_full <` [`JudgeParams::firm_margin`]: contacts loaded beyond 1 / margin of their friction limit slip partially and creep), or only once the object has turned in the hand (`lambda_full < 1 <= lambda_force`) |
//! | firm | `lambda_full >=` [`JudgeParams::firm_margin`] |
//!
//! The load is `m (g + a)` of a lift accelerating upward at [`JudgeParams::lift_acceleration`],
//! every finger pressing with at most the commanded grip force.

use super::contact::{close_hand, Closing, ObjectModel};
use super::lp::LpError;
use super::statics::{
    analyse, analyse_for_outcome, fixed_normal_load_factor, Contact, Problem, Statics,
};
use crate::geometry::Pose;
use crate::grasp::Preshape;
use crate::kinematics::Sdh;
use crate::wire::GraspOutcome;
use alloc::format;
use alloc::string::{String, ToString};
use glam::DVec3;

/// The judge's physical constants and thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JudgeParams {
    /// Gravity, m/s^2 (9.81).
    pub gravity: f64,
    /// Upward acceleration at the start of the lift, m/s^2 (0.5: the lift reaches its
    /// 0.1 m/s in 0.2 s).
    pub lift_acceleration: f64,
    /// Load factor a grasp must resist to be firm (1.5: contacts stay below two thirds of
    /// their friction limit, where soft pads show no partial slip (Cattaneo-Mindlin); also
    /// covers a 1.5 times harder start of the lift or a 33 % lower friction coefficient).
    pub firm_margin: f64,
    /// Smallest equilibrium squeeze, in grip-force units, for the contacts to count as
    /// opposing (0.5: half a finger's force can be balanced internally).
    pub min_squeeze: f64,
}

impl Default for JudgeParams {
    fn default() -> Self {
        JudgeParams {
            gravity: 9.81,
            lift_acceleration: 0.5,
            firm_margin: 1.5,
            min_squeeze: 0.5,
        }
    }
}

/// Outcome of the statics and the contact count (module docs' table).
pub fn classify(fingers: usize, s: Option<&Statics>, p: &JudgeParams) -> (GraspOutcome, String) {
    if fingers < 2 {
        return (
            GraspOutcome::Failure,
            format!("fewer than two fingers touch the object ({fingers})"),
        );
    }
    let Some(s) = s else {
        return (GraspOutcome::Failure, "no statics".into());
    };
    if s.squeeze < p.min_squeeze {
        return (
            GraspOutcome::Failure,
            format!(
                "no opposing contacts: the fingers cannot squeeze the object in equilibrium (squeeze {:.2})",
                s.squeeze
            ),
        );
    }
    if s.lambda_full >= p.firm_margin {
        (
            GraspOutcome::Firm,
            format!("resists {:.2} times the lift load", s.lambda_full),
        )
    } else if s.lambda_full >= 1.0 {
        (
            GraspOutcome::Loose,
            format!(
                "resists the lift load only {:.2} times (margin {}): the contacts slip partially",
                s.lambda_full, p.firm_margin
            ),
        )
    } else if s.lambda_force >= 1.0 {
        (
            GraspOutcome::Loose,
            format!(
                "cannot resist the load's torque (load factor {:.2}): the object turns in the hand (force alone {:.2})",
                s.lambda_full, s.lambda_force
            ),
        )
    } else {
        (
            GraspOutcome::Failure,
            format!(
                "friction cannot carry the load (load factor {:.2}, {:.2} if it turned): the object slips out",
                s.lambda_full, s.lambda_force
            ),
        )
    }
}

/// The quasi-static judge of one object model: closes the hand on it and classifies the
/// closing (module docs).
#[derive(Debug, Clone)]
pub struct StaticsJudge {
    object: ObjectModel,
    params: JudgeParams,
    sdh: Sdh,
}

impl StaticsJudge {
    /// A judge of `object` with `params` (every parameter finite and >= 0).
    pub fn new(object: ObjectModel, params: JudgeParams) -> Result<Self, String> {
        for (name, v) in [
            ("gravity", params.gravity),
            ("lift acceleration", params.lift_acceleration),
            ("firm margin", params.firm_margin),
            ("minimum squeeze", params.min_squeeze),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("judge {name} must be finite and >= 0, got {v}"));
            }
        }
        Ok(StaticsJudge {
            object,
            params,
            sdh: Sdh::new().map_err(|e| e.to_string())?,
        })
    }

    /// The object model.
    pub fn object(&self) -> &ObjectModel {
        &self.object
    }

    /// The parameters.
    pub fn params(&self) -> &JudgeParams {
        &self.params
    }

    /// The hand model.
    pub fn sdh(&self) -> &Sdh {
        &self.sdh
    }

    /// Close the hand at `wrist` from the fingers opened `opening` radians (no state change).
    pub fn close_at_opening(
        &self,
        wrist: &Pose,
        preshape: Preshape,
        opening: f64,
    ) -> Result<Closing, String> {
        close_hand(&self.object, &self.sdh, wrist, preshape, opening)
    }

    /// Load the grasp must carry, newtons (`m (g + a)`).
    pub fn load(&self) -> f64 {
        self.object.mass * (self.params.gravity + self.params.lift_acceleration)
    }

    /// The statics problem of a lift on `contacts` with grip force `force` per finger.
    fn problem<'c>(&self, contacts: &'c [Contact], force: f64, friction: f64) -> Problem<'c> {
        Problem {
            contacts,
            com: self.object.com,
            friction,
            finger_force: [force; 3],
            load: DVec3::new(0.0, 0.0, self.load()),
            torque_scale: self.object.radius.max(0.01),
        }
    }

    /// The statics of a closing with grip force `force` per finger, and the outcome they give.
    pub fn assess(&self, closing: &Closing, force: f64) -> (GraspOutcome, String, Option<Statics>) {
        self.assess_with_friction(closing, force, self.object.friction)
    }

    /// [`assess`](Self::assess) with friction coefficient `friction` instead of the object's
    /// (what a grasp would need of a surface the planner has only seen).
    pub fn assess_with_friction(
        &self,
        closing: &Closing,
        force: f64,
        friction: f64,
    ) -> (GraspOutcome, String, Option<Statics>) {
        self.assess_by(closing, force, friction, analyse)
    }

    /// The outcome and reason of [`StaticsJudge::assess_with_friction`] and the load factor
    /// `lambda_full` when it was needed, from only the linear programs the classification
    /// needs ([`crate::physics::statics::analyse_for_outcome`]): the planner's preview.
    pub fn assess_outcome(
        &self,
        closing: &Closing,
        force: f64,
        friction: f64,
    ) -> (GraspOutcome, String, Option<f64>) {
        let min_squeeze = self.params.min_squeeze;
        let (o, r, s) = self.assess_by(closing, force, friction, |p| {
            analyse_for_outcome(p, min_squeeze)
        });
        (o, r, s.map(|s| s.lambda_full).filter(|l| !l.is_nan()))
    }

    /// Classify `closing` with the statics `solve` gives (fewer than two fingers: no statics).
    fn assess_by(
        &self,
        closing: &Closing,
        force: f64,
        friction: f64,
        solve: impl Fn(&Problem<'_>) -> Result<Statics, LpError>,
    ) -> (GraspOutcome, String, Option<Statics>) {
        let n = closing.fingers_in_contact();
        if n < 2 {
            let (o, r) = classify(n, None, &self.params);
            return (o, r, None);
        }
        let contacts = closing.contacts();
        let p = self.problem(&contacts, force, friction);
        match solve(&p) {
            Ok(s) => {
                let (o, r) = classify(n, Some(&s), &self.params);
                (o, r, Some(s))
            }
            Err(e) => (GraspOutcome::Failure, format!("statics: {e}"), None),
        }
    }

    /// The load factor (full balance) of a closing with every finger's normal force held at the
    /// balanced squeeze instead of bounded by the grip force (for comparisons; see
    /// [`fixed_normal_load_factor`]).
    pub fn fixed_normal_lambda(&self, closing: &Closing, force: f64, s: &Statics) -> f64 {
        let contacts = closing.contacts();
        let p = self.problem(&contacts, force, self.object.friction);
        fixed_normal_load_factor(&p, s, true)
    }
}
