//! The object-surface density `phi_P` (paper Sec. III-C) and its fast evaluation.
//!
//! `phi_P(x) = (1/n) sum_i K(x - a_i)` with the isotropic Gaussian
//! `K(u) = exp(-|u|^2 / (2 sigma^2))` (unnormalised, as in SPEC section 3).
//!
//! [`Density`] evaluates `phi_P` exactly (with the kernel truncated at [`CUTOFF_SIGMAS`] sigma,
//! where it is below 1e-6) and draws samples from it. [`DensityField`] tabulates it on a regular
//! grid so that one evaluation costs one trilinear interpolation (about 10 ns) instead of a sum
//! over the part: this is what makes Monte Carlo similarities cheap (see [`crate::similarity`]).

use crate::error::{positive, Error, ErrorKind, Result};
use crate::geometry::Aabb;
use crate::rng::Rng;
use alloc::vec;
use alloc::vec::Vec;
use glam::{DVec3, Vec3};

/// Default kernel bandwidth: 1 cm.
pub const DEFAULT_SIGMA: f64 = 0.01;

/// The kernel is treated as zero beyond this many sigma (`exp(-5.3^2/2) = 8e-7`).
pub const CUTOFF_SIGMAS: f64 = 5.3;

/// An object-surface density `phi_P` over a set of points.
#[derive(Debug, Clone)]
pub struct Density {
    points: Vec<DVec3>,
    sigma: f64,
}

impl Density {
    /// A density over `points` with bandwidth `sigma`.
    ///
    /// Errors when there is no point, a point is not finite, or sigma is not positive.
    pub fn try_new(points: Vec<DVec3>, sigma: f64) -> Result<Self> {
        positive("sigma", sigma)?;
        if points.is_empty() {
            return Err(Error::new(
                ErrorKind::Empty,
                "density of an empty point set",
            ));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                alloc::format!("point {i} is not finite"),
            ));
        }
        Ok(Density { points, sigma })
    }

    /// The points.
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// The bandwidth.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// `phi_P(x)`, summed over all points (truncated kernel).
    pub fn eval(&self, x: DVec3) -> f64 {
        let inv = -0.5 / (self.sigma * self.sigma);
        let cut2 = (CUTOFF_SIGMAS * self.sigma) * (CUTOFF_SIGMAS * self.sigma);
        let mut s = 0.0;
        for a in &self.points {
            let d2 = (x - *a).length_squared();
            if d2 < cut2 {
                s += libm::exp(d2 * inv);
            }
        }
        s / self.points.len() as f64
    }

    /// Draw `x ~ phi_P`: a uniformly chosen point plus `N(0, sigma^2 I)` noise.
    pub fn sample(&self, rng: &mut Rng) -> DVec3 {
        self.points[rng.below(self.points.len())] + rng.normal_vec3(self.sigma)
    }

    /// The exact cross term `(1/nm) sum_ij exp(-|a_i - b_j|^2 / (4 sigma^2))`, which is
    /// `<phi_P, phi_Q>` up to the constant `(pi sigma^2)^(3/2)` (a product of Gaussians
    /// integrates in closed form). Both densities must share sigma. Cost O(nm).
    pub fn exact_inner(&self, other: &Density) -> Result<f64> {
        if self.sigma != other.sigma {
            return Err(Error::param(alloc::format!(
                "densities have different sigma ({} and {})",
                self.sigma,
                other.sigma
            )));
        }
        let inv = -0.25 / (self.sigma * self.sigma);
        // exp(-d^2 / 4 sigma^2) < 1e-6 beyond 7.5 sigma.
        let cut2 = (7.5 * self.sigma) * (7.5 * self.sigma);
        let mut s = 0.0;
        for a in &self.points {
            let mut row = 0.0;
            for b in &other.points {
                let d2 = (*a - *b).length_squared();
                if d2 < cut2 {
                    row += libm::exp(d2 * inv);
                }
            }
            s += row;
        }
        Ok(s / (self.points.len() as f64 * other.points.len() as f64))
    }
}

/// `phi_P` tabulated on a regular grid, evaluated by trilinear interpolation.
///
/// Built by splatting the points trilinearly into the grid and convolving with a separable
/// 1D Gaussian along each axis. Splatting and interpolating each blur by a tent of width `h`
/// (variance `h^2/6` per axis each), so the convolution uses `sigma_eff^2 = sigma^2 - h^2/3`
/// and the evaluated field has, to second order, exactly the bandwidth sigma. With the default
/// spacing `h = sigma / 2.5` the field is within 1.5 % of the peak (0.5 % on average) of [`Density::eval`] near the
/// surface (tested). Outside the grid (farther than 5.3 sigma from every point) it is zero.
#[derive(Debug, Clone)]
pub struct DensityField {
    origin: Vec3,
    inv_h: f32,
    dims: [usize; 3],
    values: Vec<f32>,
}

/// Default grid spacing as a fraction of sigma.
pub const DEFAULT_SPACING: f64 = 0.4;

/// Refuse grids larger than this many cells (a part spans a hand, not a room).
pub const MAX_CELLS: usize = 16 << 20;

impl DensityField {
    /// Tabulate `phi` of `points` at spacing `spacing_sigmas * sigma`.
    pub fn build(points: &[DVec3], sigma: f64, spacing_sigmas: f64) -> Result<Self> {
        positive("sigma", sigma)?;
        positive("grid spacing", spacing_sigmas)?;
        if spacing_sigmas > 1.0 {
            return Err(Error::param(alloc::format!(
                "grid spacing {spacing_sigmas} sigma is too coarse (at most 1)"
            )));
        }
        if points.is_empty() {
            return Err(Error::new(
                ErrorKind::Empty,
                "density field of an empty point set",
            ));
        }
        if points.iter().any(|p| !p.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                "density field of non-finite points",
            ));
        }
        let h = sigma * spacing_sigmas;
        let margin = CUTOFF_SIGMAS * sigma + h;
        let b: Aabb = Aabb::from_points(points.iter()).expanded(margin);
        let size = b.size();
        let dims = [
            libm::ceil(size.x / h) as usize + 2,
            libm::ceil(size.y / h) as usize + 2,
            libm::ceil(size.z / h) as usize + 2,
        ];
        let cells = dims[0].saturating_mul(dims[1]).saturating_mul(dims[2]);
        if cells > MAX_CELLS {
            return Err(Error::param(alloc::format!(
                "density grid of {dims:?} cells is too large: the points span {:.3} x {:.3} x {:.3} m at spacing {h} m",
                size.x, size.y, size.z
            )));
        }
        let origin = b.min;
        let mut grid = splat(points, origin, h, dims);
        let kernel = kernel(sigma, h, margin);
        let live = convolve_x(&mut grid, dims[0], &kernel);
        let live = convolve_rows(&mut grid, dims, 1, &kernel, &live);
        convolve_rows(&mut grid, dims, 2, &kernel, &live);
        Ok(DensityField {
            origin: origin.as_vec3(),
            inv_h: (1.0 / h) as f32,
            dims,
            values: grid,
        })
    }

    /// Grid dimensions.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Memory held by the table, in bytes.
    pub fn bytes(&self) -> usize {
        self.values.len() * 4
    }

    /// `phi(x)` by trilinear interpolation (0 outside the grid).
    #[inline]
    pub fn eval(&self, x: Vec3) -> f32 {
        let g = (x - self.origin) * self.inv_h;
        if !(g.x >= 0.0 && g.y >= 0.0 && g.z >= 0.0) {
            return 0.0;
        }
        let (i, j, k) = (g.x as usize, g.y as usize, g.z as usize);
        let [nx, ny, nz] = self.dims;
        if i + 1 >= nx || j + 1 >= ny || k + 1 >= nz {
            return 0.0;
        }
        let (fx, fy, fz) = (g.x - i as f32, g.y - j as f32, g.z - k as f32);
        let base = (k * ny + j) * nx + i;
        let v = &self.values;
        let sy = nx;
        let sz = nx * ny;
        let c00 = v[base] + (v[base + 1] - v[base]) * fx;
        let c10 = v[base + sy] + (v[base + sy + 1] - v[base + sy]) * fx;
        let c01 = v[base + sz] + (v[base + sz + 1] - v[base + sz]) * fx;
        let c11 = v[base + sz + sy] + (v[base + sz + sy + 1] - v[base + sz + sy]) * fx;
        let c0 = c00 + (c10 - c00) * fy;
        let c1 = c01 + (c11 - c01) * fy;
        c0 + (c1 - c0) * fz
    }
}

impl DensityField {
    /// `phi(x)` and its gradient (of the trilinear interpolant); zero outside the grid.
    #[inline]
    pub fn eval_grad(&self, x: Vec3) -> (f32, Vec3) {
        let g = (x - self.origin) * self.inv_h;
        if !(g.x >= 0.0 && g.y >= 0.0 && g.z >= 0.0) {
            return (0.0, Vec3::ZERO);
        }
        let (i, j, k) = (g.x as usize, g.y as usize, g.z as usize);
        let [nx, ny, nz] = self.dims;
        if i + 1 >= nx || j + 1 >= ny || k + 1 >= nz {
            return (0.0, Vec3::ZERO);
        }
        let (fx, fy, fz) = (g.x - i as f32, g.y - j as f32, g.z - k as f32);
        let base = (k * ny + j) * nx + i;
        let v = &self.values;
        let (sy, sz) = (nx, nx * ny);
        let c = |o: usize| v[base + o];
        let (v000, v100, v010, v110) = (c(0), c(1), c(sy), c(sy + 1));
        let (v001, v101, v011, v111) = (c(sz), c(sz + 1), c(sz + sy), c(sz + sy + 1));
        let c00 = v000 + (v100 - v000) * fx;
        let c10 = v010 + (v110 - v010) * fx;
        let c01 = v001 + (v101 - v001) * fx;
        let c11 = v011 + (v111 - v011) * fx;
        let c0 = c00 + (c10 - c00) * fy;
        let c1 = c01 + (c11 - c01) * fy;
        let val = c0 + (c1 - c0) * fz;
        let dz = c1 - c0;
        let dy = (c10 - c00) * (1.0 - fz) + (c11 - c01) * fz;
        let dx0 = (v100 - v000) * (1.0 - fy) + (v110 - v010) * fy;
        let dx1 = (v101 - v001) * (1.0 - fy) + (v111 - v011) * fy;
        let dx = dx0 * (1.0 - fz) + dx1 * fz;
        (val, Vec3::new(dx, dy, dz) * self.inv_h)
    }
}

/// The points' weights (1 / n each) spread trilinearly over the table of `dims` cells of side
/// `h` from `origin`.
fn splat(points: &[DVec3], origin: DVec3, h: f64, dims: [usize; 3]) -> Vec<f32> {
    let mut grid = vec![0f32; dims[0] * dims[1] * dims[2]];
    let idx = |i: usize, j: usize, k: usize| (k * dims[1] + j) * dims[0] + i;
    let w = 1.0 / points.len() as f64;
    for p in points {
        let g = (*p - origin) / h;
        let (i, j, k) = (libm::floor(g.x), libm::floor(g.y), libm::floor(g.z));
        let (fx, fy, fz) = (g.x - i, g.y - j, g.z - k);
        let (i, j, k) = (i as usize, j as usize, k as usize);
        for (dk, wz) in [(0, 1.0 - fz), (1, fz)] {
            for (dj, wy) in [(0, 1.0 - fy), (1, fy)] {
                for (di, wx) in [(0, 1.0 - fx), (1, fx)] {
                    grid[idx(i + di, j + dj, k + dk)] += (w * wx * wy * wz) as f32;
                }
            }
        }
    }
    grid
}

/// The separable kernel `k[d]` at `d` cells (up to `margin`) for bandwidth `sigma` over the
/// tents of spacing `h`.
fn kernel(sigma: f64, h: f64, margin: f64) -> Vec<f32> {
    let s2 = sigma * sigma - h * h / 3.0;
    let r = libm::ceil(margin / h) as usize;
    // The tents preserve mass, not height: scale each axis by sigma / sigma_eff so the
    // result is the unnormalised kernel of bandwidth sigma.
    let amp = libm::sqrt(sigma * sigma / s2);
    (0..=r)
        .map(|d| (amp * libm::exp(-((d as f64 * h) * (d as f64 * h)) / (2.0 * s2))) as f32)
        .collect()
}

/// In-place convolution along y (axis 1) or z (axis 2), a whole x-row at a time so the inner
/// loop runs over contiguous memory (and vectorises). `live[row]` (one flag per x-row, `row =
/// j + ny k`) is false only for rows that are all zero: they are neither read nor added, and a
/// row with no live row within the kernel's reach is left as it is (zero), so the pass touches
/// only the neighbourhood of the points, not the whole table. Returns the flags of the rows the
/// pass wrote, for the next pass. A live row that is zero adds exact zeros, so the table is the
/// same, bit for bit, as skipping only the rows that are zero (`tests::convolve_rows_all`).
fn convolve_rows(
    grid: &mut [f32],
    dims: [usize; 3],
    axis: usize,
    k: &[f32],
    live: &[bool],
) -> Vec<bool> {
    let [nx, ny, nz] = dims;
    let (n, stride, outer, outer_stride) = if axis == 1 {
        (ny, nx, nz, nx * ny)
    } else {
        (nz, nx * ny, ny, nx)
    };
    // Flag index of row t of outer o.
    let (row_t, row_o) = (stride / nx, outer_stride / nx);
    let r = k.len() - 1;
    let mut slab = vec![0f32; n * nx];
    let mut row_live = vec![false; n];
    let mut acc = vec![0f32; nx];
    let mut wrote = vec![false; live.len()];
    for o in 0..outer {
        let base = o * outer_stride;
        let mut any_row = false;
        for t in 0..n {
            row_live[t] = live[o * row_o + t * row_t];
            if row_live[t] {
                any_row = true;
                let at = base + t * stride;
                slab[t * nx..(t + 1) * nx].copy_from_slice(&grid[at..at + nx]);
            }
        }
        if !any_row {
            continue;
        }
        for t in 0..n {
            let lo = t.saturating_sub(r);
            let hi = (t + r).min(n - 1);
            if !row_live[lo..=hi].iter().any(|&z| z) {
                continue;
            }
            acc.iter_mut().for_each(|a| *a = 0.0);
            for s in lo..=hi {
                if !row_live[s] {
                    continue;
                }
                let w = k[s.abs_diff(t)];
                for (a, v) in acc.iter_mut().zip(&slab[s * nx..(s + 1) * nx]) {
                    *a += w * *v;
                }
            }
            let at = base + t * stride;
            grid[at..at + nx].copy_from_slice(&acc);
            wrote[o * row_o + t * row_t] = true;
        }
    }
    wrote
}

/// In-place convolution along x (axis 0) with a symmetric kernel `k[0..=r]`, scattering only
/// the non-zero cells: right after splatting almost every cell is zero. Returns, per x-row,
/// whether it had a non-zero cell (only those are written), for [`convolve_rows`].
fn convolve_x(grid: &mut [f32], nx: usize, k: &[f32]) -> Vec<bool> {
    let r = k.len() - 1;
    let mut out = vec![0f32; nx];
    let mut live = vec![false; grid.len() / nx];
    for (line, l) in grid.chunks_exact_mut(nx).zip(&mut live) {
        if line.iter().all(|v| *v == 0.0) {
            continue;
        }
        *l = true;
        out.iter_mut().for_each(|o| *o = 0.0);
        for (t, &v) in line.iter().enumerate() {
            if v == 0.0 {
                continue;
            }
            let lo = t.saturating_sub(r);
            let hi = (t + r).min(nx - 1);
            for (u, o) in out[lo..=hi].iter_mut().enumerate() {
                *o += v * k[(lo + u).abs_diff(t)];
            }
        }
        line.copy_from_slice(&out);
    }
    live
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(n: usize, seed: u64) -> Vec<DVec3> {
        let mut r = Rng::new(seed);
        (0..n)
            .map(|_| {
                let a = r.uniform() * core::f64::consts::TAU;
                let rad = 0.04 * libm::sqrt(r.uniform());
                DVec3::new(rad * libm::cos(a), rad * libm::sin(a), 0.3)
            })
            .collect()
    }

    #[test]
    fn single_point_closed_form() {
        let d = Density::try_new(vec![DVec3::ZERO], 0.01).unwrap();
        let x = DVec3::new(0.01, 0.0, 0.0);
        assert!((d.eval(x) - libm::exp(-0.5)).abs() < 1e-12);
        // Self inner product of one point is exp(0) = 1.
        assert!((d.exact_inner(&d).unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn field_matches_exact_sum() {
        let pts = disc(3000, 1);
        let d = Density::try_new(pts.clone(), 0.01).unwrap();
        let f = DensityField::build(&pts, 0.01, DEFAULT_SPACING).unwrap();
        let mut r = Rng::new(2);
        let peak = d.eval(DVec3::new(0.0, 0.0, 0.3));
        let (mut worst, mut sum) = (0.0f64, 0.0);
        for _ in 0..500 {
            let x = d.sample(&mut r);
            let e = d.eval(x);
            let g = f.eval(x.as_vec3()) as f64;
            worst = worst.max((e - g).abs() / peak);
            sum += (e - g).abs() / peak;
        }
        assert!(worst < 0.015, "field error {worst} of the peak");
        assert!(
            sum / 500.0 < 0.005,
            "mean field error {} of the peak",
            sum / 500.0
        );
        // Far away: zero.
        assert_eq!(f.eval(Vec3::new(1.0, 1.0, 1.0)), 0.0);
    }

    #[test]
    fn monte_carlo_mean_is_the_exact_cross_term() {
        // E_{x~phi_Q}[phi_P(x)] * 2^(3/2) = exact cross term (SPEC section 3).
        let p = Density::try_new(disc(400, 3), 0.01).unwrap();
        let q_pts: Vec<DVec3> = disc(400, 4)
            .iter()
            .map(|v| *v + DVec3::new(0.01, 0.0, 0.005))
            .collect();
        let q = Density::try_new(q_pts, 0.01).unwrap();
        let exact = p.exact_inner(&q).unwrap();
        let mut r = Rng::new(5);
        let m = 40_000;
        let mc: f64 =
            (0..m).map(|_| p.eval(q.sample(&mut r))).sum::<f64>() / m as f64 * libm::pow(2.0, 1.5);
        assert!((mc - exact).abs() / exact < 0.02, "mc {mc} exact {exact}");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let pts = disc(500, 9);
        let f = DensityField::build(&pts, 0.01, DEFAULT_SPACING).unwrap();
        let x = Vec3::new(0.011, -0.004, 0.305);
        let (v, g) = f.eval_grad(x);
        assert!((v - f.eval(x)).abs() < 1e-6);
        let e = 1e-4;
        for (axis, gv) in [(Vec3::X, g.x), (Vec3::Y, g.y), (Vec3::Z, g.z)] {
            let fd = (f.eval(x + axis * e) - f.eval(x - axis * e)) / (2.0 * e);
            assert!((fd - gv).abs() < 0.02 * g.length().max(1.0), "{fd} vs {gv}");
        }
    }

    /// The y and z passes as they were before rows were tracked: every row of the table read,
    /// the zero ones skipped by looking at them. The reference of `field_is_the_untracked_passes`.
    fn convolve_rows_all(grid: &mut [f32], dims: [usize; 3], axis: usize, k: &[f32]) {
        let [nx, ny, nz] = dims;
        let (n, stride, outer, outer_stride) = if axis == 1 {
            (ny, nx, nz, nx * ny)
        } else {
            (nz, nx * ny, ny, nx)
        };
        let r = k.len() - 1;
        let mut slab = vec![0f32; n * nx];
        let mut nonzero = vec![false; n];
        for o in 0..outer {
            let base = o * outer_stride;
            for t in 0..n {
                let row = &grid[base + t * stride..base + t * stride + nx];
                nonzero[t] = row.iter().any(|v| *v != 0.0);
                slab[t * nx..(t + 1) * nx].copy_from_slice(row);
            }
            for t in 0..n {
                let mut acc = vec![0f32; nx];
                for s in t.saturating_sub(r)..=(t + r).min(n - 1) {
                    if nonzero[s] {
                        let w = k[s.abs_diff(t)];
                        for (a, v) in acc.iter_mut().zip(&slab[s * nx..(s + 1) * nx]) {
                            *a += w * *v;
                        }
                    }
                }
                grid[base + t * stride..base + t * stride + nx].copy_from_slice(&acc);
            }
        }
    }

    #[test]
    fn field_is_the_untracked_passes() {
        // Two clusters, so that most rows are far from any point, and one point alone.
        let mut pts = disc(800, 11);
        pts.extend(
            disc(300, 12)
                .iter()
                .map(|p| *p + DVec3::new(0.15, -0.07, 0.04)),
        );
        pts.push(DVec3::new(-0.05, 0.1, 0.2));
        for (sigma, spacing) in [(0.01, DEFAULT_SPACING), (0.005, 1.0), (0.02, 0.3)] {
            let f = DensityField::build(&pts, sigma, spacing).unwrap();
            // Splat and the x pass again, then the reference passes.
            let h = sigma * spacing;
            let margin = CUTOFF_SIGMAS * sigma + h;
            let origin = Aabb::from_points(pts.iter()).expanded(margin).min;
            let dims = f.dims;
            let mut grid = splat(&pts, origin, h, dims);
            let kernel = kernel(sigma, h, margin);
            convolve_x(&mut grid, dims[0], &kernel);
            convolve_rows_all(&mut grid, dims, 1, &kernel);
            convolve_rows_all(&mut grid, dims, 2, &kernel);
            assert!(grid.iter().filter(|v| **v != 0.0).count() > 1000);
            assert!(grid.contains(&0.0));
            let same = grid
                .iter()
                .zip(&f.values)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "sigma {sigma}, spacing {spacing}: the tables differ");
        }
    }

    #[test]
    fn bad_parameters() {
        assert_eq!(
            Density::try_new(vec![], 0.01).unwrap_err().kind(),
            ErrorKind::Empty
        );
        assert_eq!(
            Density::try_new(vec![DVec3::ZERO], -1.0)
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidParameter
        );
        assert_eq!(
            DensityField::build(&[DVec3::ZERO, DVec3::splat(100.0)], 0.01, 0.4)
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidParameter
        );
    }
}
