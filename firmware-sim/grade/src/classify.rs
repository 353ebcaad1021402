//! The outcome of a simulated grasp in the paper's terms (Detry et al. 2013, Table I: "loose
//! successful grasps correspond to grasps for which the object moved during lift-up"), from
//! the object's motion alone.
//!
//! | outcome | rule (first that applies) |
//! |---|---|
//! | failure | on approach, the object moved more than [`PUSH_AWAY`] or tilted more than [`KNOCK_OVER`] (pushed away, knocked over) |
//! | failure | a hand link went more than [`TABLE_DEPTH`] into the table on approach |
//! | failure | the object rose less than [`LIFTED`] of the palm's rise by the end of the hold (not lifted) |
//! | failure | after the shake, the object is more than [`DROPPED`] from where the palm held it, or rose less than [`LIFTED`] of the palm's rise (dropped) |
//! | loose | as the object left the table (until the palm rose [`crate::simulate::CARRY_RISE`]), it moved more than [`SETTLE_SHIFT`] or turned more than [`SETTLE_TURN`] relative to the palm |
//! | loose | once carried, during the lift or the hold, the object moved more than [`LOOSE_SHIFT`] or turned more than [`LOOSE_TURN`] relative to the palm |
//! | firm | otherwise |
//!
//! The load transfer has its own, wider bound: while the object still rests on the table the
//! fingers' friction presses it down (they slide down its sides as they curl in), and as the
//! hand rises that static friction reverses, which takes a few millimetres of pad shear on a
//! real hand (a few millimetres of slip in the engine) without the object slipping away.
//! Dropped is measured from where the hand carried it.
//!
//! Motion in the shake that does not drop the object is reported ([`crate::Slip`]) but does
//! not make a grasp loose: the paper's criterion is the lift. The thresholds are those of the
//! pybullet cross-check (`scripts/validate_physics.py`: 5 mm / 5 degrees), chosen before the
//! engine was run.

use serde::{Deserialize, Serialize};

/// Object displacement on approach beyond which it was pushed away, metres.
pub const PUSH_AWAY: f64 = 0.02;
/// Object tilt on approach beyond which it was knocked over, radians (15 degrees).
pub const KNOCK_OVER: f64 = 15.0 * core::f64::consts::PI / 180.0;
/// Depth of a hand link below the table top on approach that counts as driving into the
/// table, metres (the quasi-static judge's 2 mm, plus 1 mm for the engine's contact skin).
pub const TABLE_DEPTH: f64 = 0.003;
/// Fraction of the palm's rise the object must follow to count as lifted.
pub const LIFTED: f64 = 0.5;
/// Distance from the held position after the shake beyond which the object was dropped,
/// metres.
pub const DROPPED: f64 = 0.03;
/// Motion relative to the palm during the load transfer beyond which the grasp is loose,
/// metres (twice [`LOOSE_SHIFT`]).
pub const SETTLE_SHIFT: f64 = 0.01;
/// Rotation relative to the palm during the load transfer beyond which the grasp is loose,
/// radians (10 degrees).
pub const SETTLE_TURN: f64 = 10.0 * core::f64::consts::PI / 180.0;
/// Motion relative to the palm during the lift and hold beyond which the grasp is loose,
/// metres.
pub const LOOSE_SHIFT: f64 = 0.005;
/// Rotation relative to the palm during the lift and hold beyond which the grasp is loose,
/// radians (5 degrees).
pub const LOOSE_TURN: f64 = 5.0 * core::f64::consts::PI / 180.0;

/// A grasp's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Held without moving in the hand.
    Firm,
    /// Held, but moved in the hand during the lift.
    Loose,
    /// Not held.
    Failure,
}

impl Outcome {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Firm => "firm",
            Outcome::Loose => "loose",
            Outcome::Failure => "failure",
        }
    }
}

/// The measures the outcome is decided from.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Measures {
    /// Largest displacement of the object's centre of mass on approach, metres.
    pub approach_shift: f64,
    /// Largest tilt of the object on approach, radians.
    pub approach_tilt: f64,
    /// Deepest a hand link went below the table top on approach, metres (0 when above).
    pub table_depth: f64,
    /// The palm's rise from the grasp to the end of the hold, metres.
    pub palm_rise: f64,
    /// The object's rise over the same time, metres.
    pub object_rise: f64,
    /// Largest motion of the object relative to the palm from the end of the squeeze until it
    /// is carried (the load transfer), metres.
    #[serde(default)]
    pub settle_shift: f64,
    /// Largest rotation relative to the palm over the same time, radians.
    #[serde(default)]
    pub settle_turn: f64,
    /// Largest motion of the object relative to the palm during the lift and hold, from where
    /// it was carried, metres.
    pub lift_shift: f64,
    /// Largest rotation relative to the palm during the lift and hold, radians.
    pub lift_turn: f64,
    /// Largest motion relative to the palm during the shake, metres.
    pub shake_shift: f64,
    /// Largest rotation relative to the palm during the shake, radians.
    pub shake_turn: f64,
    /// Distance from the held position (palm frame) at the end of the shake, metres.
    pub final_shift: f64,
    /// The object's rise at the end of the shake, metres.
    pub final_rise: f64,
    /// The palm's rise at the end of the shake, metres.
    pub final_palm_rise: f64,
}

/// The outcome and why, from the measures (module docs).
pub fn classify(m: &Measures) -> (Outcome, String) {
    use Outcome::*;
    if m.approach_shift > PUSH_AWAY {
        return (
            Failure,
            format!(
                "pushed away on approach: the object moved {:.1} cm",
                100.0 * m.approach_shift
            ),
        );
    }
    if m.approach_tilt > KNOCK_OVER {
        return (
            Failure,
            format!(
                "knocked over on approach: the object tilted {:.0} deg",
                m.approach_tilt.to_degrees()
            ),
        );
    }
    if m.table_depth > TABLE_DEPTH {
        return (
            Failure,
            format!(
                "the hand went {:.1} mm into the table on approach",
                1000.0 * m.table_depth
            ),
        );
    }
    if m.object_rise < LIFTED * m.palm_rise || m.palm_rise <= 0.0 {
        return (
            Failure,
            format!(
                "not lifted: the object rose {:.1} cm of the hand's {:.1} cm",
                100.0 * m.object_rise,
                100.0 * m.palm_rise
            ),
        );
    }
    if m.final_shift > DROPPED || m.final_rise < LIFTED * m.final_palm_rise {
        return (
            Failure,
            format!(
                "dropped in the shake: the object ended {:.1} cm from where the hand held it",
                100.0 * m.final_shift
            ),
        );
    }
    if m.settle_shift > SETTLE_SHIFT || m.settle_turn > SETTLE_TURN {
        return (
            Loose,
            format!(
                "slid in the hand as it left the table: {:.1} mm, {:.1} deg",
                1000.0 * m.settle_shift,
                m.settle_turn.to_degrees()
            ),
        );
    }
    if m.lift_shift > LOOSE_SHIFT || m.lift_turn > LOOSE_TURN {
        return (
            Loose,
            format!(
                "moved in the hand during the lift: {:.1} mm, {:.1} deg",
                1000.0 * m.lift_shift,
                m.lift_turn.to_degrees()
            ),
        );
    }
    (
        Firm,
        format!(
            "held: {:.1} mm, {:.1} deg in the hand during the lift ({:.1} mm, {:.1} deg as it left the table, {:.1} mm, {:.1} deg in the shake)",
            1000.0 * m.lift_shift,
            m.lift_turn.to_degrees(),
            1000.0 * m.settle_shift,
            m.settle_turn.to_degrees(),
            1000.0 * m.shake_shift,
            m.shake_turn.to_degrees()
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn held() -> Measures {
        Measures {
            palm_rise: 0.1,
            object_rise: 0.099,
            final_palm_rise: 0.1,
            final_rise: 0.099,
            lift_shift: 0.001,
            ..Measures::default()
        }
    }

    #[test]
    fn rules_in_order() {
        assert_eq!(classify(&held()).0, Outcome::Firm);
        let m = Measures {
            lift_turn: 0.2,
            ..held()
        };
        assert_eq!(classify(&m).0, Outcome::Loose);
        let m = Measures {
            settle_shift: 0.008,
            ..held()
        };
        assert_eq!(classify(&m).0, Outcome::Firm);
        let m = Measures {
            settle_turn: 0.3,
            ..held()
        };
        assert!(classify(&m).1.starts_with("slid in the hand"));
        let m = Measures {
            shake_shift: 0.02,
            ..held()
        };
        assert_eq!(classify(&m).0, Outcome::Firm);
        let m = Measures {
            object_rise: 0.01,
            ..held()
        };
        assert!(classify(&m).1.starts_with("not lifted"));
        let m = Measures {
            final_shift: 0.05,
            ..held()
        };
        assert!(classify(&m).1.starts_with("dropped"));
        let m = Measures {
            approach_shift: 0.03,
            ..held()
        };
        assert!(classify(&m).1.starts_with("pushed away"));
        let m = Measures {
            approach_tilt: 0.5,
            ..held()
        };
        assert!(classify(&m).1.starts_with("knocked over"));
        let m = Measures {
            table_depth: 0.01,
            ..held()
        };
        assert!(classify(&m).1.contains("into the table"));
    }
}
