//! Serial kinematic chains from a URDF: forward kinematics, the geometric Jacobian, joint
//! limits.
//!
//! A [`Chain`] keeps, for each movable joint between a base link and a tip link, the fixed
//! transform from the previous moving frame (fixed joints folded in), the joint axis and its
//! limits, plus the fixed tip offset after the last joint. It serialises with serde and checks
//! what it reads (finite numbers, unit axes, `lower <= upper`).
//!
//! The embedded default is the KUKA LBR iiwa 7 R800 ([`Chain::iiwa7`], base `iiwa_link_0`, tip
//! the flange `iiwa_link_ee`).

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::Pose;
use crate::kinematics::urdf::{JointType, Urdf};
use crate::rng::Rng;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The vendored iiwa 7 URDF.
pub const IIWA7_URDF: &str = include_str!("../../../data/robots/kuka-iiwa/iiwa7_expanded.urdf");

/// The largest number of movable joints a chain may have (the solvers keep their work on the
/// stack).
pub const MAX_DOF: usize = 16;

/// How a chain joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation about the axis within `[lower, upper]`.
    Revolute,
    /// Rotation about the axis without limits (`lower`/`upper` are `-pi`/`pi`, used only to
    /// draw random configurations).
    Continuous,
    /// Translation along the axis within `[lower, upper]`.
    Prismatic,
}

/// One movable joint of a [`Chain`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainJoint {
    /// URDF joint name.
    pub name: String,
    /// Motion type.
    pub kind: JointKind,
    /// The joint frame (at position 0) in the previous joint's child frame (the chain base for
    /// the first joint), fixed joints in between folded in.
    pub origin: Pose,
    /// Unit axis in the joint frame.
    pub axis: DVec3,
    /// Lowest position (rad or m).
    pub lower: f64,
    /// Highest position (rad or m).
    pub upper: f64,
    /// Speed limit (rad/s or m/s; 0 when the URDF gives none).
    pub velocity: f64,
    /// Effort limit (N m or N; 0 when the URDF gives none).
    pub effort: f64,
    /// Name of the joint's child link.
    pub link: String,
}

impl ChainJoint {
    /// Whether the joint has position limits (not continuous).
    pub fn is_limited(&self) -> bool {
        self.kind != JointKind::Continuous
    }
}

/// Cheap necessary condition for reaching a pose: the distance between a point fixed in the
/// base (on the first joint's axis: the shoulder) and a point fixed in the tip frame (the wrist
/// centre where the last three axes meet, else the tip origin) lies in `[min, max]` for every
/// configuration within limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    /// Shoulder point, base frame.
    pub shoulder: DVec3,
    /// Wrist point, tip frame.
    pub wrist_in_tip: DVec3,
    /// Smallest shoulder-wrist distance over the joint ranges (m).
    pub min: f64,
    /// Largest shoulder-wrist distance over the joint ranges (m).
    pub max: f64,
}

/// A serial chain of revolute, continuous and prismatic joints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ChainRepr", into = "ChainRepr")]
pub struct Chain {
    base: String,
    tip: String,
    joints: Vec<ChainJoint>,
    tip_offset: Pose,
    reach: Option<Reach>,
    fast: Vec<FastJoint>,
}

/// Per-joint constants of the forward kinematics' inner loop: the revolute joint rotation is
/// `cos(q/2) r0 + sin(q/2) ra` with `ra = r0 (axis, 0)`, the prismatic translation
/// `t + d q` with `d = r0 axis`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FastJoint {
    r0: glam::DQuat,
    ra: glam::DQuat,
    t: DVec3,
    d: DVec3,
    prismatic: bool,
}

#[derive(Serialize, Deserialize)]
struct ChainRepr {
    base: String,
    tip: String,
    joints: Vec<ChainJoint>,
    tip_offset: Pose,
}

impl From<Chain> for ChainRepr {
    fn from(c: Chain) -> Self {
        ChainRepr {
            base: c.base,
            tip: c.tip,
            joints: c.joints,
            tip_offset: c.tip_offset,
        }
    }
}

impl TryFrom<ChainRepr> for Chain {
    type Error = Error;
    fn try_from(r: ChainRepr) -> Result<Chain> {
        Chain::new(r.base, r.tip, r.joints, r.tip_offset)
    }
}

impl Chain {
    /// A chain from its parts, validated (1 to [`MAX_DOF`] joints, finite poses, unit axes,
    /// `lower <= upper`); computes the reach bounds.
    pub fn new(
        base: String,
        tip: String,
        mut joints: Vec<ChainJoint>,
        tip_offset: Pose,
    ) -> Result<Chain> {
        if joints.is_empty() {
            return Err(Error::new(
                ErrorKind::Empty,
                format!("chain '{base}' -> '{tip}' has no movable joint"),
            ));
        }
        if joints.len() > MAX_DOF {
            return Err(Error::new(
                ErrorKind::Unsupported,
                format!(
                    "chain has {} joints, at most {MAX_DOF} supported",
                    joints.len()
                ),
            ));
        }
        if !tip_offset.is_finite() || (tip_offset.r.length() - 1.0).abs() > 1e-6 {
            return Err(Error::new(
                ErrorKind::NonFinite,
                "chain tip offset is not a finite rigid pose",
            ));
        }
        for j in &mut joints {
            if !j.origin.is_finite() || (j.origin.r.length() - 1.0).abs() > 1e-6 {
                return Err(Error::new(
                    ErrorKind::NonFinite,
                    format!("joint '{}': origin is not a finite rigid pose", j.name),
                ));
            }
            let n = j.axis.length();
            if !n.is_finite() || (n - 1.0).abs() > 1e-6 {
                return Err(Error::param(format!(
                    "joint '{}': axis {} is not a unit vector",
                    j.name, j.axis
                )));
            }
            j.axis /= n;
            if j.kind == JointKind::Continuous {
                j.lower = -core::f64::consts::PI;
                j.upper = core::f64::consts::PI;
            }
            if !(j.lower.is_finite() && j.upper.is_finite() && j.lower <= j.upper) {
                return Err(Error::param(format!(
                    "joint '{}': limits [{}, {}] are not a finite range",
                    j.name, j.lower, j.upper
                )));
            }
            if !(j.velocity.is_finite() && j.effort.is_finite()) {
                return Err(Error::new(
                    ErrorKind::NonFinite,
                    format!("joint '{}': velocity or effort limit is not finite", j.name),
                ));
            }
        }
        let mut c = Chain {
            base,
            tip,
            joints,
            tip_offset,
            reach: None,
            fast: Vec::new(),
        };
        c.fast = c
            .joints
            .iter()
            .map(|j| FastJoint {
                r0: j.origin.r,
                ra: j.origin.r * glam::DQuat::from_xyzw(j.axis.x, j.axis.y, j.axis.z, 0.0),
                t: j.origin.t,
                d: j.origin.r * j.axis,
                prismatic: j.kind == JointKind::Prismatic,
            })
            .collect();
        c.reach = c.compute_reach();
        Ok(c)
    }

    /// The chain of movable joints from link `base` down to link `tip` of a URDF.
    ///
    /// Fixed joints are folded into the next joint's origin (or the tip offset); floating and
    /// planar joints are refused; revolute and prismatic joints take their `<limit>`.
    pub fn from_urdf(urdf: &Urdf, base: &str, tip: &str) -> Result<Chain> {
        let path = urdf.path(base, tip)?;
        let mut joints = Vec::new();
        let mut acc = Pose::IDENTITY;
        for j in path {
            if j.mimic.is_some() {
                return Err(Error::new(
                    ErrorKind::Unsupported,
                    format!(
                        "joint '{}': mimic joints in a chain are not supported",
                        j.name
                    ),
                ));
            }
            let kind = match j.joint_type {
                JointType::Fixed => {
                    acc = acc.mul_pose(&j.origin);
                    continue;
                }
                JointType::Revolute => JointKind::Revolute,
                JointType::Continuous => JointKind::Continuous,
                JointType::Prismatic => JointKind::Prismatic,
                JointType::Floating | JointType::Planar => {
                    return Err(Error::new(
                        ErrorKind::Unsupported,
                        format!(
                            "joint '{}': {} joints are not supported in a chain",
                            j.name,
                            j.joint_type.as_str()
                        ),
                    ))
                }
            };
            let (lower, upper, velocity, effort) = match j.limit {
                Some(l) => (l.lower, l.upper, l.velocity, l.effort),
                None => (-core::f64::consts::PI, core::f64::consts::PI, 0.0, 0.0),
            };
            joints.push(ChainJoint {
                name: j.name.clone(),
                kind,
                origin: acc.mul_pose(&j.origin),
                axis: j.axis,
                lower,
                upper,
                velocity,
                effort,
                link: j.child.clone(),
            });
            acc = Pose::IDENTITY;
        }
        Chain::new(base.to_string(), tip.to_string(), joints, acc)
    }

    /// The KUKA LBR iiwa 7 R800 from the vendored URDF, `iiwa_link_0` to the flange
    /// `iiwa_link_ee` (7 revolute joints).
    pub fn iiwa7() -> Result<Chain> {
        Chain::from_urdf(&Urdf::parse(IIWA7_URDF)?, "iiwa_link_0", "iiwa_link_ee")
    }

    /// Number of movable joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The joints, base to tip.
    pub fn joints(&self) -> &[ChainJoint] {
        &self.joints
    }

    /// Joint names, base to tip.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Base link name.
    pub fn base(&self) -> &str {
        &self.base
    }

    /// Tip link name.
    pub fn tip(&self) -> &str {
        &self.tip
    }

    /// Tip frame in the last joint's child frame.
    pub fn tip_offset(&self) -> Pose {
        self.tip_offset
    }

    /// The reach bounds used by the inverse kinematics' pre-check, when the chain starts with
    /// a revolute joint.
    pub fn reach(&self) -> Option<&Reach> {
        self.reach.as_ref()
    }

    /// Names of the links whose poses [`Chain::link_poses`] returns: the base, each joint's
    /// child link, the tip.
    pub fn link_names(&self) -> Vec<&str> {
        let mut v = Vec::with_capacity(self.joints.len() + 2);
        v.push(self.base.as_str());
        v.extend(self.joints.iter().map(|j| j.link.as_str()));
        v.push(self.tip.as_str());
        v
    }

    /// Lower limits, base to tip.
    pub fn lower(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.lower).collect()
    }

    /// Upper limits, base to tip.
    pub fn upper(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.upper).collect()
    }

    /// `q` has one finite value per joint.
    pub fn check_configuration(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.joints.len() {
            return Err(Error::new(
                ErrorKind::Mismatch,
                format!(
                    "configuration has {} values, the chain {} joints",
                    q.len(),
                    self.joints.len()
                ),
            ));
        }
        for (v, j) in q.iter().zip(&self.joints) {
            if !v.is_finite() {
                return Err(Error::new(
                    ErrorKind::NonFinite,
                    format!("joint '{}': position {v} is not finite", j.name),
                ));
            }
        }
        Ok(())
    }

    /// `q` is a configuration within every joint's limits (continuous joints are unlimited).
    /// The error names the joint and the limit.
    pub fn check_limits(&self, q: &[f64]) -> Result<()> {
        self.check_configuration(q)?;
        for (v, j) in q.iter().zip(&self.joints) {
            if !j.is_limited() {
                continue;
            }
            if *v < j.lower {
                return Err(Error::param(format!(
                    "joint '{}': {v} is below its lower limit {}",
                    j.name, j.lower
                )));
            }
            if *v > j.upper {
                return Err(Error::param(format!(
                    "joint '{}': {v} is above its upper limit {}",
                    j.name, j.upper
                )));
            }
        }
        Ok(())
    }

    /// Clamp each limited joint of `q` into its range (continuous joints are wrapped to
    /// `[-pi, pi]`).
    pub fn clamp(&self, q: &mut [f64]) {
        for (v, j) in q.iter_mut().zip(&self.joints) {
            *v = if j.is_limited() {
                v.clamp(j.lower, j.upper)
            } else {
                wrap_angle(*v)
            };
        }
    }

    /// A configuration drawn uniformly within the limits.
    pub fn random_configuration(&self, rng: &mut Rng) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| j.lower + rng.uniform() * (j.upper - j.lower))
            .collect()
    }

    /// The middle of every joint range.
    pub fn mid_configuration(&self) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| 0.5 * (j.lower + j.upper))
            .collect()
    }

    /// Poses of each joint's child link (`frames[i]`) in the base frame; returns the tip pose.
    /// `q` and `frames` must have `dof()` entries (not checked).
    #[inline]
    pub(crate) fn frames_into(&self, q: &[f64], frames: &mut [Pose]) -> Pose {
        // Compose without renormalising: 16 products of unit quaternions drift by ~1e-15.
        let mut r = glam::DQuat::IDENTITY;
        let mut t = DVec3::ZERO;
        for ((j, v), f) in self.fast.iter().zip(q).zip(frames.iter_mut()) {
            let (lr, lt) = if j.prismatic {
                (j.r0, j.t + j.d * *v)
            } else {
                let (s, c) = libm::sincos(0.5 * *v);
                (j.r0 * c + j.ra * s, j.t)
            };
            t += r * lt;
            r *= lr;
            *f = Pose { r, t };
        }
        Pose {
            r: (r * self.tip_offset.r).normalize(),
            t: t + r * self.tip_offset.t,
        }
    }

    /// Geometric Jacobian columns `[v; w]` from the frames and tip position.
    #[inline]
    pub(crate) fn jacobian_into(&self, frames: &[Pose], tip: DVec3, out: &mut [[f64; 6]]) {
        for ((j, f), c) in self.joints.iter().zip(frames).zip(out.iter_mut()) {
            let a = f.r * j.axis;
            match j.kind {
                JointKind::Prismatic => *c = [a.x, a.y, a.z, 0.0, 0.0, 0.0],
                _ => {
                    let v = a.cross(tip - f.t);
                    *c = [v.x, v.y, v.z, a.x, a.y, a.z];
                }
            }
        }
    }

    /// The tip pose in the base frame at `q`.
    pub fn forward(&self, q: &[f64]) -> Result<Pose> {
        self.check_configuration(q)?;
        let mut frames = [Pose::IDENTITY; MAX_DOF];
        Ok(self.frames_into(q, &mut frames[..self.joints.len()]))
    }

    /// Poses of the links named by [`Chain::link_names`] (base, each joint's child, tip) in the
    /// base frame at `q`.
    pub fn link_poses(&self, q: &[f64]) -> Result<Vec<Pose>> {
        self.check_configuration(q)?;
        let mut frames = [Pose::IDENTITY; MAX_DOF];
        let n = self.joints.len();
        let tip = self.frames_into(q, &mut frames[..n]);
        let mut out = Vec::with_capacity(n + 2);
        out.push(Pose::IDENTITY);
        out.extend(frames[..n].iter().map(|f| Pose::new(f.r, f.t)));
        out.push(tip);
        Ok(out)
    }

    /// The geometric Jacobian (6 x n) at `q`, one column per joint, `[vx, vy, vz, wx, wy, wz]`:
    /// the linear velocity of the tip origin and the angular velocity of the tip frame, both in
    /// the base frame, per unit joint speed.
    pub fn jacobian(&self, q: &[f64]) -> Result<Vec<[f64; 6]>> {
        self.check_configuration(q)?;
        let n = self.joints.len();
        let mut frames = [Pose::IDENTITY; MAX_DOF];
        let tip = self.frames_into(q, &mut frames[..n]);
        let mut out = alloc::vec![[0.0; 6]; n];
        self.jacobian_into(&frames[..n], tip.t, &mut out);
        Ok(out)
    }

    /// Reach bounds: shoulder on the first axis (where it meets the second, if it does), wrist
    /// where the last three axes meet (else the tip origin); distance range by sampling and
    /// local refinement within the limits.
    fn compute_reach(&self) -> Option<Reach> {
        let n = self.joints.len();
        if self.joints[0].kind == JointKind::Prismatic {
            return None;
        }
        let q0 = alloc::vec![0.0; n];
        let mut frames = [Pose::IDENTITY; MAX_DOF];
        let tip = self.frames_into(&q0, &mut frames[..n]);
        let line = |i: usize| (frames[i].t, frames[i].r * self.joints[i].axis);
        let revolute = |i: usize| self.joints[i].kind != JointKind::Prismatic;
        let shoulder = if n >= 2 && revolute(1) {
            match meet(&[line(0), line(1)]) {
                Some(p) => p,
                None => line(0).0,
            }
        } else {
            line(0).0
        };
        let wrist_world = if n >= 4 && (n - 3..n).all(revolute) {
            meet(&[line(n - 3), line(n - 2), line(n - 1)]).unwrap_or(tip.t)
        } else {
            tip.t
        };
        let wrist_in_tip = tip.inverse().transform_point(wrist_world);
        let dist = |q: &[f64]| -> f64 {
            let mut fr = [Pose::IDENTITY; MAX_DOF];
            let t = self.frames_into(q, &mut fr[..n]);
            (t.transform_point(wrist_in_tip) - shoulder).length()
        };
        let mut rng = Rng::new(0x5eac);
        let mut best_max: Vec<(f64, Vec<f64>)> = Vec::new();
        let mut best_min: Vec<(f64, Vec<f64>)> = Vec::new();
        for k in 0..512 {
            let q = if k == 0 {
                self.mid_configuration()
            } else {
                self.random_configuration(&mut rng)
            };
            let d = dist(&q);
            keep(&mut best_max, -d, &q, 3);
            keep(&mut best_min, d, &q, 3);
        }
        let mut hi = f64::NEG_INFINITY;
        for (_, q) in best_max {
            hi = hi.max(self.refine(q, 1.0, &dist));
        }
        let mut lo = f64::INFINITY;
        for (_, q) in best_min {
            lo = lo.min(-self.refine(q, -1.0, &dist));
        }
        if !(hi.is_finite() && lo.is_finite()) {
            return None;
        }
        Some(Reach {
            shoulder,
            wrist_in_tip,
            min: lo,
            max: hi,
        })
    }

    /// Projected coordinate ascent of `sign * f` within the limits; returns the best value.
    fn refine(&self, mut q: Vec<f64>, sign: f64, f: &dyn Fn(&[f64]) -> f64) -> f64 {
        let mut best = sign * f(&q);
        let mut step: Vec<f64> = self
            .joints
            .iter()
            .map(|j| 0.25 * (j.upper - j.lower))
            .collect();
        for _ in 0..40 {
            for i in 0..q.len() {
                let j = &self.joints[i];
                for dir in [1.0, -1.0] {
                    let old = q[i];
                    q[i] = (old + dir * step[i]).clamp(j.lower, j.upper);
                    let v = sign * f(&q);
                    if v > best {
                        best = v;
                    } else {
                        q[i] = old;
                    }
                }
                step[i] *= 0.7;
            }
        }
        best
    }
}

fn keep(best: &mut Vec<(f64, Vec<f64>)>, key: f64, q: &[f64], k: usize) {
    if best.len() < k || key < best[best.len() - 1].0 {
        let pos = best
            .iter()
            .position(|(v, _)| key < *v)
            .unwrap_or(best.len());
        best.insert(pos, (key, q.to_vec()));
        best.truncate(k);
    }
}

/// The point nearest to all lines `(point, unit direction)`, if they pass within 1e-7 m of it.
fn meet(lines: &[(DVec3, DVec3)]) -> Option<DVec3> {
    // Minimise sum |(I - d d^T)(x - p)|^2: A x = b with A = sum (I - d d^T).
    let mut a = glam::DMat3::ZERO;
    let mut b = DVec3::ZERO;
    for (p, d) in lines {
        let m = glam::DMat3::IDENTITY - glam::DMat3::from_cols(*d * d.x, *d * d.y, *d * d.z);
        a += m;
        b += m * *p;
    }
    if a.determinant().abs() < 1e-9 {
        return None;
    }
    let x = a.inverse() * b;
    let ok = lines.iter().all(|(p, d)| {
        let r = x - *p;
        (r - *d * r.dot(*d)).length() < 1e-7
    });
    ok.then_some(x)
}

/// Wrap an angle to `[-pi, pi]`.
pub(crate) fn wrap_angle(a: f64) -> f64 {
    let t = core::f64::consts::TAU;
    let mut x = libm::fmod(a + core::f64::consts::PI, t);
    if x < 0.0 {
        x += t;
    }
    x - core::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iiwa_structure_and_reach() {
        let c = Chain::iiwa7().unwrap();
        assert_eq!(c.dof(), 7);
        assert_eq!(c.link_names().len(), 9);
        let r = c.reach().unwrap();
        assert!(
            (r.shoulder - DVec3::new(0.0, 0.0, 0.34)).length() < 1e-9,
            "{r:?}"
        );
        // Wrist centre 0.126 m behind the flange along its axis... 0.0607 + 0.081 - 0.0607 = 0.081 + 0.045.
        assert!(
            (r.wrist_in_tip - DVec3::new(0.0, 0.0, -0.126)).length() < 1e-9,
            "{r:?}"
        );
        assert!((r.max - 0.8).abs() < 1e-6, "{r:?}");
        assert!((r.min - 0.4).abs() < 1e-6, "{r:?}");
        assert!(
            (wrap_angle(3.0 * core::f64::consts::PI) - core::f64::consts::PI).abs() < 1e-12
                || (wrap_angle(3.0 * core::f64::consts::PI) + core::f64::consts::PI).abs() < 1e-12
        );
    }
}
