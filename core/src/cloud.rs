//! Point clouds with optional normals and colours, organised or not.

use crate::error::{Error, ErrorKind, Result};
use crate::geometry::{Aabb, Pose};
use alloc::vec::Vec;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A point cloud.
///
/// An *organised* cloud (a depth image) has `width * height == points.len()` with
/// `height > 1`, row-major, and may hold NaN points where the sensor saw nothing; an
/// unorganised cloud has `height == 1`. Optional per-point attributes have the same length as
/// `points` when present.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PointCloud {
    /// Positions (may contain NaN in organised clouds).
    pub points: Vec<DVec3>,
    /// Unit normals, if known.
    pub normals: Option<Vec<DVec3>>,
    /// Colours as `[r, g, b]`, if known.
    pub colors: Option<Vec<[u8; 3]>>,
    /// Image width (== len for unorganised clouds).
    pub width: usize,
    /// Image height (1 for unorganised clouds).
    pub height: usize,
    /// Sensor pose (PCD `VIEWPOINT`), if the file gave one.
    pub viewpoint: Option<Pose>,
}

impl PointCloud {
    /// An unorganised cloud from points.
    pub fn from_points(points: Vec<DVec3>) -> Self {
        let n = points.len();
        PointCloud {
            points,
            width: n,
            height: 1,
            ..Default::default()
        }
    }

    /// An unorganised cloud from points and normals.
    pub fn with_normals(points: Vec<DVec3>, normals: Vec<DVec3>) -> Result<Self> {
        if points.len() != normals.len() {
            return Err(Error::new(
                ErrorKind::Mismatch,
                alloc::format!("{} points but {} normals", points.len(), normals.len()),
            ));
        }
        let mut c = Self::from_points(points);
        c.normals = Some(normals);
        Ok(c)
    }

    /// Number of points (NaN ones included).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there is no point at all.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Whether this is a depth image layout.
    pub fn is_organized(&self) -> bool {
        self.height > 1 && self.width * self.height == self.points.len()
    }

    /// Number of finite points.
    pub fn finite_count(&self) -> usize {
        self.points.iter().filter(|p| p.is_finite()).count()
    }

    /// An unorganised copy holding only the finite points (and their attributes; a point whose
    /// normal is not finite keeps a zero normal).
    pub fn finite(&self) -> PointCloud {
        let keep: Vec<usize> = (0..self.len())
            .filter(|&i| self.points[i].is_finite())
            .collect();
        self.select(&keep)
    }

    /// An unorganised cloud of the points at `idx`, attributes kept.
    pub fn select(&self, idx: &[usize]) -> PointCloud {
        let mut c = PointCloud::from_points(idx.iter().map(|&i| self.points[i]).collect());
        c.normals = self.normals.as_ref().map(|n| {
            idx.iter()
                .map(|&i| if n[i].is_finite() { n[i] } else { DVec3::ZERO })
                .collect()
        });
        c.colors = self
            .colors
            .as_ref()
            .map(|col| idx.iter().map(|&i| col[i]).collect());
        c.viewpoint = self.viewpoint;
        c
    }

    /// Error unless there is at least one finite point.
    pub fn require_finite(&self, what: &str) -> Result<()> {
        if self.finite_count() == 0 {
            return Err(Error::new(
                ErrorKind::Empty,
                alloc::format!(
                    "{what}: cloud has no finite point ({} points in all)",
                    self.len()
                ),
            ));
        }
        Ok(())
    }

    /// Apply a rigid transform to points and normals.
    pub fn transform(&mut self, t: &Pose) {
        for p in &mut self.points {
            *p = t.transform_point(*p);
        }
        if let Some(n) = &mut self.normals {
            for v in n {
                *v = t.transform_vector(*v);
            }
        }
    }

    /// A transformed copy.
    pub fn transformed(&self, t: &Pose) -> PointCloud {
        let mut c = self.clone();
        c.transform(t);
        c
    }

    /// Bounding box of the finite points.
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(self.points.iter().filter(|p| p.is_finite()))
    }

    /// Centroid of the finite points (None when there is none).
    pub fn centroid(&self) -> Option<DVec3> {
        let mut s = DVec3::ZERO;
        let mut n = 0usize;
        for p in self.points.iter().filter(|p| p.is_finite()) {
            s += *p;
            n += 1;
        }
        (n > 0).then(|| s / n as f64)
    }
}
