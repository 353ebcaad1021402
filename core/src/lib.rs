#![doc = include_str!("../README.md")]
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

extern crate alloc;

pub mod cloud;
pub mod cluster;
pub mod density;
pub mod dictionary;
pub mod dissimilarity;
pub mod embedding;
pub mod error;
pub mod fit;
pub mod geometry;
pub mod grasp;
pub mod io;
pub mod learn;
pub mod limits;
pub mod mesh;
pub mod parts;
pub mod perturbation;
pub mod physics;
pub mod plan;
pub mod progress;
pub mod rng;
pub mod similarity;
pub mod teach;

pub use cloud::PointCloud;
pub use error::{Error, ErrorKind, Result};
pub use geometry::{Aabb, Pose};
pub use mesh::TriMesh;
pub mod kinematics;
pub mod render;
pub mod scene;
pub mod snapshot;
pub mod spatial;
pub mod wire;

/// `a()` and `b()`: side by side on the thread pool with std, one after the other without
/// (the same results either way: each closure owns its work).
pub(crate) fn join<A: Send, B: Send>(
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    #[cfg(feature = "std")]
    return rayon::join(a, b);
    #[cfg(not(feature = "std"))]
    (a(), b())
}
