//! The synthetic grasp tasks whose outcome is known from first principles: shared by
//! `tests/grade.rs` (the engine's grades) and `examples/synthetic_dump.rs` (a physics dump of
//! the same tasks for `scripts/validate_physics.py`, the pybullet replay).
#![allow(dead_code)]

use glam::{DMat3, DQuat, DVec3};
use protograsp::geometry::Pose;
use protograsp::kinematics::sdh::{Preshape, DEFAULT_OPENING};
use protograsp_grade::{GraspTask, HandSample, ObjectSpec};

/// The hand pointing straight down, palm frame at (x, y, h), fingers closing along world x
/// (thumb at -x).
pub fn down(x: f64, y: f64, h: f64) -> Pose {
    let r = DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z);
    Pose::new(DQuat::from_mat3(&r), DVec3::new(x, y, h))
}

/// The eight corners of a box with half extents `half` around the origin: one convex part.
pub fn cuboid(half: DVec3) -> Vec<Vec<[f64; 3]>> {
    let mut p = Vec::new();
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                p.push([sx * half.x, sy * half.y, sz * half.z]);
            }
        }
    }
    vec![p]
}

/// A box standing on the table with its centre at (x, y).
pub fn box_at(half: DVec3, x: f64, y: f64, mass: f64, mu: f64) -> ObjectSpec {
    ObjectSpec {
        parts: cuboid(half),
        pose: Pose::from_translation(DVec3::new(x, y, half.z)),
        mass,
        friction: mu,
        com: None,
    }
}

/// Straight-line approach from `from` to `to` in `secs`, sampled every 10 ms.
pub fn line(from: Pose, to: Pose, secs: f64) -> Vec<HandSample> {
    let n = (secs / 0.01).round() as usize;
    (0..=n)
        .map(|k| {
            let u = k as f64 / n as f64;
            HandSample {
                t: u * secs,
                palm: Pose::new(from.r.slerp(to.r, u), from.t.lerp(to.t, u)),
                knuckle: 0.0,
                opening: DEFAULT_OPENING,
            }
        })
        .collect()
}

/// Descend 16 cm onto the grasp pose, close with 10 N, lift 10 cm.
pub fn task(object: ObjectSpec, at: Pose) -> GraspTask {
    let above = Pose::new(at.r, at.t + DVec3::Z * 0.16);
    GraspTask {
        object,
        approach: line(above, at, 1.0),
        preshape: Preshape::Parallel,
        lift: Pose::new(at.r, at.t + DVec3::Z * 0.1),
        force: 10.0,
    }
}

/// The thumb and finger pads meet at hand x = -0.0095 (world x = 0.6 - 0.0095 for this
/// orientation, thumb on the -x side).
pub const PADS_X: f64 = 0.6 - 0.0095;
/// Half extents of the 5 x 6 x 10 cm box.
pub const BOX: DVec3 = DVec3::new(0.025, 0.03, 0.05);
/// Half extents of the 30 cm bar lying along y.
pub const BAR: DVec3 = DVec3::new(0.025, 0.15, 0.05);
/// Half extents of the box 14 cm across the closing axis (wider than the open hand).
pub const WIDE: DVec3 = DVec3::new(0.07, 0.03, 0.05);

/// The grasp pose of the cases: the hand down at (0.6, 0, 0.28).
pub fn at() -> Pose {
    down(0.6, 0.0, 0.28)
}

/// A 0.3 kg box, mu 0.6, squeezed by the three fingers (10 N) at its centre: firm.
pub fn box_centre() -> GraspTask {
    task(box_at(BOX, PADS_X, 0.0, 0.3, 0.6), at())
}

/// The same box with frictionless pads: the pads cannot carry its weight, not lifted.
pub fn box_frictionless() -> GraspTask {
    task(box_at(BOX, PADS_X, 0.0, 0.3, 0.0), at())
}

/// A 0.6 kg bar, mu 0.5, held 12 cm from its centre of mass: its weight's moment about the
/// pads (0.7 N m) exceeds what the pads' friction resists, it turns (loose or failure).
pub fn bar_end() -> GraspTask {
    task(box_at(BAR, PADS_X, 0.12, 0.6, 0.5), at())
}

/// The same bar held at its centre: firm.
pub fn bar_centre() -> GraspTask {
    task(box_at(BAR, PADS_X, 0.0, 0.6, 0.5), at())
}

/// The open hand sweeping sideways (along y, 1.5 s) at grasp height through a box that does
/// not fit between its fingers: pushed away (failure).
pub fn wide_sweep() -> GraspTask {
    let mut t = task(box_at(WIDE, PADS_X, -0.15, 0.3, 0.6), at());
    t.approach = line(down(0.6, -0.3, 0.28), at(), 1.5);
    t
}

/// What first principles say of a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Truth {
    /// Held without moving in the hand.
    Firm,
    /// Not held.
    Failure,
    /// Loose or failure: it turns in the hand.
    NotFirm,
}

impl Truth {
    /// Lower-case name (`not_firm`: loose or failure).
    pub fn name(self) -> &'static str {
        match self {
            Truth::Firm => "firm",
            Truth::Failure => "failure",
            Truth::NotFirm => "not_firm",
        }
    }
}

/// Every case: name, task, truth.
pub fn cases() -> Vec<(&'static str, GraspTask, Truth)> {
    vec![
        ("box_centre", box_centre(), Truth::Firm),
        ("box_frictionless", box_frictionless(), Truth::Failure),
        ("bar_end", bar_end(), Truth::NotFirm),
        ("bar_centre", bar_centre(), Truth::Firm),
        ("wide_sweep", wide_sweep(), Truth::Failure),
    ]
}
