//! Fitting prototypes to a snapshot (paper III-E, Eq. 6-7).

pub mod anneal;
