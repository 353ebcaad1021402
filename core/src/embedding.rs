//! The geometric embedding of a dissimilarity matrix (paper Eq. 5).
//!
//! Treating `D` as distances, the double-centred Gram matrix is
//! `K = -1/2 J (D o D) J` with `J = I - 11^T / n`. Its Frobenius-nearest positive
//! semi-definite matrix `C = argmin ||K - C||_F` is obtained in closed form by setting the
//! negative eigenvalues of `K` to zero. The embedded coordinates are `X = V sqrt(L+)` (rows are
//! points, columns sorted by decreasing eigenvalue), so that `C = X X^T` and embedded
//! distances are `delta_ij^2 = C_ii + C_jj - 2 C_ij`. The leading two columns give the paper's
//! Fig. 4.

use crate::dissimilarity::Matrix;
use crate::error::{Error, ErrorKind, Result};
use alloc::vec::Vec;
use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// The embedding of `n` items.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Embedding {
    /// Number of items.
    pub n: usize,
    /// Eigenvalues of `K`, decreasing (negative ones included, for diagnostics).
    pub eigenvalues: Vec<f64>,
    /// Coordinates, `n` rows of `dim` columns (only columns with positive eigenvalues).
    pub coords: Vec<Vec<f64>>,
}

impl Embedding {
    /// Embed a dissimilarity matrix.
    pub fn from_dissimilarities(d: &Matrix) -> Result<Self> {
        let n = d.n;
        if n == 0 {
            return Err(Error::new(ErrorKind::Empty, "embedding of an empty matrix"));
        }
        if d.data.iter().any(|v| !v.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                "dissimilarity matrix has a non-finite entry",
            ));
        }
        let d2 = DMatrix::from_fn(n, n, |i, j| d.get(i, j) * d.get(i, j));
        let row_mean: Vec<f64> = (0..n).map(|i| d2.row(i).sum() / n as f64).collect();
        let all_mean = row_mean.iter().sum::<f64>() / n as f64;
        // -1/2 J D2 J, elementwise: -1/2 (d2_ij - r_i - r_j + m).
        let k = DMatrix::from_fn(n, n, |i, j| {
            -0.5 * (d2[(i, j)] - row_mean[i] - row_mean[j] + all_mean)
        });
        let (eigenvalues, vectors) = sorted_eigen(k, "K")?;
        let scale = eigenvalues
            .first()
            .copied()
            .unwrap_or(0.0)
            .abs()
            .max(1e-300);
        let mut coords = alloc::vec![Vec::new(); n];
        for (l, v) in eigenvalues.iter().zip(&vectors) {
            if *l <= 1e-12 * scale {
                break; // eigenvalues are sorted: the rest are clipped to zero as well
            }
            let l = libm::sqrt(*l);
            for (row, x) in coords.iter_mut().zip(v) {
                row.push(x * l);
            }
        }
        Ok(Embedding {
            n,
            eigenvalues,
            coords,
        })
    }

    /// Dimension kept (number of positive eigenvalues).
    pub fn dim(&self) -> usize {
        self.coords.first().map_or(0, |r| r.len())
    }

    /// `C_ij` of the PSD approximation.
    pub fn gram(&self, i: usize, j: usize) -> f64 {
        self.coords[i]
            .iter()
            .zip(&self.coords[j])
            .map(|(a, b)| a * b)
            .sum()
    }

    /// Squared embedded distance `delta_ij^2 = C_ii + C_jj - 2 C_ij`.
    pub fn dist2(&self, i: usize, j: usize) -> f64 {
        self.coords[i]
            .iter()
            .zip(&self.coords[j])
            .map(|(a, b)| (a - b) * (a - b))
            .sum()
    }

    /// The leading two coordinates of every item (zero-padded when fewer exist).
    pub fn plane(&self) -> Vec<[f64; 2]> {
        self.coords
            .iter()
            .map(|r| {
                [
                    r.first().copied().unwrap_or(0.0),
                    r.get(1).copied().unwrap_or(0.0),
                ]
            })
            .collect()
    }
}

/// Eigen-decomposition of a symmetric matrix with eigenvalues sorted in decreasing order and
/// each eigenvector's sign fixed (largest-magnitude entry positive), so results do not depend
/// on the solver's arbitrary choices. `what` names the matrix in the error.
pub(crate) fn sorted_eigen(m: DMatrix<f64>, what: &str) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
    let n = m.nrows();
    let eig = SymmetricEigen::try_new(m, 1e-12, 10_000).ok_or_else(|| {
        Error::new(
            ErrorKind::NoConvergence,
            alloc::format!("eigen-decomposition of {what} did not converge"),
        )
    })?;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        eig.eigenvalues[b]
            .total_cmp(&eig.eigenvalues[a])
            .then(a.cmp(&b))
    });
    let values = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let vectors = order
        .iter()
        .map(|&c| {
            let v = eig.eigenvectors.column(c);
            let big = (0..n).fold(0, |b, t| {
                if v[t].abs() > v[b].abs() + 1e-12 {
                    t
                } else {
                    b
                }
            });
            let s = if v[big] < 0.0 { -1.0 } else { 1.0 };
            (0..n).map(|i| s * v[i]).collect()
        })
        .collect();
    Ok((values, vectors))
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    #[test]
    fn euclidean_distances_are_recovered() {
        // Points in the plane: the embedding reproduces their distances exactly.
        let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [3.0, 1.0], [-1.0, 0.5]];
        let rows: Vec<Vec<f64>> = pts
            .iter()
            .map(|a| {
                pts.iter()
                    .map(|b| libm::hypot(a[0] - b[0], a[1] - b[1]))
                    .collect()
            })
            .collect();
        let e = Embedding::from_dissimilarities(&Matrix::try_from_rows(&rows).unwrap()).unwrap();
        assert_eq!(e.dim(), 2);
        for (i, row) in rows.iter().enumerate() {
            for (j, d) in row.iter().enumerate() {
                assert!((libm::sqrt(e.dist2(i, j)) - d).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn non_metric_input_is_projected_to_psd() {
        // A triangle-inequality violation gives a negative eigenvalue, which is clipped:
        // C is then the nearest PSD matrix, so ||K - C||_F = |negative eigenvalue|.
        let rows = vec![
            vec![0.0, 1.0, 3.0],
            vec![1.0, 0.0, 1.0],
            vec![3.0, 1.0, 0.0],
        ];
        let e = Embedding::from_dissimilarities(&Matrix::try_from_rows(&rows).unwrap()).unwrap();
        assert!(e.eigenvalues.iter().any(|&l| l < -1e-9));
        assert!(e.dim() < 3);
        for i in 0..3 {
            assert!(e.gram(i, i) >= 0.0);
        }
    }
}
