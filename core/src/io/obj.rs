//! Wavefront OBJ: `v`, `vn` and `f` lines.
//!
//! Face corners may be `v`, `v/vt`, `v//vn` or `v/vt/vn`, with positive (1-based) or negative
//! (relative to the vertices or normals defined so far) indices; polygons are fan-triangulated
//! and faces of fewer than 3 corners dropped. `vt`, `usemtl`, `mtllib`, `o`, `g`, `s`, `l`,
//! comments and any other statement are ignored; extra numbers on a `v` line (`w`, vertex
//! colours) are ignored.
//!
//! Per-vertex normals ([`TriMesh::normals`], unit length) come from `vn` when the file is
//! consistent about them:
//! - every face corner names a normal: each vertex gets the normalised sum of the normals its
//!   corners name (just that normal when, as usual, they agree);
//! - no corner names a normal but there are exactly as many `vn` as `v` lines (scans that list
//!   `vn` before each `v`): the `k`-th normal belongs to the `k`-th vertex;
//! - otherwise there are no normals.
//!
//! Normals are normalised (the ycb-ocrtoc `textured.obj` ones have lengths around 6); zero or
//! non-finite ones become zero.
//!
//! A file without faces is an unorganised point cloud of its vertices.

use super::text::{self, show, Lines};
use super::Geometry;
use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::mesh::TriMesh;
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;
use glam::DVec3;

fn err(line: usize, what: &str, msg: impl core::fmt::Display) -> Error {
    Error::format(format!("OBJ line {line} ({what}): {msg}"))
}

fn vec3<'a>(ln: usize, what: &str, mut tok: impl Iterator<Item = &'a [u8]>) -> Result<DVec3> {
    let mut v = [0.0; 3];
    for (k, slot) in v.iter_mut().enumerate() {
        let t = tok
            .next()
            .ok_or_else(|| err(ln, what, format!("{k} numbers, expected 3")))?;
        *slot = text::parse_f64(t)
            .ok_or_else(|| err(ln, what, format!("'{}' is not a number", show(t))))?;
    }
    Ok(DVec3::from_array(v))
}

/// A 1-based or negative index into `n` items defined so far, 0-based.
fn index(ln: usize, what: &str, t: &[u8], n: usize) -> Result<u32> {
    let i = text::parse_i64(t).ok_or_else(|| {
        err(
            ln,
            "f",
            format!("{what} index '{}' is not an integer", show(t)),
        )
    })?;
    let r = if i > 0 {
        (i - 1) as u64
    } else if i < 0 {
        let back = i.unsigned_abs();
        if back > n as u64 {
            return Err(err(
                ln,
                "f",
                format!("relative {what} index {i} reaches before the first of {n}"),
            ));
        }
        n as u64 - back
    } else {
        return Err(err(ln, "f", format!("{what} index 0 (indices start at 1)")));
    };
    if r >= n as u64 {
        return Err(err(
            ln,
            "f",
            format!("{what} index {i} but only {n} defined so far"),
        ));
    }
    Ok(r as u32)
}

/// Read an OBJ file: a mesh if it has faces, else a cloud of its vertices.
pub fn read(bytes: &[u8]) -> Result<Geometry> {
    let mut v: Vec<DVec3> = Vec::new();
    let mut vn: Vec<DVec3> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let mut fnorm: Vec<[u32; 3]> = Vec::new();
    let (mut with_n, mut without_n) = (false, false);
    let mut pv: Vec<u32> = Vec::new();
    let mut pn: Vec<u32> = Vec::new();
    for (ln, line) in Lines::new(bytes) {
        let mut tok = text::tokens(line);
        let Some(key) = tok.next() else { continue };
        match key {
            b"v" => {
                if v.len() >= u32::MAX as usize {
                    return Err(Error::new(
                        ErrorKind::Unsupported,
                        format!("OBJ line {ln}: more than 2^32 - 1 vertices"),
                    ));
                }
                v.push(vec3(ln, "v", tok)?);
            }
            b"vn" => vn.push(vec3(ln, "vn", tok)?),
            b"f" => {
                pv.clear();
                pn.clear();
                for c in tok {
                    let mut parts = c.split(|&b| b == b'/');
                    let vi = parts.next().unwrap_or_default();
                    pv.push(index(ln, "vertex", vi, v.len())?);
                    let _vt = parts.next();
                    match parts.next() {
                        Some(ni) if !ni.is_empty() => {
                            pn.push(index(ln, "normal", ni, vn.len())?);
                        }
                        _ => {}
                    }
                }
                if pv.len() < 3 {
                    continue;
                }
                if pn.len() == pv.len() {
                    with_n = true;
                } else {
                    without_n = true;
                }
                for j in 1..pv.len() - 1 {
                    faces.push([pv[0], pv[j], pv[j + 1]]);
                    if pn.len() == pv.len() {
                        fnorm.push([pn[0], pn[j], pn[j + 1]]);
                    } else {
                        fnorm.push([0; 3]);
                    }
                }
            }
            _ => {}
        }
    }
    if v.is_empty() {
        return Err(Error::new(ErrorKind::Empty, "OBJ: no vertex ('v' line)"));
    }
    let unit = |n: &DVec3| super::unit_normal(*n);
    let normals = if with_n && !without_n {
        if faces.iter().zip(&fnorm).all(|(f, n)| f == n) && vn.len() == v.len() {
            Some(vn.iter().map(unit).collect())
        } else {
            let mut acc = alloc::vec![DVec3::ZERO; v.len()];
            for (f, n) in faces.iter().zip(&fnorm) {
                for k in 0..3 {
                    acc[f[k] as usize] += unit(&vn[n[k] as usize]);
                }
            }
            acc.iter_mut().for_each(|a| *a = unit(a));
            Some(acc)
        }
    } else if !with_n && vn.len() == v.len() {
        Some(vn.iter().map(unit).collect())
    } else {
        None
    };
    if faces.is_empty() {
        let mut c = PointCloud::from_points(v);
        c.normals = normals;
        return Ok(Geometry::Cloud(c));
    }
    let m = TriMesh {
        vertices: v,
        normals,
        faces,
    };
    m.validate().map_err(|e| e.context("OBJ"))?;
    Ok(Geometry::Mesh(m))
}

/// Write a mesh as OBJ (`vn` and `f v//vn` when it has normals).
///
/// Errors: an invalid mesh ([`TriMesh::validate`]).
pub fn write(mesh: &TriMesh) -> Result<Vec<u8>> {
    use core::fmt::Write as _;
    mesh.validate()?;
    let mut s = String::with_capacity(mesh.vertices.len() * 60 + mesh.faces.len() * 30);
    s.push_str("# written by protograsp\n");
    let line = |s: &mut String, key: &str, p: DVec3| {
        s.push_str(key);
        for c in p.to_array() {
            s.push(' ');
            super::ply::push_f64(s, c);
        }
        s.push('\n');
    };
    for &p in &mesh.vertices {
        line(&mut s, "v", p);
    }
    if let Some(n) = &mesh.normals {
        for &p in n {
            line(&mut s, "vn", p);
        }
    }
    for f in &mesh.faces {
        let [a, b, c] = f.map(|i| i + 1);
        let _ = if mesh.normals.is_some() {
            writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}")
        } else {
            writeln!(s, "f {a} {b} {c}")
        };
    }
    Ok(s.into_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn mesh(f: &[u8]) -> TriMesh {
        match read(f).unwrap() {
            Geometry::Mesh(m) => m,
            Geometry::Cloud(_) => panic!("not a mesh"),
        }
    }

    #[test]
    fn corners_negative_quads() {
        let f = b"# a quad and a triangle\nmtllib x.mtl\no thing\ng grp\ns 1\n\
v 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0 0.5 0.5 0.5\n\
vt 0 0\nvt 1 0\nvn 0 0 2\nusemtl m\n\
f 1/1/1 2/2/1 3/1/1 4/2/1\n\
v 0 0 1\nf -5//-1 -4//-1 -1//-1\n";
        let m = mesh(f);
        assert_eq!(m.vertices.len(), 5);
        assert_eq!(m.vertices[2], DVec3::new(1.0, 1.0, 0.0));
        assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 4]]);
        // Every corner names normal 1 (length 2): each vertex gets +z, normalised.
        assert_eq!(m.normals.unwrap(), [DVec3::Z; 5]);
        // Plain and v/vt corners, no vn: no normals.
        let m = mesh(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 3 2 1\n");
        assert_eq!(m.faces, [[0, 1, 2], [2, 1, 0]]);
        assert!(m.normals.is_none());
        // Mixed corners: no normals.
        let m = mesh(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf 1 2 3\n");
        assert!(m.normals.is_none());
    }

    #[test]
    fn vn_before_v_per_vertex() {
        // The ycb-ocrtoc textured.obj layout: vn before each v, faces without normal index.
        let f = b"vn 6 0 0\nv 0 0 0\nvn 0 3 0\nv 1 0 0\nvn 0 0 1\nv 0 1 0\r\nf 1 2 3\r\n";
        let m = mesh(f);
        assert_eq!(m.normals.unwrap(), [DVec3::X, DVec3::Y, DVec3::Z]);
        // Normal indices differing from vertex indices are mapped per corner.
        let f = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 1 0 0\nvn 0 0 1\nf 1//2 2//2 3//1\n";
        assert_eq!(mesh(f).normals.unwrap(), [DVec3::Z, DVec3::Z, DVec3::X]);
    }

    #[test]
    fn cloud_and_errors() {
        let Geometry::Cloud(c) = read(b"v 1 2 3\nv 4 5 nan\n").unwrap() else {
            panic!()
        };
        assert_eq!(c.len(), 2);
        assert!(c.points[1].z.is_nan());
        let k = |b: &[u8]| read(b).unwrap_err().kind();
        assert_eq!(k(b""), ErrorKind::Empty);
        assert_eq!(k(b"# nothing\n"), ErrorKind::Empty);
        assert_eq!(k(b"v 1 2\n"), ErrorKind::Format);
        assert_eq!(k(b"v 1 2 x\n"), ErrorKind::Format);
        assert_eq!(
            k(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9223372036854775808\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2 3\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n"),
            ErrorKind::NonFinite
        );
        let e = read(b"v 0 0 0\nv 1 0 0\n\nv 0 1 0\nf 1 2 x\n").unwrap_err();
        assert!(e.message().contains("line 5"), "{e}");
    }

    #[test]
    fn round_trip_and_fuzz() {
        let mut rng = Rng::new(8);
        let v: Vec<DVec3> = (0..12).map(|_| rng.normal_vec3(1.0)).collect();
        let f: Vec<[u32; 3]> = (0..10u32).map(|i| [i, i + 2, i + 1]).collect();
        let mut m = TriMesh::try_new(v, f).unwrap();
        assert_eq!(mesh(&write(&m).unwrap()), m);
        m.normals = Some((0..12).map(|_| rng.unit_vec3()).collect());
        let back = mesh(&write(&m).unwrap());
        assert_eq!(back.vertices, m.vertices);
        assert_eq!(back.faces, m.faces);
        for (a, b) in back
            .normals
            .unwrap()
            .iter()
            .zip(m.normals.as_ref().unwrap())
        {
            assert!((*a - *b).length() < 1e-12);
        }
        let file = write(&m).unwrap();
        for _ in 0..3000 {
            let mut g = file.clone();
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(g.len());
                g[i] = b"0123456789-/ \nvf\xff"[rng.below(17)];
            }
            if let Ok(Geometry::Mesh(m)) = read(&g) {
                m.validate().unwrap();
            }
        }
    }
}
