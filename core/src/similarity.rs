//! The normalised surface similarity `s*` (paper Eq. 1-2, normalised as in SPEC section 3).
//!
//! `s*(P, Q) = <phi_P, phi_Q> / sqrt(<phi_P, phi_P> <phi_Q, phi_Q>)`, in `[0, 1]`, 1 exactly when
//! the densities agree. Two estimators of the inner products:
//!
//! * [`Estimator::Exact`]: the closed form `(1/nm) sum_ij exp(-|a_i - b_j|^2 / (4 sigma^2))`,
//!   deterministic, O(nm): for tests and small inputs.
//! * [`Estimator::MonteCarlo`]: Eq. 2, `2^(3/2) (1/M) sum_k phi_P(x_k)` with `x_k ~ phi_Q`,
//!   where `phi_P` is read from a [`DensityField`]; O(M) per evaluation once the part is
//!   prepared, and unbiased for the same quantity.
//!
//! A [`Part`] holds what a part needs for repeated Monte Carlo similarities: its field, a fixed
//! set of draws from its own density (reused for every perturbation, so comparisons between
//! perturbations are not blurred by independent noise) and its self term, which does not change
//! under rigid motion and is therefore computed once.
//!
//! ```
//! use protograsp::similarity::{similarity, Estimator};
//! use protograsp::geometry::DVec3;
//! let p: Vec<DVec3> = (0..50).map(|i| DVec3::new(i as f64 * 1e-3, 0.0, 0.0)).collect();
//! let s = similarity(&p, &p, 0.01, Estimator::Exact).unwrap();
//! assert!((s - 1.0).abs() < 1e-12);
//! ```

use crate::density::{Density, DensityField, DEFAULT_SPACING};
use crate::error::{positive, Error, Result};
use crate::geometry::Pose;
use crate::rng::Rng;
use alloc::vec::Vec;
use glam::{DVec3, Mat3, Vec3};

/// `2^(3/2)`: the ratio between the exact cross term and `E_{x ~ phi_Q}[phi_P(x)]`.
pub const MC_SCALE: f64 = 2.828_427_124_746_190_3;

/// How inner products of densities are computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Estimator {
    /// Closed form, O(nm).
    Exact,
    /// Monte Carlo (Eq. 2) with `samples` draws from `seed`.
    MonteCarlo {
        /// Number of draws `M`.
        samples: usize,
        /// Seed of the draws.
        seed: u64,
    },
}

impl Default for Estimator {
    fn default() -> Self {
        Estimator::MonteCarlo {
            samples: 1000,
            seed: 0,
        }
    }
}

/// Most Monte Carlo draws accepted for one part (keeps memory bounded on absurd input).
pub const MAX_SAMPLES: usize = 1 << 22;

/// `s*(P, Q)` for two point sets, coordinates used as given.
pub fn similarity(p: &[DVec3], q: &[DVec3], sigma: f64, est: Estimator) -> Result<f64> {
    match est {
        Estimator::Exact => {
            let dp = Density::try_new(p.to_vec(), sigma)?;
            let dq = Density::try_new(q.to_vec(), sigma)?;
            let pq = dp.exact_inner(&dq)?;
            let pp = dp.exact_inner(&dp)?;
            let qq = dq.exact_inner(&dq)?;
            Ok(normalise(pq, pp, qq))
        }
        Estimator::MonteCarlo { samples, seed } => {
            let pp = Part::prepare(p, sigma, samples, seed)?;
            let pq = Part::prepare(q, sigma, samples, seed ^ 0x5bd1_e995)?;
            Ok(pp.similarity(&pq, &Pose::IDENTITY))
        }
    }
}

/// `pq / sqrt(pp qq)` clamped to `[0, 1]` (Monte Carlo noise can overshoot 1 slightly).
pub fn normalise(pq: f64, pp: f64, qq: f64) -> f64 {
    let d = libm::sqrt(pp * qq);
    if d > 0.0 {
        (pq / d).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// A part prepared for fast Monte Carlo similarities.
#[derive(Debug, Clone)]
pub struct Part {
    field: DensityField,
    draws: Vec<Vec3>,
    self_term: f64,
    sigma: f64,
}

impl Part {
    /// Prepare `points` with bandwidth `sigma` and `samples` draws from `seed`.
    pub fn prepare(points: &[DVec3], sigma: f64, samples: usize, seed: u64) -> Result<Self> {
        positive("sigma", sigma)?;
        if samples == 0 || samples > MAX_SAMPLES {
            return Err(Error::param(alloc::format!(
                "Monte Carlo samples must be in 1..={MAX_SAMPLES}, got {samples}"
            )));
        }
        let density = Density::try_new(points.to_vec(), sigma)?;
        let field = DensityField::build(points, sigma, DEFAULT_SPACING)?;
        let mut rng = Rng::new(seed);
        let draws: Vec<Vec3> = (0..samples)
            .map(|_| density.sample(&mut rng).as_vec3())
            .collect();
        // The self term uses its own, larger set of draws: it enters every similarity of the
        // part, so its noise is worth reducing once.
        let self_draws = samples.max(4096);
        let s: f64 = (0..self_draws)
            .map(|_| field.eval(density.sample(&mut rng).as_vec3()) as f64)
            .sum();
        let self_term = MC_SCALE * s / self_draws as f64;
        Ok(Part {
            field,
            draws,
            self_term,
            sigma,
        })
    }

    /// The self term `<phi_P, phi_P>` (exact-form scale).
    pub fn self_term(&self) -> f64 {
        self.self_term
    }

    /// The bandwidth.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// The density field of the part.
    pub fn field(&self) -> &DensityField {
        &self.field
    }

    /// The fixed draws from the part's own density.
    pub fn draws(&self) -> &[Vec3] {
        &self.draws
    }

    /// Monte Carlo cross term `<phi_self, phi_{T(Q)}>`: draws of `q` moved by `t`, evaluated in
    /// this part's field.
    pub fn cross(&self, q: &Part, t: &Pose) -> f64 {
        self.cross_draws(&q.draws, t)
    }

    /// Cross term over the first `k` draws of `q` only (coarse evaluations in searches).
    pub fn cross_partial(&self, q: &Part, t: &Pose, k: usize) -> f64 {
        self.cross_draws(&q.draws[..k.min(q.draws.len())], t)
    }

    fn cross_draws(&self, draws: &[Vec3], t: &Pose) -> f64 {
        if draws.is_empty() {
            return 0.0;
        }
        let r = Mat3::from_quat(t.r.as_quat());
        let tt = t.t.as_vec3();
        let mut s = 0.0f32;
        // Chunked f32 sums, accumulated in f64, keep rounding error negligible for large M.
        let mut acc = 0.0f64;
        for (i, x) in draws.iter().enumerate() {
            s += self.field.eval(r * *x + tt);
            if i % 256 == 255 {
                acc += s as f64;
                s = 0.0;
            }
        }
        acc += s as f64;
        MC_SCALE * acc / draws.len() as f64
    }

    /// One mean-shift step on the pose of `q`: moves `t` uphill on the cross term using the
    /// field's gradient at the moved draws. The translation step is the mean-shift step
    /// `sigma^2 grad / phi`; the rotation, about the draws' centroid, uses the torque of the
    /// same gradient scaled by the draws' spread. Returns the proposed pose (the caller
    /// accepts it only if it improves the score).
    pub fn ascend(&self, q: &Part, t: &Pose) -> Pose {
        let r = Mat3::from_quat(t.r.as_quat());
        let tt = t.t.as_vec3();
        let n = q.draws.len().max(1) as f32;
        let ys: Vec<Vec3> = q.draws.iter().map(|x| r * *x + tt).collect();
        let c = ys.iter().copied().sum::<Vec3>() / n;
        let (mut f, mut g, mut tau, mut spread) = (0.0f32, Vec3::ZERO, Vec3::ZERO, 0.0f32);
        for y in &ys {
            let (v, gr) = self.field.eval_grad(*y);
            f += v;
            g += gr;
            tau += (*y - c).cross(gr);
            spread += (*y - c).length_squared();
        }
        if f <= 0.0 {
            return *t;
        }
        let s2 = (self.sigma * self.sigma) as f32;
        let dt = g * (s2 / f);
        let dw = tau * (s2 / f) / (spread / n).max(1e-8);
        let dq = glam::DQuat::from_scaled_axis(dw.as_dvec3());
        let c = c.as_dvec3();
        // Rotate about c, then translate: x -> dq (x - c) + c + dt.
        let rot = Pose::new(dq, c - dq * c + dt.as_dvec3());
        rot.mul_pose(t)
    }

    /// `s*(self, T(q))`.
    pub fn similarity(&self, q: &Part, t: &Pose) -> f64 {
        normalise(self.cross(q, t), self.self_term, q.self_term)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::TriMesh;

    fn plate(w: f64, h: f64, n: usize, seed: u64) -> Vec<DVec3> {
        let m = TriMesh::try_new(
            alloc::vec![
                DVec3::new(-w, -h, 0.0),
                DVec3::new(w, -h, 0.0),
                DVec3::new(w, h, 0.0),
                DVec3::new(-w, h, 0.0)
            ],
            alloc::vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        m.sample_surface(n, seed).unwrap().points
    }

    #[test]
    fn identical_is_one_and_far_is_zero() {
        let p = plate(0.03, 0.02, 800, 1);
        assert!((similarity(&p, &p, 0.01, Estimator::Exact).unwrap() - 1.0).abs() < 1e-12);
        let far: Vec<DVec3> = p.iter().map(|v| *v + DVec3::X).collect();
        assert_eq!(similarity(&p, &far, 0.01, Estimator::Exact).unwrap(), 0.0);
    }

    #[test]
    fn exact_closed_form_for_two_points() {
        // One point each, distance d: pq = exp(-d^2/4s^2), pp = qq = 1.
        let d = 0.013;
        let s = similarity(
            &[DVec3::ZERO],
            &[DVec3::new(d, 0.0, 0.0)],
            0.01,
            Estimator::Exact,
        )
        .unwrap();
        assert!((s - libm::exp(-d * d / 4e-4)).abs() < 1e-12);
    }

    #[test]
    fn monte_carlo_agrees_with_exact() {
        let p = plate(0.03, 0.02, 1500, 2);
        for shift in [0.0, 0.005, 0.012, 0.025] {
            let q: Vec<DVec3> = plate(0.025, 0.025, 1200, 3)
                .iter()
                .map(|v| *v + DVec3::new(0.0, 0.0, shift))
                .collect();
            let ex = similarity(&p, &q, 0.01, Estimator::Exact).unwrap();
            let mc = similarity(
                &p,
                &q,
                0.01,
                Estimator::MonteCarlo {
                    samples: 20_000,
                    seed: 4,
                },
            )
            .unwrap();
            assert!((ex - mc).abs() < 0.02, "shift {shift}: exact {ex} mc {mc}");
        }
    }

    #[test]
    fn invariant_under_common_rigid_motion() {
        let p = plate(0.03, 0.02, 600, 5);
        let q: Vec<DVec3> = plate(0.02, 0.03, 600, 6)
            .iter()
            .map(|v| *v + DVec3::new(0.004, 0.0, 0.006))
            .collect();
        let t = Pose::new(
            glam::DQuat::from_rotation_y(0.9),
            DVec3::new(0.3, -0.1, 0.2),
        );
        let tp: Vec<DVec3> = p.iter().map(|v| t.transform_point(*v)).collect();
        let tq: Vec<DVec3> = q.iter().map(|v| t.transform_point(*v)).collect();
        let a = similarity(&p, &q, 0.01, Estimator::Exact).unwrap();
        let b = similarity(&tp, &tq, 0.01, Estimator::Exact).unwrap();
        assert!((a - b).abs() < 1e-9);
        // Moving Q by T through Part::similarity equals moving the points.
        let pp = Part::prepare(&p, 0.01, 4000, 7).unwrap();
        let pq = Part::prepare(&q, 0.01, 4000, 8).unwrap();
        let shift = Pose::from_translation(DVec3::new(0.0, 0.0, 0.01));
        let moved: Vec<DVec3> = q.iter().map(|v| shift.transform_point(*v)).collect();
        let ex = similarity(&p, &moved, 0.01, Estimator::Exact).unwrap();
        assert!((pp.similarity(&pq, &shift) - ex).abs() < 0.03);
    }

    #[test]
    fn rejects_bad_input() {
        assert!(similarity(&[], &[DVec3::ZERO], 0.01, Estimator::Exact).is_err());
        assert!(similarity(&[DVec3::ZERO], &[DVec3::ZERO], f64::NAN, Estimator::Exact).is_err());
        assert!(similarity(
            &[DVec3::ZERO],
            &[DVec3::ZERO],
            0.01,
            Estimator::MonteCarlo {
                samples: 0,
                seed: 1
            }
        )
        .is_err());
        assert!(similarity(
            &[DVec3::splat(f64::NAN)],
            &[DVec3::ZERO],
            0.01,
            Estimator::Exact
        )
        .is_err());
    }
}
