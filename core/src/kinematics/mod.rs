//! Robot kinematics: URDF serial chains (KUKA LBR iiwa), forward and inverse kinematics, and the Schunk SDH hand.
//!
//! * [`urdf`]: a small URDF reader (links, shapes, joints, limits, mimic).
//! * [`chain`]: serial chains between two links of a URDF: forward kinematics, Jacobian, limits;
//!   the default arm [`Chain::iiwa7`].
//! * [`ik`]: inverse kinematics for any chain (damped least squares with limits, restarts and a
//!   reach pre-check): [`Chain::inverse`].
//! * [`sdh`]: the Schunk SDH hand: [`Preshape`]s, closing motion, finger and palm boxes, the
//!   grasp region, and the flange-to-palm mounting [`FLANGE_TO_PALM`].

pub mod arm_shapes;
pub mod chain;
pub mod ik;
pub mod sdh;
pub mod urdf;

pub use chain::{Chain, ChainJoint, JointKind};
pub use ik::{IkOptions, IkSolution};
pub use sdh::{Preshape, Sdh, FLANGE_TO_PALM};
pub use urdf::Urdf;

/// The iiwa 7's home joints (radians): elbow bent, flange pointing down over the table. The
/// simulator and the firmware image start here, and the planner starts from here when it is
/// not told the robot's joints.
pub const HOME: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];
