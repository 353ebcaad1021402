//! The table area the arm reaches with the hand: a sector of an annulus around the robot's
//! base, each position checked by inverse kinematics of a pre-grasp.
//!
//! The sector (radius 0.40-0.80 m from the base axis, within ±70° of `+x`, the table side) is
//! where positions are drawn; a position counts as reachable when the arm's IK reaches, within
//! its joint limits, a top pre-grasp (palm [`Workspace::clearance`] above the object's top,
//! approaching straight down, two hand yaws tried) or a side pre-grasp (palm level with the
//! object's middle, `clearance` out from its side on the robot's side, approaching
//! horizontally away from the base, two hand rolls tried). The palm's `+z` is the approach
//! direction, as in [`crate::kinematics::FLANGE_TO_PALM`].

use alloc::vec::Vec;
use glam::{DMat3, DVec3};

use crate::kinematics::{Chain, IkOptions, FLANGE_TO_PALM};
use crate::{Error, Pose, Result};

/// How a position was found reachable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Approach {
    /// From above.
    Top,
    /// From the side facing the robot.
    Side,
}

impl Approach {
    /// `"top"` or `"side"`.
    pub fn name(self) -> &'static str {
        match self {
            Approach::Top => "top",
            Approach::Side => "side",
        }
    }
}

/// The table area drawn from, and the pre-grasp checked there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    /// Nearest horizontal distance from the base axis, m (0.40).
    pub min_radius: f64,
    /// Farthest horizontal distance from the base axis, m (0.80).
    pub max_radius: f64,
    /// Largest angle from `+x` either way, radians (70°).
    pub half_angle: f64,
    /// Palm distance from the object at the pre-grasp, m (0.10).
    pub clearance: f64,
    /// IK settings (the default's, seed 0).
    pub ik: IkOptions,
}

impl Default for Workspace {
    fn default() -> Self {
        Workspace {
            min_radius: 0.40,
            max_radius: 0.80,
            half_angle: 70f64.to_radians(),
            clearance: 0.10,
            ik: IkOptions::default(),
        }
    }
}

impl Workspace {
    /// Check the settings.
    pub fn check(&self) -> Result<()> {
        let ok = self.min_radius.is_finite()
            && self.min_radius >= 0.0
            && self.max_radius.is_finite()
            && self.max_radius > self.min_radius
            && self.half_angle > 0.0
            && self.half_angle <= core::f64::consts::PI
            && self.clearance.is_finite()
            && self.clearance >= 0.0;
        if ok {
            Ok(())
        } else {
            Err(Error::param(alloc::format!(
                "Workspace: need 0 <= min_radius < max_radius, 0 < half_angle <= pi, clearance >= 0; got {self:?}"
            )))
        }
    }

    /// Whether `(x, y)` lies in the sector.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let r = libm::hypot(x, y);
        r >= self.min_radius
            && r <= self.max_radius
            && libm::fabs(libm::atan2(y, x)) <= self.half_angle
    }

    /// A position drawn uniformly (by area) from the sector, from two uniform numbers in
    /// `[0, 1)`.
    pub fn draw(&self, u: f64, v: f64) -> (f64, f64) {
        let (a, b) = (self.min_radius, self.max_radius);
        let r = libm::sqrt(a * a + u * (b * b - a * a));
        let t = (2.0 * v - 1.0) * self.half_angle;
        (r * libm::cos(t), r * libm::sin(t))
    }

    /// The palm poses of the pre-grasps checked for an object centred (horizontally) at
    /// `(x, y)`, `top` m tall, `radius` m from its centre to its farthest side: top ones first.
    pub fn pregrasps(&self, x: f64, y: f64, top: f64, radius: f64) -> Vec<(Approach, Pose)> {
        let mut out = Vec::new();
        let d = DVec3::new(x, y, 0.0).normalize_or(DVec3::X);
        let side = DVec3::Z.cross(d);
        for xa in [d, side] {
            let za = DVec3::NEG_Z;
            let m = DMat3::from_cols(xa, za.cross(xa), za);
            let t = DVec3::new(x, y, top + self.clearance);
            out.push((Approach::Top, pose_of(m, t)));
        }
        let z = (0.5 * top).max(0.03);
        for xa in [DVec3::NEG_Z, DVec3::Z] {
            let m = DMat3::from_cols(xa, d.cross(xa), d);
            let t = DVec3::new(x, y, z) - d * (radius + self.clearance);
            out.push((Approach::Side, pose_of(m, t)));
        }
        out
    }

    /// How the arm reaches an object centred at `(x, y)` (see [`Workspace::pregrasps`]),
    /// or `None` when outside the sector or no pre-grasp has an IK solution.
    ///
    /// Errors: bad settings.
    pub fn reachable(
        &self,
        arm: &Chain,
        x: f64,
        y: f64,
        top: f64,
        radius: f64,
    ) -> Result<Option<Approach>> {
        self.check()?;
        if !(self.contains(x, y) && top.is_finite() && radius.is_finite()) {
            return Ok(None);
        }
        let flange_of_palm = FLANGE_TO_PALM.inverse();
        let mid = arm.mid_configuration();
        for (a, palm) in self.pregrasps(x, y, top, radius) {
            let flange = palm.mul_pose(&flange_of_palm);
            if !arm.may_reach(&flange) {
                continue;
            }
            if arm.inverse(&flange, Some(&mid), &self.ik).is_ok() {
                return Ok(Some(a));
            }
        }
        Ok(None)
    }
}

fn pose_of(m: DMat3, t: DVec3) -> Pose {
    // The columns are orthonormal by construction.
    Pose::new(glam::DQuat::from_mat3(&m).normalize(), t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drawn_positions_lie_in_the_sector_and_near_ones_are_reached() {
        let w = Workspace::default();
        let arm = Chain::iiwa7().unwrap();
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..20 {
            let (x, y) = w.draw(rng.uniform(), rng.uniform());
            assert!(w.contains(x, y), "{x} {y}");
        }
        // The middle of the table, a 20 cm object: reached from above.
        assert_eq!(
            w.reachable(&arm, 0.6, 0.0, 0.2, 0.04).unwrap(),
            Some(Approach::Top)
        );
        // 1.2 m away is beyond the iiwa 7's 0.8 m reach; behind the robot is outside.
        assert_eq!(w.reachable(&arm, 1.2, 0.0, 0.2, 0.04).unwrap(), None);
        assert_eq!(w.reachable(&arm, -0.6, 0.0, 0.2, 0.04).unwrap(), None);
        // The pre-grasp palms approach along their +z: down, or away from the base.
        for (a, p) in w.pregrasps(0.6, 0.2, 0.1, 0.05) {
            let z = p.r * DVec3::Z;
            match a {
                Approach::Top => assert!((z - DVec3::NEG_Z).length() < 1e-12),
                Approach::Side => {
                    assert!(z.z.abs() < 1e-12 && z.dot(DVec3::new(0.6, 0.2, 0.0)) > 0.0)
                }
            }
        }
    }

    #[test]
    fn bad_settings_are_errors() {
        let w = Workspace {
            max_radius: 0.1,
            ..Default::default()
        };
        let arm = Chain::iiwa7().unwrap();
        assert!(w.reachable(&arm, 0.6, 0.0, 0.1, 0.05).is_err());
    }
}
