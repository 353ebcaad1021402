//! Simulated annealing on Metropolis-Hastings chains over poses (paper III-E, Eq. 7).
//!
//! Each chain mixes two proposal kernels: a *local* one, a small SE(3) step around the current
//! pose (vMF rotation, Gaussian translation, both shrinking as the temperature falls), and a
//! *global* one supplied by the caller (for fitting: align a random model point and normal with a
//! random scene point and normal). A proposal is accepted with probability
//! `min(1, exp((f(new) - f(old)) / T))`, i.e. the chain's invariant distribution at temperature
//! `T` is `exp(f / T)`, an increasing power of `exp(f)`. The temperature falls geometrically from
//! `t_start` to `t_end` over the first `cool_fraction` of the steps and stays at `t_end`. The
//! global kernel is not symmetric, so the chains are an optimiser, not an exact sampler, which
//! is all Eq. 7 asks. Chains are independent and seeded by their index: the result does not
//! depend on how chains are spread over threads.

use crate::error::{Error, Result};
use crate::geometry::Pose;
use crate::perturbation::{kappa_for_angle, sample_vmf};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// Annealing parameters (defaults after Nuklei's pose estimator, SPEC section 4, with fewer
/// steps: the objective here is smoother, see BENCHMARKS.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnnealParams {
    /// Independent chains.
    pub chains: usize,
    /// Steps per chain.
    pub steps: usize,
    /// Probability of a global proposal.
    pub global_fraction: f64,
    /// Starting temperature.
    pub t_start: f64,
    /// Final temperature.
    pub t_end: f64,
    /// Fraction of the steps over which the temperature falls.
    pub cool_fraction: f64,
    /// Local translation step (standard deviation, m) at `t_start`.
    pub local_sigma_t: f64,
    /// Local rotation step (90 % angle, degrees) at `t_start`.
    pub local_rot_deg: f64,
    /// Seed.
    pub seed: u64,
}

impl Default for AnnealParams {
    fn default() -> Self {
        AnnealParams {
            chains: 8,
            steps: 1500,
            global_fraction: 0.75,
            t_start: 0.5,
            t_end: 0.05,
            cool_fraction: 0.2,
            local_sigma_t: 0.01,
            local_rot_deg: 10.0,
            seed: 0,
        }
    }
}

impl AnnealParams {
    /// Check the parameters.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(Error::param(alloc::format!("annealing: {m}")));
        if self.chains == 0 || self.chains > 4096 {
            return bad("chains must be in 1..=4096");
        }
        if self.steps == 0 || self.steps > 10_000_000 {
            return bad("steps must be in 1..=1e7");
        }
        if !(0.0..=1.0).contains(&self.global_fraction)
            || !(0.0..=1.0).contains(&self.cool_fraction)
        {
            return bad("fractions must be in [0, 1]");
        }
        if !(self.t_start > 0.0
            && self.t_end > 0.0
            && self.t_start.is_finite()
            && self.t_end.is_finite())
        {
            return bad("temperatures must be finite and > 0");
        }
        if !(self.local_sigma_t >= 0.0 && self.local_sigma_t.is_finite()) {
            return bad("local_sigma_t must be finite and >= 0");
        }
        kappa_for_angle(self.local_rot_deg)?;
        Ok(())
    }
}

/// Best pose and value found by one chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainResult {
    /// Best pose visited.
    pub pose: Pose,
    /// Its objective value.
    pub value: f64,
    /// Accepted proposals.
    pub accepted: usize,
}

/// Temperature at step `k`.
pub fn temperature(p: &AnnealParams, k: usize) -> f64 {
    let cool = (p.cool_fraction * p.steps as f64).max(1.0);
    let f = (k as f64 / cool).min(1.0);
    p.t_start * libm::pow(p.t_end / p.t_start, f)
}

/// A small SE(3) step around `pose`, scaled by `scale` in (0, 1]: rotation about the point
/// `pivot` (the model's centre, so turning does not swing it far) and a translation.
pub fn local_step(
    pose: &Pose,
    pivot: glam::DVec3,
    p: &AnnealParams,
    scale: f64,
    rng: &mut Rng,
) -> Pose {
    let deg = (p.local_rot_deg * scale).max(0.05);
    let kappa = kappa_for_angle(deg.min(60.0)).unwrap_or(1e9);
    let dr = sample_vmf(kappa, rng);
    let dt = rng.normal_vec3(p.local_sigma_t * scale);
    let c = pose.transform_point(pivot);
    // x -> dr (x - c) + c + dt, after pose.
    let step = Pose {
        r: dr,
        t: c - dr * c + dt,
    };
    step.mul_pose(pose)
}

/// A feasibility test `R` (Eq. 6): true when the pose may be used.
pub type Feasible<'a> = &'a (dyn Fn(&Pose) -> bool + Sync);

/// Run chain `index`. `objective` maps a pose to a value (higher is better); `feasible` is
/// `R_T`, tested only for proposals that pass the Metropolis test (so the chain targets
/// `exp(f / T) R`, with the expensive test run as rarely as possible — Nuklei's early
/// rejection); `global` draws a global proposal; `start` is the first state (otherwise up to
/// 64 global draws until one is feasible). `pivot` is the model-frame centre of local steps.
pub fn run_chain(
    index: usize,
    objective: &dyn Fn(&Pose) -> f64,
    feasible: Feasible<'_>,
    global: &dyn Fn(&mut Rng) -> Option<Pose>,
    start: Option<Pose>,
    pivot: glam::DVec3,
    p: &AnnealParams,
) -> ChainResult {
    let mut rng = Rng::stream(p.seed, &[index as u64, 0x616e6e65]);
    let mut cur = start.unwrap_or(Pose::IDENTITY);
    let mut ok = start.is_some_and(|s| feasible(&s));
    for _ in 0..64 {
        if ok {
            break;
        }
        if let Some(g) = global(&mut rng) {
            cur = g;
            ok = feasible(&cur);
        }
    }
    let mut val = if ok {
        objective(&cur)
    } else {
        f64::NEG_INFINITY
    };
    let mut best = ChainResult {
        pose: cur,
        value: val,
        accepted: 0,
    };
    for k in 0..p.steps {
        let t = temperature(p, k);
        let scale = (t / p.t_start).max(0.1);
        let prop = if rng.uniform() < p.global_fraction {
            match global(&mut rng) {
                Some(g) => g,
                None => continue,
            }
        } else {
            local_step(&cur, pivot, p, scale, &mut rng)
        };
        let v = objective(&prop);
        let pass = v > val || (v.is_finite() && rng.uniform() < libm::exp((v - val) / t));
        if pass && feasible(&prop) {
            cur = prop;
            val = v;
            best.accepted += 1;
            if v > best.value {
                best.pose = prop;
                best.value = v;
            }
        }
    }
    best
}

/// Run all chains (in parallel on the host) and return them in chain order.
pub fn run_chains(
    objective: &(dyn Fn(&Pose) -> f64 + Sync),
    feasible: Feasible<'_>,
    global: &(dyn Fn(&mut Rng) -> Option<Pose> + Sync),
    pivot: glam::DVec3,
    p: &AnnealParams,
) -> Result<alloc::vec::Vec<ChainResult>> {
    p.validate()?;
    let one = |i: usize| run_chain(i, objective, feasible, global, None, pivot, p);
    #[cfg(feature = "std")]
    {
        use rayon::prelude::*;
        Ok((0..p.chains).into_par_iter().map(one).collect())
    }
    #[cfg(not(feature = "std"))]
    {
        Ok((0..p.chains).map(one).collect())
    }
}

/// Greedy polish: local steps at shrinking scales, keeping feasible improvements
/// (deterministic).
pub fn polish(
    objective: &dyn Fn(&Pose) -> f64,
    feasible: Feasible<'_>,
    start: Pose,
    pivot: glam::DVec3,
    p: &AnnealParams,
    steps: usize,
) -> (Pose, f64) {
    let mut rng = Rng::stream(p.seed, &[0x706f6c69]);
    let (mut best, mut val) = (start, objective(&start));
    let mut scale = 0.5;
    for _ in 0..steps {
        let cand = local_step(&best, pivot, p, scale, &mut rng);
        let v = objective(&cand);
        if v > val && feasible(&cand) {
            best = cand;
            val = v;
        } else {
            scale = (scale * 0.93).max(0.02);
        }
    }
    (best, val)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    #[test]
    fn finds_the_peak_of_a_pose_function() {
        // Objective peaked at a known pose; global proposals uniform in a 40 cm box.
        let truth = Pose::new(
            DQuat::from_rotation_z(0.8) * DQuat::from_rotation_x(0.3),
            DVec3::new(0.1, -0.05, 0.2),
        );
        let f = |t: &Pose| -> f64 {
            let dt = (t.t - truth.t).length();
            let da = t.angle_to(&truth);
            libm::exp(-dt * dt / (2.0 * 0.02 * 0.02)) * libm::exp(-da * da / (2.0 * 0.2 * 0.2))
        };
        let g = |r: &mut Rng| {
            Some(Pose::new(
                r.uniform_rotation(),
                DVec3::new(r.uniform() - 0.5, r.uniform() - 0.5, r.uniform() - 0.5) * 0.4,
            ))
        };
        let p = AnnealParams {
            steps: 3000,
            ..Default::default()
        };
        let any = |_: &Pose| true;
        let chains = run_chains(&f, &any, &g, DVec3::ZERO, &p).unwrap();
        let best = chains
            .iter()
            .max_by(|a, b| a.value.total_cmp(&b.value))
            .unwrap();
        let (pose, v) = polish(&f, &any, best.pose, DVec3::ZERO, &p, 300);
        assert!(v > 0.98, "{v}");
        assert!((pose.t - truth.t).length() < 0.005);
        assert!(pose.angle_to(&truth) < 0.05);
        // Deterministic.
        assert_eq!(chains, run_chains(&f, &any, &g, DVec3::ZERO, &p).unwrap());
        // A feasibility test that forbids the peak's half space keeps every chain out of it.
        let half = |t: &Pose| t.t.x < 0.05;
        let c = run_chains(&f, &half, &g, DVec3::ZERO, &p).unwrap();
        assert!(c.iter().all(|r| r.pose.t.x < 0.05));
        assert!(temperature(&p, 0) == 0.5 && (temperature(&p, 600) - 0.05).abs() < 1e-12);
        assert!(AnnealParams { chains: 0, ..p }.validate().is_err());
    }
}
