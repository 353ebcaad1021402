//! Normalised-cuts clustering (Shi and Malik 2000) in the embedding of Eq. 5 (paper III-D).
//!
//! The affinity is `W_ij = exp(-delta_ij^2 / (2 tau^2))` on embedded distances, with the
//! scale rule `tau` = the median, over items, of the distance to their `m`-th nearest
//! neighbour, `m = clamp(n / 4, 1, 7)`: local enough that tight clusters stay tight (a cluster
//! of a quarter of the items or more keeps its neighbours inside), global so that one number
//! describes the data. The relaxed problem is solved spectrally
//! (Ng-Jordan-Weiss form): the top `k` eigenvectors of `D^-1/2 W D^-1/2`, rows normalised, then
//! k-means with seeded k-means++ starts (the best of 16 by inertia).
//!
//! The number of clusters is given, or chosen by the largest eigengap of `D^-1/2 W D^-1/2`
//! among `k = 2..=k_max` (the relaxation's own criterion: a gap after `k` eigenvalues near 1
//! means `k` nearly disconnected groups; `k = 1` is never chosen automatically for 4 items or
//! more, since a one-prototype dictionary is not a clustering). Labels are renumbered by first
//! appearance.

use crate::error::{Error, ErrorKind, Result};
use crate::rng::Rng;
use alloc::vec;
use alloc::vec::Vec;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// How many clusters to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ClusterCount {
    /// Exactly this many (at least 1, at most the item count).
    Fixed(usize),
    /// Choose by eigengap, up to this many.
    Auto {
        /// Largest count considered.
        max: usize,
    },
}

/// Result of a clustering.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clustering {
    /// Label of every item, `0..k`.
    pub labels: Vec<usize>,
    /// Number of clusters.
    pub k: usize,
    /// The affinity scale used.
    pub tau: f64,
    /// Leading eigenvalues of the normalised affinity (decreasing).
    pub eigenvalues: Vec<f64>,
}

/// Cluster items given their squared pairwise distances (row-major `n x n`).
pub fn normalized_cuts(
    dist2: &[f64],
    n: usize,
    count: ClusterCount,
    seed: u64,
) -> Result<Clustering> {
    if n == 0 {
        return Err(Error::new(ErrorKind::Empty, "nothing to cluster"));
    }
    if dist2.len() != n * n {
        return Err(Error::new(
            ErrorKind::Mismatch,
            alloc::format!("{} distances for {n} items", dist2.len()),
        ));
    }
    if dist2.iter().any(|v| !v.is_finite() || *v < -1e-12) {
        return Err(Error::new(
            ErrorKind::NonFinite,
            "distances must be finite and >= 0",
        ));
    }
    match count {
        ClusterCount::Fixed(k) if k == 0 || k > n => {
            return Err(Error::param(alloc::format!(
                "cluster count {k} must be in 1..={n} (the number of items)"
            )))
        }
        ClusterCount::Auto { max: 0 } => {
            return Err(Error::param("automatic cluster count needs max >= 1"))
        }
        _ => {}
    }
    if n == 1 {
        return Ok(Clustering {
            labels: vec![0],
            k: 1,
            tau: 0.0,
            eigenvalues: vec![1.0],
        });
    }
    let tau = scale(dist2, n);
    let w = DMatrix::from_fn(n, n, |i, j| {
        if tau > 0.0 {
            libm::exp(-dist2[i * n + j].max(0.0) / (2.0 * tau * tau))
        } else if dist2[i * n + j] <= 0.0 {
            1.0
        } else {
            0.0
        }
    });
    let deg: Vec<f64> = (0..n).map(|i| w.row(i).sum()).collect();
    let m = DMatrix::from_fn(n, n, |i, j| w[(i, j)] / libm::sqrt(deg[i] * deg[j]));
    let (eigenvalues, vectors) = crate::embedding::sorted_eigen(m, "the affinity")?;
    let k = match count {
        ClusterCount::Fixed(k) => k,
        ClusterCount::Auto { max } => {
            let kmax = max.min(n - 1);
            let kmin = if n >= 4 { 2.min(kmax) } else { 1 };
            (kmin..=kmax)
                .max_by(|&a, &b| {
                    let ga = eigenvalues[a - 1] - eigenvalues[a];
                    let gb = eigenvalues[b - 1] - eigenvalues[b];
                    ga.total_cmp(&gb).then(b.cmp(&a))
                })
                .unwrap_or(1)
        }
    };
    // Spectral rows, normalised to the unit sphere.
    let rows: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let mut r: Vec<f64> = vectors[..k].iter().map(|v| v[i]).collect();
            let l = libm::sqrt(r.iter().map(|x| x * x).sum::<f64>());
            if l > 0.0 {
                r.iter_mut().for_each(|x| *x /= l);
            }
            r
        })
        .collect();
    let labels = kmeans(&rows, k, seed, 16)?;
    Ok(Clustering {
        labels,
        k,
        tau,
        eigenvalues: eigenvalues.into_iter().take(10).collect(),
    })
}

fn scale(dist2: &[f64], n: usize) -> f64 {
    let kth = (n / 4).clamp(1, 7).min(n - 1);
    let mut per: Vec<f64> = (0..n)
        .map(|i| {
            let mut d: Vec<f64> = (0..n)
                .filter(|&j| j != i)
                .map(|j| dist2[i * n + j].max(0.0))
                .collect();
            d.sort_by(f64::total_cmp);
            libm::sqrt(d[kth - 1])
        })
        .collect();
    per.sort_by(f64::total_cmp);
    per[n / 2]
}

/// k-means on rows with seeded k-means++ starts; the best of `restarts` by inertia. Labels are
/// renumbered by first appearance.
pub fn kmeans(rows: &[Vec<f64>], k: usize, seed: u64, restarts: usize) -> Result<Vec<usize>> {
    let n = rows.len();
    if k == 0 || k > n {
        return Err(Error::param(alloc::format!(
            "k-means with k = {k} on {n} items"
        )));
    }
    let d2 = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
    let mut best: Option<(f64, Vec<usize>)> = None;
    for r in 0..restarts.max(1) {
        let mut rng = Rng::stream(seed, &[r as u64]);
        let mut centres: Vec<Vec<f64>> = vec![rows[rng.below(n)].clone()];
        while centres.len() < k {
            let w: Vec<f64> = rows
                .iter()
                .map(|x| {
                    centres
                        .iter()
                        .map(|c| d2(x, c))
                        .fold(f64::INFINITY, f64::min)
                })
                .collect();
            let total: f64 = w.iter().sum();
            let pick = if total > 0.0 {
                let mut u = rng.uniform() * total;
                let mut idx = n - 1;
                for (i, wi) in w.iter().enumerate() {
                    if u < *wi {
                        idx = i;
                        break;
                    }
                    u -= wi;
                }
                idx
            } else {
                rng.below(n)
            };
            centres.push(rows[pick].clone());
        }
        let mut labels = vec![0usize; n];
        for _ in 0..200 {
            let mut changed = false;
            for (i, x) in rows.iter().enumerate() {
                let l = (0..k)
                    .min_by(|&a, &b| {
                        d2(x, &centres[a])
                            .total_cmp(&d2(x, &centres[b]))
                            .then(a.cmp(&b))
                    })
                    .unwrap_or(0);
                if l != labels[i] {
                    labels[i] = l;
                    changed = true;
                }
            }
            for (c, centre) in centres.iter_mut().enumerate() {
                let members: Vec<&Vec<f64>> = rows
                    .iter()
                    .zip(&labels)
                    .filter(|(_, &l)| l == c)
                    .map(|(x, _)| x)
                    .collect();
                if members.is_empty() {
                    continue;
                }
                for (d, v) in centre.iter_mut().enumerate() {
                    *v = members.iter().map(|m| m[d]).sum::<f64>() / members.len() as f64;
                }
            }
            if !changed {
                break;
            }
        }
        let inertia: f64 = rows
            .iter()
            .zip(&labels)
            .map(|(x, &l)| d2(x, &centres[l]))
            .sum();
        if best.as_ref().is_none_or(|b| inertia < b.0 - 1e-12) {
            best = Some((inertia, labels));
        }
    }
    let labels = best.map(|b| b.1).unwrap_or_default();
    Ok(renumber(&labels))
}

/// Renumber labels by first appearance (0 for the first item's cluster, ...).
pub fn renumber(labels: &[usize]) -> Vec<usize> {
    let mut map: Vec<(usize, usize)> = Vec::new();
    labels
        .iter()
        .map(|&l| match map.iter().find(|(a, _)| *a == l) {
            Some(&(_, b)) => b,
            None => {
                let b = map.len();
                map.push((l, b));
                b
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blobs(seed: u64) -> (Vec<[f64; 2]>, Vec<usize>) {
        let mut r = Rng::new(seed);
        let centres = [[0.0, 0.0], [1.0, 0.2], [0.3, 1.1]];
        let mut pts = Vec::new();
        let mut truth = Vec::new();
        for (c, m) in centres.iter().enumerate() {
            for _ in 0..(10 + 5 * c) {
                pts.push([m[0] + 0.08 * r.normal(), m[1] + 0.08 * r.normal()]);
                truth.push(c);
            }
        }
        (pts, truth)
    }

    fn d2(pts: &[[f64; 2]]) -> Vec<f64> {
        let n = pts.len();
        let mut d = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                d[i * n + j] = (pts[i][0] - pts[j][0]).powi(2) + (pts[i][1] - pts[j][1]).powi(2);
            }
        }
        d
    }

    #[test]
    fn recovers_three_blobs_fixed_and_auto() {
        let (pts, truth) = blobs(1);
        let n = pts.len();
        for count in [ClusterCount::Fixed(3), ClusterCount::Auto { max: 8 }] {
            let c = normalized_cuts(&d2(&pts), n, count, 7).unwrap();
            assert_eq!(c.k, 3, "{count:?}");
            assert_eq!(c.labels, renumber(&truth), "{count:?}");
        }
    }

    #[test]
    fn two_blocks_of_two() {
        let d = [
            0.0, 1.0, 25.0, 25.0, 1.0, 0.0, 25.0, 25.0, 25.0, 25.0, 0.0, 1.0, 25.0, 25.0, 1.0, 0.0,
        ];
        let c = normalized_cuts(&d, 4, ClusterCount::Auto { max: 3 }, 1).unwrap();
        assert_eq!(c.labels, vec![0, 0, 1, 1]);
    }

    #[test]
    fn deterministic_and_checked() {
        let (pts, _) = blobs(2);
        let n = pts.len();
        let a = normalized_cuts(&d2(&pts), n, ClusterCount::Fixed(2), 3).unwrap();
        assert_eq!(
            a,
            normalized_cuts(&d2(&pts), n, ClusterCount::Fixed(2), 3).unwrap()
        );
        assert!(normalized_cuts(&d2(&pts), n, ClusterCount::Fixed(0), 3).is_err());
        assert!(normalized_cuts(&d2(&pts), n, ClusterCount::Fixed(n + 1), 3).is_err());
        assert!(normalized_cuts(&[0.0, f64::NAN, 1.0, 0.0], 2, ClusterCount::Fixed(1), 3).is_err());
        assert_eq!(renumber(&[2, 2, 0, 1, 0]), vec![0, 0, 1, 2, 1]);
    }
}
