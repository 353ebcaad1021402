//! Collision shapes of the iiwa 7's links: one capsule per link, precomputed once from the
//! URDF's collision meshes (`data/robots/kuka-iiwa/meshes/iiwa7/collision/link_K.stl`, placed
//! by the URDF's `<collision><origin>`), in the link's frame. Each capsule encloses every
//! vertex of its mesh (a test re-reads the meshes and checks it): the axis is the best of the
//! principal axis and the link frame's three axes (least volume), the radius the largest
//! distance of a vertex to it, the segment as short as keeps every vertex inside.
//!
//! [`arm_collision`] tests the capsules at a configuration against obstacle points, the table
//! plane and each other (self-collision), and the hand against the arm.
//!
//! # Margins
//!
//! * [`ARM_TABLE_CLEARANCE`]: how far above the table plane every capsule of links 2-7 must
//!   stay (0: the capsules already enclose the meshes, by 1-3 cm on the joint housings).
//! * [`ARM_POINT_MARGIN`]: clearance between the capsules of links 2-7 and obstacle points
//!   (5 mm: depth noise of the snapshot).
//! * Links 0 and 1 stand on the robot's base at the table's height and turn about the
//!   vertical: they are never tested against the table or the snapshot.
//! * Self-collision: link pairs at least three joints apart among links 2-7, and the hand
//!   (a capsule enclosing the open SDH's boxes, [`hand_capsule`]) against links 2-5; their
//!   capsules must not overlap.

use crate::geometry::{DVec3, Obb, Pose};
use crate::spatial::SpatialGrid;
use crate::Result;
use alloc::vec::Vec;

/// A capsule in a link's frame: the points within `radius` of the segment `a`-`b`, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmCapsule {
    /// URDF link name.
    pub link: &'static str,
    /// Segment end, link frame.
    pub a: [f64; 3],
    /// Other segment end, link frame.
    pub b: [f64; 3],
    /// Radius, metres.
    pub radius: f64,
}

/// The iiwa 7's link capsules, `iiwa_link_0` to `iiwa_link_7` (module docs).
pub const IIWA7_CAPSULES: [ArmCapsule; 8] = [
    ArmCapsule {
        link: "iiwa_link_0",
        a: [-0.00653065, 0.000195388, 0.00946661],
        b: [-0.00653065, 0.000195388, 0.0972652],
        radius: 0.124184,
    },
    ArmCapsule {
        link: "iiwa_link_1",
        a: [3.6197e-05, -0.00426757, 0.052497],
        b: [-1.88467e-05, -0.0516338, 0.191828],
        radius: 0.08486,
    },
    ArmCapsule {
        link: "iiwa_link_2",
        a: [-0.000856632, 0.0258536, 0.0462977],
        b: [0.000174311, 0.182995, 0.0366477],
        radius: 0.104651,
    },
    ArmCapsule {
        link: "iiwa_link_3",
        a: [-0.000175432, 0.000106751, 0.0275118],
        b: [-0.000418203, 0.0540523, 0.190572],
        radius: 0.0866911,
    },
    ArmCapsule {
        link: "iiwa_link_4",
        a: [-0.00082366, 0.0264622, 0.0463416],
        b: [0.000150068, 0.183101, 0.037214],
        radius: 0.105217,
    },
    ArmCapsule {
        link: "iiwa_link_5",
        a: [0.000239788, -0.000230108, 0.00662829],
        b: [-0.000660734, 0.078237, 0.167103],
        radius: 0.0757214,
    },
    ArmCapsule {
        link: "iiwa_link_6",
        a: [3.1148e-05, -0.0273008, 0.0556177],
        b: [3.1148e-05, 0.0293874, 0.0556177],
        radius: 0.075822,
    },
    ArmCapsule {
        link: "iiwa_link_7",
        a: [6.91553e-05, -5.16647e-05, 0.00198588],
        b: [6.91553e-05, -5.16647e-05, 0.00664981],
        radius: 0.0520638,
    },
];

/// Clearance every tested link keeps above the table plane, metres (module docs).
pub const ARM_TABLE_CLEARANCE: f64 = 0.0;
/// Clearance between tested links and obstacle points, metres (module docs).
pub const ARM_POINT_MARGIN: f64 = 0.005;
/// First link tested against the table and the snapshot (module docs).
const FIRST_TESTED: usize = 2;

/// What an arm link hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArmObstacle {
    /// The table plane.
    Table,
    /// Obstacle points (the snapshot, the completed object backs, a box).
    Points,
    /// Another link of the arm.
    Link(&'static str),
    /// The hand.
    Hand,
}

/// A collision of an arm link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArmHit {
    /// The link's URDF name.
    pub link: &'static str,
    /// What it hits.
    pub with: ArmObstacle,
}

impl core::fmt::Display for ArmHit {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.with {
            ArmObstacle::Table => write!(f, "{} would go through the table", self.link),
            ArmObstacle::Points => write!(f, "{} would hit the object or the scene", self.link),
            ArmObstacle::Link(l) => write!(f, "{} would hit {l} (self-collision)", self.link),
            ArmObstacle::Hand => write!(f, "{} would hit the hand (self-collision)", self.link),
        }
    }
}

/// A capsule in the base frame.
#[derive(Debug, Clone, Copy)]
struct Placed {
    a: DVec3,
    b: DVec3,
    r: f64,
}

fn v3(p: [f64; 3]) -> DVec3 {
    DVec3::new(p[0], p[1], p[2])
}

/// Distance from `p` to the segment `a`-`b`.
fn point_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let l = ab.length_squared();
    let t = if l > 0.0 {
        ((p - a).dot(ab) / l).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).length()
}

/// Distance between segments `p1`-`q1` and `p2`-`q2` (Ericson, Real-Time Collision
/// Detection, 5.1.9).
pub fn segment_distance(p1: DVec3, q1: DVec3, p2: DVec3, q2: DVec3) -> f64 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    const EPS: f64 = 1e-12;
    let (s, t);
    if a <= EPS && e <= EPS {
        return r.length();
    }
    if a <= EPS {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(d2);
            let den = a * e - b * b;
            let s0 = if den > EPS {
                ((b * f - c * e) / den).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    ((p1 + d1 * s) - (p2 + d2 * t)).length()
}

/// A capsule along the palm's approach axis enclosing the corners of `boxes` (hand boxes in
/// the flange frame): the hand as one shape for the self-collision test.
pub fn hand_capsule(boxes: &[Obb]) -> ArmCapsule {
    let mut corners = Vec::new();
    for b in boxes {
        for i in 0..8 {
            let s = |k: usize| if i & (1 << k) != 0 { 1.0 } else { -1.0 };
            corners.push(
                b.pose
                    .transform_point(DVec3::new(s(0), s(1), s(2)) * b.half),
            );
        }
    }
    let radius = corners
        .iter()
        .map(|c| libm::sqrt(c.x * c.x + c.y * c.y))
        .fold(0.0, f64::max);
    let lo = corners.iter().map(|c| c.z).fold(f64::INFINITY, f64::min);
    let hi = corners
        .iter()
        .map(|c| c.z)
        .fold(f64::NEG_INFINITY, f64::max);
    // Shorten the segment by the radius where that still encloses the ends (flat ends).
    let (a, b) = if hi - lo > 2.0 * radius {
        (lo + radius, hi - radius)
    } else {
        let m = 0.5 * (lo + hi);
        (m, m)
    };
    ArmCapsule {
        link: "sdh",
        a: [0.0, 0.0, a],
        b: [0.0, 0.0, b],
        radius: radius.max(0.5 * (hi - lo)).min(radius + 0.5 * (hi - lo)),
    }
}

/// The first collision of the arm at link poses `links` (from
/// [`crate::kinematics::Chain::link_poses`]: base, links 1-7, tip): its links 2-7 against
/// `points` (within [`ARM_POINT_MARGIN`]) and the table plane `n . x = d`
/// ([`ARM_TABLE_CLEARANCE`]), then self-collision (module docs), the hand's capsule `hand`
/// (flange frame) included when given.
pub fn arm_collision(
    links: &[Pose],
    points: Option<&SpatialGrid>,
    table: Option<(DVec3, f64)>,
    hand: Option<&ArmCapsule>,
) -> Option<ArmHit> {
    let placed: Vec<Placed> = IIWA7_CAPSULES
        .iter()
        .zip(links)
        .map(|(c, p)| Placed {
            a: p.transform_point(v3(c.a)),
            b: p.transform_point(v3(c.b)),
            r: c.radius,
        })
        .collect();
    for (k, c) in placed.iter().enumerate().skip(FIRST_TESTED) {
        let link = IIWA7_CAPSULES[k].link;
        if let Some((n, d)) = table {
            let low = (n.dot(c.a) - d).min(n.dot(c.b) - d) - c.r;
            if low < ARM_TABLE_CLEARANCE {
                return Some(ArmHit {
                    link,
                    with: ArmObstacle::Table,
                });
            }
        }
        if let Some(g) = points {
            let r = c.r + ARM_POINT_MARGIN;
            // The capsule's bounding box, then the exact distance.
            let mid = 0.5 * (c.a + c.b);
            let half = 0.5 * (c.b - c.a).abs() + DVec3::splat(r);
            let bx = Obb {
                pose: Pose::new(crate::geometry::DQuat::IDENTITY, mid),
                half,
            };
            if g.any_in_obb_where(&bx, |x| point_segment(x, c.a, c.b) <= r) {
                return Some(ArmHit {
                    link,
                    with: ArmObstacle::Points,
                });
            }
        }
    }
    for i in FIRST_TESTED..placed.len() {
        for j in (i + 3)..placed.len() {
            let (p, q) = (&placed[i], &placed[j]);
            if segment_distance(p.a, p.b, q.a, q.b) < p.r + q.r {
                return Some(ArmHit {
                    link: IIWA7_CAPSULES[i].link,
                    with: ArmObstacle::Link(IIWA7_CAPSULES[j].link),
                });
            }
        }
    }
    if let (Some(h), Some(tip)) = (hand, links.get(IIWA7_CAPSULES.len())) {
        let (ha, hb) = (tip.transform_point(v3(h.a)), tip.transform_point(v3(h.b)));
        for (k, c) in placed.iter().enumerate().take(6).skip(FIRST_TESTED) {
            if segment_distance(ha, hb, c.a, c.b) < h.radius + c.r {
                return Some(ArmHit {
                    link: IIWA7_CAPSULES[k].link,
                    with: ArmObstacle::Hand,
                });
            }
        }
    }
    None
}

/// [`arm_collision`] at joints `q` of `arm` (the iiwa 7 chain).
pub fn arm_collision_at(
    arm: &crate::kinematics::Chain,
    q: &[f64],
    points: Option<&SpatialGrid>,
    table: Option<(DVec3, f64)>,
    hand: Option<&ArmCapsule>,
) -> Result<Option<ArmHit>> {
    Ok(arm_collision(&arm.link_poses(q)?, points, table, hand))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::feasibility::{feasible, Refusal, World};
    use crate::geometry::DQuat;
    use crate::kinematics::{Chain, IkOptions, Sdh, FLANGE_TO_PALM};

    const ORIGIN_Z: [f64; 8] = [0.0, 0.0075, 0.0, -0.026, 0.0, -0.026, 0.0, -0.0005];

    fn mesh_dir() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../data/robots/kuka-iiwa/meshes/iiwa7/collision")
    }

    /// Every vertex of every vendored collision mesh, placed by the URDF's collision origin,
    /// lies inside its link's capsule; and the capsules are not loose: some vertex lies within
    /// 2 mm of the surface.
    #[test]
    fn capsules_enclose_the_collision_meshes() {
        for (k, c) in IIWA7_CAPSULES.iter().enumerate() {
            let m = crate::io::read_mesh_file(&mesh_dir().join(format!("link_{k}.stl"))).unwrap();
            let (a, b) = (v3(c.a), v3(c.b));
            let mut outermost = 0.0f64;
            for v in &m.vertices {
                let d = point_segment(*v + DVec3::Z * ORIGIN_Z[k], a, b);
                assert!(
                    d <= c.radius + 1e-5,
                    "{}: vertex {v} at {d} > {}",
                    c.link,
                    c.radius
                );
                outermost = outermost.max(d);
            }
            assert!(
                outermost > c.radius - 0.002,
                "{} loose: {outermost}",
                c.link
            );
        }
    }

    /// Closed forms of the segment distance: parallel, crossing, end to end.
    #[test]
    fn segment_distances() {
        let d = segment_distance(DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Y + DVec3::X);
        assert!((d - 1.0).abs() < 1e-12);
        let d = segment_distance(
            DVec3::new(-1.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, -1.0, 0.5),
            DVec3::new(0.0, 1.0, 0.5),
        );
        assert!((d - 0.5).abs() < 1e-12);
        let d = segment_distance(
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(3.0, 0.0, 0.0),
            DVec3::new(4.0, 0.0, 0.0),
        );
        assert!((d - 2.0).abs() < 1e-12);
    }

    /// The evaluation's ready pose is clear of the table at z = 0 and of itself, the open
    /// hand included.
    #[test]
    fn the_ready_pose_is_clear() {
        let arm = Chain::iiwa7().unwrap();
        let sdh = Sdh::new().unwrap();
        let boxes: Vec<Obb> = sdh
            .boxes_at(&sdh.opened_joints(crate::grasp::Preshape::Cylindric, 0.5))
            .unwrap()
            .into_iter()
            .map(|(_, b)| b.transformed(&FLANGE_TO_PALM))
            .collect();
        let hand = hand_capsule(&boxes);
        let q = crate::plan::ready_joints(&arm).unwrap();
        let hit = arm_collision_at(&arm, &q, None, Some((DVec3::Z, 0.0)), Some(&hand)).unwrap();
        assert_eq!(hit, None);
        // The same pose with the table raised to 40 cm: the forearm is in it.
        let hit = arm_collision_at(&arm, &q, None, Some((DVec3::Z, 0.4)), None).unwrap();
        assert!(
            matches!(
                hit,
                Some(ArmHit {
                    with: ArmObstacle::Table,
                    ..
                })
            ),
            "{hit:?}"
        );
    }

    /// A grasp whose hand clears the table but whose arm configuration puts a link through it
    /// is refused by `R` (as [`Refusal::Arm`], the link named by [`arm_collision`]); with the
    /// table lower than the arm it is feasible.
    #[test]
    fn a_grasp_with_the_forearm_through_the_table_is_rejected_in_r() {
        let arm = Chain::iiwa7().unwrap();
        let sdh = Sdh::new().unwrap();
        let boxes: Vec<Obb> = sdh
            .boxes_at(&sdh.opened_joints(
                crate::grasp::Preshape::Parallel,
                crate::kinematics::sdh::DEFAULT_OPENING,
            ))
            .unwrap()
            .into_iter()
            .map(|(_, b)| b)
            .collect();
        let far = SpatialGrid::build(&[DVec3::new(5.0, 5.0, 5.0)], 0.01).unwrap();
        let world = |d: f64| World {
            obstacles: &far,
            table: (DVec3::Z, d),
            arm: &arm,
            ik: IkOptions::default(),
            table_clearance: 0.0,
        };
        let mut tried = 0;
        // Grasps over the table in several approach directions: those whose arm hangs lower
        // than the hand (a low grasp near the robot, the forearm folded down).
        let mut poses = Vec::new();
        for xi in 0..6 {
            for yi in 0..3 {
                for zi in 0..4 {
                    for dir in [
                        DVec3::X,
                        -DVec3::Z,
                        DVec3::Y,
                        -DVec3::Y,
                        DVec3::new(1.0, 0.0, -1.0).normalize(),
                    ] {
                        let p = DVec3::new(
                            0.3 + 0.1 * xi as f64,
                            -0.2 + 0.2 * yi as f64,
                            [0.05, 0.1, 0.2, 0.3][zi],
                        );
                        poses.push(Pose::new(DQuat::from_rotation_arc(DVec3::Z, dir), p));
                    }
                }
            }
        }
        for t in poses {
            if tried >= 3 {
                break;
            }
            let Ok(q) = feasible(&world(-1.0), &boxes, &Pose::IDENTITY, &t, None) else {
                continue;
            };
            let hand_low = boxes
                .iter()
                .map(|b| {
                    b.transformed(&t)
                        .min_signed_distance_to_plane(DVec3::Z, 0.0)
                })
                .fold(f64::INFINITY, f64::min);
            let links = arm.link_poses(&q).unwrap();
            let arm_low = IIWA7_CAPSULES
                .iter()
                .zip(&links)
                .skip(FIRST_TESTED)
                .map(|(c, p)| {
                    p.transform_point(v3(c.a))
                        .z
                        .min(p.transform_point(v3(c.b)).z)
                        - c.radius
                })
                .fold(f64::INFINITY, f64::min);
            if arm_low > hand_low - 0.01 {
                continue;
            }
            tried += 1;
            let d = 0.5 * (arm_low + hand_low);
            assert_eq!(
                feasible(&world(d), &boxes, &Pose::IDENTITY, &t, None),
                Err(Refusal::Arm),
                "table {d}, hand {hand_low}, arm {arm_low}"
            );
            let hit = arm_collision(&links, None, Some((DVec3::Z, d)), None).unwrap();
            assert_eq!(hit.with, ArmObstacle::Table);
            assert!(hit.link.starts_with("iiwa_link_"), "{hit}");
            assert!(feasible(&world(arm_low - 0.01), &boxes, &Pose::IDENTITY, &t, None).is_ok());
        }
        assert!(tried > 0, "no side grasp with the arm below the hand");
    }
}
