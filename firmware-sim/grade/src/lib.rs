//! Grading of simulated grasps by a rigid-body engine (rapier3d, `enhanced-determinism`).
//!
//! [`grade`] rebuilds one executed grasp as a rigid-body scene and simulates it through:
//!
//! 1. **settle**: the object (dynamic, its convex parts, mass, friction, centre of mass)
//!    settles on the table (fixed) for [`GradeParams::settle`];
//! 2. **approach**: the palm (kinematic) follows the recorded wrist trajectory
//!    ([`HandSample`]s, e.g. the arm's joints through the iiwa's forward kinematics, see
//!    [`palm_pose`]), the knuckle and fingers held at the commanded preshape and opening by
//!    their motors: anything the open hand touches is pushed ([`Push`]);
//! 3. **close**: the fingers close along the SDH's closing motion at the simulator's closing
//!    speed, each on its own motors limited to the torque that gives the commanded grip force
//!    at the pad (capped by the URDF effort limits), and keep pressing where they stall;
//! 4. **lift**: the palm rises to the lift pose (0.5 m/s^2 up to 0.1 m/s), **holds**, and is
//!    **shaken** (horizontal sinusoids along world x, then y);
//! 5. the outcome in the paper's terms comes from the object's motion relative to the palm
//!    ([`classify`](mod@classify) has the rules and thresholds): firm, loose (moved in the hand
//!    during the lift and hold) or failure (not lifted, dropped in the shake, knocked over or
//!    pushed away on approach, the hand driven into the table).
//!
//! Everything is plain data in and out ([`GraspTask`] to [`Grade`], both serde), so the same
//! grading runs in the simulator, the CLI and the browser (the crate builds for
//! `wasm32-unknown-unknown`). rapier runs single-threaded (its `parallel` feature is off) with
//! `enhanced-determinism`: the same task gives the same grade on every machine.
#![warn(missing_docs)]

pub mod classify;
pub mod hand;
pub mod object;
pub mod simulate;

pub use classify::Outcome;
pub use hand::Hand;
pub use object::{convex_parts, ObjectSpec};
pub use simulate::{
    grade, rest_pose, DumpedGrade, Grade, GradeParams, GraspTask, HandSample, Phase, Push, Slip,
    TracePoint, REST_HOLD, REST_SPEED,
};

use protograsp::geometry::Pose;
use protograsp::kinematics::{Chain, FLANGE_TO_PALM};

/// The palm pose (`sdh_palm_link` in the robot base frame) of the iiwa at joints `q`: forward
/// kinematics to the flange, then the adapter plate ([`FLANGE_TO_PALM`]).
pub fn palm_pose(arm: &Chain, q: &[f64]) -> protograsp::Result<Pose> {
    Ok(arm.forward(q)?.mul_pose(&FLANGE_TO_PALM))
}
