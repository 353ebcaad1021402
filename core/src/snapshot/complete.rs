//! Completion of the unseen back of an object by mirror symmetry (Bohg et al., "Mind the
//! gap: robotic grasping under incomplete observation", ICRA 2011, in its simplest form).
//!
//! A depth camera sees the front of an object; the hand must not run into its back. Most
//! household objects are roughly symmetric about a vertical plane, so the visible points are
//! reflected through the vertical plane perpendicular to the camera's horizontal viewing
//! direction `d`, placed at
//!
//! `c = max(front + w / 2, (front + back) / 2)`
//!
//! along `d`, where `front` and `back` are the smallest and largest visible coordinates along
//! `d` and `w` is the visible width across it: half the width behind the front (a cylinder's
//! axis), or half-way through the visible depth when that is larger (a top face seen from
//! above reaches the back already). Only points in front of the plane are reflected; normals
//! are reflected with them.

use crate::geometry::DVec3;
use alloc::vec::Vec;

/// The mirrored points and normals of one object's visible `points` (see the module docs),
/// seen from `camera` over a table with unit normal `up`. Empty when the camera looks
/// straight down on the object (no horizontal viewing direction) or `points` is empty.
pub fn mirror_completion(
    points: &[DVec3],
    normals: &[DVec3],
    camera: DVec3,
    up: DVec3,
) -> (Vec<DVec3>, Vec<DVec3>) {
    let mut out = (Vec::new(), Vec::new());
    if points.is_empty() {
        return out;
    }
    let centroid = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    let view = centroid - camera;
    let dir = view - up * up.dot(view);
    if !(dir.length() > 1e-6) {
        return out;
    }
    let dir = dir.normalize();
    let side = up.cross(dir);
    let (mut front, mut back) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        let a = p.dot(dir);
        front = front.min(a);
        back = back.max(a);
        let s = p.dot(side);
        lo = lo.min(s);
        hi = hi.max(s);
    }
    let plane = (front + 0.5 * (hi - lo)).max(0.5 * (front + back));
    for (i, p) in points.iter().enumerate() {
        let a = p.dot(dir);
        if a < plane {
            out.0.push(*p + dir * (2.0 * (plane - a)));
            let n = normals.get(i).copied().unwrap_or(DVec3::ZERO);
            out.1.push(n - dir * (2.0 * n.dot(dir)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;

    #[test]
    fn the_front_half_of_a_cylinder_completes_to_the_whole() {
        // Radius 4 cm, axis at (0.6, 0, *), camera at the origin, 0.5 m up: the visible half
        // faces -x.
        let (r, c) = (0.04, DVec3::new(0.6, 0.0, 0.0));
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for k in 0..=36 {
            let a = core::f64::consts::FRAC_PI_2 + core::f64::consts::PI * k as f64 / 36.0;
            for h in 0..10 {
                let n = DVec3::new(a.cos(), a.sin(), 0.0);
                pts.push(c + n * r + DVec3::Z * (0.01 * h as f64));
                nrm.push(n);
            }
        }
        let (m, mn) = mirror_completion(&pts, &nrm, DVec3::new(0.0, 0.0, 0.5), DVec3::Z);
        assert!(!m.is_empty() && m.len() == mn.len());
        for (p, n) in m.iter().zip(&mn) {
            // On the same cylinder, on the far side, normals outward.
            let radial = DVec3::new(p.x - c.x, p.y - c.y, 0.0);
            assert!((radial.length() - r).abs() < 1e-9, "{p}");
            assert!(p.x >= c.x - 1e-9);
            assert!(n.dot(radial.normalize()) > 0.999);
        }
    }

    #[test]
    fn degenerate_views_give_nothing() {
        assert!(mirror_completion(&[], &[], DVec3::ZERO, DVec3::Z)
            .0
            .is_empty());
        let p = [DVec3::new(0.0, 0.0, 0.1)];
        assert!(
            mirror_completion(&p, &[DVec3::Z], DVec3::new(0.0, 0.0, 1.0), DVec3::Z)
                .0
                .is_empty()
        );
    }
}
