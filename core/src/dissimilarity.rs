//! The pose-robust dissimilarity `d(P, Q)` (paper Eq. 4) and the pairwise matrix.
//!
//! `d(P, Q) = (1 - max_i s*(P, T_i(Q)))^p` over the identity and `l` small random transforms
//! applied about the hand-frame origin ([`crate::perturbation`]).
//!
//! Two searches for the max:
//! * [`Search::Random`]: the paper's: evaluate every `T_i` with all `M` draws.
//! * [`Search::Refine`]: evaluate every `T_i` with a few draws, re-evaluate the best few with
//!   all `M`, then climb from the best by local jitter of shrinking size. It reaches an equal
//!   or higher max for less work (measured by `protograsp bench`, see BENCHMARKS.md).
//!
//! Both use the same draws of `Q` for every transform (common random numbers), so the max is
//! taken over a deterministic, smooth function of `T` rather than over independent noise.

use crate::error::{positive, Error, ErrorKind, Result};
use crate::geometry::Pose;
use crate::perturbation::{kappa_for_angle, Perturbations, DEFAULT_ROT_DEG, DEFAULT_SIGMA_T};
use crate::progress::Progress;
use crate::similarity::{normalise, Part};
use alloc::vec;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// How the max of Eq. 4 is searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Search {
    /// The paper's random search over the `l` perturbations.
    Random,
    /// Coarse screening of the `l` perturbations, then local refinement of the best.
    Refine,
}

/// Parameters of Eq. 4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DissimilarityParams {
    /// Kernel bandwidth (m).
    pub sigma: f64,
    /// Number `l` of random perturbations (the identity is added).
    pub perturbations: usize,
    /// Translation standard deviation of the perturbations (m).
    pub sigma_t: f64,
    /// 90 % of perturbation rotations are below this angle (degrees).
    pub rot_deg: f64,
    /// Exponent `p`.
    pub p: f64,
    /// Monte Carlo draws `M` per similarity.
    pub samples: usize,
    /// Seed of perturbations and draws.
    pub seed: u64,
    /// Search strategy for the max.
    pub search: Search,
}

impl Default for DissimilarityParams {
    fn default() -> Self {
        DissimilarityParams {
            sigma: crate::density::DEFAULT_SIGMA,
            perturbations: 50,
            sigma_t: DEFAULT_SIGMA_T,
            rot_deg: DEFAULT_ROT_DEG,
            p: 2.0,
            samples: 1000,
            seed: 0,
            search: Search::Refine,
        }
    }
}

impl DissimilarityParams {
    /// Check every field.
    pub fn validate(&self) -> Result<()> {
        positive("sigma", self.sigma)?;
        positive("p", self.p)?;
        if self.p > 16.0 {
            return Err(Error::param(alloc::format!(
                "p = {} is absurd (at most 16)",
                self.p
            )));
        }
        if self.samples < 16 || self.samples > crate::similarity::MAX_SAMPLES {
            return Err(Error::param(alloc::format!(
                "samples must be in 16..={}, got {}",
                crate::similarity::MAX_SAMPLES,
                self.samples
            )));
        }
        kappa_for_angle(self.rot_deg)?;
        Perturbations::random(0, self.rot_deg, self.sigma_t, 0)?;
        if self.perturbations > 100_000 {
            return Err(Error::param("more than 100000 perturbations"));
        }
        Ok(())
    }

    /// The perturbation set these parameters define.
    pub fn perturbation_set(&self) -> Result<Perturbations> {
        Perturbations::random(self.perturbations, self.rot_deg, self.sigma_t, self.seed)
    }
}

/// Outcome of one dissimilarity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dissimilarity {
    /// `d(P, Q)`.
    pub d: f64,
    /// The max similarity found.
    pub max_similarity: f64,
    /// The transform of Q that reached it.
    pub best: Pose,
    /// Number of point evaluations spent (work measure).
    pub evaluations: u64,
}

/// `d(P, Q)` for prepared parts with a given perturbation set.
pub fn dissimilarity(
    p: &Part,
    q: &Part,
    perts: &Perturbations,
    params: &DissimilarityParams,
) -> Dissimilarity {
    let m = q.draws().len();
    let sim = |t: &Pose| normalise(p.cross(q, t), p.self_term(), q.self_term());
    let (best_s, best_t, evals) = match params.search {
        Search::Random => {
            let mut best = (-1.0, Pose::IDENTITY);
            for t in &perts.poses {
                let s = sim(t);
                if s > best.0 {
                    best = (s, *t);
                }
            }
            (best.0, best.1, (m * perts.poses.len()) as u64)
        }
        Search::Refine => refine(p, q, perts, &sim),
    };
    let best_s = best_s.clamp(0.0, 1.0);
    Dissimilarity {
        d: libm::pow(1.0 - best_s, params.p),
        max_similarity: best_s,
        best: best_t,
        evaluations: evals,
    }
}

fn refine(
    p: &Part,
    q: &Part,
    perts: &Perturbations,
    sim: &dyn Fn(&Pose) -> f64,
) -> (f64, Pose, u64) {
    let m = q.draws().len();
    let coarse = (m / 5).clamp(16, m);
    let mut evals = 0u64;
    // Screen: coarse cross terms (the normalisation is a common factor, ranks are unchanged).
    let mut scored: Vec<(f64, usize)> = perts
        .poses
        .iter()
        .enumerate()
        .map(|(i, t)| (p.cross_partial(q, t, coarse), i))
        .collect();
    evals += (coarse * perts.poses.len()) as u64;
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let keep = scored.len().min(4);
    let mut best = (-1.0, Pose::IDENTITY);
    for &(_, i) in &scored[..keep] {
        let s = sim(&perts.poses[i]);
        evals += m as u64;
        if s > best.0 {
            best = (s, perts.poses[i]);
        }
    }
    // Climb: mean-shift steps on the field's gradient from the best, kept while they improve.
    let mut step_evals = 0u64;
    for _ in 0..REFINE_STEPS {
        let cand = p.ascend(q, &best.1);
        let s = sim(&cand);
        step_evals += 2 * m as u64;
        if s > best.0 + 1e-6 {
            best = (s, cand);
        } else {
            break;
        }
    }
    evals += step_evals;
    (best.0, best.1, evals)
}

/// Most mean-shift steps of [`Search::Refine`].
pub const REFINE_STEPS: usize = 10;

/// A symmetric pairwise dissimilarity matrix, row-major `n x n`, zero diagonal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Matrix {
    /// Order.
    pub n: usize,
    /// Entries, row-major.
    pub data: Vec<f64>,
}

impl Matrix {
    /// A matrix from rows, checking squareness, finiteness and symmetry (1e-9).
    pub fn try_from_rows(rows: &[Vec<f64>]) -> Result<Self> {
        let n = rows.len();
        if n == 0 {
            return Err(Error::new(ErrorKind::Empty, "matrix has no row"));
        }
        let mut data = Vec::with_capacity(n * n);
        for (i, r) in rows.iter().enumerate() {
            if r.len() != n {
                return Err(Error::new(
                    ErrorKind::Mismatch,
                    alloc::format!("row {} has {} entries, expected {n}", i + 1, r.len()),
                ));
            }
            if let Some(j) = r.iter().position(|v| !v.is_finite()) {
                return Err(Error::new(
                    ErrorKind::NonFinite,
                    alloc::format!("entry ({}, {}) is not finite", i + 1, j + 1),
                ));
            }
            data.extend_from_slice(r);
        }
        let m = Matrix { n, data };
        for i in 0..n {
            for j in 0..i {
                if (m.get(i, j) - m.get(j, i)).abs() > 1e-9 {
                    return Err(Error::new(
                        ErrorKind::Mismatch,
                        alloc::format!("matrix is not symmetric at ({}, {})", i + 1, j + 1),
                    ));
                }
            }
        }
        Ok(m)
    }

    /// Entry `(i, j)`.
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.n + j]
    }
}

/// The pairwise matrix `D_ij = d(P_i, P_j)` for `i < j`, mirrored (the perturbation
/// distribution is symmetric under inversion, so `d` is symmetric in expectation; computing
/// one triangle halves the work). Each pair is independent and deterministic, so the result is
/// the same on any thread count. Reports one unit of progress per pair and stops with
/// [`ErrorKind::Cancelled`] when asked.
pub fn pairwise(
    parts: &[Part],
    params: &DissimilarityParams,
    progress: &dyn Progress,
) -> Result<Matrix> {
    params.validate()?;
    let perts = params.perturbation_set()?;
    let n = parts.len();
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .collect();
    progress.begin("dissimilarity matrix", pairs.len() as u64);
    let one = |&(i, j): &(usize, usize)| -> Result<f64> {
        if progress.cancelled() {
            return Err(Error::cancelled());
        }
        let d = dissimilarity(&parts[i], &parts[j], &perts, params).d;
        progress.advance(1);
        Ok(d)
    };
    #[cfg(feature = "std")]
    let values: Result<Vec<f64>> = {
        use rayon::prelude::*;
        pairs.par_iter().map(one).collect()
    };
    #[cfg(not(feature = "std"))]
    let values: Result<Vec<f64>> = pairs.iter().map(one).collect();
    let values = values?;
    let mut data = vec![0.0; n * n];
    for (&(i, j), d) in pairs.iter().zip(values) {
        data[i * n + j] = d;
        data[j * n + i] = d;
    }
    Ok(Matrix { n, data })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::TriMesh;
    use crate::progress::{Counter, Silent};
    use glam::{DQuat, DVec3};

    fn box_part(h: DVec3, seed: u64) -> Vec<DVec3> {
        let mut m = TriMesh::cuboid(h);
        m.transform(&Pose::from_translation(DVec3::new(0.0, 0.0, 0.12)));
        m.sample_surface(1500, seed).unwrap().points
    }

    #[test]
    fn identical_parts_are_at_zero_and_perturbed_copies_are_close() {
        let params = DissimilarityParams::default();
        let perts = params.perturbation_set().unwrap();
        let a = box_part(DVec3::new(0.03, 0.04, 0.05), 1);
        let pa = Part::prepare(&a, 0.01, 1000, 2).unwrap();
        let d0 = dissimilarity(&pa, &pa, &perts, &params);
        assert!(d0.d < 1e-3, "{d0:?}");
        // A copy moved by 3 degrees and 1 cm: Eq. 4 absorbs the offset, s* alone does not.
        let t = Pose::new(
            DQuat::from_rotation_x(3f64.to_radians()),
            DVec3::new(0.01, 0.0, 0.0),
        );
        let b: Vec<DVec3> = a.iter().map(|x| t.transform_point(*x)).collect();
        let pb = Part::prepare(&b, 0.01, 1000, 3).unwrap();
        let plain = 1.0 - pa.similarity(&pb, &Pose::IDENTITY);
        let robust = dissimilarity(&pa, &pb, &perts, &params);
        assert!(robust.d < 0.01, "{robust:?}");
        assert!(
            robust.d < plain * plain * 0.5,
            "robust {} plain {}",
            robust.d,
            plain * plain
        );
        // A different shape stays far.
        let c = box_part(DVec3::new(0.01, 0.08, 0.02), 4);
        let pc = Part::prepare(&c, 0.01, 1000, 5).unwrap();
        assert!(dissimilarity(&pa, &pc, &perts, &params).d > 0.05);
    }

    #[test]
    fn refine_finds_at_least_the_random_max() {
        let a = box_part(DVec3::new(0.03, 0.04, 0.05), 1);
        let t = Pose::new(DQuat::from_rotation_z(0.12), DVec3::new(0.02, -0.015, 0.01));
        let b: Vec<DVec3> = a.iter().map(|x| t.transform_point(*x)).collect();
        let pa = Part::prepare(&a, 0.01, 1000, 2).unwrap();
        let pb = Part::prepare(&b, 0.01, 1000, 3).unwrap();
        let mut params = DissimilarityParams {
            search: Search::Random,
            ..Default::default()
        };
        let perts = params.perturbation_set().unwrap();
        let r = dissimilarity(&pa, &pb, &perts, &params);
        params.search = Search::Refine;
        let f = dissimilarity(&pa, &pb, &perts, &params);
        assert!(f.max_similarity >= r.max_similarity - 1e-3, "{f:?} {r:?}");
        assert!(f.evaluations < r.evaluations);
    }

    #[test]
    fn matrix_symmetric_deterministic_cancellable() {
        let parts: Vec<Part> = (0..5)
            .map(|k| {
                let pts = box_part(DVec3::new(0.02 + 0.01 * k as f64, 0.03, 0.04), k);
                Part::prepare(&pts, 0.01, 400, k).unwrap()
            })
            .collect();
        let params = DissimilarityParams {
            samples: 400,
            perturbations: 20,
            ..Default::default()
        };
        let m1 = pairwise(&parts, &params, &Silent).unwrap();
        let m2 = pairwise(&parts, &params, &Silent).unwrap();
        assert_eq!(m1, m2);
        for i in 0..5 {
            assert_eq!(m1.get(i, i), 0.0);
            for j in 0..5 {
                assert_eq!(m1.get(i, j), m1.get(j, i));
            }
        }
        // Neighbours in size are closer than the extremes.
        assert!(m1.get(0, 1) < m1.get(0, 4));
        let c = Counter::default();
        c.cancel_after
            .store(3, core::sync::atomic::Ordering::Relaxed);
        assert_eq!(
            pairwise(&parts, &params, &c).unwrap_err().kind(),
            ErrorKind::Cancelled
        );
    }

    #[test]
    fn bad_params() {
        let p = DissimilarityParams {
            samples: 0,
            ..Default::default()
        };
        assert!(p.validate().is_err());
        let p = DissimilarityParams {
            rot_deg: f64::NAN,
            ..Default::default()
        };
        assert!(p.validate().is_err());
        assert!(Matrix::try_from_rows(&[vec![0.0, 1.0], vec![2.0, 0.0]]).is_err());
        assert!(Matrix::try_from_rows(&[vec![0.0, 1.0]]).is_err());
    }
}
