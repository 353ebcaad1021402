//! Grasp physics for the simulator (host build only): finger contacts on the object mesh,
//! friction cones, the object's weight and the lift's inertia decide how a grasp ends. See
//! `firmware-sim/PHYSICS.md` for the model, every threshold and its validation against an
//! independent physics engine (pybullet).
//!
//! * [`lp`]: a small two-phase simplex solver.
//! * [`statics`]: the grasp wrench linear programs (load factor with and without torque
//!   balance, equilibrium squeeze).
//! * [`contact`]: the object model, the hand's link boxes, collision and closing.
//!
//! The judge that ties them to the simulated robot is [`crate::host::judge::PhysicsJudge`].

pub mod contact;
pub mod lp;
pub mod statics;
