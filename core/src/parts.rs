//! Part candidates (paper III-B): object surface cut by box regions of interest in the hand
//! frame.
//!
//! The object mesh is sampled uniformly by area (with normals, seeded), the samples are
//! expressed in the hand frame `sdh_palm_link` (+z is the approach direction), and those inside
//! each of three boxes are kept. The boxes are defined per preshape from the Schunk SDH
//! geometry ([`crate::kinematics::sdh`], from `data/robots/schunk-sdh/sdh_expanded.urdf`): the
//! knuckles stand on the palm top at `z = 0.0745`; at the open preshape the fingertips reach
//! `z = 0.234`; in the parallel preshape the thumb pad is at `x = -0.0666` and the finger pads at
//! `x = +0.0475` (closing meets near `x = -0.0095`), the two fingers at `y = ±0.033`; in the
//! cylindric preshape the three pads lie on a circle of radius 0.0666 m. In metres:
//!
//! | preshape | ROI | x | y | z | what it covers |
//! |---|---|---|---|---|---|
//! | parallel | small | -0.055..0.035 | ±0.035 | 0.09..0.21 | between the pads, one finger pair wide |
//! | parallel | medium | -0.075..0.055 | ±0.06 | 0.075..0.235 | the whole closing volume |
//! | parallel | large | -0.10..0.08 | ±0.10 | 0.06..0.28 | closing volume plus the context around it |
//! | cylindric | small | ±0.045 | ±0.045 | 0.10..0.21 | inside the three-finger circle |
//! | cylindric | medium | ±0.065 | ±0.065 | 0.08..0.235 | the whole closing volume |
//! | cylindric | large | ±0.09 | ±0.09 | 0.06..0.28 | closing volume plus context |
//!
//! Above the fingertips (z > 0.234) the large ROIs keep a little of what lies beyond the
//! grasp, which is what lets the dictionary tell a bottle cap from the top of a can.

use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{Aabb, Pose};
use crate::grasp::{Demo, Preshape};
use crate::mesh::TriMesh;
use crate::rng::Rng;
use alloc::string::String;
use alloc::vec::Vec;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A box region of interest in the hand frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Roi {
    /// `small`, `medium` or `large`.
    pub name: &'static str,
    /// Preshape it belongs to.
    pub preshape: Preshape,
    /// The box in the hand frame.
    pub region: Aabb,
}

fn b(x0: f64, x1: f64, y: f64, z0: f64, z1: f64) -> Aabb {
    Aabb::new(DVec3::new(x0, -y, z0), DVec3::new(x1, y, z1))
}

impl Roi {
    /// The three ROIs of a preshape, small to large (see the module table).
    pub fn standard(preshape: Preshape) -> [Roi; 3] {
        let r = |name, region| Roi {
            name,
            preshape,
            region,
        };
        match preshape {
            Preshape::Parallel => [
                r("small", b(-0.055, 0.035, 0.035, 0.09, 0.21)),
                r("medium", b(-0.075, 0.055, 0.06, 0.075, 0.235)),
                r("large", b(-0.10, 0.08, 0.10, 0.06, 0.28)),
            ],
            Preshape::Cylindric => [
                r("small", b(-0.045, 0.045, 0.045, 0.10, 0.21)),
                r("medium", b(-0.065, 0.065, 0.065, 0.08, 0.235)),
                r("large", b(-0.09, 0.09, 0.09, 0.06, 0.28)),
            ],
        }
    }
}

/// A part candidate: the object surface inside one ROI of one demo, in the hand frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartCandidate {
    /// Index of the demo it comes from.
    pub demo: usize,
    /// Demo identifier.
    pub demo_id: String,
    /// Object mesh path of the demo.
    pub object: String,
    /// ROI name.
    pub roi: String,
    /// Preshape of the demo.
    pub preshape: Preshape,
    /// Grip of the demo.
    pub grip: crate::grasp::Grip,
    /// Preshape opening of the demo, radians.
    #[serde(default = "crate::grasp::default_opening")]
    pub opening: f64,
    /// Surface points and normals in the hand frame.
    pub cloud: PointCloud,
}

/// How candidates are cut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CandidateParams {
    /// Surface sampling density, points per square metre.
    pub density: f64,
    /// At most this many points per candidate (seeded subsample beyond).
    pub max_points: usize,
    /// Seed of the surface sampling.
    pub seed: u64,
}

impl Default for CandidateParams {
    fn default() -> Self {
        // One point per 5 mm^2: a spacing of about 2.2 mm, far below sigma = 1 cm.
        CandidateParams {
            density: 200_000.0,
            max_points: 5000,
            seed: 0,
        }
    }
}

/// Cut the three candidates of a demo from its object mesh.
///
/// Errors when a ROI catches no surface: the object is then not between the fingers.
pub fn candidates(
    demo_index: usize,
    demo: &Demo,
    mesh: &TriMesh,
    params: &CandidateParams,
) -> Result<[PartCandidate; 3]> {
    let sample_seed = Rng::stream(params.seed, &[demo_index as u64]).next_u64();
    let mut cloud = mesh
        .sample_surface_density(params.density, sample_seed)
        .map_err(|e| e.context(alloc::format!("demo {:?}", demo.id)))?;
    cloud.transform(&demo.object_in_hand());
    let rois = Roi::standard(demo.preshape);
    let mut out: Vec<PartCandidate> = Vec::with_capacity(3);
    for (k, roi) in rois.iter().enumerate() {
        let mut idx: Vec<usize> = (0..cloud.len())
            .filter(|&i| roi.region.contains(cloud.points[i]))
            .collect();
        if idx.is_empty() {
            return Err(Error::new(
                ErrorKind::Empty,
                alloc::format!(
                    "demo {:?}: the {} {} ROI contains no object surface (is the object between the fingers?)",
                    demo.id,
                    demo.preshape.name(),
                    roi.name
                ),
            ));
        }
        if idx.len() > params.max_points {
            // Partial Fisher-Yates with a per-candidate stream, then restore order.
            let mut rng = Rng::stream(params.seed, &[demo_index as u64, k as u64, 1]);
            for i in 0..params.max_points {
                let j = i + rng.below(idx.len() - i);
                idx.swap(i, j);
            }
            idx.truncate(params.max_points);
            idx.sort_unstable();
        }
        out.push(PartCandidate {
            demo: demo_index,
            demo_id: demo.id.clone(),
            object: demo.object.clone(),
            roi: String::from(roi.name),
            preshape: demo.preshape,
            grip: demo.grip,
            opening: demo.opening,
            cloud: cloud.select(&idx),
        });
    }
    out.try_into()
        .map_err(|_| Error::new(ErrorKind::Mismatch, "expected three candidates"))
}

/// The part frame of a candidate: origin at the centroid of its points, axes of the hand.
/// Returns `part_to_hand`.
pub fn part_frame(c: &PointCloud) -> Pose {
    Pose::from_translation(c.centroid().unwrap_or(DVec3::ZERO))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rois_nest_and_cut() {
        for p in Preshape::ALL {
            let r = Roi::standard(p);
            for w in r.windows(2) {
                assert!(
                    w[1].region.contains(w[0].region.min) && w[1].region.contains(w[0].region.max)
                );
            }
        }
        // A 9 cm cube centred between the pads: all three ROIs catch surface, the small one
        // only what lies inside it, the medium one all of it.
        let m = TriMesh::cuboid(DVec3::splat(0.045));
        let demo = Demo {
            id: "t".into(),
            object: "cube".into(),
            object_pose: Pose::from_translation(DVec3::new(-0.01, 0.0, 0.155)),
            wrist_pose: Pose::IDENTITY,
            preshape: Preshape::Parallel,
            grip: Default::default(),
            opening: crate::kinematics::sdh::DEFAULT_OPENING,
            note: String::new(),
        };
        let params = CandidateParams {
            max_points: 100_000,
            ..Default::default()
        };
        let c = candidates(0, &demo, &m, &params).unwrap();
        let small = Roi::standard(Preshape::Parallel)[0].region;
        assert!(c[0].cloud.points.iter().all(|p| small.contains(*p)));
        assert!(c[0].cloud.len() < c[1].cloud.len());
        // The medium ROI holds the whole cube: area 6 * 0.09^2 = 0.0486 m^2 at 2e5/m^2.
        assert_eq!(c[1].cloud.len(), 9720);
        assert_eq!(c[2].cloud.len(), 9720);
        // The cap subsamples deterministically.
        let capped = candidates(0, &demo, &m, &CandidateParams::default()).unwrap();
        assert_eq!(capped[1].cloud.len(), 5000);
        assert_eq!(
            capped,
            candidates(0, &demo, &m, &CandidateParams::default()).unwrap()
        );
        // Moving the cube out of the hand empties the ROIs: a clear error.
        let mut far = demo.clone();
        far.object_pose = Pose::from_translation(DVec3::new(0.5, 0.0, 0.0));
        assert_eq!(
            candidates(0, &far, &m, &CandidateParams::default())
                .unwrap_err()
                .kind(),
            ErrorKind::Empty
        );
    }
}
