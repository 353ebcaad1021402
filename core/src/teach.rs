//! Placing and checking demonstrated grasps geometrically (the teaching tool).
//!
//! The paper's teacher placed each object in the hand by teleoperation. protograsp's teaching
//! tool does the geometric part of that: given the object, its pose, the preshape, the
//! approach direction, the closing axis and the point the grasp should centre on, it slides the
//! hand along its approach axis to the deepest pose where no palm or finger box touches the
//! object at the preshape (minus a margin), and then checks the grasp by closing the fingers
//! from the demo's opening ([`Sdh::closing_joints_from`]): each finger's first contact with the object surface is recorded,
//! and a grasp passes when the object lies between the fingers (parallel: the thumb and at least
//! one finger touch; cylindric: all three touch), the touched surfaces oppose (their normals
//! face apart: [`OPPOSING_COSINE`], [`CYLINDRIC_RESULTANT`]; fingertips landing on one top face
//! touch but squeeze nothing) and the palm does not touch.

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{DMat3, Obb, Pose};
use crate::grasp::{Demo, Grip, Preshape};
use crate::kinematics::sdh::Sdh;
use crate::mesh::TriMesh;
use alloc::string::String;
use alloc::vec::Vec;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Object surface samples used by the checks.
pub const CHECK_SAMPLES: usize = 20_000;
/// Clearance kept between the hand boxes and the object when placing, metres.
pub const MARGIN: f64 = 0.004;
/// Points of the object inside a box needed to call it a contact (robust to one stray sample).
const CONTACT_POINTS: usize = 3;
/// Steps of the closing motion.
const CLOSING_STEPS: usize = 50;

/// The hand-frame point a grasp centres on: where the pads meet when closing.
pub fn grasp_centre(preshape: Preshape) -> DVec3 {
    match preshape {
        Preshape::Parallel => DVec3::new(-0.0095, 0.0, 0.155),
        Preshape::Cylindric => DVec3::new(0.0, 0.0, 0.155),
    }
}

/// Outcome of [`check`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoCheck {
    /// Demo id.
    pub id: String,
    /// Object samples inside the palm or a finger box at the preshape (must be 0).
    pub penetrating: usize,
    /// Closing parameter `s` in [0, 1] at the first contact of finger 1, finger 2 and the thumb.
    pub contacts: [Option<f64>; 3],
    /// How well the touched surfaces oppose: parallel, the cosine between the surface normals at
    /// the thumb's contact and at the finger contact facing it most (at most
    /// [`OPPOSING_COSINE`]); cylindric, the length of the mean of the three contacts' normals
    /// (at most [`CYLINDRIC_RESULTANT`]). None when the fingers did not touch.
    #[serde(default)]
    pub opposition: Option<f64>,
    /// Smallest distance from the object to the palm box's front face, metres.
    pub palm_clearance: f64,
    /// Whether every check passed.
    pub ok: bool,
    /// What failed.
    pub problems: Vec<String>,
}

fn hand_points(demo: &Demo, samples: &[DVec3]) -> Vec<DVec3> {
    let t = demo.object_in_hand();
    samples.iter().map(|p| t.transform_point(*p)).collect()
}

/// Check one demo against its object mesh.
pub fn check(demo: &Demo, mesh: &TriMesh, sdh: &Sdh) -> Result<DemoCheck> {
    let s = mesh.sample_surface(CHECK_SAMPLES, 0x7465_6163)?;
    check_points(demo, &s.points, &s.normals.unwrap_or_default(), sdh)
}

/// The most the surface normals at the thumb's and a finger's contacts may agree (cosine) for
/// a parallel grasp to squeeze: about 107 degrees apart. Fingertips that come down on one top
/// face touch surfaces facing the same way, and squeeze nothing.
pub const OPPOSING_COSINE: f64 = -0.3;
/// The longest mean of the three contacts' unit normals of a cylindric grasp: three normals
/// 120 degrees apart average to 0, three parallel ones to 1.
pub const CYLINDRIC_RESULTANT: f64 = 0.7;

fn check_points(demo: &Demo, samples: &[DVec3], normals: &[DVec3], sdh: &Sdh) -> Result<DemoCheck> {
    if normals.len() != samples.len() {
        return Err(Error::new(
            ErrorKind::Mismatch,
            alloc::format!("{}: one normal per object sample is required", demo.id),
        ));
    }
    let pts = hand_points(demo, samples);
    let to_hand = demo.object_in_hand().r;
    let palm = sdh.palm_box();
    let boxes = sdh.finger_boxes_opened(demo.preshape, demo.opening)?;
    let penetrating = pts
        .iter()
        .filter(|p| palm.contains(**p) || boxes.iter().any(|b| b.contains(**p)))
        .count();
    let palm_top = palm.pose.t.z + palm.half.z;
    let palm_clearance = pts
        .iter()
        .filter(|p| p.x.abs() < 0.06 && p.y.abs() < 0.06)
        .map(|p| p.z - palm_top)
        .fold(f64::INFINITY, f64::min);
    let mut contacts = [None; 3];
    // Mean surface normal (hand frame) of the samples each finger first touches.
    let mut contact_normals = [None::<DVec3>; 3];
    for step in 0..=CLOSING_STEPS {
        let s = step as f64 / CLOSING_STEPS as f64;
        let joints = sdh.closing_joints_from(demo.preshape, demo.opening, s)?;
        let bx = sdh.boxes_at(&joints)?;
        for (f, c) in contacts.iter_mut().enumerate() {
            if c.is_some() {
                continue;
            }
            // Proximal and distal links of finger f (the knuckle does not move).
            let inside: Vec<usize> = bx[3 * f + 1..3 * f + 3]
                .iter()
                .flat_map(|(_, b)| (0..pts.len()).filter(|&i| b.contains(pts[i])))
                .collect();
            if inside.len() >= CONTACT_POINTS {
                *c = Some(s);
                let n: DVec3 = inside.iter().map(|&i| to_hand * normals[i]).sum();
                contact_normals[f] = Some(n.normalize_or_zero());
            }
        }
    }
    let mut problems = Vec::new();
    if penetrating > 0 {
        problems.push(alloc::format!(
            "{penetrating} object samples inside the hand at the preshape"
        ));
    }
    let opposition = match demo.preshape {
        Preshape::Parallel => {
            if contacts[2].is_none() || (contacts[0].is_none() && contacts[1].is_none()) {
                problems.push(alloc::format!(
                    "object not between thumb and fingers (contacts f1 {:?}, f2 {:?}, thumb {:?})",
                    contacts[0],
                    contacts[1],
                    contacts[2]
                ));
                None
            } else {
                // The thumb's contact against the finger whose contact opposes it most.
                let t = contact_normals[2].unwrap_or_default();
                let cos = contact_normals[..2]
                    .iter()
                    .flatten()
                    .map(|n| n.dot(t))
                    .fold(f64::INFINITY, f64::min);
                if cos > OPPOSING_COSINE {
                    problems.push(alloc::format!(
                        "the contacts do not oppose: the surfaces the thumb and the fingers touch face {:.0} degrees apart (at least {:.0} needed)",
                        libm::acos(cos.clamp(-1.0, 1.0)).to_degrees(),
                        libm::acos(OPPOSING_COSINE).to_degrees()
                    ));
                }
                Some(cos)
            }
        }
        Preshape::Cylindric => {
            if contacts.iter().any(|c| c.is_none()) {
                problems.push(alloc::format!(
                    "object not between the three fingers (contacts {:?})",
                    contacts
                ));
                None
            } else {
                let mean = contact_normals
                    .iter()
                    .flatten()
                    .copied()
                    .sum::<DVec3>()
                    .length()
                    / 3.0;
                if mean > CYLINDRIC_RESULTANT {
                    problems.push(alloc::format!(
                        "the contacts do not oppose: the three touched surfaces face the same way (mean normal {mean:.2}, at most {CYLINDRIC_RESULTANT})"
                    ));
                }
                Some(mean)
            }
        }
    };
    Ok(DemoCheck {
        id: demo.id.clone(),
        penetrating,
        contacts,
        opposition,
        palm_clearance,
        ok: problems.is_empty(),
        problems,
    })
}

/// A grasp to place: where and how the hand should take the object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// Demo id.
    pub id: String,
    /// Object mesh path (relative to the demo file).
    pub object: String,
    /// Object pose in the world.
    pub object_pose: Pose,
    /// Preshape.
    pub preshape: Preshape,
    /// Which part of the fingers holds the object (default: the pads).
    #[serde(default, skip_serializing_if = "Grip::is_pads")]
    pub grip: Grip,
    /// World point the grasp centres on.
    pub target: [f64; 3],
    /// Approach direction in the world (hand +z).
    pub approach: [f64; 3],
    /// Closing axis in the world (hand +x: from the thumb toward the fingers), made orthogonal
    /// to the approach.
    pub closing_axis: [f64; 3],
    /// Free text.
    #[serde(default)]
    pub note: String,
    /// Height of the table top in the world, when the hand must stay above it: every palm
    /// and finger box at the preshape keeps [`MARGIN`] above the plane `z = table_z` (a top
    /// grasp on a low object, where the deepest pose clear of the object would put the
    /// fingertips through the table). None: no table (the object alone, as in the paper's
    /// teleoperated demonstrations).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table_z: Option<f64>,
    /// How far the fingers open at the preshape, radians (default: the standard 30 degrees;
    /// at most [`MAX_OPENING`](crate::kinematics::sdh::MAX_OPENING)). A pinch across a box
    /// wider than the standard fingers span needs a wider one.
    #[serde(
        default = "crate::grasp::default_opening",
        skip_serializing_if = "crate::grasp::is_default_opening"
    )]
    pub opening: f64,
}

/// Hand orientation from approach (+z) and closing axis (+x).
pub fn hand_rotation(approach: DVec3, closing: DVec3) -> Result<glam::DQuat> {
    let z = approach.normalize_or_zero();
    let x = (closing - z * closing.dot(z)).normalize_or_zero();
    if z == DVec3::ZERO || x == DVec3::ZERO {
        return Err(Error::param(
            "approach and closing axis must be non-zero and not parallel",
        ));
    }
    let y = z.cross(x);
    Ok(Pose::try_from_matrix(DMat3::from_cols(x, y, z), DVec3::ZERO)?.r)
}

/// Place a grasp: the deepest non-penetrating standoff along the approach, then check it.
pub fn place(p: &Placement, mesh: &TriMesh, sdh: &Sdh) -> Result<(Demo, DemoCheck)> {
    let r = hand_rotation(
        DVec3::from_array(p.approach),
        DVec3::from_array(p.closing_axis),
    )?;
    let target = DVec3::from_array(p.target);
    if !target.is_finite() {
        return Err(Error::new(
            ErrorKind::NonFinite,
            alloc::format!("{}: target is not finite", p.id),
        ));
    }
    if p.table_z.is_some_and(|z| !z.is_finite()) {
        return Err(Error::new(
            ErrorKind::NonFinite,
            alloc::format!("{}: table_z is not finite", p.id),
        ));
    }
    let centre = grasp_centre(p.preshape);
    let sampled = mesh.sample_surface(CHECK_SAMPLES, 0x7465_6163)?;
    let normals = sampled.normals.unwrap_or_default();
    let samples = sampled.points;
    let palm = sdh.palm_box();
    let boxes = sdh
        .finger_boxes_opened(p.preshape, p.opening)
        .map_err(|e| Error::param(alloc::format!("{}: {e}", p.id)))?;
    let grown: Vec<_> = core::iter::once(palm)
        .chain(boxes.iter().copied())
        .map(|mut b| {
            b.half += DVec3::splat(MARGIN);
            b
        })
        .collect();
    let make = |offset: f64| -> Demo {
        // Hand point `centre` sits at target + offset along the approach (offset < 0: hand
        // pulled back).
        let wrist_t = target - r * centre + r * DVec3::new(0.0, 0.0, offset);
        Demo {
            id: p.id.clone(),
            object: p.object.clone(),
            object_pose: p.object_pose,
            wrist_pose: Pose::new(r, wrist_t),
            preshape: p.preshape,
            grip: p.grip,
            opening: p.opening,
            note: p.note.clone(),
        }
    };
    let above_table = |d: &Demo| {
        p.table_z.is_none_or(|z| {
            let placed = grown.iter().map(|b| b.transformed(&d.wrist_pose));
            Obb::lowest_above_plane(placed, DVec3::Z, z) >= 0.0
        })
    };
    let clear = |d: &Demo| {
        above_table(d)
            && hand_points(d, &samples)
                .iter()
                .all(|q| grown.iter().all(|b| !b.contains(*q)))
    };
    // Deepest clear offset, scanning from 8 cm deep to 15 cm back in 1 mm steps (with a table,
    // the first pose clear of both: pulling back only lifts a top grasp further off it).
    let mut best = None;
    let mut o = 0.08;
    while o >= -0.15 {
        let d = make(o);
        if clear(&d) {
            best = Some(d);
            break;
        }
        o -= 0.001;
    }
    let demo = best.ok_or_else(|| {
        Error::new(
            ErrorKind::Empty,
            alloc::format!("{}: no non-penetrating standoff along the approach", p.id),
        )
    })?;
    let c = check_points(&demo, &samples, &normals, sdh)?;
    Ok((demo, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sugar-box-sized block lying flat (17.5 x 9 x 4.5 cm) with its bottom on z = 0, and a
    /// top grasp across its 9 cm.
    fn flat_box(table_z: Option<f64>) -> (Placement, TriMesh) {
        let half = DVec3::new(0.0875, 0.045, 0.0225);
        let p = Placement {
            id: "flat".into(),
            object: "block".into(),
            object_pose: Pose::from_translation(DVec3::new(0.6, 0.0, half.z)),
            preshape: Preshape::Parallel,
            grip: Grip::Tips,
            target: [0.6, 0.0, 0.03],
            approach: [0.0, 0.0, -1.0],
            closing_axis: [0.0, 1.0, 0.0],
            note: String::new(),
            table_z,
            opening: crate::kinematics::sdh::DEFAULT_OPENING,
        };
        (p, TriMesh::cuboid(half))
    }

    fn lowest(d: &Demo, sdh: &Sdh) -> f64 {
        let fingers = sdh.finger_boxes_opened(d.preshape, d.opening).unwrap();
        let hand = core::iter::once(sdh.palm_box()).chain(fingers);
        Obb::lowest_above_plane(hand.map(|b| b.transformed(&d.wrist_pose)), DVec3::Z, 0.0)
    }

    #[test]
    fn a_top_grasp_on_a_low_box_keeps_the_hand_above_the_table() {
        let sdh = Sdh::new().unwrap();
        // Without the table the deepest pose clear of the block puts the open fingertips
        // through the table: they straddle the block.
        let (p, mesh) = flat_box(None);
        let (free, _) = place(&p, &mesh, &sdh).unwrap();
        assert!(lowest(&free, &sdh) < 0.0, "{}", lowest(&free, &sdh));
        // With it, the first pose clear of both: MARGIN above the table (1 mm steps), and the
        // closing fingers still find the block between them.
        let (p, mesh) = flat_box(Some(0.0));
        let (demo, check) = place(&p, &mesh, &sdh).unwrap();
        let low = lowest(&demo, &sdh);
        assert!((MARGIN - 1e-9..MARGIN + 0.0011).contains(&low), "{low}");
        assert!(check.ok, "{:?}", check.problems);
        assert_eq!(demo.grip, Grip::Tips);
        // The hand only moved along the approach.
        let d = demo.wrist_pose.t - free.wrist_pose.t;
        assert!(d.x.abs() < 1e-12 && d.y.abs() < 1e-12 && d.z > 0.0, "{d:?}");
    }

    /// A block too wide for the open fingers (cracker-box-sized, 16.4 cm across): the hand
    /// stops with its fingertips over the top face, and closing them touches that face from
    /// both sides. They touch, but they do not oppose: refused.
    #[test]
    fn fingertips_on_one_top_face_do_not_oppose() {
        let sdh = Sdh::new().unwrap();
        let half = DVec3::new(0.1067, 0.082, 0.0359);
        let (mut p, _) = flat_box(Some(0.0));
        p.object_pose = Pose::from_translation(DVec3::new(0.6, 0.0, half.z));
        p.target = [0.6, 0.0, 2.0 * half.z - 0.015];
        let (_, check) = place(&p, &TriMesh::cuboid(half), &sdh).unwrap();
        assert!(check.contacts[2].is_some(), "{check:?}");
        assert!(!check.ok);
        let cos = check.opposition.unwrap();
        assert!(cos > OPPOSING_COSINE, "{cos}");
        assert!(
            check.problems.iter().any(|m| m.contains("do not oppose")),
            "{:?}",
            check.problems
        );
        // The sugar-box-sized block's pinch opposes: its sides face 180 degrees apart.
        let (p, mesh) = flat_box(Some(0.0));
        let (_, check) = place(&p, &mesh, &sdh).unwrap();
        assert!(check.opposition.unwrap() < -0.95, "{check:?}");
    }

    /// The sugar-box-sized block pinched along its 17.6 cm: at the standard opening the
    /// fingers' inner faces are 11 cm apart and the tips come down on the top face; opened
    /// 75 degrees (19.5 cm apart) they pass around it and squeeze its end faces.
    #[test]
    fn a_wider_opening_pinches_a_box_the_standard_fingers_land_on() {
        let sdh = Sdh::new().unwrap();
        let (mut p, mesh) = flat_box(Some(0.0));
        p.closing_axis = [1.0, 0.0, 0.0];
        let (standard, check) = place(&p, &mesh, &sdh).unwrap();
        assert!(!check.ok, "{check:?}");
        assert_eq!(standard.opening, crate::kinematics::sdh::DEFAULT_OPENING);
        p.opening = 75f64.to_radians();
        let (wide, check) = place(&p, &mesh, &sdh).unwrap();
        assert!(check.ok, "{:?}", check.problems);
        assert!(check.opposition.unwrap() < -0.95, "{check:?}");
        assert_eq!(wide.opening, p.opening);
        // The wide hand keeps its margin above the table too.
        let low = lowest(&wide, &sdh);
        assert!((MARGIN - 1e-9..MARGIN + 0.0011).contains(&low), "{low}");
        // An opening the hand cannot reach is refused, naming the grasp.
        p.opening = 2.0;
        let e = place(&p, &mesh, &sdh).unwrap_err();
        assert!(e.to_string().contains("flat"), "{e}");
    }

    #[test]
    fn a_table_that_is_not_a_number_is_refused() {
        let sdh = Sdh::new().unwrap();
        let (p, mesh) = flat_box(Some(f64::NAN));
        let e = place(&p, &mesh, &sdh).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NonFinite);
    }
}
