//! The Schunk SDH three-finger hand: preshapes, closing motion, finger and palm boxes, and the
//! grasp region, all in the hand frame.
//!
//! # Hand frame
//!
//! The hand frame is the URDF link `sdh_palm_link`: origin at the base of the palm, `+z` the
//! approach direction out of the palm (`sdh_grasp_link` sits at `z = 0.15`). The palm's top face
//! is at `z = 0.0743`; the three finger bases (knuckles) stand on it at `z = 0.0745`, on a circle
//! of radius 0.0381 m about the z axis: finger 1 at `(0.01905, 0.033)` (60 degrees), finger 2 at
//! `(0.01905, -0.033)` (-60 degrees), the thumb at `(-0.03811, 0)` (180 degrees).
//!
//! # Joints, read from the URDF
//!
//! * `sdh_knuckle_joint` turns finger 1 about `+z`; `sdh_finger_21_joint` mimics it (multiplier 1)
//!   about `-z`, so the two fingers turn symmetrically. The thumb's base is fixed.
//! * Each finger has a proximal (`*_12`, `*_22`, `thumb_2`) and a distal (`*_13`, `*_23`,
//!   `thumb_3`) flexion joint about the link's `+y`. Finger links are rotated 180 degrees about z
//!   at knuckle 0, so for all three fingers a **positive flexion angle closes** the finger
//!   (moves it toward the hand axis) and a negative one opens it.
//! * Knuckle 0 ([`Preshape::Parallel`]): fingers 1 and 2 close along `-x`, side by side at
//!   `y = +-0.033`, facing the thumb, which closes along `+x`.
//! * Knuckle 60 degrees ([`Preshape::Cylindric`]): finger 1 closes toward 240 degrees, finger 2
//!   toward 120 degrees and the thumb toward 0 degrees: each finger closes toward the axis from
//!   its base at 60, -60 and 180 degrees, three fingers 120 degrees apart.
//!
//! # Preshape flexion: proximal -30 degrees, distal +30 degrees
//!
//! Both preshapes open every finger with the proximal joint at [`PRESHAPE_PROXIMAL`] = -30
//! degrees and the distal joint at [`PRESHAPE_DISTAL`] = +30 degrees, so the distal links stand
//! parallel to the approach axis with their pads facing the axis. The proximal link (0.0865 m
//! between joint axes) then moves each distal joint `0.0865 sin 30 = 0.0433` m outward, and the
//! pad face lies 0.01485 m inside the distal link axis (mesh bounds below):
//!
//! * parallel: thumb pad at `x = -0.0666`, finger pads at `x = 0.0475`: an aperture of 0.114 m,
//!   enough to surround a 10 cm object with 7 mm to spare on each side;
//! * cylindric: the three pads on a circle of radius 0.0666 m (0.133 m diameter).
//!
//! Fingertips (the top of the distal links) are then at `z = 0.2344`.
//!
//! # Closing motion
//!
//! [`Sdh::closing_joints`] interpolates linearly in joint space, `q(s) = (1 - s) q_pre + s
//! q_closed` for `s` in `[0, 1]`, with the knuckle held. The closed flexion is proximal 0 and
//! distal [`CLOSED_DISTAL_PARALLEL`] = 25 degrees (parallel: the thumb's and the fingers' tip
//! centres meet at `x = -0.0095`, the pads interleave, as the thumb passes between the two
//! fingers) or [`CLOSED_DISTAL_CYLINDRIC`] = 20 degrees (cylindric: the three pads meet at the
//! axis). A simulator moves along `s` until the fingers touch the object.
//!
//! # Boxes
//!
//! Boxes are the axis-aligned bounds, in each link's frame, of the union of the link's visual
//! and collision STL meshes, rounded outward to 0.01 mm (checked against the vendored STL files
//! in the tests):
//!
//! | link | mesh | min (m) | max (m) | size (m) |
//! |---|---|---|---|---|
//! | palm | `palm.stl`, `palm_collision.stl` | (-0.06696, -0.06153, -0.00291) | (0.04705, 0.06191, 0.07431) | 0.1140 x 0.1234 x 0.0772 |
//! | knuckle (`*_11`, `*_21`, `thumb_1`) | `knuckle.stl`, `knuckle_collision.stl` | (-0.02246, -0.02246, -0.00101) | (0.02246, 0.02653, 0.03051) | 0.0449 x 0.0490 x 0.0315 |
//! | proximal (`*_12`, `*_22`, `thumb_2`) | `finger.stl` | (-0.01400, -0.01391, -0.01387) | (0.01530, 0.01391, 0.10037) | 0.0293 x 0.0278 x 0.1142 |
//! | distal (`*_13`, `*_23`, `thumb_3`) | `finger_tip.stl` | (-0.01398, -0.01391, -0.01401) | (0.01486, 0.01746, 0.06851) | 0.0288 x 0.0314 x 0.0825 |
//!
//! # Grasp region
//!
//! [`Sdh::grasp_region`] is the box of space between the finger pads at the preshape, from the
//! palm's top face (`z = 0.0743`) to the fingertips (`z = 0.2344`):
//!
//! * parallel: `x` from the thumb pad to the finger pads, `y` across the two fingers' distal
//!   links: `[-0.0666, 0.0475] x [-0.0505, 0.0505] x [0.0743, 0.2344]` (the finger boxes are
//!   asymmetric in y; the region takes the wider side on both, so it is centred on y = 0);
//! * cylindric: the square circumscribing the pads' circle (radius 0.0666):
//!   `[-0.0666, 0.0666]^2 x [0.0743, 0.2344]`.
//!
//! The proximal links lean outward from their bases, so the free width between them grows from
//! about 2 cm at `z = 0.09` to the full aperture at the distal joints (`z = 0.166`): an object
//! 10 cm wide sits between the distal links, and the region's lower part is where narrower
//! parts (handles, rims, caps) go.

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{Aabb, Obb, Pose};
use crate::kinematics::urdf::{JointType, Urdf};
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;
use glam::{DQuat, DVec3};

/// The vendored SDH URDF.
pub const SDH_URDF: &str = include_str!("../../../data/robots/schunk-sdh/sdh_expanded.urdf");

/// Thickness of the flange adapter plate between the arm's flange (`iiwa_link_ee`) and the
/// SDH palm base (`sdh_palm_link`): 3 cm.
pub const ADAPTER_THICKNESS: f64 = 0.03;

/// Pose of the hand frame `sdh_palm_link` in the arm's flange frame `iiwa_link_ee`: a 3 cm
/// adapter plate along the flange's `+z`, no rotation, so the approach direction is the flange
/// axis. (The palm mesh reaches 2.9 mm below its frame origin, into the plate's recess.)
pub const FLANGE_TO_PALM: Pose = Pose {
    r: DQuat::IDENTITY,
    t: DVec3::new(0.0, 0.0, ADAPTER_THICKNESS),
};

/// Name of the hand frame link.
pub const PALM_LINK: &str = "sdh_palm_link";

/// Preshape proximal flexion, radians (-30 degrees: fingers open).
pub const PRESHAPE_PROXIMAL: f64 = -core::f64::consts::FRAC_PI_6;
/// Preshape distal flexion, radians (+30 degrees: distal links parallel to the approach axis).
pub const PRESHAPE_DISTAL: f64 = core::f64::consts::FRAC_PI_6;
/// Opening of the preshape, radians: how far the proximal links stand open before the hand
/// closes (the proximal flexion is `-opening`, the distal `+opening`, so the distal links stay
/// parallel to the approach axis). The standard opening is 30 degrees, the one the
/// demonstrations, the learning and the fit use; the robot may open wider for a large object
/// (see [`Sdh::closing_joints_from`]).
pub const DEFAULT_OPENING: f64 = -PRESHAPE_PROXIMAL;
/// Widest opening the robot side accepts, radians (80 degrees: the proximal joints' limit is
/// 90).
pub const MAX_OPENING: f64 = 80.0 * core::f64::consts::PI / 180.0;
/// Closed proximal flexion, radians (both preshapes).
pub const CLOSED_PROXIMAL: f64 = 0.0;
/// Closed distal flexion of the parallel preshape, radians (25 degrees).
pub const CLOSED_DISTAL_PARALLEL: f64 = 25.0 * core::f64::consts::PI / 180.0;
/// Closed distal flexion of the cylindric preshape, radians (20 degrees).
pub const CLOSED_DISTAL_CYLINDRIC: f64 = 20.0 * core::f64::consts::PI / 180.0;

/// The thumb's grip in the parallel preshape, in units of a finger's: it opposes both fingers
/// and presses with their sum, so that the presses balance. The simulated SDH's motors
/// (`protograsp-grade`) press so, through [`grip_share`].
pub const THUMB_BALANCE: f64 = 2.0;

/// The force finger `finger` (0 finger 1, 1 finger 2, 2 thumb) presses with in `preshape`, in
/// units of the commanded grip force: [`THUMB_BALANCE`] for the thumb of the parallel
/// preshape, where it opposes the two fingers; 1 otherwise (the cylindric preshape's three
/// fingers stand 120 degrees apart and press alike).
pub fn grip_share(preshape: crate::grasp::Preshape, finger: usize) -> f64 {
    match (preshape, finger) {
        (crate::grasp::Preshape::Parallel, 2) => THUMB_BALANCE,
        _ => 1.0,
    }
}

/// The SDH's revolute joints, URDF names: knuckle, its mimic, then proximal and distal of
/// finger 1, finger 2 and the thumb.
pub const JOINTS: [&str; 8] = [
    "sdh_knuckle_joint",
    "sdh_finger_21_joint",
    "sdh_finger_12_joint",
    "sdh_finger_13_joint",
    "sdh_finger_22_joint",
    "sdh_finger_23_joint",
    "sdh_thumb_2_joint",
    "sdh_thumb_3_joint",
];

const PROXIMAL_JOINTS: [&str; 3] = [
    "sdh_finger_12_joint",
    "sdh_finger_22_joint",
    "sdh_thumb_2_joint",
];
const DISTAL_JOINTS: [&str; 3] = [
    "sdh_finger_13_joint",
    "sdh_finger_23_joint",
    "sdh_thumb_3_joint",
];

/// The finger links, in the order of [`Sdh::finger_boxes`]: knuckle, proximal, distal of
/// finger 1, finger 2, thumb.
pub const FINGER_LINKS: [&str; 9] = [
    "sdh_finger_11_link",
    "sdh_finger_12_link",
    "sdh_finger_13_link",
    "sdh_finger_21_link",
    "sdh_finger_22_link",
    "sdh_finger_23_link",
    "sdh_thumb_1_link",
    "sdh_thumb_2_link",
    "sdh_thumb_3_link",
];

/// The distal links (fingertips) of finger 1, finger 2, thumb.
pub const DISTAL_LINKS: [&str; 3] = [
    "sdh_finger_13_link",
    "sdh_finger_23_link",
    "sdh_thumb_3_link",
];

/// Palm mesh bounds in `sdh_palm_link` (see the module docs).
pub const PALM_MESH_BOX: Aabb = Aabb {
    min: DVec3::new(-0.06696, -0.06153, -0.00291),
    max: DVec3::new(0.04705, 0.06191, 0.07431),
};
/// Knuckle mesh bounds in `sdh_*_11_link`, `sdh_*_21_link`, `sdh_thumb_1_link`.
pub const KNUCKLE_MESH_BOX: Aabb = Aabb {
    min: DVec3::new(-0.02246, -0.02246, -0.00101),
    max: DVec3::new(0.02246, 0.02653, 0.03051),
};
/// Proximal finger mesh bounds (`finger.stl`) in `sdh_*_12_link`, `sdh_*_22_link`, `sdh_thumb_2_link`.
pub const PROXIMAL_MESH_BOX: Aabb = Aabb {
    min: DVec3::new(-0.01400, -0.01391, -0.01387),
    max: DVec3::new(0.01530, 0.01391, 0.10037),
};
/// Distal finger mesh bounds (`finger_tip.stl`) in `sdh_*_13_link`, `sdh_*_23_link`, `sdh_thumb_3_link`.
pub const DISTAL_MESH_BOX: Aabb = Aabb {
    min: DVec3::new(-0.01398, -0.01391, -0.01401),
    max: DVec3::new(0.01486, 0.01746, 0.06851),
};

/// Top of the palm (where the knuckles stand), z in the hand frame.
pub const PALM_TOP_Z: f64 = 0.0743;

pub use crate::grasp::Preshape;

/// Hand geometry of each preshape.
impl Preshape {
    /// Knuckle joint angle, radians.
    pub fn knuckle(self) -> f64 {
        match self {
            Preshape::Parallel => 0.0,
            Preshape::Cylindric => core::f64::consts::FRAC_PI_3,
        }
    }

    /// Closed distal flexion, radians.
    pub fn closed_distal(self) -> f64 {
        match self {
            Preshape::Parallel => CLOSED_DISTAL_PARALLEL,
            Preshape::Cylindric => CLOSED_DISTAL_CYLINDRIC,
        }
    }

    fn index(self) -> usize {
        match self {
            Preshape::Parallel => 0,
            Preshape::Cylindric => 1,
        }
    }
}

/// Check a preshape opening (radians): finite and in `[0, MAX_OPENING]`.
pub fn check_opening(opening: f64) -> Result<()> {
    if opening.is_finite() && (0.0..=MAX_OPENING).contains(&opening) {
        Ok(())
    } else {
        Err(Error::param(format!(
            "hand opening must be in [0, {MAX_OPENING:.3}] rad, got {opening}"
        )))
    }
}

/// Proximal and distal flexion (radians) at closure `s` (clamped to `[0, 1]`) of the closing
/// motion of `preshape` from the fingers opened `opening` radians: proximal from `-opening` to
/// [`CLOSED_PROXIMAL`], distal from `opening` to the preshape's closed flexion, linear in `s`.
pub fn closing_flexion(preshape: Preshape, opening: f64, s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (
        -opening + s * (CLOSED_PROXIMAL + opening),
        opening + s * (preshape.closed_distal() - opening),
    )
}

/// The seven joints a hand configuration sets, in the order of the arrays the closing
/// search passes ([`Sdh::finger_link_pose`]): the knuckle, then the proximal and distal
/// joints of finger 1, finger 2 and the thumb (`sdh_finger_21_joint` mimics the knuckle).
pub const HAND_INPUTS: [&str; 7] = [
    JOINTS[0], JOINTS[2], JOINTS[3], JOINTS[4], JOINTS[5], JOINTS[6], JOINTS[7],
];

/// Where a joint on a finger link's chain takes its position from.
#[derive(Debug, Clone, Copy)]
enum Source {
    /// A fixed joint.
    Fixed,
    /// Entry `i` of [`HAND_INPUTS`].
    Input(usize),
    /// `multiplier * input + offset` (a URDF mimic joint).
    Mimic(usize, f64, f64),
}

/// One joint of a finger link's chain from the palm: type, origin, axis, position source.
type ChainJoint = (JointType, Pose, DVec3, Source);

/// The mesh box of finger link `i` ([`FINGER_LINKS`] order): knuckle, proximal, distal per finger.
pub fn link_mesh_box(i: usize) -> Aabb {
    match i % 3 {
        0 => KNUCKLE_MESH_BOX,
        1 => PROXIMAL_MESH_BOX,
        _ => DISTAL_MESH_BOX,
    }
}

/// The SDH hand model (from its URDF) with the boxes and regions of both preshapes cached.
#[derive(Debug, Clone)]
pub struct Sdh {
    urdf: Urdf,
    boxes: [Vec<Obb>; 2],
    regions: [Aabb; 2],
    /// The joints from the palm to each finger link ([`FINGER_LINKS`] order): the closing
    /// search poses one link thousands of times, without walking the URDF by name.
    chains: [Vec<ChainJoint>; 9],
}

impl Sdh {
    /// The hand from the vendored URDF (`data/robots/schunk-sdh/sdh_expanded.urdf`, embedded).
    pub fn new() -> Result<Sdh> {
        Self::from_urdf(Urdf::parse(SDH_URDF)?)
    }

    /// The hand from a parsed SDH URDF, which must have the joints [`JOINTS`] (revolute), the
    /// links [`FINGER_LINKS`] below [`PALM_LINK`], and `sdh_finger_21_joint` mimicking the knuckle.
    pub fn from_urdf(urdf: Urdf) -> Result<Sdh> {
        for j in JOINTS {
            match urdf.joint(j) {
                Some(x) if x.joint_type == JointType::Revolute => {}
                Some(x) => {
                    return Err(Error::new(
                        ErrorKind::Mismatch,
                        format!(
                            "SDH joint '{j}' is {}, expected revolute",
                            x.joint_type.as_str()
                        ),
                    ))
                }
                None => {
                    return Err(Error::new(
                        ErrorKind::Mismatch,
                        format!("SDH URDF has no joint '{j}'"),
                    ))
                }
            }
        }
        match urdf.joint(JOINTS[1]).and_then(|j| j.mimic.as_ref()) {
            Some(m) if m.joint == JOINTS[0] => {}
            _ => {
                return Err(Error::new(
                    ErrorKind::Mismatch,
                    "SDH joint 'sdh_finger_21_joint' must mimic 'sdh_knuckle_joint'",
                ))
            }
        }
        let mut chains: [Vec<ChainJoint>; 9] = Default::default();
        for (chain, l) in chains.iter_mut().zip(FINGER_LINKS) {
            let path = urdf
                .path(PALM_LINK, l)
                .map_err(|e| Error::new(ErrorKind::Mismatch, e.message()).context("SDH URDF"))?;
            for j in path {
                let input = |n: &str| HAND_INPUTS.iter().position(|i| *i == n);
                let source = match (&j.mimic, input(&j.name)) {
                    _ if !j.joint_type.is_movable() => Source::Fixed,
                    (Some(m), _) => match input(&m.joint) {
                        Some(i) => Source::Mimic(i, m.multiplier, m.offset),
                        None => {
                            return Err(Error::new(
                                ErrorKind::Mismatch,
                                format!(
                                    "SDH joint '{}' mimics '{}', which is not a hand joint",
                                    j.name, m.joint
                                ),
                            ))
                        }
                    },
                    (None, Some(i)) => Source::Input(i),
                    (None, None) => {
                        return Err(Error::new(
                            ErrorKind::Mismatch,
                            format!(
                                "SDH joint '{}' on the way to {l} is not a hand joint",
                                j.name
                            ),
                        ))
                    }
                };
                chain.push((j.joint_type, j.origin, j.axis, source));
            }
        }
        let mut sdh = Sdh {
            urdf,
            boxes: [Vec::new(), Vec::new()],
            regions: [Aabb::EMPTY; 2],
            chains,
        };
        for p in Preshape::ALL {
            let joints = sdh.hand_joints(p);
            let boxes: Vec<Obb> = sdh.boxes_at(&joints)?.into_iter().map(|(_, b)| b).collect();
            sdh.regions[p.index()] = region(p, &boxes);
            sdh.boxes[p.index()] = boxes;
        }
        Ok(sdh)
    }

    /// The parsed URDF.
    pub fn urdf(&self) -> &Urdf {
        &self.urdf
    }

    /// The pose of finger link `i` ([`FINGER_LINKS`] order) in the palm frame with the hand
    /// joints at `q` ([`HAND_INPUTS`] order): the pose [`Sdh::link_poses`] gives that link,
    /// bit for bit, without the rest of the hand.
    pub fn finger_link_pose(&self, i: usize, q: &[f64; 7]) -> Result<Pose> {
        let chain = self.chains.get(i).ok_or_else(|| {
            Error::param(format!(
                "finger link {i}: the SDH has {}",
                FINGER_LINKS.len()
            ))
        })?;
        if let Some(k) = q.iter().position(|v| !v.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                format!(
                    "joint '{}': position {} is not finite",
                    HAND_INPUTS[k], q[k]
                ),
            ));
        }
        let mut pose = Pose::IDENTITY;
        for &(ty, origin, axis, source) in chain {
            let v = match source {
                Source::Fixed => 0.0,
                Source::Input(k) => q[k],
                Source::Mimic(k, multiplier, offset) => multiplier * q[k] + offset,
            };
            pose = pose.mul_pose(&crate::kinematics::urdf::motion(ty, origin, axis, v));
        }
        Ok(pose)
    }

    /// A point on the axis of the joint that hand input `input` ([`HAND_INPUTS`] order)
    /// drives on the way to finger link `i` ([`FINGER_LINKS`] order), palm frame, with the
    /// hand joints at `q`: None when no joint on that way moves with the input. The closing
    /// search bounds how far a link can move with it (a point at distance `r` from the axis
    /// moves at most `r` times the angle). An error when the input drives that way through a
    /// mimic or a prismatic joint, where no such bound holds.
    pub fn input_axis_point(&self, i: usize, input: usize, q: &[f64; 7]) -> Result<Option<DVec3>> {
        let chain = self.chains.get(i).ok_or_else(|| {
            Error::param(format!(
                "finger link {i}: the SDH has {}",
                FINGER_LINKS.len()
            ))
        })?;
        let mut pose = Pose::IDENTITY;
        let mut found = None;
        for &(ty, origin, axis, source) in chain {
            let v = match source {
                Source::Fixed => 0.0,
                Source::Input(k) => q[k],
                Source::Mimic(k, multiplier, offset) => {
                    if k == input {
                        return Err(Error::new(
                            ErrorKind::Mismatch,
                            format!("hand input {input} drives link {i} through a mimic joint"),
                        ));
                    }
                    multiplier * q[k] + offset
                }
            };
            pose = pose.mul_pose(&crate::kinematics::urdf::motion(ty, origin, axis, v));
            if matches!(source, Source::Input(k) if k == input) {
                if !matches!(ty, JointType::Revolute | JointType::Continuous) || found.is_some() {
                    return Err(Error::new(
                        ErrorKind::Mismatch,
                        format!(
                            "hand input {input} drives link {i} other than by one revolute joint"
                        ),
                    ));
                }
                // A revolute joint turns its frame about an axis through the frame's origin.
                found = Some(pose.t);
            }
        }
        Ok(found)
    }

    /// The box of finger link `i` ([`FINGER_LINKS`] order) in the palm frame at joints `q`
    /// ([`HAND_INPUTS`] order): the box [`Sdh::boxes_at`] gives that link.
    pub fn finger_link_box(&self, i: usize, q: &[f64; 7]) -> Result<Obb> {
        let mesh = link_mesh_box(i);
        Ok(Obb::from_aabb(&mesh).transformed(&self.finger_link_pose(i, q)?))
    }

    fn joints_with(&self, knuckle: f64, proximal: f64, distal: f64) -> Vec<(&'static str, f64)> {
        let mimic = self
            .urdf
            .joint(JOINTS[1])
            .and_then(|j| j.mimic.as_ref())
            .map_or(knuckle, |m| m.multiplier * knuckle + m.offset);
        let mut out = Vec::with_capacity(JOINTS.len());
        out.push((JOINTS[0], knuckle));
        out.push((JOINTS[1], mimic));
        for (p, d) in PROXIMAL_JOINTS.iter().zip(DISTAL_JOINTS.iter()) {
            out.push((*p, proximal));
            out.push((*d, distal));
        }
        // Order as in JOINTS.
        out.sort_by_key(|(n, _)| JOINTS.iter().position(|j| j == n));
        out
    }

    /// Every SDH revolute joint (URDF names, [`JOINTS`] order) at the preshape.
    pub fn hand_joints(&self, preshape: Preshape) -> Vec<(&'static str, f64)> {
        self.joints_with(preshape.knuckle(), PRESHAPE_PROXIMAL, PRESHAPE_DISTAL)
    }

    /// Every SDH revolute joint at the preshape opened by `opening` radians
    /// ([`DEFAULT_OPENING`] gives [`hand_joints`](Self::hand_joints)).
    pub fn opened_joints(&self, preshape: Preshape, opening: f64) -> Vec<(&'static str, f64)> {
        self.joints_with(preshape.knuckle(), -opening, opening)
    }

    /// Every SDH revolute joint at the end of the closing motion of `preshape`.
    pub fn closed_joints(&self, preshape: Preshape) -> Vec<(&'static str, f64)> {
        self.joints_with(
            preshape.knuckle(),
            CLOSED_PROXIMAL,
            preshape.closed_distal(),
        )
    }

    /// The closing motion: joints at `s` in `[0, 1]` (0 = preshape, 1 = closed), linear in
    /// joint space with the knuckle held.
    pub fn closing_joints(&self, preshape: Preshape, s: f64) -> Result<Vec<(&'static str, f64)>> {
        self.closing_joints_from(preshape, DEFAULT_OPENING, s)
    }

    /// The closing motion from the preshape opened by `opening` radians (in
    /// `[0, MAX_OPENING]`): proximal from `-opening` to [`CLOSED_PROXIMAL`], distal from
    /// `opening` to the preshape's closed flexion, linear in `s`. A wider opening lets the
    /// fingers pass around a larger object; the closed hand is the same.
    pub fn closing_joints_from(
        &self,
        preshape: Preshape,
        opening: f64,
        s: f64,
    ) -> Result<Vec<(&'static str, f64)>> {
        if !s.is_finite() || !(0.0..=1.0).contains(&s) {
            return Err(Error::param(format!(
                "closing parameter s must be in [0, 1], got {s}"
            )));
        }
        check_opening(opening)?;
        let (proximal, distal) = closing_flexion(preshape, opening, s);
        Ok(self.joints_with(preshape.knuckle(), proximal, distal))
    }

    /// Check joint positions against the URDF limits; the error names the joint and the limit.
    pub fn check_limits(&self, joints: &[(&str, f64)]) -> Result<()> {
        for (n, q) in joints {
            let j = self
                .urdf
                .joint(n)
                .ok_or_else(|| Error::param(format!("joint '{n}' is not an SDH joint")))?;
            if !q.is_finite() {
                return Err(Error::new(
                    ErrorKind::NonFinite,
                    format!("joint '{n}': position {q} is not finite"),
                ));
            }
            if let Some(l) = j.limit {
                if *q < l.lower - 1e-12 {
                    return Err(Error::param(format!(
                        "joint '{n}': {q} is below its lower limit {}",
                        l.lower
                    )));
                }
                if *q > l.upper + 1e-12 {
                    return Err(Error::param(format!(
                        "joint '{n}': {q} is above its upper limit {}",
                        l.upper
                    )));
                }
            }
        }
        Ok(())
    }

    /// Pose of every hand link in the palm frame (palm first), for the given joints (see
    /// [`Urdf::link_poses`]; `sdh_finger_21_joint` may be left out).
    pub fn link_poses(&self, joints: &[(&str, f64)]) -> Result<Vec<(String, Pose)>> {
        self.urdf.link_poses(PALM_LINK, joints)
    }

    /// The boxes of the nine finger links ([`FINGER_LINKS`]) in the palm frame at `joints`.
    pub fn boxes_at(&self, joints: &[(&str, f64)]) -> Result<Vec<(&'static str, Obb)>> {
        let poses = self.link_poses(joints)?;
        let mut out = Vec::with_capacity(FINGER_LINKS.len());
        for (i, name) in FINGER_LINKS.iter().enumerate() {
            let pose = poses
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, p)| *p)
                .ok_or_else(|| Error::new(ErrorKind::Mismatch, format!("no SDH link '{name}'")))?;
            let mesh = link_mesh_box(i);
            out.push((*name, Obb::from_aabb(&mesh).transformed(&pose)));
        }
        Ok(out)
    }

    /// The nine finger link boxes ([`FINGER_LINKS`] order) at the preshape, palm frame.
    pub fn finger_boxes(&self, preshape: Preshape) -> Vec<Obb> {
        self.boxes[preshape.index()].clone()
    }

    /// The nine finger link boxes ([`FINGER_LINKS`] order) at the preshape opened `opening`
    /// radians ([`Sdh::opened_joints`]), palm frame; at [`DEFAULT_OPENING`] the boxes of
    /// [`Sdh::finger_boxes`]. Refuses an opening outside `[0, MAX_OPENING]`.
    pub fn finger_boxes_opened(&self, preshape: Preshape, opening: f64) -> Result<Vec<Obb>> {
        check_opening(opening)?;
        if opening == DEFAULT_OPENING {
            return Ok(self.finger_boxes(preshape));
        }
        Ok(self
            .boxes_at(&self.opened_joints(preshape, opening))?
            .into_iter()
            .map(|(_, b)| b)
            .collect())
    }

    /// The nine finger link boxes at the preshape opened `opening` radians, then the palm
    /// box, palm frame: the whole open hand (the learning's `B` of Eq. 6).
    pub fn hand_boxes_opened(&self, preshape: Preshape, opening: f64) -> Result<Vec<Obb>> {
        let mut b = self.finger_boxes_opened(preshape, opening)?;
        b.push(self.palm_box());
        Ok(b)
    }

    /// The palm box, palm frame.
    pub fn palm_box(&self) -> Obb {
        Obb::from_aabb(&PALM_MESH_BOX)
    }

    /// The box of space between the fingers at the preshape, palm frame (module docs).
    pub fn grasp_region(&self, preshape: Preshape) -> Aabb {
        self.regions[preshape.index()]
    }

    /// Fingertip points (centre of the top of each distal link box) of finger 1, finger 2 and
    /// the thumb in the palm frame at `joints`.
    pub fn fingertips(&self, joints: &[(&str, f64)]) -> Result<[DVec3; 3]> {
        let poses = self.link_poses(joints)?;
        let mut out = [DVec3::ZERO; 3];
        let tip = DVec3::new(0.0, 0.0, DISTAL_MESH_BOX.max.z);
        for (o, name) in out.iter_mut().zip(DISTAL_LINKS) {
            let p = poses
                .iter()
                .find(|(n, _)| n == name)
                .ok_or_else(|| Error::new(ErrorKind::Mismatch, format!("no SDH link '{name}'")))?;
            *o = p.1.transform_point(tip);
        }
        Ok(out)
    }
}

/// The grasp region from the preshape's finger boxes (FINGER_LINKS order).
fn region(p: Preshape, boxes: &[Obb]) -> Aabb {
    let distal = [&boxes[2], &boxes[5], &boxes[8]];
    let mut top = f64::NEG_INFINITY;
    for b in distal {
        for c in b.corners() {
            top = top.max(c.z);
        }
    }
    // Pad face centre of a distal box: its +x face (the link's +x points toward the axis).
    let pad = |b: &Obb| {
        let c = DISTAL_MESH_BOX.center();
        b.pose
            .transform_point(DVec3::new(DISTAL_MESH_BOX.max.x - c.x, 0.0, 0.0))
    };
    match p {
        Preshape::Parallel => {
            let thumb = pad(distal[2]).x;
            let fingers = pad(distal[0]).x.min(pad(distal[1]).x);
            let mut y = 0.0f64;
            for b in &distal[..2] {
                for c in b.corners() {
                    y = y.max(c.y.abs());
                }
            }
            Aabb::new(
                DVec3::new(thumb, -y, PALM_TOP_Z),
                DVec3::new(fingers, y, top),
            )
        }
        Preshape::Cylindric => {
            let r = distal
                .iter()
                .map(|b| {
                    let c = pad(b);
                    libm::sqrt(c.x * c.x + c.y * c.y)
                })
                .fold(f64::INFINITY, f64::min);
            Aabb::new(DVec3::new(-r, -r, PALM_TOP_Z), DVec3::new(r, r, top))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The point `input_axis_point` gives is on the joint's axis: turning that input alone
    /// moves every corner of the link's box around it at a fixed distance; an input that does
    /// not move the link has no axis point on its way.
    #[test]
    fn an_input_axis_point_stays_at_a_fixed_distance_from_the_turning_link() {
        let sdh = Sdh::new().unwrap();
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..20 {
            let q: [f64; 7] = core::array::from_fn(|_| (rng.uniform() - 0.5) * 2.0);
            for k in 0..3 {
                let (prox, dist) = (1 + 2 * k, 2 + 2 * k);
                for (i, inputs) in [(3 * k + 1, vec![prox]), (3 * k + 2, vec![prox, dist])] {
                    for input in inputs {
                        let p = sdh.input_axis_point(i, input, &q).unwrap().unwrap();
                        let mut turned = q;
                        turned[input] += 0.7;
                        let a = sdh.finger_link_box(i, &q).unwrap().corners();
                        let b = sdh.finger_link_box(i, &turned).unwrap().corners();
                        let moved = a.iter().zip(&b).any(|(x, y)| (*x - *y).length() > 1e-3);
                        assert!(moved, "link {i} did not move with input {input}");
                        for (x, y) in a.iter().zip(&b) {
                            let (dx, dy) = ((*x - p).length(), (*y - p).length());
                            assert!(
                                (dx - dy).abs() < 1e-12,
                                "link {i}, input {input}: {dx} vs {dy}"
                            );
                        }
                    }
                }
                // The distal joint does not move the proximal link; the knuckle's mimic
                // partner is no input of the closing.
                assert_eq!(sdh.input_axis_point(3 * k + 1, dist, &q).unwrap(), None);
            }
        }
        assert!(sdh.input_axis_point(9, 1, &[0.0; 7]).is_err());
    }

    #[test]
    fn a_finger_link_posed_alone_is_where_the_whole_hand_puts_it_bit_for_bit() {
        let sdh = Sdh::new().unwrap();
        let mut rng = crate::rng::Rng::new(7);
        for _ in 0..50 {
            let q: [f64; 7] = core::array::from_fn(|_| (rng.uniform() - 0.5) * 2.5);
            let named: Vec<(&str, f64)> = HAND_INPUTS.iter().copied().zip(q).collect();
            let poses = sdh.link_poses(&named).unwrap();
            for (i, name) in FINGER_LINKS.iter().enumerate() {
                let whole = poses.iter().find(|(n, _)| n == name).unwrap().1;
                assert_eq!(sdh.finger_link_pose(i, &q).unwrap(), whole, "{name}");
            }
            let boxes = sdh.boxes_at(&named).unwrap();
            for (i, (_, b)) in boxes.iter().enumerate() {
                assert_eq!(sdh.finger_link_box(i, &q).unwrap(), *b);
            }
        }
        let mut q = [0.0; 7];
        q[3] = f64::NAN;
        assert_eq!(
            sdh.finger_link_pose(4, &q).unwrap_err().kind(),
            ErrorKind::NonFinite
        );
        assert!(sdh.finger_link_pose(9, &[0.0; 7]).is_err());
    }

    #[test]
    fn builds_and_regions_are_sane() {
        let h = Sdh::new().unwrap();
        for p in Preshape::ALL {
            let r = h.grasp_region(p);
            assert!(r.size().cmpgt(DVec3::splat(0.09)).all(), "{p:?} {r:?}");
            assert_eq!(h.finger_boxes(p).len(), 9);
            assert_eq!(h.hand_joints(p).len(), JOINTS.len());
            h.check_limits(&h.hand_joints(p)).unwrap();
            h.check_limits(&h.closed_joints(p)).unwrap();
        }
        assert_eq!(
            "cylindric".parse::<Preshape>().unwrap(),
            Preshape::Cylindric
        );
        assert!(h.closing_joints(Preshape::Parallel, f64::NAN).is_err());
    }
}
