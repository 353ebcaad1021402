//! Robot kinematics: URDF serial chains (KUKA LBR iiwa), forward and inverse kinematics, and the Schunk SDH hand.
//!
//! * [`urdf`]: a small URDF reader (links, shapes, joints, limits, mimic).
//! * [`sdh`]: the Schunk SDH hand: [`Preshape`]s, closing motion, finger and palm boxes, the
//!   grasp region, and the flange-to-palm mounting [`FLANGE_TO_PALM`].

pub mod sdh;
pub mod urdf;

pub use sdh::{Preshape, Sdh, FLANGE_TO_PALM};
pub use urdf::Urdf;
