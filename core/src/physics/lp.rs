//! A small dense linear-program solver: two-phase primal simplex with Bland's rule.
//!
//! Solves `maximise c.x` subject to rows `a.x <= b`, `a.x = b` or `a.x >= b` and `x >= 0`.
//! The grasp statics need programs of a few rows (six wrench rows and one per finger) and at
//! most a few hundred columns (friction-cone edges), for which a dense tableau is simple and
//! fast (tens of microseconds). Bland's rule (lowest index enters, lowest basic index leaves
//! among ties) cannot cycle, so the solver always terminates; an iteration cap guards against
//! numerical trouble anyway. No panics: malformed programs (rows of the wrong length,
//! non-finite numbers) are reported as [`LpError::Malformed`].

// Dense tableau code reads best with indices.
#![allow(clippy::needless_range_loop)]

use alloc::format;
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;
use core::fmt;

/// Pivot tolerance: entries smaller than this are treated as zero.
const EPS: f64 = 1e-10;
/// Feasibility tolerance of phase 1 (sum of the artificial variables), relative to the
/// right-hand sides' scale.
const FEAS_EPS: f64 = 1e-8;

/// The sense of a constraint row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sense {
    /// `a.x <= b`.
    Le,
    /// `a.x = b`.
    Eq,
    /// `a.x >= b`.
    Ge,
}

/// A linear program over `x >= 0`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Lp {
    /// Number of variables.
    pub n: usize,
    /// Objective coefficients (maximised), length `n`.
    pub c: Vec<f64>,
    /// Constraint rows: coefficients (length `n`), sense, right-hand side.
    pub rows: Vec<(Vec<f64>, Sense, f64)>,
}

/// Why a program has no optimum.
#[derive(Debug, Clone, PartialEq)]
pub enum LpError {
    /// No `x >= 0` satisfies the rows.
    Infeasible,
    /// The objective grows without bound.
    Unbounded,
    /// The iteration cap was reached (numerical trouble).
    IterationLimit,
    /// A row or the objective has the wrong length or a non-finite entry.
    Malformed(String),
}

impl fmt::Display for LpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LpError::Infeasible => write!(f, "linear program infeasible"),
            LpError::Unbounded => write!(f, "linear program unbounded"),
            LpError::IterationLimit => write!(f, "linear program: iteration limit reached"),
            LpError::Malformed(m) => write!(f, "malformed linear program: {m}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for LpError {}

/// An optimal solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The variables.
    pub x: Vec<f64>,
    /// The objective value `c.x`.
    pub value: f64,
}

impl Lp {
    /// A program with `n` variables, objective `c`, no rows yet.
    pub fn new(n: usize, c: Vec<f64>) -> Lp {
        Lp {
            n,
            c,
            rows: Vec::new(),
        }
    }

    /// Add a row `a.x (sense) b`.
    pub fn row(&mut self, a: Vec<f64>, sense: Sense, b: f64) {
        self.rows.push((a, sense, b));
    }

    /// Solve; see the [module docs](self).
    pub fn solve(&self) -> Result<Solution, LpError> {
        self.check()?;
        let n = self.n;
        let m = self.rows.len();
        // Normalise to b >= 0.
        let mut rows: Vec<(Vec<f64>, Sense, f64)> = self
            .rows
            .iter()
            .map(|(a, s, b)| {
                if *b < 0.0 {
                    let flipped = match s {
                        Sense::Le => Sense::Ge,
                        Sense::Ge => Sense::Le,
                        Sense::Eq => Sense::Eq,
                    };
                    (a.iter().map(|v| -v).collect(), flipped, -b)
                } else {
                    (a.clone(), *s, *b)
                }
            })
            .collect();
        let n_slack = rows.iter().filter(|r| r.1 != Sense::Eq).count();
        let n_art = rows.iter().filter(|r| r.1 != Sense::Le).count();
        let total = n + n_slack + n_art;
        let rhs = total;
        let width = total + 1;
        let mut t = vec![0.0; m * width];
        let mut basis = vec![0usize; m];
        let (mut si, mut ai) = (n, n + n_slack);
        let scale = rows.iter().map(|r| r.2.abs()).fold(1.0f64, f64::max);
        for (i, (a, s, b)) in rows.iter_mut().enumerate() {
            let row = &mut t[i * width..(i + 1) * width];
            row[..n].copy_from_slice(a);
            row[rhs] = *b;
            match s {
                Sense::Le => {
                    row[si] = 1.0;
                    basis[i] = si;
                    si += 1;
                }
                Sense::Ge => {
                    row[si] = -1.0;
                    si += 1;
                    row[ai] = 1.0;
                    basis[i] = ai;
                    ai += 1;
                }
                Sense::Eq => {
                    row[ai] = 1.0;
                    basis[i] = ai;
                    ai += 1;
                }
            }
        }
        let art_start = n + n_slack;
        let max_iter = 50 * (m + total) + 1000;
        let mut tab = Tableau {
            t,
            width,
            m,
            basis,
            allowed: total,
            max_iter,
        };
        if n_art > 0 {
            // Phase 1: maximise -sum(artificials).
            let mut c1 = vec![0.0; total];
            for c in c1.iter_mut().skip(art_start) {
                *c = -1.0;
            }
            let v = tab.optimise(&c1)?;
            if v < -FEAS_EPS * scale {
                return Err(LpError::Infeasible);
            }
            // Drive artificial variables out of the basis.
            let mut keep = vec![true; m];
            for i in 0..m {
                if tab.basis[i] >= art_start {
                    let row = &tab.t[i * width..(i + 1) * width];
                    match (0..art_start).find(|&j| row[j].abs() > 1e-9) {
                        Some(j) => tab.pivot(i, j),
                        None => keep[i] = false,
                    }
                }
            }
            if keep.iter().any(|k| !k) {
                let mut nt = Vec::with_capacity(tab.t.len());
                let mut nb = Vec::with_capacity(m);
                for i in 0..m {
                    if keep[i] {
                        nt.extend_from_slice(&tab.t[i * width..(i + 1) * width]);
                        nb.push(tab.basis[i]);
                    }
                }
                tab.m = nb.len();
                tab.t = nt;
                tab.basis = nb;
            }
        }
        tab.allowed = art_start;
        let mut c2 = vec![0.0; total];
        c2[..n].copy_from_slice(&self.c);
        let value = tab.optimise(&c2)?;
        let mut x = vec![0.0; n];
        for i in 0..tab.m {
            if tab.basis[i] < n {
                x[tab.basis[i]] = tab.t[i * width + rhs].max(0.0);
            }
        }
        Ok(Solution { x, value })
    }

    fn check(&self) -> Result<(), LpError> {
        if self.c.len() != self.n {
            return Err(LpError::Malformed(format!(
                "objective has {} coefficients for {} variables",
                self.c.len(),
                self.n
            )));
        }
        if self.c.iter().any(|v| !v.is_finite()) {
            return Err(LpError::Malformed("non-finite objective".into()));
        }
        for (i, (a, _, b)) in self.rows.iter().enumerate() {
            if a.len() != self.n {
                return Err(LpError::Malformed(format!(
                    "row {i} has {} coefficients for {} variables",
                    a.len(),
                    self.n
                )));
            }
            if !b.is_finite() || a.iter().any(|v| !v.is_finite()) {
                return Err(LpError::Malformed(format!("row {i} is not finite")));
            }
        }
        Ok(())
    }
}

struct Tableau {
    t: Vec<f64>,
    width: usize,
    m: usize,
    basis: Vec<usize>,
    /// Columns below this index may enter the basis.
    allowed: usize,
    max_iter: usize,
}

impl Tableau {
    fn pivot(&mut self, r: usize, c: usize) {
        let w = self.width;
        let p = self.t[r * w + c];
        for v in &mut self.t[r * w..(r + 1) * w] {
            *v /= p;
        }
        let pivot_row: Vec<f64> = self.t[r * w..(r + 1) * w].to_vec();
        for i in 0..self.m {
            if i == r {
                continue;
            }
            let f = self.t[i * w + c];
            if f != 0.0 {
                for (v, pr) in self.t[i * w..(i + 1) * w].iter_mut().zip(&pivot_row) {
                    *v -= f * pr;
                }
            }
        }
        self.basis[r] = c;
    }

    /// Maximise `c.x` from the current feasible basis; returns the optimum.
    fn optimise(&mut self, c: &[f64]) -> Result<f64, LpError> {
        let w = self.width;
        let rhs = w - 1;
        for _ in 0..self.max_iter {
            // Reduced costs d_j = c_j - c_B B^-1 A_j; enter the lowest j with d_j > EPS.
            let mut enter = None;
            for j in 0..self.allowed {
                if self.basis.contains(&j) {
                    continue;
                }
                let mut d = c[j];
                for i in 0..self.m {
                    d -= c[self.basis[i]] * self.t[i * w + j];
                }
                if d > EPS {
                    enter = Some(j);
                    break;
                }
            }
            let Some(j) = enter else {
                let mut v = 0.0;
                for i in 0..self.m {
                    v += c[self.basis[i]] * self.t[i * w + rhs];
                }
                return Ok(v);
            };
            let mut leave: Option<(usize, f64)> = None;
            for i in 0..self.m {
                let a = self.t[i * w + j];
                if a > EPS {
                    let ratio = self.t[i * w + rhs] / a;
                    leave = match leave {
                        None => Some((i, ratio)),
                        Some((k, best)) => {
                            if ratio < best - 1e-12
                                || (ratio <= best + 1e-12 && self.basis[i] < self.basis[k])
                            {
                                Some((i, ratio))
                            } else {
                                Some((k, best))
                            }
                        }
                    };
                }
            }
            let Some((r, _)) = leave else {
                return Err(LpError::Unbounded);
            };
            self.pivot(r, j);
        }
        Err(LpError::IterationLimit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textbook_programs() {
        // max 3x + 5y, x <= 4, 2y <= 12, 3x + 2y <= 18: (2, 6), 36.
        let mut lp = Lp::new(2, vec![3.0, 5.0]);
        lp.row(vec![1.0, 0.0], Sense::Le, 4.0);
        lp.row(vec![0.0, 2.0], Sense::Le, 12.0);
        lp.row(vec![3.0, 2.0], Sense::Le, 18.0);
        let s = lp.solve().unwrap();
        assert!((s.value - 36.0).abs() < 1e-9 && (s.x[0] - 2.0).abs() < 1e-9);
        // Equalities and >=: max x + y, x + y = 2, x - y >= 1 -> value 2 with x >= 1.5.
        let mut lp = Lp::new(2, vec![1.0, 1.0]);
        lp.row(vec![1.0, 1.0], Sense::Eq, 2.0);
        lp.row(vec![1.0, -1.0], Sense::Ge, 1.0);
        let s = lp.solve().unwrap();
        assert!((s.value - 2.0).abs() < 1e-9 && s.x[0] >= 1.5 - 1e-9);
        // Infeasible and unbounded.
        let mut lp = Lp::new(1, vec![1.0]);
        lp.row(vec![1.0], Sense::Le, 1.0);
        lp.row(vec![1.0], Sense::Ge, 2.0);
        assert_eq!(lp.solve(), Err(LpError::Infeasible));
        let mut lp = Lp::new(2, vec![1.0, 0.0]);
        lp.row(vec![-1.0, 1.0], Sense::Le, 1.0);
        assert_eq!(lp.solve(), Err(LpError::Unbounded));
        // Redundant equality rows and negative right-hand sides.
        let mut lp = Lp::new(2, vec![-1.0, -1.0]);
        lp.row(vec![1.0, 1.0], Sense::Eq, 1.0);
        lp.row(vec![2.0, 2.0], Sense::Eq, 2.0);
        lp.row(vec![-1.0, 0.0], Sense::Le, -0.25);
        let s = lp.solve().unwrap();
        assert!((s.value + 1.0).abs() < 1e-9 && s.x[0] >= 0.25 - 1e-9);
        // Malformed.
        let mut lp = Lp::new(2, vec![1.0, 0.0]);
        lp.row(vec![1.0], Sense::Le, 1.0);
        assert!(matches!(lp.solve(), Err(LpError::Malformed(_))));
        let mut lp = Lp::new(1, vec![f64::NAN]);
        lp.row(vec![1.0], Sense::Le, 1.0);
        assert!(matches!(lp.solve(), Err(LpError::Malformed(_))));
    }
}
