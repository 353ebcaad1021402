//! Seeded random numbers, identical on every target.
//!
//! One generator, xoshiro256++ (`rand_xoshiro`), seeded from a `u64` through SplitMix64;
//! [`Rng::stream`] derives independent generators for parallel work so results do not depend on
//! how work is split across threads. Normal deviates use Box-Muller with `libm`, so the bits are
//! the same on x86, wasm and Cortex-M.

use glam::{DQuat, DVec3};
use rand_core::{Rng as _, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The project's random generator.
#[derive(Debug, Clone)]
pub struct Rng {
    inner: Xoshiro256PlusPlus,
    spare: Option<f64>,
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Rng {
            inner: Xoshiro256PlusPlus::seed_from_u64(seed),
            spare: None,
        }
    }

    /// An independent generator for sub-task `ids` of the work seeded by `seed` (for example
    /// the pair `(i, j)` of a matrix): the same whatever thread runs it.
    pub fn stream(seed: u64, ids: &[u64]) -> Self {
        let mut h = splitmix(seed);
        for &i in ids {
            h = splitmix(h ^ i.wrapping_mul(0xD1B5_4A32_D192_ED03));
        }
        Self::new(h)
    }

    /// A uniform `u64`.
    pub fn next_u64(&mut self) -> u64 {
        self.inner.next_u64()
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in `[0, n)` (n > 0), unbiased (Lemire's method).
    pub fn below(&mut self, n: usize) -> usize {
        debug_assert!(n > 0);
        let n = n as u64;
        loop {
            let m = (self.next_u64() as u128) * (n as u128);
            let lo = m as u64;
            if lo >= n || lo >= n.wrapping_neg() % n {
                return (m >> 64) as usize;
            }
        }
    }

    /// Standard normal deviate (Box-Muller, both values used).
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = libm::sqrt(-2.0 * libm::log(u1));
        let (s, c) = libm::sincos(core::f64::consts::TAU * u2);
        self.spare = Some(r * s);
        r * c
    }

    /// Isotropic normal vector with standard deviation `sigma` per axis.
    pub fn normal_vec3(&mut self, sigma: f64) -> DVec3 {
        DVec3::new(self.normal(), self.normal(), self.normal()) * sigma
    }

    /// A uniformly distributed unit vector.
    pub fn unit_vec3(&mut self) -> DVec3 {
        loop {
            let v = self.normal_vec3(1.0);
            let l = v.length();
            if l > 1e-12 {
                return v / l;
            }
        }
    }

    /// A uniformly distributed rotation (Shoemake).
    pub fn uniform_rotation(&mut self) -> DQuat {
        let (u1, u2, u3) = (self.uniform(), self.uniform(), self.uniform());
        let a = libm::sqrt(1.0 - u1);
        let b = libm::sqrt(u1);
        let (s2, c2) = libm::sincos(core::f64::consts::TAU * u2);
        let (s3, c3) = libm::sincos(core::f64::consts::TAU * u3);
        DQuat::from_xyzw(a * s2, a * c2, b * s3, b * c3).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_moments() {
        let mut r = Rng::new(7);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = r.normal();
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
    }

    #[test]
    fn streams_differ_and_repeat() {
        let a = Rng::stream(1, &[2, 3]).next_u64();
        assert_eq!(a, Rng::stream(1, &[2, 3]).next_u64());
        assert_ne!(a, Rng::stream(1, &[3, 2]).next_u64());
        let mut r = Rng::new(3);
        let counts = (0..30_000).fold([0usize; 3], |mut c, _| {
            c[r.below(3)] += 1;
            c
        });
        assert!(
            counts.iter().all(|&c| (9_500..10_500).contains(&c)),
            "{counts:?}"
        );
    }
}
