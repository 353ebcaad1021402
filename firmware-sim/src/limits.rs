//! Limits the robot side enforces on every command: the table lives in the core
//! ([`protograsp::limits`]) so the host's planner and the controller check one set of values.

pub use protograsp::limits::*;
