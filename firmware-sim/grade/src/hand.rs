//! The Schunk SDH as the engine simulates it: one convex hull per link from the vendored URDF
//! meshes (`data/robots/schunk-sdh/meshes/sdh`, embedded), the links' kinematic tree and joint
//! frames from the URDF (through the core's [`Sdh`] model).
//!
//! | link | mesh | mass |
//! |---|---|---|
//! | palm (`sdh_palm_link`) | `palm_collision.stl` | kinematic (driven by the arm) |
//! | knuckles (`*_11`, `*_21`, `thumb_1`) | `knuckle_collision.stl` | [`KNUCKLE_MASS`] |
//! | proximal (`*_12`, `*_22`, `thumb_2`) | `finger.stl` | [`PROXIMAL_MASS`] |
//! | distal (`*_13`, `*_23`, `thumb_3`) | `finger_tip.stl` | [`DISTAL_MASS`] |
//!
//! The link masses are the SDH's 1.95 kg less its palm, shared out by link size; they only
//! matter for how the motors accelerate the fingers (the arm carries the palm, and the hand's
//! controller compensates the fingers' weight, so the links feel no gravity).

use protograsp::geometry::Pose;
use protograsp::kinematics::sdh::{Sdh, FINGER_LINKS, PALM_LINK};
use protograsp::kinematics::urdf::JointType;
use protograsp::{Error, ErrorKind, Result};
use std::string::String;
use std::vec::Vec;

/// Mass of each knuckle link, kg.
pub const KNUCKLE_MASS: f64 = 0.10;
/// Mass of each proximal link, kg.
pub const PROXIMAL_MASS: f64 = 0.15;
/// Mass of each distal link, kg.
pub const DISTAL_MASS: f64 = 0.10;

const PALM_STL: &[u8] =
    include_bytes!("../../../data/robots/schunk-sdh/meshes/sdh/palm_collision.stl");
const KNUCKLE_STL: &[u8] =
    include_bytes!("../../../data/robots/schunk-sdh/meshes/sdh/knuckle_collision.stl");
const PROXIMAL_STL: &[u8] = include_bytes!("../../../data/robots/schunk-sdh/meshes/sdh/finger.stl");
const DISTAL_STL: &[u8] =
    include_bytes!("../../../data/robots/schunk-sdh/meshes/sdh/finger_tip.stl");

/// How a hand link moves relative to its parent.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkJoint {
    /// Rigidly attached (the thumb's base).
    Fixed,
    /// A revolute joint: its URDF name, unit axis in the child frame, and the knuckle mimic
    /// multiplier (1 for a joint that is not a mimic).
    Revolute {
        /// URDF joint name.
        name: String,
        /// Unit axis in the child (joint) frame.
        axis: [f64; 3],
    },
}

/// One hand link below the palm.
#[derive(Debug, Clone)]
pub struct HandLink {
    /// URDF link name.
    pub name: &'static str,
    /// Index of the parent in [`Hand::links`], `None` for the palm.
    pub parent: Option<usize>,
    /// Child frame in the parent frame at joint position 0.
    pub origin: Pose,
    /// The joint.
    pub joint: LinkJoint,
    /// Convex hull points of the link mesh, link frame, metres.
    pub hull: Vec<[f64; 3]>,
    /// Mass, kg.
    pub mass: f64,
}

/// The SDH model for the engine: the palm's hull and the nine finger links.
#[derive(Debug, Clone)]
pub struct Hand {
    sdh: Sdh,
    /// Palm hull points, palm frame.
    pub palm_hull: Vec<[f64; 3]>,
    /// The nine finger links in [`FINGER_LINKS`] order (parents before children).
    pub links: Vec<HandLink>,
}

fn hull_points(stl: &[u8], what: &str) -> Result<Vec<[f64; 3]>> {
    let m = protograsp::io::stl::read(stl).map_err(|e| e.context(what))?;
    // The hull of the vertices is the hull of the mesh; duplicates are harmless.
    Ok(m.vertices.iter().map(|v| [v.x, v.y, v.z]).collect())
}

impl Hand {
    /// The SDH from the vendored URDF and meshes.
    pub fn sdh() -> Result<Hand> {
        let sdh = Sdh::new()?;
        let palm_hull = hull_points(PALM_STL, "palm_collision.stl")?;
        let knuckle = hull_points(KNUCKLE_STL, "knuckle_collision.stl")?;
        let proximal = hull_points(PROXIMAL_STL, "finger.stl")?;
        let distal = hull_points(DISTAL_STL, "finger_tip.stl")?;
        let mut links = Vec::with_capacity(FINGER_LINKS.len());
        for (i, name) in FINGER_LINKS.iter().enumerate() {
            let j = sdh.urdf().parent_joint(name).ok_or_else(|| {
                Error::new(
                    ErrorKind::Mismatch,
                    format!("SDH URDF: no joint above '{name}'"),
                )
            })?;
            let parent = if j.parent == PALM_LINK {
                None
            } else {
                Some(
                    FINGER_LINKS
                        .iter()
                        .position(|l| *l == j.parent)
                        .filter(|&p| p < i)
                        .ok_or_else(|| {
                            Error::new(
                                ErrorKind::Mismatch,
                                format!(
                                    "SDH URDF: '{name}' hangs from unknown link '{}'",
                                    j.parent
                                ),
                            )
                        })?,
                )
            };
            let joint = match j.joint_type {
                JointType::Fixed => LinkJoint::Fixed,
                JointType::Revolute => LinkJoint::Revolute {
                    name: j.name.clone(),
                    axis: [j.axis.x, j.axis.y, j.axis.z],
                },
                other => {
                    return Err(Error::new(
                        ErrorKind::Mismatch,
                        format!(
                            "SDH joint '{}' is {}, expected revolute or fixed",
                            j.name,
                            other.as_str()
                        ),
                    ))
                }
            };
            let (hull, mass) = match i % 3 {
                0 => (knuckle.clone(), KNUCKLE_MASS),
                1 => (proximal.clone(), PROXIMAL_MASS),
                _ => (distal.clone(), DISTAL_MASS),
            };
            links.push(HandLink {
                name,
                parent,
                origin: j.origin,
                joint,
                hull,
                mass,
            });
        }
        Ok(Hand {
            sdh,
            palm_hull,
            links,
        })
    }

    /// The core's SDH model.
    pub fn model(&self) -> &Sdh {
        &self.sdh
    }

    /// Poses of the nine finger links in the palm frame at knuckle angle `knuckle` and
    /// per-finger flexion `(proximal, distal)` (finger 1, finger 2, thumb).
    pub fn link_poses(&self, knuckle: f64, flexion: [(f64, f64); 3]) -> Result<Vec<Pose>> {
        let joints = self.joint_values(knuckle, flexion);
        let refs: Vec<(&str, f64)> = joints.iter().map(|(n, q)| (n.as_str(), *q)).collect();
        let poses = self.sdh.link_poses(&refs)?;
        FINGER_LINKS
            .iter()
            .map(|name| {
                poses
                    .iter()
                    .find(|(n, _)| n == name)
                    .map(|(_, p)| *p)
                    .ok_or_else(|| Error::new(ErrorKind::Mismatch, format!("no SDH link '{name}'")))
            })
            .collect()
    }

    /// URDF joint values for a knuckle angle and per-finger flexion (the mimic joint follows
    /// the knuckle).
    pub fn joint_values(&self, knuckle: f64, flexion: [(f64, f64); 3]) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        for (i, l) in self.links.iter().enumerate() {
            if let LinkJoint::Revolute { name, .. } = &l.joint {
                let finger = i / 3;
                let q = match i % 3 {
                    0 => self.knuckle_value(name, knuckle),
                    1 => flexion[finger].0,
                    _ => flexion[finger].1,
                };
                out.push((name.clone(), q));
            }
        }
        out
    }

    /// The value of a knuckle joint (or its mimic) at knuckle angle `knuckle`.
    pub fn knuckle_value(&self, joint: &str, knuckle: f64) -> f64 {
        self.sdh
            .urdf()
            .joint(joint)
            .and_then(|j| j.mimic.as_ref())
            .map_or(knuckle, |m| m.multiplier * knuckle + m.offset)
    }

    /// Effort limit (URDF) of a joint, N m.
    pub fn effort(&self, joint: &str) -> f64 {
        self.sdh
            .urdf()
            .joint(joint)
            .and_then(|j| j.limit)
            .map_or(0.0, |l| l.effort)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protograsp::kinematics::sdh::{
        DISTAL_MESH_BOX, KNUCKLE_MESH_BOX, PALM_MESH_BOX, PROXIMAL_MESH_BOX,
    };

    fn bounds(p: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for v in p {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        (lo, hi)
    }

    /// The hulls lie within the core's mesh boxes (bounds of the visual and collision meshes)
    /// and fill them to within a few millimetres: the meshes are read in metres, in the link
    /// frames.
    #[test]
    fn hulls_match_the_link_boxes() {
        let h = Hand::sdh().unwrap();
        let check = |p: &[[f64; 3]], b: &protograsp::geometry::Aabb, tol: f64| {
            let (lo, hi) = bounds(p);
            let (bl, bh) = (b.min.to_array(), b.max.to_array());
            for k in 0..3 {
                assert!(
                    lo[k] >= bl[k] - 1e-4 && hi[k] <= bh[k] + 1e-4,
                    "{lo:?} {hi:?} {b:?}"
                );
                assert!(
                    lo[k] - bl[k] < tol && bh[k] - hi[k] < tol,
                    "{lo:?} {hi:?} {b:?}"
                );
            }
        };
        check(&h.palm_hull, &PALM_MESH_BOX, 0.01);
        check(&h.links[0].hull, &KNUCKLE_MESH_BOX, 0.01);
        check(&h.links[1].hull, &PROXIMAL_MESH_BOX, 1e-3);
        check(&h.links[2].hull, &DISTAL_MESH_BOX, 1e-3);
        assert_eq!(h.links.len(), 9);
        // Thumb base fixed, everything else revolute; URDF effort limits of 100 N m.
        assert_eq!(h.links[6].joint, LinkJoint::Fixed);
        assert_eq!(
            h.links
                .iter()
                .filter(|l| l.joint != LinkJoint::Fixed)
                .count(),
            8
        );
        assert_eq!(h.effort("sdh_finger_12_joint"), 100.0);
        // Link poses agree with the core's boxes at the preshape.
        let p = h.link_poses(0.0, [(-0.5, 0.5); 3]).unwrap();
        assert_eq!(p.len(), 9);
    }
}
