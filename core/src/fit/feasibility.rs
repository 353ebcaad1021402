//! Reachability `R_T(B, S)` of Eq. 6, extended as SPEC section 4 asks: a pose is feasible only
//! when no scene point lies inside the transformed finger, knuckle and palm boxes, no box
//! passes below the table plane (and, for a fingertip pinch, the hand reaches within
//! [`PINCH_TABLE_GAP`] of it), and the arm's inverse kinematics reaches the wrist pose within
//! joint limits with every arm link (links 2-7, [`crate::kinematics::arm_shapes`]) clear of the
//! table plane and the obstacle points. Checks run cheapest first (plane, points, reach test,
//! IK, arm).

use crate::geometry::{Obb, Pose};
use crate::kinematics::{Chain, IkOptions, FLANGE_TO_PALM};
use crate::spatial::SpatialGrid;
use alloc::vec::Vec;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Why a pose was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Refusal {
    /// A hand box crosses below the table plane, or a pinch's hand stays further above it
    /// than [`PINCH_TABLE_GAP`].
    Table,
    /// A scene point lies inside a hand box.
    Collision,
    /// No inverse kinematics solution within joint limits.
    Unreachable,
    /// The arm's solution puts a link through the table or the obstacle points (or into
    /// itself).
    Arm,
}

/// Counts of refusals, for reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Refusals {
    /// Refused by the table plane (a box below it, or a pinch too far above it).
    pub table: u64,
    /// Refused by scene points in the boxes.
    pub collision: u64,
    /// Refused by IK.
    pub unreachable: u64,
    /// Refused by the arm's links.
    #[serde(default)]
    pub arm: u64,
}

impl Refusals {
    /// Count one refusal.
    pub fn add(&mut self, r: Refusal) {
        match r {
            Refusal::Table => self.table += 1,
            Refusal::Collision => self.collision += 1,
            Refusal::Unreachable => self.unreachable += 1,
            Refusal::Arm => self.arm += 1,
        }
    }
    /// Sum of two counts.
    pub fn merged(self, o: Refusals) -> Refusals {
        Refusals {
            table: self.table + o.table,
            collision: self.collision + o.collision,
            unreachable: self.unreachable + o.unreachable,
            arm: self.arm + o.arm,
        }
    }
}

/// What the feasibility test needs of the world.
pub struct World<'a> {
    /// Obstacle points (the scene without the table), base frame.
    pub obstacles: &'a SpatialGrid,
    /// Table plane `n . x = d` (n unit, pointing up), base frame.
    pub table: (DVec3, f64),
    /// The arm, base `iiwa_link_0` to flange `iiwa_link_ee`.
    pub arm: &'a Chain,
    /// IK options.
    pub ik: IkOptions,
    /// Clearance kept above the table, metres.
    pub table_clearance: f64,
}

/// How high above the table the open hand's lowest point may be for a fingertip pinch
/// ([`crate::grasp::Grip::Tips`]), metres. The pinches are taught with the fingertips just
/// above the table (4 mm, [`crate::teach::MARGIN`]): the straight open fingers of the SDH reach
/// about 8 cm past the point where the pads meet, so the same pinch far from the table closes
/// the tips on the upper part of a tall object, or on nothing.
pub const PINCH_TABLE_GAP: f64 = 0.03;

/// Test the hand boxes (part frame) at part pose `t` and solve IK for the wrist pose.
/// Returns the joint solution when feasible. `max_table_gap`: the most the boxes' lowest
/// point may be above the table ([`PINCH_TABLE_GAP`] for a pinch; refused as
/// [`Refusal::Table`]).
pub fn feasible(
    world: &World<'_>,
    boxes: &[Obb],
    wrist_in_part: &Pose,
    t: &Pose,
    max_table_gap: Option<f64>,
) -> Result<Vec<f64>, Refusal> {
    let (n, d) = world.table;
    let placed: Vec<Obb> = boxes.iter().map(|b| b.transformed(t)).collect();
    let lowest = Obb::lowest_above_plane(placed.iter().copied(), n, d);
    if lowest < world.table_clearance || max_table_gap.is_some_and(|g| lowest > g) {
        return Err(Refusal::Table);
    }
    if placed.iter().any(|b| world.obstacles.any_in_obb(b)) {
        return Err(Refusal::Collision);
    }
    let wrist = t.mul_pose(wrist_in_part);
    let flange = wrist.mul_pose(&FLANGE_TO_PALM.inverse());
    if !world.arm.may_reach(&flange) {
        return Err(Refusal::Unreachable);
    }
    let q = world
        .arm
        .inverse(&flange, None, &world.ik)
        .map(|s| s.q)
        .map_err(|_| Refusal::Unreachable)?;
    // The arm itself: a grasp whose arm configuration puts the forearm through the table is
    // no grasp.
    match crate::kinematics::arm_shapes::arm_collision_at(
        world.arm,
        &q,
        Some(world.obstacles),
        Some(world.table),
        None,
    ) {
        Ok(None) => Ok(q),
        _ => Err(Refusal::Arm),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Sdh;

    /// The open parallel hand pointing down (approach -z) with its lowest point `gap` above the
    /// table `z = 0`, over the table in front of the robot.
    fn hand_down(gap: f64) -> (Vec<Obb>, Pose) {
        let sdh = Sdh::new().unwrap();
        let boxes: Vec<Obb> = sdh.finger_boxes(crate::grasp::Preshape::Parallel);
        let r = glam::DQuat::from_rotation_arc(DVec3::Z, -DVec3::Z);
        let turned = Pose::new(r, DVec3::ZERO);
        let low =
            Obb::lowest_above_plane(boxes.iter().map(|b| b.transformed(&turned)), DVec3::Z, 0.0);
        (boxes, Pose::new(r, DVec3::new(0.6, 0.0, gap - low)))
    }

    #[test]
    fn a_pinch_must_close_near_the_table() {
        let arm = Chain::iiwa7().unwrap();
        let far = SpatialGrid::build(&[DVec3::new(5.0, 5.0, 5.0)], 0.01).unwrap();
        let world = World {
            obstacles: &far,
            table: (DVec3::Z, 0.0),
            arm: &arm,
            ik: IkOptions::default(),
            table_clearance: 0.002,
        };
        let gap = Some(PINCH_TABLE_GAP);
        // 1 cm above the table: a pinch as taught, feasible (the arm reaches it).
        let (boxes, t) = hand_down(0.01);
        assert!(feasible(&world, &boxes, &Pose::IDENTITY, &t, gap).is_ok());
        // 10 cm above: a wrapping grasp may be there, a pinch may not.
        let (boxes, t) = hand_down(0.10);
        assert!(feasible(&world, &boxes, &Pose::IDENTITY, &t, None).is_ok());
        assert_eq!(
            feasible(&world, &boxes, &Pose::IDENTITY, &t, gap),
            Err(Refusal::Table)
        );
        // Through the table: refused either way.
        let (boxes, t) = hand_down(-0.01);
        assert_eq!(
            feasible(&world, &boxes, &Pose::IDENTITY, &t, gap),
            Err(Refusal::Table)
        );
        assert_eq!(
            feasible(&world, &boxes, &Pose::IDENTITY, &t, None),
            Err(Refusal::Table)
        );
    }
}
