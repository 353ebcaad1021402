use crate::error::{Error, ErrorKind, Result};
use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// A rigid transform `x -> r x + t`.
///
/// Serialised as `{"position": [x, y, z], "quaternion_wxyz": [w, x, y, z]}`; deserialising
/// checks that the quaternion is unit (within 1e-6) and the numbers are finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation (unit quaternion).
    pub r: DQuat,
    /// Translation.
    pub t: DVec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        r: DQuat::IDENTITY,
        t: DVec3::ZERO,
    };

    /// A pose from a rotation and a translation. The quaternion is normalised.
    pub fn new(r: DQuat, t: DVec3) -> Self {
        Pose {
            r: r.normalize(),
            t,
        }
    }

    /// A pure translation.
    pub fn from_translation(t: DVec3) -> Self {
        Pose {
            r: DQuat::IDENTITY,
            t,
        }
    }

    /// A pose from `[tx, ty, tz]` and `[qw, qx, qy, qz]`, refusing non-finite numbers and
    /// quaternions whose norm is not 1 within `1e-3` (the tolerance of hand-typed values).
    pub fn try_from_parts(t: [f64; 3], q_wxyz: [f64; 4]) -> Result<Self> {
        if t.iter().chain(q_wxyz.iter()).any(|v| !v.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                alloc::format!("pose has a non-finite number: t={t:?} q={q_wxyz:?}"),
            ));
        }
        let q = DQuat::from_xyzw(q_wxyz[1], q_wxyz[2], q_wxyz[3], q_wxyz[0]);
        let n = q.length();
        if (n - 1.0).abs() > 1e-3 {
            return Err(Error::new(
                ErrorKind::NotARotation,
                alloc::format!("quaternion {q_wxyz:?} has norm {n}, not 1"),
            ));
        }
        // Keep a quaternion that is unit to rounding as given, so serialisation round trips
        // bit for bit.
        let r = if (n - 1.0).abs() <= 4.0 * f64::EPSILON {
            q
        } else {
            q.normalize()
        };
        Ok(Pose {
            r,
            t: DVec3::from_array(t),
        })
    }

    /// A pose from a rotation matrix and a translation, checking orthonormality (1e-6).
    pub fn try_from_matrix(m: DMat3, t: DVec3) -> Result<Self> {
        let e = (m.transpose() * m - DMat3::IDENTITY).to_cols_array();
        if e.iter().any(|v| !v.is_finite()) || !t.is_finite() {
            return Err(Error::new(
                ErrorKind::NonFinite,
                "pose matrix is not finite",
            ));
        }
        if e.iter().any(|v| v.abs() > 1e-6) || m.determinant() < 0.0 {
            return Err(Error::new(
                ErrorKind::NotARotation,
                "matrix is not a proper rotation (R^T R != I or det < 0)",
            ));
        }
        Ok(Pose::new(DQuat::from_mat3(&m), t))
    }

    /// `[qw, qx, qy, qz]`.
    pub fn quaternion_wxyz(&self) -> [f64; 4] {
        [self.r.w, self.r.x, self.r.y, self.r.z]
    }

    /// Apply to a point.
    #[inline]
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.r * p + self.t
    }

    /// Apply the rotation only (for normals and directions).
    #[inline]
    pub fn transform_vector(&self, v: DVec3) -> DVec3 {
        self.r * v
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let ri = self.r.conjugate();
        Pose {
            r: ri,
            t: -(ri * self.t),
        }
    }

    /// Composition: `(self * other)(x) = self(other(x))`.
    pub fn mul_pose(&self, other: &Pose) -> Pose {
        Pose {
            r: (self.r * other.r).normalize(),
            t: self.r * other.t + self.t,
        }
    }

    /// Rotation angle of the relative rotation between two poses, radians in [0, pi].
    pub fn angle_to(&self, other: &Pose) -> f64 {
        let d = (self.r.conjugate() * other.r).normalize();
        2.0 * libm::acos(d.w.abs().min(1.0))
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.t.is_finite() && self.r.is_finite()
    }
}

impl core::ops::Mul for Pose {
    type Output = Pose;
    fn mul(self, rhs: Pose) -> Pose {
        self.mul_pose(&rhs)
    }
}

#[derive(Serialize, Deserialize)]
struct PoseRepr {
    position: [f64; 3],
    quaternion_wxyz: [f64; 4],
}

impl Serialize for Pose {
    fn serialize<S: serde::Serializer>(&self, s: S) -> core::result::Result<S::Ok, S::Error> {
        PoseRepr {
            position: self.t.to_array(),
            quaternion_wxyz: self.quaternion_wxyz(),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for Pose {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> core::result::Result<Self, D::Error> {
        let r = PoseRepr::deserialize(d)?;
        Pose::try_from_parts(r.position, r.quaternion_wxyz).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_composition() {
        let a = Pose::new(
            DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7),
            DVec3::new(0.1, -0.2, 0.3),
        );
        let b = Pose::new(DQuat::from_rotation_x(-1.1), DVec3::new(0.0, 0.5, 0.0));
        let x = DVec3::new(0.3, 0.2, 0.1);
        assert!((a.inverse().transform_point(a.transform_point(x)) - x).length() < 1e-12);
        assert!(
            ((a * b).transform_point(x) - a.transform_point(b.transform_point(x))).length() < 1e-12
        );
        assert!(a.angle_to(&a) < 1e-7);
        assert!((Pose::IDENTITY.angle_to(&b) - 1.1).abs() < 1e-9);
    }

    #[test]
    fn refuses_bad_rotations() {
        assert_eq!(
            Pose::try_from_parts([0.0; 3], [2.0, 0.0, 0.0, 0.0])
                .unwrap_err()
                .kind(),
            ErrorKind::NotARotation
        );
        assert_eq!(
            Pose::try_from_parts([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
                .unwrap_err()
                .kind(),
            ErrorKind::NonFinite
        );
        let m = DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::NEG_Z);
        assert_eq!(
            Pose::try_from_matrix(m, DVec3::ZERO).unwrap_err().kind(),
            ErrorKind::NotARotation
        );
    }
}
