//! PLY (Stanford polygon files): `ascii`, `binary_little_endian`, `binary_big_endian`.
//!
//! Reading keeps the `vertex` element's `x y z` (required), `nx ny nz` (or `normal_x ...`) and
//! `red green blue` (or `r g b`, `diffuse_red ...`; integers clamped to 0..=255, floats taken
//! as 0..=1), and the `face` element's `vertex_indices` (or `vertex_index`) list of any integer
//! type; polygons are fan-triangulated, faces of fewer than 3 vertices are dropped. Every other
//! element and property (texture coordinates, face colours, `edge`, `material`, ...) is skipped
//! by its declared type. Scalar types: `char uchar short ushort int uint float double` and the
//! `int8 ... float64` spellings.
//!
//! Normals are normalised (scanners write unnormalised ones: the ycb-ocrtoc `visual.ply` have
//! lengths around 6); zero or non-finite ones become zero.
//!
//! A file with at least one face is a mesh (its vertex colours are dropped: [`TriMesh`] has
//! none); otherwise it is an unorganised point cloud.
//!
//! Writing uses `double` coordinates and normals (lossless), `uchar` colours and
//! `list uchar int vertex_indices`.

use super::text::{self, show, Lines, Tokens};
use super::Geometry;
use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::mesh::TriMesh;
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;
use core::fmt::Write as _;
use glam::DVec3;

/// How the data of a PLY file is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlyEncoding {
    /// Whitespace-separated text.
    Ascii,
    /// Little-endian binary.
    BinaryLittleEndian,
    /// Big-endian binary.
    BinaryBigEndian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Ty {
    fn parse(s: &[u8]) -> Option<Ty> {
        Some(match s {
            b"char" | b"int8" => Ty::I8,
            b"uchar" | b"uint8" => Ty::U8,
            b"short" | b"int16" => Ty::I16,
            b"ushort" | b"uint16" => Ty::U16,
            b"int" | b"int32" => Ty::I32,
            b"uint" | b"uint32" => Ty::U32,
            b"float" | b"float32" => Ty::F32,
            b"double" | b"float64" => Ty::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::F64 => 8,
        }
    }
    fn is_float(self) -> bool {
        matches!(self, Ty::F32 | Ty::F64)
    }
}

#[derive(Debug, Clone)]
struct Prop {
    name: String,
    ty: Ty,
    /// Count type, for list properties.
    list: Option<Ty>,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Prop>,
    line: usize,
}

struct Header {
    encoding: PlyEncoding,
    elements: Vec<Element>,
    data_offset: usize,
    data_line: usize,
}

fn hdr_err(line: usize, msg: impl core::fmt::Display) -> Error {
    Error::format(format!("PLY header line {line}: {msg}"))
}

fn read_header(bytes: &[u8]) -> Result<Header> {
    let mut lines = Lines::new(bytes);
    match lines.next() {
        Some((_, l)) if text::trim(l) == b"ply" => {}
        _ => return Err(Error::format("PLY: the first line is not 'ply'")),
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut end = None;
    for (ln, raw) in lines.by_ref() {
        let line = text::trim(raw);
        let mut tok = text::tokens(line);
        let Some(key) = tok.next() else { continue };
        match key {
            b"comment" | b"obj_info" => {}
            b"format" => {
                let f = tok.next().unwrap_or_default();
                encoding = Some(match f {
                    b"ascii" => PlyEncoding::Ascii,
                    b"binary_little_endian" => PlyEncoding::BinaryLittleEndian,
                    b"binary_big_endian" => PlyEncoding::BinaryBigEndian,
                    _ => {
                        return Err(Error::new(
                            ErrorKind::Unsupported,
                            format!("PLY header line {ln}: unknown format '{}'", show(f)),
                        ))
                    }
                });
            }
            b"element" => {
                let (Some(name), Some(count)) = (tok.next(), tok.next()) else {
                    return Err(hdr_err(ln, "expected 'element <name> <count>'"));
                };
                let count = text::parse_u64(count).ok_or_else(|| {
                    hdr_err(
                        ln,
                        format!("element count '{}' is not a count", show(count)),
                    )
                })?;
                elements.push(Element {
                    name: String::from_utf8_lossy(name).into_owned(),
                    count,
                    props: Vec::new(),
                    line: ln,
                });
            }
            b"property" => {
                let Some(el) = elements.last_mut() else {
                    return Err(hdr_err(ln, "property before any element"));
                };
                let rest: Vec<&[u8]> = tok.collect();
                let bad_ty = |t: &[u8]| hdr_err(ln, format!("unknown type '{}'", show(t)));
                let prop = match rest.as_slice() {
                    [b"list", ct, it, name] => {
                        let ct = Ty::parse(ct).ok_or_else(|| bad_ty(ct))?;
                        let it = Ty::parse(it).ok_or_else(|| bad_ty(it))?;
                        if ct.is_float() {
                            return Err(hdr_err(ln, "list count type must be an integer"));
                        }
                        Prop {
                            name: String::from_utf8_lossy(name).into_owned(),
                            ty: it,
                            list: Some(ct),
                        }
                    }
                    [t, name] => Prop {
                        name: String::from_utf8_lossy(name).into_owned(),
                        ty: Ty::parse(t).ok_or_else(|| bad_ty(t))?,
                        list: None,
                    },
                    _ => return Err(hdr_err(ln, "expected 'property <type> <name>'")),
                };
                el.props.push(prop);
            }
            b"end_header" => {
                end = Some(ln);
                break;
            }
            _ => return Err(hdr_err(ln, format!("unknown keyword '{}'", show(key)))),
        }
    }
    let Some(end) = end else {
        return Err(Error::format("PLY: no end_header line"));
    };
    let encoding = encoding.ok_or_else(|| Error::format("PLY header: no format line"))?;
    Ok(Header {
        encoding,
        elements,
        data_offset: lines.offset(),
        data_line: end + 1,
    })
}

enum Fail {
    Eof,
    Bad(String),
}

/// The data after the header, ascii tokens or binary bytes.
enum Src<'a> {
    A(Tokens<'a>),
    B { d: &'a [u8], pos: usize, be: bool },
}

impl Src<'_> {
    fn at(&self) -> String {
        match self {
            Src::A(t) => format!("line {}", t.line()),
            Src::B { pos, .. } => format!("byte {pos}"),
        }
    }

    fn remaining(&self) -> usize {
        match self {
            Src::A(_) => usize::MAX,
            Src::B { d, pos, .. } => d.len() - *pos,
        }
    }

    #[inline]
    fn bytes<const N: usize>(&mut self) -> core::result::Result<[u8; N], Fail> {
        let Src::B { d, pos, be } = self else {
            return Err(Fail::Eof);
        };
        let s = d.get(*pos..*pos + N).ok_or(Fail::Eof)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        if *be {
            a.reverse();
        }
        *pos += N;
        Ok(a)
    }

    /// A scalar of type `t` as f64.
    #[inline]
    fn num(&mut self, t: Ty) -> core::result::Result<f64, Fail> {
        if let Src::A(tk) = self {
            let tok = tk.next_token().ok_or(Fail::Eof)?;
            // A `float` property reads as the f32 its text denotes, as in binary files.
            let v = if t == Ty::F32 {
                text::parse_f32(tok).map(f64::from)
            } else {
                text::parse_f64(tok)
            };
            return v.ok_or_else(|| Fail::Bad(show(tok)));
        }
        Ok(match t {
            Ty::I8 => self.bytes::<1>()?[0] as i8 as f64,
            Ty::U8 => self.bytes::<1>()?[0] as f64,
            Ty::I16 => i16::from_le_bytes(self.bytes()?) as f64,
            Ty::U16 => u16::from_le_bytes(self.bytes()?) as f64,
            Ty::I32 => i32::from_le_bytes(self.bytes()?) as f64,
            Ty::U32 => u32::from_le_bytes(self.bytes()?) as f64,
            Ty::F32 => f32::from_le_bytes(self.bytes()?) as f64,
            Ty::F64 => f64::from_le_bytes(self.bytes()?),
        })
    }

    /// An integer of integer type `t`.
    #[inline]
    fn int(&mut self, t: Ty) -> core::result::Result<i64, Fail> {
        if let Src::A(tk) = self {
            let tok = tk.next_token().ok_or(Fail::Eof)?;
            return text::parse_i64(tok)
                .or_else(|| {
                    let v = text::parse_f64(tok)?;
                    (v == libm::trunc(v) && v.abs() < 9e15).then_some(v as i64)
                })
                .ok_or_else(|| Fail::Bad(show(tok)));
        }
        Ok(match t {
            Ty::I8 => self.bytes::<1>()?[0] as i8 as i64,
            Ty::U8 => self.bytes::<1>()?[0] as i64,
            Ty::I16 => i16::from_le_bytes(self.bytes()?) as i64,
            Ty::U16 => u16::from_le_bytes(self.bytes()?) as i64,
            Ty::I32 => i32::from_le_bytes(self.bytes()?) as i64,
            Ty::U32 => u32::from_le_bytes(self.bytes()?) as i64,
            // Float list items are read and truncated only when skipped.
            Ty::F32 => f32::from_le_bytes(self.bytes()?) as i64,
            Ty::F64 => f64::from_le_bytes(self.bytes()?) as i64,
        })
    }

    /// Skip one scalar.
    #[inline]
    fn skip(&mut self, t: Ty) -> core::result::Result<(), Fail> {
        match self {
            Src::A(tk) => tk.next_token().map(|_| ()).ok_or(Fail::Eof),
            Src::B { d, pos, .. } => {
                let n = t.size();
                if d.len() - *pos < n {
                    return Err(Fail::Eof);
                }
                *pos += n;
                Ok(())
            }
        }
    }
}

/// Read a PLY file: a mesh if it has faces, else a cloud.
pub fn read(bytes: &[u8]) -> Result<Geometry> {
    let h = read_header(bytes)?;
    let data = &bytes[h.data_offset..];
    let mut src = match h.encoding {
        PlyEncoding::Ascii => Src::A(Tokens::new(data, h.data_line)),
        e => Src::B {
            d: data,
            pos: 0,
            be: e == PlyEncoding::BinaryBigEndian,
        },
    };
    let base = h.data_offset;
    let mut vertices: Option<Vec<DVec3>> = None;
    let mut normals: Option<Vec<DVec3>> = None;
    let mut colors: Option<Vec<[u8; 3]>> = None;
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let mut poly: Vec<u32> = Vec::new();
    for el in &h.elements {
        // Reject counts the remaining bytes cannot hold before allocating anything.
        let (min_item, ascii) = match src {
            Src::A(_) => (2 * el.props.len(), true),
            Src::B { .. } => (
                el.props
                    .iter()
                    .map(|p| p.list.unwrap_or(p.ty).size())
                    .sum::<usize>(),
                false,
            ),
        };
        if el.props.is_empty() {
            continue;
        }
        let avail = match &src {
            Src::A(tk) => data.len() - tk.pos() + 1,
            Src::B { d, pos, .. } => d.len() - pos,
        };
        let cap = (avail / min_item) as u64;
        if el.count > cap {
            return Err(Error::format(format!(
                "PLY element '{}' (header line {}) claims {} items of at least {min_item} {} \
                 but only {avail} bytes remain{}",
                el.name,
                el.line,
                el.count,
                if ascii { "characters" } else { "bytes" },
                if ascii {
                    String::new()
                } else {
                    format!(" at byte {}", base + data.len() - avail)
                }
            )));
        }
        let count = el.count as usize;
        let fail = |f: Fail, src: &Src, item: usize, prop: &str| -> Error {
            let at = match src {
                Src::A(_) => src.at(),
                Src::B { pos, .. } => format!("byte {}", base + pos),
            };
            match f {
                Fail::Eof => Error::format(format!(
                    "PLY data ends in element '{}' item {item} property '{prop}' ({at})",
                    el.name
                )),
                Fail::Bad(t) => Error::format(format!(
                    "PLY {at}: element '{}' item {item} property '{prop}': '{t}' is not a number",
                    el.name
                )),
            }
        };
        let slot_of = |names: &[&[&str]]| -> Vec<u8> {
            el.props
                .iter()
                .map(|p| {
                    names
                        .iter()
                        .position(|alts| alts.contains(&p.name.as_str()) && p.list.is_none())
                        .map_or(u8::MAX, |s| s as u8)
                })
                .collect()
        };
        if el.name == "vertex" && vertices.is_none() {
            let slot = slot_of(&[
                &["x"],
                &["y"],
                &["z"],
                &["nx", "normal_x"],
                &["ny", "normal_y"],
                &["nz", "normal_z"],
                &["red", "r", "diffuse_red"],
                &["green", "g", "diffuse_green"],
                &["blue", "b", "diffuse_blue"],
            ]);
            let has = |s: u8| slot.contains(&s);
            for (s, n) in ["x", "y", "z"].iter().enumerate() {
                if !has(s as u8) {
                    return Err(Error::format(format!(
                        "PLY element 'vertex' (header line {}) has no scalar property '{n}'",
                        el.line
                    )));
                }
            }
            let with_n = has(3) && has(4) && has(5);
            let with_c = has(6) && has(7) && has(8);
            let mut vs = Vec::with_capacity(count);
            let mut ns = Vec::with_capacity(if with_n { count } else { 0 });
            let mut cs = Vec::with_capacity(if with_c { count } else { 0 });
            for item in 0..count {
                let mut v = [0.0f64; 9];
                for (p, &s) in el.props.iter().zip(&slot) {
                    if let Some(ct) = p.list {
                        let k = src.int(ct).map_err(|f| fail(f, &src, item, &p.name))?;
                        skip_list(&mut src, k, p.ty).map_err(|f| fail(f, &src, item, &p.name))?;
                    } else if s == u8::MAX {
                        src.skip(p.ty).map_err(|f| fail(f, &src, item, &p.name))?;
                    } else {
                        let x = src.num(p.ty).map_err(|f| fail(f, &src, item, &p.name))?;
                        v[s as usize] = if s >= 6 {
                            if p.ty.is_float() {
                                libm::round(x * 255.0)
                            } else {
                                x
                            }
                        } else {
                            x
                        };
                    }
                }
                vs.push(DVec3::new(v[0], v[1], v[2]));
                if with_n {
                    ns.push(super::unit_normal(DVec3::new(v[3], v[4], v[5])));
                }
                if with_c {
                    let c = |x: f64| {
                        if x >= 255.0 {
                            255
                        } else if x > 0.0 {
                            x as u8
                        } else {
                            0
                        }
                    };
                    cs.push([c(v[6]), c(v[7]), c(v[8])]);
                }
            }
            vertices = Some(vs);
            normals = with_n.then_some(ns);
            colors = with_c.then_some(cs);
        } else if el.name == "face" && faces.is_empty() {
            let Some(ip) = el.props.iter().position(|p| {
                p.list.is_some() && (p.name == "vertex_indices" || p.name == "vertex_index")
            }) else {
                return Err(Error::format(format!(
                    "PLY element 'face' (header line {}) has no 'vertex_indices' list",
                    el.line
                )));
            };
            if el.props[ip].ty.is_float() {
                return Err(Error::new(
                    ErrorKind::Unsupported,
                    format!(
                        "PLY element 'face' (header line {}): float vertex indices",
                        el.line
                    ),
                ));
            }
            faces.reserve(count);
            for item in 0..count {
                for (pi, p) in el.props.iter().enumerate() {
                    match p.list {
                        Some(ct) => {
                            let k = src.int(ct).map_err(|f| fail(f, &src, item, &p.name))?;
                            if pi != ip {
                                skip_list(&mut src, k, p.ty)
                                    .map_err(|f| fail(f, &src, item, &p.name))?;
                                continue;
                            }
                            if k < 0 || k as u64 > src.remaining() as u64 {
                                return Err(Error::format(format!(
                                    "PLY face {item}: list of {k} indices ({})",
                                    src.at()
                                )));
                            }
                            poly.clear();
                            for _ in 0..k {
                                let at = src.at();
                                let i = src.int(p.ty).map_err(|f| fail(f, &src, item, &p.name))?;
                                let i = u32::try_from(i).map_err(|_| {
                                    Error::format(format!(
                                        "PLY face {item} ({at}): vertex index {i} is out of range"
                                    ))
                                })?;
                                poly.push(i);
                            }
                            for j in 1..poly.len().saturating_sub(1) {
                                faces.push([poly[0], poly[j], poly[j + 1]]);
                            }
                        }
                        None => src.skip(p.ty).map_err(|f| fail(f, &src, item, &p.name))?,
                    }
                }
            }
        } else {
            for item in 0..count {
                for p in &el.props {
                    match p.list {
                        Some(ct) => {
                            let k = src.int(ct).map_err(|f| fail(f, &src, item, &p.name))?;
                            skip_list(&mut src, k, p.ty)
                                .map_err(|f| fail(f, &src, item, &p.name))?;
                        }
                        None => src.skip(p.ty).map_err(|f| fail(f, &src, item, &p.name))?,
                    }
                }
            }
        }
    }
    let Some(vertices) = vertices else {
        return Err(Error::format("PLY: no 'vertex' element"));
    };
    if faces.is_empty() {
        let n = vertices.len();
        return Ok(Geometry::Cloud(PointCloud {
            points: vertices,
            normals,
            colors,
            width: n,
            height: 1,
            viewpoint: None,
        }));
    }
    let m = TriMesh {
        vertices,
        normals,
        faces,
    };
    m.validate().map_err(|e| e.context("PLY"))?;
    Ok(Geometry::Mesh(m))
}

fn skip_list(src: &mut Src, k: i64, t: Ty) -> core::result::Result<(), Fail> {
    if k < 0 {
        return Err(Fail::Bad(format!("list length {k}")));
    }
    if let Src::B { d, pos, .. } = src {
        let need = (k as u64).saturating_mul(t.size() as u64);
        if need > (d.len() - *pos) as u64 {
            return Err(Fail::Eof);
        }
        *pos += need as usize;
        return Ok(());
    }
    for _ in 0..k {
        src.skip(t)?;
    }
    Ok(())
}

/// The text of a float PLY (and OBJ) readers take back exactly.
pub(crate) fn push_f64(s: &mut String, v: f64) {
    if v.is_nan() {
        s.push_str("nan");
    } else {
        let _ = write!(s, "{v}");
    }
}

struct Out {
    enc: PlyEncoding,
    bin: Vec<u8>,
    txt: String,
}

impl Out {
    fn new(enc: PlyEncoding, header: String) -> Self {
        if enc == PlyEncoding::Ascii {
            Out {
                enc,
                bin: Vec::new(),
                txt: header,
            }
        } else {
            Out {
                enc,
                bin: header.into_bytes(),
                txt: String::new(),
            }
        }
    }
    fn sep(&mut self, first: bool) {
        if self.enc == PlyEncoding::Ascii && !first {
            self.txt.push(' ');
        }
    }
    fn f64(&mut self, v: f64, first: bool) {
        self.sep(first);
        match self.enc {
            PlyEncoding::Ascii => push_f64(&mut self.txt, v),
            PlyEncoding::BinaryLittleEndian => self.bin.extend_from_slice(&v.to_le_bytes()),
            PlyEncoding::BinaryBigEndian => self.bin.extend_from_slice(&v.to_be_bytes()),
        }
    }
    fn u8(&mut self, v: u8, first: bool) {
        self.sep(first);
        match self.enc {
            PlyEncoding::Ascii => {
                let _ = write!(self.txt, "{v}");
            }
            _ => self.bin.push(v),
        }
    }
    fn i32(&mut self, v: i32) {
        self.sep(false);
        match self.enc {
            PlyEncoding::Ascii => {
                let _ = write!(self.txt, "{v}");
            }
            PlyEncoding::BinaryLittleEndian => self.bin.extend_from_slice(&v.to_le_bytes()),
            PlyEncoding::BinaryBigEndian => self.bin.extend_from_slice(&v.to_be_bytes()),
        }
    }
    fn end(&mut self) {
        if self.enc == PlyEncoding::Ascii {
            self.txt.push('\n');
        }
    }
    fn finish(self) -> Vec<u8> {
        if self.enc == PlyEncoding::Ascii {
            self.txt.into_bytes()
        } else {
            self.bin
        }
    }
}

fn header(enc: PlyEncoding, n: usize, normals: bool, colors: bool, faces: Option<usize>) -> String {
    let mut s = String::from("ply\nformat ");
    s.push_str(match enc {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        PlyEncoding::BinaryBigEndian => "binary_big_endian",
    });
    let _ = write!(
        s,
        " 1.0\ncomment written by protograsp\nelement vertex {n}\n\
         property double x\nproperty double y\nproperty double z\n"
    );
    if normals {
        s.push_str("property double nx\nproperty double ny\nproperty double nz\n");
    }
    if colors {
        s.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    if let Some(f) = faces {
        let _ = write!(
            s,
            "element face {f}\nproperty list uchar int vertex_indices\n"
        );
    }
    s.push_str("end_header\n");
    s
}

/// Write a cloud as PLY vertices (with normals and colours when present).
///
/// Errors: attributes whose length differs from the points ([`ErrorKind::Mismatch`]).
pub fn write_cloud(cloud: &PointCloud, enc: PlyEncoding) -> Result<Vec<u8>> {
    super::pcd::check_attrs(cloud)?;
    let n = cloud.points.len();
    let nr = cloud.normals.as_deref();
    let cl = cloud.colors.as_deref();
    let mut o = Out::new(enc, header(enc, n, nr.is_some(), cl.is_some(), None));
    for i in 0..n {
        write_vertex(&mut o, cloud.points[i], nr.map(|v| v[i]), cl.map(|c| c[i]));
    }
    Ok(o.finish())
}

fn write_vertex(o: &mut Out, p: DVec3, n: Option<DVec3>, c: Option<[u8; 3]>) {
    o.f64(p.x, true);
    o.f64(p.y, false);
    o.f64(p.z, false);
    if let Some(n) = n {
        for v in n.to_array() {
            o.f64(v, false);
        }
    }
    if let Some(c) = c {
        for v in c {
            o.u8(v, false);
        }
    }
    o.end();
}

/// Write a mesh as PLY (vertex normals when present).
///
/// Errors: an invalid mesh ([`TriMesh::validate`]), more than `i32::MAX` vertices
/// ([`ErrorKind::Unsupported`]).
pub fn write_mesh(mesh: &TriMesh, enc: PlyEncoding) -> Result<Vec<u8>> {
    mesh.validate()?;
    let n = mesh.vertices.len();
    if n > i32::MAX as usize {
        return Err(Error::new(
            ErrorKind::Unsupported,
            format!("PLY: {n} vertices do not fit 'int' indices"),
        ));
    }
    let nr = mesh.normals.as_deref();
    let mut o = Out::new(
        enc,
        header(enc, n, nr.is_some(), false, Some(mesh.faces.len())),
    );
    for i in 0..n {
        write_vertex(&mut o, mesh.vertices[i], nr.map(|v| v[i]), None);
    }
    for f in &mesh.faces {
        o.u8(3, true);
        for &v in f {
            o.i32(v as i32);
        }
        o.end();
    }
    Ok(o.finish())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn mesh() -> TriMesh {
        let mut rng = Rng::new(5);
        let v: Vec<DVec3> = (0..9).map(|_| rng.normal_vec3(1.0)).collect();
        let f = (0..7u32).map(|i| [i, i + 1, i + 2]).collect();
        let mut m = TriMesh::try_new(v, f).unwrap();
        m.normals = Some((0..9).map(|_| rng.unit_vec3()).collect());
        m
    }

    const ENCS: [PlyEncoding; 3] = [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ];

    #[test]
    fn round_trips() {
        for enc in ENCS {
            let m = mesh();
            let Geometry::Mesh(back) = read(&write_mesh(&m, enc).unwrap()).unwrap() else {
                panic!("not a mesh")
            };
            assert_eq!(back, m, "{enc:?}");
            let mut m2 = m.clone();
            m2.normals = None;
            let Geometry::Mesh(back) = read(&write_mesh(&m2, enc).unwrap()).unwrap() else {
                panic!()
            };
            assert_eq!(back, m2);

            let mut c = PointCloud::from_points(m.vertices.clone());
            c.points[2] = DVec3::NAN;
            c.normals = m.normals.clone();
            c.colors = Some((0..9u8).map(|i| [i, 255 - i, 7]).collect());
            let Geometry::Cloud(back) = read(&write_cloud(&c, enc).unwrap()).unwrap() else {
                panic!()
            };
            assert!(back.points[2].is_nan());
            c.points[2] = DVec3::ZERO;
            let mut b2 = back.clone();
            b2.points[2] = DVec3::ZERO;
            assert_eq!(b2, c, "{enc:?}");
        }
    }

    #[test]
    fn big_endian_with_extras() {
        // As some tools write: big endian, uchar/int face lists, an extra element, extra
        // vertex properties, float colours, a quad and a degenerate 2-gon.
        let mut f = b"ply\r\nformat binary_big_endian 1.0\r\ncomment made by hand\r\n\
element vertex 4\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n\
property list uchar short junk\r\nproperty float red\r\nproperty float green\r\n\
property float blue\r\nproperty uint extra\r\n\
element face 2\r\nproperty uchar flags\r\nproperty list uchar int vertex_indices\r\n\
property list int float texcoord\r\n\
element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\nend_header\r\n"
            .to_vec();
        let pts = [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.5],
        ];
        for (i, p) in pts.iter().enumerate() {
            for v in p {
                f.extend_from_slice(&v.to_be_bytes());
            }
            f.push(i as u8); // junk list
            for _ in 0..i {
                f.extend_from_slice(&7i16.to_be_bytes());
            }
            for v in [1.0f32, 0.5, 0.0] {
                f.extend_from_slice(&v.to_be_bytes());
            }
            f.extend_from_slice(&9u32.to_be_bytes());
        }
        f.push(0);
        f.push(4);
        for i in [0i32, 1, 2, 3] {
            f.extend_from_slice(&i.to_be_bytes());
        }
        f.extend_from_slice(&2i32.to_be_bytes());
        f.extend_from_slice(&[0; 8]);
        f.push(1);
        f.push(2);
        f.extend_from_slice(&0i32.to_be_bytes());
        f.extend_from_slice(&3i32.to_be_bytes());
        f.extend_from_slice(&0i32.to_be_bytes());
        f.extend_from_slice(&1i32.to_be_bytes());
        f.extend_from_slice(&0i32.to_be_bytes());
        let Geometry::Mesh(m) = read(&f).unwrap() else {
            panic!()
        };
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.vertices[3], DVec3::new(0.0, 1.0, 0.5));
        assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3]]);
        assert!(m.normals.is_none());
        // Without faces it is a cloud with its colours.
        let h = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
element face 0\nproperty list uchar int vertex_index\nend_header\n1 2 3 255 0 10\n4 5 6 1 2 3\n";
        let Geometry::Cloud(c) = read(h).unwrap() else {
            panic!()
        };
        assert_eq!(c.points, [DVec3::new(1., 2., 3.), DVec3::new(4., 5., 6.)]);
        assert_eq!(c.colors.unwrap(), [[255, 0, 10], [1, 2, 3]]);
    }

    #[test]
    fn hostile() {
        let k = |b: &[u8]| read(b).unwrap_err().kind();
        assert_eq!(k(b""), ErrorKind::Format);
        assert_eq!(k(b"ply\n"), ErrorKind::Format);
        assert_eq!(k(b"ply\nformat ascii 1.0\nend_header\n"), ErrorKind::Format);
        assert_eq!(
            k(b"ply\nformat zip 1.0\nend_header\n"),
            ErrorKind::Unsupported
        );
        assert_eq!(
            k(b"ply\nformat ascii 1.0\nproperty float x\nend_header\n"),
            ErrorKind::Format
        );
        let v = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                 property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let with = |body: &str| alloc::format!("{v}{body}").into_bytes();
        assert!(read(&with("0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")).is_ok());
        assert_eq!(
            k(&with("0 0 0\n1 0 0\nnan 1 0\n3 0 1 2\n")),
            ErrorKind::NonFinite
        );
        assert_eq!(
            k(&with("0 0 0\n1 0 0\nabc 1 0\n3 0 1 2\n")),
            ErrorKind::Format
        );
        assert_eq!(
            k(&with("0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n")),
            ErrorKind::Format
        );
        assert_eq!(
            k(&with("0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n")),
            ErrorKind::Format
        );
        assert_eq!(k(&with("0 0 0\n1 0 0\n0 1 0\n3 0 1\n")), ErrorKind::Format);
        assert_eq!(k(&with("0 0 0\n1 0 0\n0 1 0\n-3 0 1\n")), ErrorKind::Format);
        let e = read(&with("0 0 0\n1 0 0\n0 1 zz\n3 0 1 2\n")).unwrap_err();
        assert!(
            e.message().contains("line 12") && e.message().contains("'z'"),
            "{e}"
        );
        // 4e9 vertices claimed: refused from the byte count, without allocating.
        let b = b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n\
property float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0";
        let e = read(b).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        assert!(e.message().contains("4000000000"), "{e}");
        let b = b"ply\nformat ascii 1.0\nelement vertex 4000000000\n\
property float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
        assert_eq!(k(b), ErrorKind::Format);
        // A face list claiming 4e9 indices.
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 1\n\
property float x\nproperty float y\nproperty float z\nelement face 1\n\
property list uint int vertex_indices\nend_header\n"
            .to_vec();
        b.extend_from_slice(&[0; 12]);
        b.extend_from_slice(&4_000_000_000u32.to_le_bytes());
        assert_eq!(k(&b), ErrorKind::Format);
    }

    #[test]
    fn fuzz_no_panic() {
        let m = mesh();
        let mut rng = Rng::new(12);
        for enc in ENCS {
            let f = write_mesh(&m, enc).unwrap();
            for cut in 0..f.len() {
                let _ = read(&f[..cut]);
            }
            for _ in 0..2000 {
                let mut g = f.clone();
                for _ in 0..1 + rng.below(4) {
                    let i = rng.below(g.len());
                    g[i] = match rng.below(4) {
                        0 => rng.below(256) as u8,
                        1 => b' ',
                        2 => b'9',
                        _ => 0xff,
                    };
                }
                if let Ok(Geometry::Mesh(m)) = read(&g) {
                    m.validate().unwrap();
                }
            }
        }
    }
}
