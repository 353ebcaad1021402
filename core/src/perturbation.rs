//! Small random rigid transforms for the pose-robust dissimilarity (paper Eq. 3-4).
//!
//! Rotations come from the von Mises-Fisher distribution on unit quaternions centred on the
//! identity, `v(r) ∝ exp(k q.r) + exp(-k q.r)` (Eq. 3; the two terms make it a distribution on
//! rotations, since `r` and `-r` are the same rotation), sampled exactly with Wood's (1994)
//! rejection algorithm on S^3. Translations are `N(0, sigma_t^2 I)`.
//!
//! The concentration is set from an angle: [`kappa_for_angle`] returns the `k` for which 90 %
//! of rotation angles fall below it. protograsp's default is 10 degrees (so most angles are in
//! the paper's [0, 10] degree range: median 6.2 degrees), which gives `k ≈ 820`.

use crate::error::{positive, Error, Result};
use crate::geometry::Pose;
use crate::rng::Rng;
use alloc::vec::Vec;
use glam::{DQuat, DVec3};

/// Default angle below which 90 % of perturbation rotations fall: 10 degrees.
pub const DEFAULT_ROT_DEG: f64 = 10.0;
/// Default translation standard deviation: 5 cm (paper).
pub const DEFAULT_SIGMA_T: f64 = 0.05;

/// 90th percentile of the chi distribution with 3 degrees of freedom.
const CHI3_P90: f64 = 2.500_212_9;

/// Concentration `k` such that 90 % of rotation angles are below `deg` degrees.
///
/// For large `k`, `exp(k w)` with `w = cos(theta/2) ≈ 1 - |v|^2/2` makes the quaternion's
/// vector part `v ~ N(0, I/k)` and `theta ≈ 2 |v|`, so `theta_90 = 2 chi3_90 / sqrt(k)`.
/// Checked against samples in the tests.
pub fn kappa_for_angle(deg: f64) -> Result<f64> {
    positive("rotation angle", deg)?;
    if deg > 60.0 {
        return Err(Error::param(alloc::format!(
            "perturbation rotation of {deg} degrees is not small (at most 60)"
        )));
    }
    let half = deg.to_radians() / 2.0;
    Ok((CHI3_P90 / half) * (CHI3_P90 / half))
}

/// Sample a unit quaternion from the von Mises-Fisher distribution on S^3 with mean identity
/// and concentration `kappa` (Wood 1994).
pub fn sample_vmf(kappa: f64, rng: &mut Rng) -> DQuat {
    if kappa <= 0.0 {
        return rng.uniform_rotation();
    }
    let m1 = 3.0; // dimension of the sphere, S^3 in R^4
    let b = (-2.0 * kappa + libm::sqrt(4.0 * kappa * kappa + m1 * m1)) / m1;
    let x0 = (1.0 - b) / (1.0 + b);
    let c = kappa * x0 + m1 * libm::log(1.0 - x0 * x0);
    let w = loop {
        // Beta(3/2, 3/2) as (1 + x) / 2 with x a coordinate of a uniform point on S^3.
        let g = [rng.normal(), rng.normal(), rng.normal(), rng.normal()];
        let n = libm::sqrt(g.iter().map(|v| v * v).sum::<f64>());
        if n < 1e-12 {
            continue;
        }
        let z = 0.5 * (1.0 + g[0] / n);
        let w = (1.0 - (1.0 + b) * z) / (1.0 - (1.0 - b) * z);
        let u = rng.uniform();
        if kappa * w + m1 * libm::log(1.0 - x0 * w) - c >= libm::log(u.max(1e-300)) {
            break w;
        }
    };
    let v = rng.unit_vec3() * libm::sqrt((1.0 - w * w).max(0.0));
    DQuat::from_xyzw(v.x, v.y, v.z, w).normalize()
}

/// The set `{T_0 = identity, T_1..T_l}` of Eq. 4.
#[derive(Debug, Clone, PartialEq)]
pub struct Perturbations {
    /// Transforms, identity first.
    pub poses: Vec<Pose>,
}

impl Perturbations {
    /// `l` random transforms (plus the identity) with rotations 90 % below `rot_deg` degrees
    /// and translations of standard deviation `sigma_t`, from `seed`.
    pub fn random(l: usize, rot_deg: f64, sigma_t: f64, seed: u64) -> Result<Self> {
        if l > 100_000 {
            return Err(Error::param(alloc::format!(
                "{l} perturbations is absurd (at most 100000)"
            )));
        }
        if !(sigma_t.is_finite() && sigma_t >= 0.0) {
            return Err(Error::param(alloc::format!(
                "sigma_t must be finite and >= 0, got {sigma_t}"
            )));
        }
        let kappa = kappa_for_angle(rot_deg)?;
        let mut rng = Rng::new(seed);
        let mut poses = Vec::with_capacity(l + 1);
        poses.push(Pose::IDENTITY);
        for _ in 0..l {
            let r = sample_vmf(kappa, &mut rng);
            let t = rng.normal_vec3(sigma_t);
            poses.push(Pose { r, t });
        }
        Ok(Perturbations { poses })
    }
}

/// Angle of a rotation, radians.
pub fn rotation_angle(q: DQuat) -> f64 {
    2.0 * libm::acos(q.w.abs().min(1.0))
}

/// A unit vector helper for tests and callers.
pub fn axis_of(q: DQuat) -> DVec3 {
    DVec3::new(q.x, q.y, q.z).normalize_or_zero()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_quantile_matches_kappa() {
        let k = kappa_for_angle(10.0).unwrap();
        assert!((800.0..840.0).contains(&k), "{k}");
        let mut rng = Rng::new(1);
        let mut a: Vec<f64> = (0..20_000)
            .map(|_| rotation_angle(sample_vmf(k, &mut rng)).to_degrees())
            .collect();
        a.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let p90 = a[18_000];
        let p50 = a[10_000];
        assert!((p90 - 10.0).abs() < 0.3, "p90 {p90}");
        assert!((p50 - 6.2).abs() < 0.3, "median {p50}");
        // Isotropic axes: the mean axis is near zero.
        let mut rng = Rng::new(2);
        let mean: DVec3 = (0..20_000)
            .map(|_| axis_of(sample_vmf(k, &mut rng)))
            .sum::<DVec3>()
            / 20_000.0;
        assert!(mean.length() < 0.03, "{mean}");
    }

    #[test]
    fn small_kappa_density_shape() {
        // For kappa = 2 the marginal of w on S^3 is ∝ exp(2w) sqrt(1-w^2)^... check E[w] against
        // numerical integration of exp(k w) (1-w^2)^(1/2) on [-1, 1].
        let k = 2.0;
        let (mut num, mut den) = (0.0, 0.0);
        let n = 20_000;
        for i in 0..n {
            let w = -1.0 + (i as f64 + 0.5) * 2.0 / n as f64;
            let f = libm::exp(k * w) * libm::sqrt(1.0 - w * w);
            num += w * f;
            den += f;
        }
        let mut rng = Rng::new(3);
        let m = 100_000;
        let ew: f64 = (0..m).map(|_| sample_vmf(k, &mut rng).w).sum::<f64>() / m as f64;
        assert!((ew - num / den).abs() < 0.01, "{ew} vs {}", num / den);
    }

    #[test]
    fn perturbation_set() {
        let p = Perturbations::random(50, 10.0, 0.05, 9).unwrap();
        assert_eq!(p.poses.len(), 51);
        assert_eq!(p.poses[0], Pose::IDENTITY);
        assert_eq!(p, Perturbations::random(50, 10.0, 0.05, 9).unwrap());
        let sd = libm::sqrt(
            p.poses[1..]
                .iter()
                .map(|q| q.t.length_squared())
                .sum::<f64>()
                / 150.0,
        );
        assert!((sd - 0.05).abs() < 0.01, "{sd}");
        assert!(Perturbations::random(5, 0.0, 0.05, 1).is_err());
        assert!(Perturbations::random(5, 10.0, -1.0, 1).is_err());
    }
}
