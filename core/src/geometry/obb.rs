use super::{Aabb, Pose};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// An oriented box: an axis-aligned box `[-half, half]` placed by `pose`.
///
/// Used for the ROIs that cut part candidates and for the finger and palm boxes `B` of Eq. 6.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Obb {
    /// Placement of the box centre and axes.
    pub pose: Pose,
    /// Half side lengths along the box axes.
    pub half: DVec3,
}

impl Obb {
    /// A box from its placement and half extents.
    pub fn new(pose: Pose, half: DVec3) -> Self {
        Obb { pose, half }
    }

    /// The box spanning an axis-aligned box in the frame where `pose` is expressed.
    pub fn from_aabb(b: &Aabb) -> Self {
        Obb {
            pose: Pose::from_translation(b.center()),
            half: b.size() * 0.5,
        }
    }

    /// Whether `p` (in the frame of `pose`) lies inside.
    #[inline]
    pub fn contains(&self, p: DVec3) -> bool {
        let l = self.pose.inverse().transform_point(p);
        l.abs().cmple(self.half).all()
    }

    /// The same box moved by `t` (applied after the box's own pose).
    pub fn transformed(&self, t: &Pose) -> Self {
        Obb {
            pose: t.mul_pose(&self.pose),
            half: self.half,
        }
    }

    /// The eight corners.
    pub fn corners(&self) -> [DVec3; 8] {
        let mut out = [DVec3::ZERO; 8];
        for (i, c) in out.iter_mut().enumerate() {
            let s = DVec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            *c = self.pose.transform_point(s * self.half);
        }
        out
    }

    /// Lowest value of `dot(n, x) - d` over the box: negative when the box crosses below the
    /// plane `n . x = d` (n unit).
    pub fn min_signed_distance_to_plane(&self, n: DVec3, d: f64) -> f64 {
        let c = self.pose.t;
        let axes = [
            self.pose.transform_vector(DVec3::X),
            self.pose.transform_vector(DVec3::Y),
            self.pose.transform_vector(DVec3::Z),
        ];
        let r = self.half.x * n.dot(axes[0]).abs()
            + self.half.y * n.dot(axes[1]).abs()
            + self.half.z * n.dot(axes[2]).abs();
        n.dot(c) - d - r
    }

    /// The least [`Obb::min_signed_distance_to_plane`] over `boxes`: how far above the plane
    /// the lowest of them reaches (negative: below it); infinite for no box.
    pub fn lowest_above_plane(boxes: impl IntoIterator<Item = Obb>, n: DVec3, d: f64) -> f64 {
        boxes
            .into_iter()
            .map(|b| b.min_signed_distance_to_plane(n, d))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn contains_and_plane() {
        let b = Obb::new(
            Pose::new(
                DQuat::from_rotation_z(core::f64::consts::FRAC_PI_4),
                DVec3::new(0.0, 0.0, 1.0),
            ),
            DVec3::new(1.0, 0.1, 0.5),
        );
        // Along the rotated x axis, 0.9 in: inside; 0.2 off the y axis: outside.
        let ax = DVec3::new(1.0, 1.0, 0.0).normalize();
        assert!(b.contains(DVec3::new(0.0, 0.0, 1.0) + 0.9 * ax));
        assert!(
            !b.contains(DVec3::new(0.0, 0.0, 1.0) + 0.2 * DVec3::new(-1.0, 1.0, 0.0).normalize())
        );
        // Lowest corner is at z = 0.5; closed form against the corners.
        let lo = b
            .corners()
            .iter()
            .map(|c| c.z)
            .fold(f64::INFINITY, f64::min);
        assert!((b.min_signed_distance_to_plane(DVec3::Z, 0.0) - lo).abs() < 1e-12);
        assert!((lo - 0.5).abs() < 1e-12);
    }
}
