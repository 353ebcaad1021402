//! Reachability `R_T(B, S)` of Eq. 6, extended as SPEC section 4 asks: a pose is feasible only
//! when no scene point lies inside the transformed finger, knuckle and palm boxes, no box
//! passes below the table plane, and the arm's inverse kinematics reaches the wrist pose within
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
    /// A hand box crosses below the table plane.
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
    /// Refused by the table plane.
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

/// Test the hand boxes (part frame) at part pose `t` and solve IK for the wrist pose.
/// Returns the joint solution when feasible.
pub fn feasible(
    world: &World<'_>,
    boxes: &[Obb],
    wrist_in_part: &Pose,
    t: &Pose,
) -> Result<Vec<f64>, Refusal> {
    let (n, d) = world.table;
    let placed: Vec<Obb> = boxes.iter().map(|b| b.transformed(t)).collect();
    if placed
        .iter()
        .any(|b| b.min_signed_distance_to_plane(n, d) < world.table_clearance)
    {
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
