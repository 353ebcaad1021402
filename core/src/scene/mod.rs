//! Benchmark scenes drawn from a pool of objects: convex hulls, stable resting faces, the
//! table area the arm reaches, and the seeded drawing of objects, poses, cameras, masses and
//! frictions ([`generate()`]).

pub mod generate;
pub mod hull;
pub mod reach;
pub mod rest;

pub use generate::{
    generate, CameraParams, GenParams, Placement, Pool, PoolObject, Prepared, Scene, Skipped, Split,
};
pub use hull::ConvexHull;
pub use reach::{Approach, Workspace};
pub use rest::{resting_faces, RestParams, RestingFace};
