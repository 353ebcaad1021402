//! Quasi-static grasp physics: finger contacts on an object model, friction cones, the
//! object's weight and the lift's inertia decide how a grasp ends. The planner's preview
//! ([`crate::plan`]) judges candidates with it on the perceived object; the simulator
//! (`firmware-sim`) grades executed grasps with it on the true mesh. See
//! `firmware-sim/PHYSICS.md` for the model, every threshold and its validation against an
//! independent physics engine (pybullet).
//!
//! * [`lp`]: a small two-phase simplex solver.
//! * [`statics`]: the grasp wrench linear programs (load factor with and without torque
//!   balance, equilibrium squeeze).
//! * [`contact`]: the object model, the hand's link boxes, collision and closing.
//! * [`judge`]: the outcome of a closing (firm, loose, failure) from its statics.

pub mod contact;
pub mod judge;
pub mod lp;
pub mod statics;
