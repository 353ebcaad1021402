//! Rigid poses, quaternions and boxes.
//!
//! Vectors and quaternions are glam's `f64` types (built with `libm` so every target computes
//! the same bits).

mod aabb;
mod obb;
mod pose;

pub use aabb::Aabb;
pub use glam::{DMat3, DQuat, DVec3};
pub use obb::Obb;
pub use pose::Pose;
