//! STL (stereolithography), ascii and binary.
//!
//! Detection: a file of exactly `84 + 50 n` bytes, `n` being the little-endian `u32` at byte
//! 80, is binary even when it begins with `solid` (many exporters write that); otherwise a file
//! beginning with `solid` is ascii, and anything else of at least `84 + 50 n` bytes is binary
//! with trailing bytes ignored.
//!
//! STL repeats each corner per triangle; the reader merges corners with bit-identical
//! coordinates (`-0.0` taken as `0.0`) into shared vertices, keeping first-seen order. Facet
//! normals are not kept ([`TriMesh::normals`] is per vertex). An ascii `outer loop` of more than
//! 3 vertices is fan-triangulated.

use super::text::{self, show, Tokens};
use crate::error::{Error, ErrorKind, Result};
use crate::mesh::TriMesh;
use alloc::format;
use alloc::vec::Vec;
use glam::DVec3;

/// Whether `bytes` is a binary STL by the size rule (see the module docs).
pub fn is_binary(bytes: &[u8]) -> bool {
    if bytes.len() < 84 {
        return false;
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
    let need = 84 + 50 * n;
    let len = bytes.len() as u64;
    if len == need {
        return true;
    }
    !starts_with_solid(bytes) && len >= need
}

pub(crate) fn starts_with_solid(bytes: &[u8]) -> bool {
    let t = text::trim(&bytes[..bytes.len().min(64)]);
    t.len() >= 5 && t[..5].eq_ignore_ascii_case(b"solid")
}

/// Read an STL file (either encoding).
pub fn read(bytes: &[u8]) -> Result<TriMesh> {
    let m = if is_binary(bytes) {
        read_binary(bytes)?
    } else if starts_with_solid(bytes) {
        read_ascii(bytes)?
    } else if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]);
        return Err(Error::format(format!(
            "STL: binary header at byte 80 claims {n} triangles ({} bytes) but the file has {} \
             bytes",
            84 + 50 * n as u64,
            bytes.len()
        )));
    } else {
        return Err(Error::format(format!(
            "STL: {} bytes, neither 'solid ...' text nor an 84-byte binary header",
            bytes.len()
        )));
    };
    if m.faces.is_empty() {
        return Err(Error::new(ErrorKind::Empty, "STL: no triangle"));
    }
    m.validate().map_err(|e| e.context("STL"))?;
    Ok(m)
}

fn read_binary(b: &[u8]) -> Result<TriMesh> {
    let n = u32::from_le_bytes([b[80], b[81], b[82], b[83]]) as usize;
    let mut corners = Vec::with_capacity(3 * n);
    for t in 0..n {
        let rec = &b[84 + 50 * t..84 + 50 * t + 50];
        for c in 0..3 {
            let mut p = [0u32; 3];
            for (k, v) in p.iter_mut().enumerate() {
                let o = 12 + 12 * c + 4 * k;
                *v = u32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]);
            }
            corners.push(p);
        }
    }
    Ok(weld(corners))
}

fn read_ascii(b: &[u8]) -> Result<TriMesh> {
    let mut t = Tokens::new(b, 1);
    let mut corners: Vec<[u32; 3]> = Vec::new();
    let mut poly: Vec<[u32; 3]> = Vec::new();
    let mut in_loop = false;
    while let Some(tok) = t.next_token() {
        if tok.eq_ignore_ascii_case(b"solid") || tok.eq_ignore_ascii_case(b"endsolid") {
            t.skip_line();
        } else if tok.eq_ignore_ascii_case(b"outer") {
            poly.clear();
            in_loop = true;
        } else if tok.eq_ignore_ascii_case(b"vertex") {
            let ln = t.line();
            if !in_loop {
                return Err(Error::format(format!(
                    "STL ascii line {ln}: 'vertex' outside 'outer loop'"
                )));
            }
            let mut p = [0u32; 3];
            for v in &mut p {
                let x = t.next_token().ok_or_else(|| {
                    Error::format(format!("STL ascii line {ln}: file ends inside 'vertex'"))
                })?;
                let f = text::parse_f64(x).ok_or_else(|| {
                    Error::format(format!(
                        "STL ascii line {}: vertex coordinate '{}' is not a number",
                        t.line(),
                        show(x)
                    ))
                })?;
                *v = (f as f32).to_bits();
            }
            poly.push(p);
        } else if tok.eq_ignore_ascii_case(b"endloop") {
            if poly.len() < 3 {
                return Err(Error::format(format!(
                    "STL ascii line {}: loop of {} vertices",
                    t.line(),
                    poly.len()
                )));
            }
            for j in 1..poly.len() - 1 {
                corners.extend_from_slice(&[poly[0], poly[j], poly[j + 1]]);
            }
            in_loop = false;
        }
        // facet, normal, its numbers, endfacet: nothing to do.
    }
    if in_loop {
        return Err(Error::format(format!(
            "STL ascii: file ends inside an 'outer loop' (line {})",
            t.line()
        )));
    }
    Ok(weld(corners))
}

/// Merge bit-identical corners (`f32` bit patterns) into shared vertices.
fn weld(corners: Vec<[u32; 3]>) -> TriMesh {
    let canon = |b: u32| if b == 0x8000_0000 { 0 } else { b };
    let keys: Vec<[u32; 3]> = corners.iter().map(|p| p.map(canon)).collect();
    let mut order: Vec<u32> = (0..keys.len() as u32).collect();
    order.sort_unstable_by(|&a, &b| keys[a as usize].cmp(&keys[b as usize]).then(a.cmp(&b)));
    // First occurrence of each key, then vertex ids in first-seen order.
    let mut rep = alloc::vec![0u32; keys.len()];
    let mut i = 0;
    while i < order.len() {
        let first = order[i];
        let mut j = i;
        while j < order.len() && keys[order[j] as usize] == keys[first as usize] {
            rep[order[j] as usize] = first;
            j += 1;
        }
        i = j;
    }
    let mut id = alloc::vec![u32::MAX; keys.len()];
    let mut vertices = Vec::new();
    let mut idx = Vec::with_capacity(keys.len());
    for (c, &r) in rep.iter().enumerate() {
        let r = r as usize;
        if id[r] == u32::MAX {
            id[r] = vertices.len() as u32;
            let k = keys[c];
            vertices.push(DVec3::new(
                f32::from_bits(k[0]) as f64,
                f32::from_bits(k[1]) as f64,
                f32::from_bits(k[2]) as f64,
            ));
        }
        idx.push(id[r]);
    }
    let faces = idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    TriMesh {
        vertices,
        normals: None,
        faces,
    }
}

/// Write a mesh as binary STL (`f32`, facet normals from the winding).
///
/// Errors: an invalid mesh ([`TriMesh::validate`]), more than `u32::MAX` faces
/// ([`ErrorKind::Unsupported`]).
pub fn write_binary(mesh: &TriMesh) -> Result<Vec<u8>> {
    mesh.validate()?;
    let n = u32::try_from(mesh.faces.len()).map_err(|_| {
        Error::new(
            ErrorKind::Unsupported,
            format!("STL: {} faces exceed 2^32 - 1", mesh.faces.len()),
        )
    })?;
    let mut out = Vec::with_capacity(84 + 50 * mesh.faces.len());
    let mut head = [b' '; 80];
    let h = b"binary STL written by protograsp";
    head[..h.len()].copy_from_slice(h);
    out.extend_from_slice(&head);
    out.extend_from_slice(&n.to_le_bytes());
    for i in 0..mesh.faces.len() {
        let nr = mesh.face_normal(i);
        for p in core::iter::once(nr).chain(mesh.triangle(i)) {
            for c in p.to_array() {
                out.extend_from_slice(&(c as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&[0, 0]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    const ASCII: &[u8] = b"solid cube_corner exported by hand\n\
  facet normal 0 0 -1\n    outer loop\n      vertex 0 0 0\n      vertex 1 0 0\n\
      vertex 0 1 0\n    endloop\n  endfacet\n\
  FACET NORMAL 0 0 1\n    OUTER LOOP\n      VERTEX 1 0 0\n      VERTEX 1 1 0\n\
      VERTEX -0 1.0e0 0\n    ENDLOOP\n  ENDFACET\nendsolid cube_corner\n";

    #[test]
    fn ascii_fixture() {
        let m = read(ASCII).unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.faces, [[0, 1, 2], [1, 3, 2]]);
        assert_eq!(m.vertices[3], DVec3::new(1.0, 1.0, 0.0));
        assert!((m.area() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn binary_starting_with_solid() {
        let m = read(ASCII).unwrap();
        let mut b = write_binary(&m).unwrap();
        b[..12].copy_from_slice(b"solid thing ");
        assert!(is_binary(&b));
        assert_eq!(read(&b).unwrap(), m);
        // With trailing bytes it is still binary unless it starts with "solid".
        b[..12].copy_from_slice(b"VCG         ");
        b.extend_from_slice(b"\0\0");
        assert_eq!(read(&b).unwrap(), m);
    }

    #[test]
    fn round_trip_welds() {
        let mut rng = Rng::new(2);
        let v: Vec<DVec3> = (0..30)
            .map(|_| {
                let p = rng.normal_vec3(1.0);
                DVec3::new(p.x as f32 as f64, p.y as f32 as f64, p.z as f32 as f64)
            })
            .collect();
        let f: Vec<[u32; 3]> = (0..28u32).map(|i| [i, i + 1, i + 2]).collect();
        let m = TriMesh::try_new(v, f).unwrap();
        let back = read(&write_binary(&m).unwrap()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn hostile() {
        let k = |b: &[u8]| read(b).unwrap_err().kind();
        assert_eq!(k(b""), ErrorKind::Format);
        assert_eq!(k(b"solid x\nendsolid x\n"), ErrorKind::Empty);
        assert_eq!(
            k(b"solid x\nouter loop\nvertex 1 2 nan\nvertex 0 0 0\nvertex 1 1 1\nendloop\n"),
            ErrorKind::NonFinite
        );
        assert_eq!(k(b"solid x\nouter loop\nvertex 1 2 q\n"), ErrorKind::Format);
        assert_eq!(
            k(b"solid x\nouter loop\nvertex 1 2 3\nendloop\n"),
            ErrorKind::Format
        );
        assert_eq!(k(b"solid x\nouter loop\nvertex 1 2 3\n"), ErrorKind::Format);
        assert_eq!(k(b"solid x\nvertex 1 2 3\n"), ErrorKind::Format);
        let mut b = write_binary(&read(ASCII).unwrap()).unwrap();
        b.pop();
        assert_eq!(k(&b), ErrorKind::Format);
        let mut h = [0u8; 84];
        h[80..].copy_from_slice(&u32::MAX.to_le_bytes());
        assert_eq!(k(&h), ErrorKind::Format);
        h[80..].copy_from_slice(&0u32.to_le_bytes());
        assert_eq!(k(&h), ErrorKind::Empty);
        let mut rng = Rng::new(4);
        for src in [ASCII.to_vec(), b] {
            for _ in 0..2000 {
                let mut g = src.clone();
                for _ in 0..1 + rng.below(4) {
                    let i = rng.below(g.len());
                    g[i] = rng.below(256) as u8;
                }
                let _ = read(&g);
            }
        }
    }
}
