//! A uniform-grid spatial index over points: radius, box and nearest-neighbour queries.
//!
//! [`SpatialGrid`] buckets points into cubic cells of side `cell` anchored at the lower corner
//! of their bounding box. Points are stored in cell order (a copy, for cache locality), so a
//! cell, and a run of cells along `x`, is a contiguous slice. The cell table is *dense* (one
//! `u32` offset per cell of the bounding box) when that costs at most 32 words per point (or
//! 4 MB); otherwise it has one offset per *row* of cells along `x` when rows are few, a run of
//! cells being found by binary search in its row; otherwise it is *sparse*: the non-empty cells
//! sorted by key, a run being found by binary search over them.
//!
//! Queries:
//!
//! - [`within_radius`](SpatialGrid::within_radius): all points with `|p - x| <= r`;
//! - [`in_obb`](SpatialGrid::in_obb), [`any_in_obb`](SpatialGrid::any_in_obb),
//!   [`count_in_obb`](SpatialGrid::count_in_obb): points inside an oriented box (the finger and
//!   palm boxes of the collision test). The cells overlapping the box's bounding box are
//!   visited; a cell whose centre is farther than its half diagonal outside the box (in the
//!   box's own axes) is skipped, and the points of the remaining cells get the exact test.
//!   `any_in_obb` stops at the first point found. A grid built
//!   [`with_block_counts`](SpatialGrid::with_block_counts) also counts the points of any block
//!   of cells in eight reads (a summed-volume table), so a box whose bounding box holds no
//!   point, and each level of cells of a box that holds none, is settled without visiting its
//!   cells: the collision tests' boxes are mostly in free space (on a real Kinect cloud with
//!   three objects, three quarters of the hand and arm boxes that overlap the grid);
//! - [`nearest`](SpatialGrid::nearest) within a maximum radius, by radius queries of doubling
//!   radius;
//! - [`k_nearest`](SpatialGrid::k_nearest) within a maximum radius.
//!
//! Determinism: the `Vec`-returning queries give indices in increasing order (nearest-first for
//! the k-nearest query, ties broken by the smaller index); the `for_each_*` visitors call back
//! in cell order then input order, which depends only on the points and the cell size.
//!
//! A good cell size is about the query radius, or the smallest side of the query boxes.
//!
//! ```
//! use protograsp::spatial::SpatialGrid;
//! use protograsp::geometry::{DVec3, Obb, Pose};
//! let pts: Vec<DVec3> = (0..1000).map(|i| DVec3::new((i % 10) as f64, ((i / 10) % 10) as f64, (i / 100) as f64) * 0.01).collect();
//! let g = SpatialGrid::build(&pts, 0.01).unwrap();
//! assert_eq!(g.within_radius(DVec3::ZERO, 0.0101), vec![0, 1, 10, 100]);
//! let b = Obb::new(Pose::from_translation(DVec3::splat(0.045)), DVec3::splat(0.006));
//! assert_eq!(g.count_in_obb(&b), 8);
//! assert_eq!(g.nearest(DVec3::splat(-0.001), 0.1).unwrap().0, 0);
//! ```

// `!(x > 0.0)` is meant: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{Aabb, DMat3, DVec3, Obb};
use alloc::vec;
use alloc::vec::Vec;

/// Largest number of cells along one axis (keys pack three 21-bit coordinates).
const MAX_DIM: u64 = 1 << 21;

#[derive(Debug, Clone)]
enum Lookup {
    /// `start[key]..start[key + 1]` are the points of cell `key` (len = cells + 1).
    Dense { start: Vec<u32> },
    /// `start[y + ny z]..start[y + ny z + 1]` are the points of row `(y, z)`, whose `x` cells
    /// are `xcell[..]` (increasing within the row): a run is found by binary search.
    Rows { start: Vec<u32>, xcell: Vec<u32> },
    /// Non-empty cells sorted by key: `keys[c]` with points `start[c]..start[c + 1]`
    /// (len = keys + 1); a row of cells is found by binary search.
    Sparse { keys: Vec<u64>, start: Vec<u32> },
}

/// Sort `(key, index)` pairs with keys below `key_bound` by key, stably (LSD radix sort,
/// 11-bit digits): pairs made in increasing index order end up sorted by `(key, index)`.
pub(crate) fn sort_keyed(keyed: &mut Vec<(u64, u32)>, key_bound: u64) {
    const BITS: u32 = 11;
    const RADIX: usize = 1 << BITS;
    let bits = 64 - key_bound.saturating_sub(1).leading_zeros();
    let passes = bits.div_ceil(BITS);
    if keyed.len() < 256 || passes > 4 {
        keyed.sort_unstable();
        return;
    }
    let mut tmp = vec![(0u64, 0u32); keyed.len()];
    for pass in 0..passes {
        let shift = pass * BITS;
        let mut count = [0usize; RADIX + 1];
        for &(k, _) in keyed.iter() {
            count[((k >> shift) as usize & (RADIX - 1)) + 1] += 1;
        }
        for i in 0..RADIX {
            count[i + 1] += count[i];
        }
        for &e in keyed.iter() {
            let d = (e.0 >> shift) as usize & (RADIX - 1);
            tmp[count[d]] = e;
            count[d] += 1;
        }
        core::mem::swap(keyed, &mut tmp);
    }
}

/// A uniform grid over a fixed set of points (see the [module docs](self)).
#[derive(Debug, Clone)]
pub struct SpatialGrid {
    cell: f64,
    inv_cell: f64,
    origin: DVec3,
    dims: [u64; 3],
    /// Points in cell order.
    points: Vec<DVec3>,
    /// Input index of each stored point.
    index: Vec<u32>,
    lookup: Lookup,
    /// The number of points in every block of cells, when built
    /// ([`SpatialGrid::with_block_counts`]).
    blocks: Option<BlockCounts>,
}

/// A summed-volume table of the cell counts: `sum[(x + 1) + (nx + 1) ((y + 1) + (ny + 1) (z +
/// 1))]` is the number of points in the cells `0..=x, 0..=y, 0..=z` (a zero border below), so
/// the points of any block of cells are counted with eight reads.
#[derive(Debug, Clone)]
struct BlockCounts {
    sum: Vec<u32>,
    /// Strides of y and z in `sum`.
    sy: usize,
    sz: usize,
}

/// Largest summed-volume table [`SpatialGrid::with_block_counts`] builds, entries (16 MB).
const MAX_BLOCK_ENTRIES: u64 = 1 << 22;

/// Cell range along one axis: `[lo, hi]`, or None when empty.
type Range3 = ([u64; 3], [u64; 3]);

impl SpatialGrid {
    /// Index `points` with cubic cells of side `cell` (metres, finite, > 0).
    ///
    /// Errors: [`ErrorKind::InvalidParameter`] for a bad cell size or one so small that the
    /// points' extent spans more than 2^21 cells along an axis, [`ErrorKind::NonFinite`] for a
    /// non-finite point, [`ErrorKind::InvalidParameter`] for more than `u32::MAX - 1` points.
    /// An empty point set gives an empty grid whose queries find nothing.
    pub fn build(points: &[DVec3], cell: f64) -> Result<SpatialGrid> {
        crate::error::positive("spatial grid cell size", cell)?;
        if points.len() >= u32::MAX as usize {
            return Err(Error::param(alloc::format!(
                "spatial grid: {} points, at most {}",
                points.len(),
                u32::MAX - 1
            )));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(Error::new(
                ErrorKind::NonFinite,
                alloc::format!("spatial grid: point {i} is not finite: {:?}", points[i]),
            ));
        }
        let inv_cell = 1.0 / cell;
        let bounds = Aabb::from_points(points.iter());
        let origin = if bounds.is_empty() {
            DVec3::ZERO
        } else {
            bounds.min
        };
        let mut dims = [1u64; 3];
        if !bounds.is_empty() {
            let ext = (bounds.max - bounds.min) * inv_cell;
            for (k, e) in ext.to_array().into_iter().enumerate() {
                let d = libm::floor(e) + 1.0;
                if !(d <= MAX_DIM as f64) {
                    return Err(Error::param(alloc::format!(
                        "spatial grid: cell size {cell} is too small for an extent of {} m \
                         ({d} cells along an axis, at most {MAX_DIM})",
                        e * cell
                    )));
                }
                dims[k] = d as u64;
            }
        }
        let mut g = SpatialGrid {
            cell,
            inv_cell,
            origin,
            dims,
            points: Vec::new(),
            index: Vec::new(),
            lookup: Lookup::Dense { start: vec![0, 0] },
            blocks: None,
        };
        let mut keyed: Vec<(u64, u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let c = g.cell_of(*p);
                (g.key(c), i as u32)
            })
            .collect();
        sort_keyed(&mut keyed, dims[0] * dims[1] * dims[2]);
        g.points = keyed.iter().map(|&(_, i)| points[i as usize]).collect();
        g.index = keyed.iter().map(|&(_, i)| i).collect();
        let n = points.len() as u64;
        let ncells = dims[0] * dims[1] * dims[2];
        if ncells <= (32 * n).max(1 << 20) && ncells <= 1 << 26 {
            let mut start = vec![0u32; ncells as usize + 1];
            for &(k, _) in &keyed {
                start[k as usize + 1] += 1;
            }
            for i in 0..ncells as usize {
                start[i + 1] += start[i];
            }
            g.lookup = Lookup::Dense { start };
        } else if dims[1] * dims[2] <= (4 * n).max(1 << 16) {
            let nrows = (dims[1] * dims[2]) as usize;
            let mut start = vec![0u32; nrows + 1];
            let mut xcell = Vec::with_capacity(keyed.len());
            for &(k, _) in &keyed {
                start[(k / dims[0]) as usize + 1] += 1;
                xcell.push((k % dims[0]) as u32);
            }
            for i in 0..nrows {
                start[i + 1] += start[i];
            }
            g.lookup = Lookup::Rows { start, xcell };
        } else {
            let mut keys = Vec::new();
            let mut start = Vec::new();
            for (j, &(k, _)) in keyed.iter().enumerate() {
                if keys.last() != Some(&k) {
                    keys.push(k);
                    start.push(j as u32);
                }
            }
            start.push(keyed.len() as u32);
            g.lookup = Lookup::Sparse { keys, start };
        }
        Ok(g)
    }

    /// The grid with a count of the points of every block of cells (a summed-volume table,
    /// one `u32` per cell), so that a box query whose bounding box holds no point returns at
    /// once instead of visiting its cells: for the collision tests, whose boxes are mostly in
    /// free space. The same answers, in the same order, as without. Left out (the grid as
    /// it was) when the table would exceed 2^22 entries (16 MB).
    ///
    /// ```
    /// use protograsp::spatial::SpatialGrid;
    /// use protograsp::geometry::{DVec3, Obb, Pose};
    /// let pts = [DVec3::ZERO, DVec3::new(1.0, 1.0, 0.5)];
    /// let g = SpatialGrid::build(&pts, 0.02).unwrap().with_block_counts();
    /// assert!(g.has_block_counts());
    /// // Between the two points: settled by the table alone.
    /// let free = Obb::new(Pose::from_translation(DVec3::splat(0.5)), DVec3::splat(0.1));
    /// assert!(!g.any_in_obb(&free));
    /// let near = Obb::new(Pose::from_translation(DVec3::splat(0.01)), DVec3::splat(0.02));
    /// assert_eq!(g.count_in_obb(&near), 1);
    /// ```
    pub fn with_block_counts(mut self) -> SpatialGrid {
        let [nx, ny, nz] = self.dims.map(|d| d as usize);
        let entries = (self.dims[0] + 1)
            .saturating_mul(self.dims[1] + 1)
            .saturating_mul(self.dims[2] + 1);
        if entries > MAX_BLOCK_ENTRIES {
            return self;
        }
        // Strides of y and z in the table.
        let (sy, sz) = (nx + 1, (nx + 1) * (ny + 1));
        let mut sum = vec![0u32; sz * (nz + 1)];
        let at =
            |c: [u64; 3]| (c[0] as usize + 1) + sy * (c[1] as usize + 1) + sz * (c[2] as usize + 1);
        for p in &self.points {
            sum[at(self.cell_of(*p))] += 1;
        }
        // Prefix sums along x (within each row), then y (within each level), then z; the zero
        // border (index 0 of each axis) stays zero.
        for row in sum.chunks_exact_mut(sy) {
            for i in 2..sy {
                row[i] += row[i - 1];
            }
        }
        for level in sum.chunks_exact_mut(sz) {
            for i in 2 * sy..sz {
                level[i] += level[i - sy];
            }
        }
        for i in 2 * sz..sum.len() {
            sum[i] += sum[i - sz];
        }
        self.blocks = Some(BlockCounts { sum, sy, sz });
        self
    }

    /// Whether the grid counts the points of blocks of cells ([`SpatialGrid::with_block_counts`]).
    pub fn has_block_counts(&self) -> bool {
        self.blocks.is_some()
    }

    /// Whether the cells `l..=h` hold no point, when the grid knows (block counts built).
    #[inline]
    fn block_empty(&self, l: [u64; 3], h: [u64; 3]) -> bool {
        let Some(b) = &self.blocks else {
            return false;
        };
        let (x0, x1) = (l[0] as usize, h[0] as usize + 1);
        let (y0, y1) = (l[1] as usize * b.sy, (h[1] as usize + 1) * b.sy);
        let (z0, z1) = (l[2] as usize * b.sz, (h[2] as usize + 1) * b.sz);
        let s = &b.sum;
        // Inclusion-exclusion over the block's corners (wrapping: the total is exact).
        let n = s[x1 + y1 + z1]
            .wrapping_sub(s[x0 + y1 + z1])
            .wrapping_sub(s[x1 + y0 + z1])
            .wrapping_sub(s[x1 + y1 + z0])
            .wrapping_add(s[x0 + y0 + z1])
            .wrapping_add(s[x0 + y1 + z0])
            .wrapping_add(s[x1 + y0 + z0])
            .wrapping_sub(s[x0 + y0 + z0]);
        n == 0
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no point is indexed.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The cell side length.
    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    /// Whether the cell table is dense (one offset per cell of the bounding box).
    pub fn is_dense(&self) -> bool {
        matches!(self.lookup, Lookup::Dense { .. })
    }

    /// The cell table's layout: `"dense"`, `"rows"` or `"sparse"` (see the module docs).
    pub fn layout(&self) -> &'static str {
        match self.lookup {
            Lookup::Dense { .. } => "dense",
            Lookup::Rows { .. } => "rows",
            Lookup::Sparse { .. } => "sparse",
        }
    }

    /// Integer cell coordinates of `p`, clamped to the grid.
    #[inline]
    fn cell_of(&self, p: DVec3) -> [u64; 3] {
        let q = (p - self.origin) * self.inv_cell;
        let c = |v: f64, d: u64| -> u64 {
            let f = libm::floor(v);
            if f <= 0.0 {
                0
            } else if f >= (d - 1) as f64 {
                d - 1
            } else {
                f as u64
            }
        };
        [
            c(q.x, self.dims[0]),
            c(q.y, self.dims[1]),
            c(q.z, self.dims[2]),
        ]
    }

    #[inline]
    fn key(&self, c: [u64; 3]) -> u64 {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Cells overlapping the axis-aligned box `[lo, hi]`, or None when it misses the grid.
    fn cell_range(&self, lo: DVec3, hi: DVec3) -> Option<Range3> {
        if self.points.is_empty() || !(lo.is_finite() && hi.is_finite()) {
            return None;
        }
        let a = (lo - self.origin) * self.inv_cell;
        let b = (hi - self.origin) * self.inv_cell;
        let mut l = [0u64; 3];
        let mut h = [0u64; 3];
        for k in 0..3 {
            let (fa, fb) = (libm::floor(a[k]), libm::floor(b[k]));
            let d = self.dims[k] as f64;
            if fb < 0.0 || fa >= d || fa > fb {
                return None;
            }
            l[k] = if fa < 0.0 { 0 } else { fa as u64 };
            h[k] = if fb >= d { self.dims[k] - 1 } else { fb as u64 };
        }
        Some((l, h))
    }

    /// Points `start..end` of the cells `x0..=x1` of row `(y, z)` (contiguous in storage).
    #[inline]
    fn row_points(&self, x0: u64, x1: u64, y: u64, z: u64) -> (usize, usize) {
        match &self.lookup {
            Lookup::Dense { start } => {
                let k0 = self.key([x0, y, z]) as usize;
                let k1 = self.key([x1, y, z]) as usize;
                (start[k0] as usize, start[k1 + 1] as usize)
            }
            Lookup::Rows { start, xcell } => {
                let r = (y + self.dims[1] * z) as usize;
                let (s, e) = (start[r] as usize, start[r + 1] as usize);
                let row = &xcell[s..e];
                let i = row.partition_point(|&c| (c as u64) < x0);
                let j = i + row[i..].partition_point(|&c| (c as u64) <= x1);
                (s + i, s + j)
            }
            Lookup::Sparse { keys, start } => {
                // Contiguous too (keys sorted, same row); empty cells have no entry.
                let k0 = self.key([x0, y, z]);
                let k1 = self.key([x1, y, z]);
                let i = keys.partition_point(|&k| k < k0);
                let mut j = i;
                while j < keys.len() && keys[j] <= k1 {
                    j += 1;
                }
                (start[i] as usize, start[j] as usize)
            }
        }
    }

    /// Call `f(index, squared_distance)` for every point with `|p - x| <= r`, in cell order.
    pub fn for_each_within_radius(&self, x: DVec3, r: f64, mut f: impl FnMut(usize, f64)) {
        if !(r >= 0.0) {
            return;
        }
        let Some((l, h)) = self.cell_range(x - DVec3::splat(r), x + DVec3::splat(r)) else {
            return;
        };
        let r2 = r * r;
        let q = x - self.origin;
        // Squared distance from coordinate v to the cell interval [i c, (i + 1) c].
        let gap2 = |v: f64, i: u64| -> f64 {
            let lo = i as f64 * self.cell;
            let d = if v < lo {
                lo - v
            } else {
                (v - lo - self.cell).max(0.0)
            };
            d * d
        };
        for z in l[2]..=h[2] {
            let dz2 = gap2(q.z, z);
            if dz2 > r2 {
                continue;
            }
            for y in l[1]..=h[1] {
                let dyz2 = dz2 + gap2(q.y, y);
                if dyz2 > r2 {
                    continue;
                }
                // Only the cells of the row that meet the ball's cross-section.
                let w = libm::sqrt(r2 - dyz2);
                let fa = libm::floor((q.x - w) * self.inv_cell);
                let fb = libm::floor((q.x + w) * self.inv_cell);
                let x0 = if fa > l[0] as f64 { fa as u64 } else { l[0] };
                let x1 = if fb < h[0] as f64 { fb as u64 } else { h[0] };
                if x0 > x1 {
                    continue;
                }
                let (s, e) = self.row_points(x0, x1, y, z);
                for j in s..e {
                    let d2 = (self.points[j] - x).length_squared();
                    if d2 <= r2 {
                        f(self.index[j] as usize, d2);
                    }
                }
            }
        }
    }

    /// Indices (increasing) of the points with `|p - x| <= r`.
    pub fn within_radius(&self, x: DVec3, r: f64) -> Vec<usize> {
        let mut out = Vec::new();
        self.for_each_within_radius(x, r, |i, _| out.push(i));
        out.sort_unstable();
        out
    }

    /// The `k` nearest points within `max_r` of `x` as `(index, distance)`, nearest first, ties
    /// broken by the smaller index.
    pub fn k_nearest(&self, x: DVec3, k: usize, max_r: f64) -> Vec<(usize, f64)> {
        let mut v: Vec<(f64, usize)> = Vec::new();
        self.for_each_within_radius(x, max_r, |i, d2| v.push((d2, i)));
        let cmp = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        if v.len() > k {
            if k == 0 {
                return Vec::new();
            }
            v.select_nth_unstable_by(k - 1, cmp);
            v.truncate(k);
        }
        v.sort_unstable_by(cmp);
        v.into_iter().map(|(d2, i)| (i, libm::sqrt(d2))).collect()
    }

    /// The nearest point within `max_r` of `x` as `(index, distance)` (ties: smaller index).
    ///
    /// Radius queries of doubling radius (one cell, two, four, ... up to `max_r`) until one
    /// finds a point: the cost is that of a radius query about twice the nearest distance.
    pub fn nearest(&self, x: DVec3, max_r: f64) -> Option<(usize, f64)> {
        if self.points.is_empty() || !(max_r >= 0.0) || !x.is_finite() {
            return None;
        }
        let mut r = self.cell.min(max_r);
        loop {
            let mut best: Option<(f64, usize)> = None;
            self.for_each_within_radius(x, r, |i, d2| {
                if best.is_none_or(|b| (d2, i) < b) {
                    best = Some((d2, i));
                }
            });
            if let Some((d2, i)) = best {
                return Some((i, libm::sqrt(d2)));
            }
            if r >= max_r {
                return None;
            }
            r = (2.0 * r).min(max_r);
        }
    }

    /// Visit the stored points that may lie in `b`; `f(stored_slot)` returns true to stop.
    /// Returns whether it was stopped.
    fn scan_obb(&self, b: &Obb, mut f: impl FnMut(usize) -> bool) -> bool {
        if self.points.is_empty() || !b.pose.is_finite() || !b.half.is_finite() {
            return false;
        }
        let half = b.half.abs();
        let rot = DMat3::from_quat(b.pose.r);
        let rt = rot.transpose();
        let c = b.pose.t;
        // Bounding box of the oriented box.
        let ext = DVec3::new(
            half.dot(rot.row(0).abs()),
            half.dot(rot.row(1).abs()),
            half.dot(rot.row(2).abs()),
        );
        let Some((l, h)) = self.cell_range(c - ext, c + ext) else {
            return false;
        };
        if self.block_empty(l, h) {
            return false;
        }
        let inside = |p: DVec3| -> bool {
            let q = rt * (p - c);
            q.x.abs() <= half.x && q.y.abs() <= half.y && q.z.abs() <= half.z
        };
        let cell = self.cell;
        let o = self.origin;
        // Cells are pruned conservatively: a point of z-level `z` is within cell / 2 of the
        // level's mid-plane, so it can be in the box only if that plane meets the box grown by
        // cell / 2 (in box axes), and only at a `y` within the section's extent; a point of row
        // `(y, z)` is within cell / sqrt(2) of the row's centre line, so its `x` lies where that
        // line crosses the box grown by cell / sqrt(2).
        let g_level = half + DVec3::splat(0.5 * cell);
        let g_line = half + DVec3::splat(core::f64::consts::FRAC_1_SQRT_2 * cell);
        let mut corners = [DVec3::ZERO; 8];
        for (i, k) in corners.iter_mut().enumerate() {
            let sgn = DVec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            *k = c + rot * (sgn * g_level);
        }
        // Box-axes direction of world x, and its inverse per axis.
        let a = rt * DVec3::X;
        let inv_a = DVec3::new(1.0 / a.x, 1.0 / a.y, 1.0 / a.z);
        let to_cell = |v: f64, axis: usize| libm::floor((v - o[axis]) * self.inv_cell);
        for z in l[2]..=h[2] {
            let zc = o.z + (z as f64 + 0.5) * cell;
            // Extent in y of the section of the grown box by the plane z = zc.
            let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
            for i in 0..8 {
                for bit in [1usize, 2, 4] {
                    if i & bit != 0 {
                        continue;
                    }
                    let (p, q) = (corners[i], corners[i | bit]);
                    let (dp, dq) = (p.z - zc, q.z - zc);
                    if dp == 0.0 && dq == 0.0 {
                        ylo = ylo.min(p.y.min(q.y));
                        yhi = yhi.max(p.y.max(q.y));
                    } else if (dp <= 0.0 && dq >= 0.0) || (dp >= 0.0 && dq <= 0.0) {
                        let y = p.y + (q.y - p.y) * (dp / (dp - dq));
                        ylo = ylo.min(y);
                        yhi = yhi.max(y);
                    }
                }
            }
            if !(ylo <= yhi) {
                continue;
            }
            let y0 = to_cell(ylo, 1).max(l[1] as f64);
            let y1 = to_cell(yhi, 1).min(h[1] as f64);
            if !(y0 <= y1) || self.block_empty([l[0], y0 as u64, z], [h[0], y1 as u64, z]) {
                continue;
            }
            for y in y0 as u64..=y1 as u64 {
                let yc = o.y + (y as f64 + 0.5) * cell;
                let q0 = rt * (DVec3::new(0.0, yc, zc) - c);
                let (mut xa, mut xb) = (f64::NEG_INFINITY, f64::INFINITY);
                for i in 0..3 {
                    if a[i].abs() < 1e-12 {
                        if q0[i].abs() > g_line[i] {
                            xa = f64::INFINITY;
                        }
                    } else {
                        let t1 = (-g_line[i] - q0[i]) * inv_a[i];
                        let t2 = (g_line[i] - q0[i]) * inv_a[i];
                        xa = xa.max(t1.min(t2));
                        xb = xb.min(t1.max(t2));
                    }
                }
                if !(xa <= xb) {
                    continue;
                }
                let x0 = to_cell(xa, 0).max(l[0] as f64);
                let x1 = to_cell(xb, 0).min(h[0] as f64);
                if !(x0 <= x1) {
                    continue;
                }
                let (s, t) = self.row_points(x0 as u64, x1 as u64, y, z);
                for j in s..t {
                    if inside(self.points[j]) && f(j) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Whether some point inside `b` (boundary included) satisfies `f(point)`; stops at the
    /// first.
    pub fn any_in_obb_where(&self, b: &Obb, mut f: impl FnMut(DVec3) -> bool) -> bool {
        self.scan_obb(b, |j| f(self.points[j]))
    }

    /// Call `f(index)` for every point inside `b` (boundary included), in cell order.
    pub fn for_each_in_obb(&self, b: &Obb, mut f: impl FnMut(usize)) {
        self.scan_obb(b, |j| {
            f(self.index[j] as usize);
            false
        });
    }

    /// Indices (increasing) of the points inside `b`.
    pub fn in_obb(&self, b: &Obb) -> Vec<usize> {
        let mut out = Vec::new();
        self.for_each_in_obb(b, |i| out.push(i));
        out.sort_unstable();
        out
    }

    /// Number of points inside `b`.
    pub fn count_in_obb(&self, b: &Obb) -> usize {
        let mut n = 0;
        self.scan_obb(b, |_| {
            n += 1;
            false
        });
        n
    }

    /// Whether at least `min` points lie inside `b` (stops at the `min`-th one).
    pub fn at_least_in_obb(&self, b: &Obb, min: usize) -> bool {
        if min == 0 {
            return true;
        }
        let mut n = 0;
        self.scan_obb(b, |_| {
            n += 1;
            n >= min
        })
    }

    /// Whether any point lies inside `b` (stops at the first one).
    pub fn any_in_obb(&self, b: &Obb) -> bool {
        self.scan_obb(b, |_| true)
    }

    /// Indices (increasing) of the points inside the axis-aligned box `b`.
    pub fn in_aabb(&self, b: &Aabb) -> Vec<usize> {
        let mut out = Vec::new();
        if let Some((l, h)) = self.cell_range(b.min, b.max) {
            for z in l[2]..=h[2] {
                for y in l[1]..=h[1] {
                    let (s, e) = self.row_points(l[0], h[0], y, z);
                    for j in s..e {
                        if b.contains(self.points[j]) {
                            out.push(self.index[j] as usize);
                        }
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::rng::Rng;

    fn random_points(n: usize, seed: u64, spread: f64) -> Vec<DVec3> {
        let mut r = Rng::new(seed);
        (0..n)
            .map(|_| DVec3::new(r.uniform(), r.uniform(), r.uniform()) * spread)
            .collect()
    }

    #[test]
    fn dense_and_sparse_agree_with_brute_force() {
        let pts = random_points(3000, 1, 1.0);
        for cell in [0.05, 0.003] {
            let g = SpatialGrid::build(&pts, cell).unwrap();
            assert_eq!(g.is_dense(), cell > 0.004);
            let mut r = Rng::new(2);
            for _ in 0..50 {
                let x = DVec3::new(r.uniform(), r.uniform(), r.uniform()) * 1.2 - 0.1;
                let rad = 0.02 + 0.1 * r.uniform();
                let brute: Vec<usize> = (0..pts.len())
                    .filter(|&i| (pts[i] - x).length() <= rad)
                    .collect();
                assert_eq!(g.within_radius(x, rad), brute);
                let nn = (0..pts.len())
                    .map(|i| ((pts[i] - x).length(), i))
                    .filter(|&(d, _)| d <= rad)
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                assert_eq!(g.nearest(x, rad).map(|v| v.0), nn.map(|v| v.1));
                let b = Obb::new(
                    Pose::new(r.uniform_rotation(), x),
                    DVec3::new(0.01, 0.05, 0.1) * (0.5 + r.uniform()),
                );
                let brute: Vec<usize> = (0..pts.len()).filter(|&i| b.contains(pts[i])).collect();
                assert_eq!(g.in_obb(&b), brute);
                assert_eq!(g.any_in_obb(&b), !brute.is_empty());
                for min in [1, 3, brute.len(), brute.len() + 1] {
                    assert_eq!(g.at_least_in_obb(&b, min), brute.len() >= min, "{min}");
                }
            }
        }
    }

    #[test]
    fn block_counts_give_the_same_box_answers_in_the_same_order() {
        // Two clusters far apart, as an object on a table: most boxes between them are empty.
        let mut pts = random_points(1500, 3, 0.1);
        pts.extend(
            random_points(1500, 4, 0.1)
                .iter()
                .map(|p| *p + DVec3::new(0.6, 0.3, 0.2)),
        );
        for cell in [0.02, 0.007] {
            let plain = SpatialGrid::build(&pts, cell).unwrap();
            let g = plain.clone().with_block_counts();
            assert!(g.has_block_counts() && !plain.has_block_counts());
            // Every block's count against counting its cells one by one.
            let mut r = Rng::new(5);
            for _ in 0..200 {
                let mut l = [0u64; 3];
                let mut h = [0u64; 3];
                for k in 0..3 {
                    let a = (r.uniform() * g.dims[k] as f64) as u64;
                    let b = (r.uniform() * g.dims[k] as f64) as u64;
                    (l[k], h[k]) = (a.min(b), a.max(b));
                }
                let n = pts
                    .iter()
                    .filter(|p| {
                        let c = g.cell_of(**p);
                        (0..3).all(|k| l[k] <= c[k] && c[k] <= h[k])
                    })
                    .count();
                assert_eq!(g.block_empty(l, h), n == 0, "{l:?} {h:?}: {n} points");
            }
            let mut empty = 0;
            for k in 0..300 {
                // Half the boxes near a point, half anywhere.
                let x = if k % 2 == 0 {
                    pts[k * 7] + DVec3::new(r.uniform(), r.uniform(), r.uniform()) * 0.04
                } else {
                    DVec3::new(r.uniform(), r.uniform(), r.uniform()) * 0.8 - 0.05
                };
                let b = Obb::new(
                    Pose::new(r.uniform_rotation(), x),
                    DVec3::new(0.01, 0.02, 0.06) * (0.5 + r.uniform()),
                );
                let brute: Vec<usize> = (0..pts.len()).filter(|&i| b.contains(pts[i])).collect();
                empty += usize::from(brute.is_empty());
                assert_eq!(g.any_in_obb(&b), !brute.is_empty());
                assert_eq!(g.count_in_obb(&b), brute.len());
                let (mut a, mut c) = (Vec::new(), Vec::new());
                g.for_each_in_obb(&b, |i| a.push(i));
                plain.for_each_in_obb(&b, |i| c.push(i));
                assert_eq!(a, c);
            }
            assert!(empty > 100 && empty < 200, "{empty} empty boxes");
        }
        // A table past the cap is left out: the grid answers as before.
        let far = [DVec3::ZERO, DVec3::splat(3.0)];
        let g = SpatialGrid::build(&far, 0.01).unwrap().with_block_counts();
        assert!(!g.has_block_counts());
        assert!(g.any_in_obb(&Obb::new(Pose::IDENTITY, DVec3::splat(0.001))));
    }

    #[test]
    fn bad_input() {
        assert_eq!(
            SpatialGrid::build(&[DVec3::NAN], 0.1).unwrap_err().kind(),
            ErrorKind::NonFinite
        );
        assert_eq!(
            SpatialGrid::build(&[DVec3::ZERO], 0.0).unwrap_err().kind(),
            ErrorKind::InvalidParameter
        );
        assert_eq!(
            SpatialGrid::build(&[DVec3::ZERO, DVec3::splat(1e6)], 1e-3)
                .unwrap_err()
                .kind(),
            ErrorKind::InvalidParameter
        );
        let g = SpatialGrid::build(&[], 0.1).unwrap();
        assert!(g.within_radius(DVec3::ZERO, 1.0).is_empty());
        assert!(g.nearest(DVec3::ZERO, 1.0).is_none());
    }
}
