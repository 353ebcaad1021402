//! PCD, the Point Cloud Library's format: headers v0.5 to v0.7, `DATA ascii`, `binary` and
//! `binary_compressed` (LZF).
//!
//! Reading keeps `x y z` (required), `normal_x normal_y normal_z` (or `nx ny nz`) as normals,
//! and `rgb` (packed float) or `rgba` (packed u32), `0x??RRGGBB`, as colours; every other field
//! (`label`, `curvature`, `_` padding, ...) is skipped whatever its `SIZE`, `TYPE` and `COUNT`
//! (of a field with `COUNT > 1` only the first element is read). Any of `F4 F8 U1 U2 U4 U8 I1
//! I2 I4 I8` is accepted for the kept fields. Organised clouds (`HEIGHT > 1`) keep `width`,
//! `height` and their NaN points.
//!
//! `VIEWPOINT tx ty tz qw qx qy qz` becomes [`PointCloud::viewpoint`]; an identity viewpoint
//! (the PCL default `0 0 0 1 0 0 0`) or an absent one gives `None`.
//!
//! In `ascii` data, a `TYPE F` colour written as a plain integer (what PCL >= 1.8 writes) is
//! the packed `u32`; written as a float (older PCL) it is the float's bit pattern.
//!
//! Older headers: `COLUMNS` is accepted for `FIELDS`; a missing `SIZE`/`TYPE`/`COUNT` means
//! `4`/`F`/`1` for every field; a missing `HEIGHT` means 1, a missing `POINTS` means
//! `WIDTH * HEIGHT`, a missing `WIDTH` means `POINTS`. Before v0.7 a `WIDTH * HEIGHT` that
//! disagrees with `POINTS` gives an unorganised cloud of `POINTS` points; from v0.7 it is an
//! error.
//!
//! Writing uses `F4` coordinates (what PCL's point types hold), `normal_*` when the cloud has
//! normals and `rgb` (`TYPE F`, bits `0x00RRGGBB`) when it has colours.

use super::lzf;
use super::text::{self, show, Lines};
use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::Pose;
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;
use core::fmt::Write as _;
use glam::DVec3;

/// How the point data of a PCD file is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PcdEncoding {
    /// One line of text per point.
    Ascii,
    /// Little-endian records, one per point.
    Binary,
    /// LZF-compressed field-major ("structure of arrays") data.
    BinaryCompressed,
}

/// One field of a PCD header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PcdField {
    /// Name (`x`, `rgb`, `label`, ...).
    pub name: String,
    /// Bytes per element: 1, 2, 4 or 8.
    pub size: usize,
    /// `b'F'`, `b'I'` or `b'U'`.
    pub kind: u8,
    /// Elements per point (>= 1).
    pub count: usize,
}

/// A parsed PCD header.
#[derive(Debug, Clone, PartialEq)]
pub struct PcdHeader {
    /// The `VERSION` value as written (`0.7`, `.7`, ...), empty if absent.
    pub version: String,
    /// The fields in file order.
    pub fields: Vec<PcdField>,
    /// Image width (number of points for unorganised clouds).
    pub width: usize,
    /// Image height (1 for unorganised clouds).
    pub height: usize,
    /// Number of points.
    pub points: usize,
    /// `VIEWPOINT tx ty tz qw qx qy qz` (identity if absent).
    pub viewpoint: [f64; 7],
    /// Data encoding.
    pub encoding: PcdEncoding,
    /// Byte offset of the data (just after the `DATA` line).
    pub data_offset: usize,
    /// Line number of the `DATA` line.
    pub data_line: usize,
}

const IDENTITY_VIEW: [f64; 7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
const MAX_COUNT: usize = 1 << 24;

fn hdr_err(line: usize, key: &str, msg: impl core::fmt::Display) -> Error {
    Error::format(format!("PCD header line {line} ({key}): {msg}"))
}

/// Parse the header of a PCD file.
pub fn read_header(bytes: &[u8]) -> Result<PcdHeader> {
    let mut lines = Lines::new(bytes);
    let mut version = String::new();
    let mut names: Option<Vec<String>> = None;
    let mut sizes: Option<Vec<usize>> = None;
    let mut kinds: Option<Vec<u8>> = None;
    let mut counts: Option<Vec<usize>> = None;
    let mut width: Option<usize> = None;
    let mut height: Option<usize> = None;
    let mut points: Option<usize> = None;
    let mut viewpoint = IDENTITY_VIEW;
    let mut encoding = None;
    let mut data_line = 0;
    for (ln, raw) in lines.by_ref() {
        let line = text::trim(raw);
        if line.is_empty() || line[0] == b'#' {
            continue;
        }
        let mut tok = text::tokens(line);
        let key_b = tok.next().unwrap_or_default();
        let vals: Vec<&[u8]> = tok.collect();
        let key = String::from_utf8_lossy(key_b).to_ascii_uppercase();
        let key = key.as_str();
        let one_usize = |vals: &[&[u8]]| -> Result<usize> {
            match vals {
                [v] => text::parse_u64(v)
                    .and_then(|x| usize::try_from(x).ok())
                    .ok_or_else(|| hdr_err(ln, key, format!("'{}' is not a count", show(v)))),
                _ => Err(hdr_err(
                    ln,
                    key,
                    format!("expected one value, got {}", vals.len()),
                )),
            }
        };
        match key {
            "VERSION" => {
                version = String::from_utf8_lossy(vals.first().copied().unwrap_or_default()).into()
            }
            "FIELDS" | "COLUMNS" => {
                if vals.is_empty() {
                    return Err(hdr_err(ln, key, "no field names"));
                }
                names = Some(
                    vals.iter()
                        .map(|v| String::from_utf8_lossy(v).into_owned())
                        .collect(),
                );
            }
            "SIZE" => {
                let mut s = Vec::with_capacity(vals.len());
                for v in &vals {
                    match text::parse_u64(v) {
                        Some(x @ (1 | 2 | 4 | 8)) => s.push(x as usize),
                        _ => {
                            return Err(hdr_err(
                                ln,
                                key,
                                format!("size '{}' is not 1, 2, 4 or 8", show(v)),
                            ))
                        }
                    }
                }
                sizes = Some(s);
            }
            "TYPE" => {
                let mut s = Vec::with_capacity(vals.len());
                for v in &vals {
                    match v {
                        [c @ (b'F' | b'I' | b'U' | b'f' | b'i' | b'u')] => {
                            s.push(c.to_ascii_uppercase())
                        }
                        _ => {
                            return Err(hdr_err(
                                ln,
                                key,
                                format!("type '{}' is not F, I or U", show(v)),
                            ))
                        }
                    }
                }
                kinds = Some(s);
            }
            "COUNT" => {
                let mut s = Vec::with_capacity(vals.len());
                for v in &vals {
                    match text::parse_u64(v) {
                        Some(x) if x >= 1 && x <= MAX_COUNT as u64 => s.push(x as usize),
                        _ => {
                            return Err(hdr_err(
                                ln,
                                key,
                                format!("count '{}' is not in 1..={MAX_COUNT}", show(v)),
                            ))
                        }
                    }
                }
                counts = Some(s);
            }
            "WIDTH" => width = Some(one_usize(&vals)?),
            "HEIGHT" => height = Some(one_usize(&vals)?),
            "POINTS" => points = Some(one_usize(&vals)?),
            "VIEWPOINT" => {
                if vals.len() != 7 {
                    return Err(hdr_err(
                        ln,
                        key,
                        format!(
                            "expected 7 numbers (tx ty tz qw qx qy qz), got {}",
                            vals.len()
                        ),
                    ));
                }
                for (k, v) in vals.iter().enumerate() {
                    viewpoint[k] = text::parse_f64(v).ok_or_else(|| {
                        hdr_err(ln, key, format!("'{}' is not a number", show(v)))
                    })?;
                }
            }
            "DATA" => {
                let v = vals.first().copied().unwrap_or_default();
                encoding = Some(if text::eq_ic(v, "ascii") {
                    PcdEncoding::Ascii
                } else if text::eq_ic(v, "binary") {
                    PcdEncoding::Binary
                } else if text::eq_ic(v, "binary_compressed") {
                    PcdEncoding::BinaryCompressed
                } else {
                    return Err(Error::new(
                        ErrorKind::Unsupported,
                        format!(
                            "PCD header line {ln} (DATA): unknown encoding '{}'",
                            show(v)
                        ),
                    ));
                });
                data_line = ln;
                break;
            }
            _ => {
                return Err(hdr_err(
                    ln,
                    "?",
                    format!("unknown keyword '{}'", show(key_b)),
                ))
            }
        }
    }
    let Some(encoding) = encoding else {
        return Err(Error::format("PCD header: no DATA line"));
    };
    let data_offset = lines.offset();
    let names = names.ok_or_else(|| Error::format("PCD header: no FIELDS line"))?;
    let n = names.len();
    let check = |what: &str, len: usize| {
        if len == n {
            Ok(())
        } else {
            Err(Error::format(format!(
                "PCD header: {what} has {len} values for {n} FIELDS"
            )))
        }
    };
    let sizes = sizes.unwrap_or_else(|| alloc::vec![4; n]);
    check("SIZE", sizes.len())?;
    let kinds = kinds.unwrap_or_else(|| alloc::vec![b'F'; n]);
    check("TYPE", kinds.len())?;
    let counts = counts.unwrap_or_else(|| alloc::vec![1; n]);
    check("COUNT", counts.len())?;
    let mut fields = Vec::with_capacity(n);
    for (i, name) in names.into_iter().enumerate() {
        if kinds[i] == b'F' && sizes[i] < 4 {
            return Err(Error::new(
                ErrorKind::Unsupported,
                format!(
                    "PCD header: field '{name}' is a {}-byte float (only F4 and F8)",
                    sizes[i]
                ),
            ));
        }
        fields.push(PcdField {
            name,
            size: sizes[i],
            kind: kinds[i],
            count: counts[i],
        });
    }
    let v7 = {
        let v = version.trim_start_matches('v');
        v.parse::<f64>().map_or(true, |x| x >= 0.7 - 1e-9)
    };
    let (width, height, points) = match (width, height, points) {
        (None, None, None) => return Err(Error::format("PCD header: no WIDTH and no POINTS")),
        (w, h, p) => {
            let h = h.unwrap_or(1);
            let p = match (p, w) {
                (Some(p), _) => p,
                (None, Some(w)) => w.checked_mul(h).ok_or_else(|| {
                    Error::format(format!("PCD header: WIDTH {w} x HEIGHT {h} overflows"))
                })?,
                (None, None) => 0,
            };
            let w = w.unwrap_or(p.checked_div(h).unwrap_or(0));
            if w.checked_mul(h) != Some(p) {
                if v7 {
                    return Err(Error::format(format!(
                        "PCD header: WIDTH {w} x HEIGHT {h} != POINTS {p}"
                    )));
                }
                (p, 1, p)
            } else {
                (w, h, p)
            }
        }
    };
    Ok(PcdHeader {
        version,
        fields,
        width,
        height,
        points,
        viewpoint,
        encoding,
        data_offset,
        data_line,
    })
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Ty {
    F4,
    F8,
    U1,
    U2,
    U4,
    U8,
    I1,
    I2,
    I4,
    I8,
}

impl Ty {
    fn of(f: &PcdField) -> Ty {
        match (f.kind, f.size) {
            (b'F', 8) => Ty::F8,
            (b'F', _) => Ty::F4,
            (b'U', 1) => Ty::U1,
            (b'U', 2) => Ty::U2,
            (b'U', 4) => Ty::U4,
            (b'U', _) => Ty::U8,
            (_, 1) => Ty::I1,
            (_, 2) => Ty::I2,
            (_, 4) => Ty::I4,
            _ => Ty::I8,
        }
    }
}

/// Where element 0 of a field of point `i` lies: `base + i * stride`.
#[derive(Clone, Copy)]
struct Col {
    base: usize,
    stride: usize,
    ty: Ty,
}

#[inline]
fn arr<const N: usize>(b: &[u8], p: usize) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&b[p..p + N]);
    a
}

impl Col {
    /// Call `f(i, value)` for every point `i < n` (the type dispatch hoisted out of the loop).
    #[inline]
    fn for_each(&self, b: &[u8], n: usize, mut f: impl FnMut(usize, f64)) {
        let (base, stride) = (self.base, self.stride);
        macro_rules! go {
            ($t:ty, $n:literal) => {
                for i in 0..n {
                    f(
                        i,
                        <$t>::from_le_bytes(arr::<$n>(b, base + i * stride)) as f64,
                    )
                }
            };
        }
        match self.ty {
            Ty::F4 => go!(f32, 4),
            Ty::F8 => go!(f64, 8),
            Ty::U1 => go!(u8, 1),
            Ty::U2 => go!(u16, 2),
            Ty::U4 => go!(u32, 4),
            Ty::U8 => go!(u64, 8),
            Ty::I1 => go!(i8, 1),
            Ty::I2 => go!(i16, 2),
            Ty::I4 => go!(i32, 4),
            Ty::I8 => go!(i64, 8),
        }
    }
    #[inline]
    fn bits32(&self, b: &[u8], i: usize) -> u32 {
        u32::from_le_bytes(arr(b, self.base + i * self.stride))
    }
}

/// Indices of the kept fields.
struct Kept {
    xyz: [usize; 3],
    normal: Option<[usize; 3]>,
    color: Option<usize>,
}

fn kept(h: &PcdHeader) -> Result<Kept> {
    let find = |n: &str| h.fields.iter().position(|f| f.name == n);
    let mut xyz = [0; 3];
    for (k, n) in ["x", "y", "z"].iter().enumerate() {
        xyz[k] = find(n).ok_or_else(|| {
            Error::format(format!("PCD: no '{n}' field (FIELDS must hold x y z)"))
        })?;
    }
    let tri = |a, b, c| Some([find(a)?, find(b)?, find(c)?]);
    let normal = tri("normal_x", "normal_y", "normal_z").or_else(|| tri("nx", "ny", "nz"));
    let color = find("rgb").or_else(|| find("rgba"));
    if let Some(c) = color {
        let f = &h.fields[c];
        if f.size != 4 {
            return Err(Error::new(
                ErrorKind::Unsupported,
                format!(
                    "PCD: colour field '{}' has SIZE {} (packed colours are 4 bytes)",
                    f.name, f.size
                ),
            ));
        }
    }
    Ok(Kept { xyz, normal, color })
}

#[inline]
fn unpack(v: u32) -> [u8; 3] {
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

fn viewpoint(v: &[f64; 7]) -> Result<Option<Pose>> {
    if *v == IDENTITY_VIEW {
        return Ok(None);
    }
    Pose::try_from_parts([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
        .map(Some)
        .map_err(|e| e.context("PCD header (VIEWPOINT)"))
}

/// Read a PCD file.
pub fn read(bytes: &[u8]) -> Result<PointCloud> {
    let h = read_header(bytes)?;
    let k = kept(&h)?;
    let view = viewpoint(&h.viewpoint)?;
    let data = &bytes[h.data_offset..];
    let n = h.points;
    let mut cloud = match h.encoding {
        PcdEncoding::Ascii => read_ascii(&h, &k, data)?,
        PcdEncoding::Binary => {
            let (offs, rec) = offsets(&h)?;
            let need = n
                .checked_mul(rec)
                .filter(|&b| b <= data.len())
                .ok_or_else(|| {
                    Error::format(format!(
                        "PCD binary data: {n} points of {rec} bytes need {} bytes but {} follow \
                     the header (byte {}); truncated at point {}",
                        (n as u128) * (rec as u128),
                        data.len(),
                        h.data_offset,
                        data.len() / rec
                    ))
                })?;
            let cols: Vec<Col> = h
                .fields
                .iter()
                .zip(&offs)
                .map(|(f, &o)| Col {
                    base: o,
                    stride: rec,
                    ty: Ty::of(f),
                })
                .collect();
            decode(&data[..need], n, &cols, &k)
        }
        PcdEncoding::BinaryCompressed => {
            let (offs, rec) = offsets(&h)?;
            if data.len() < 8 {
                return Err(Error::format(format!(
                    "PCD binary_compressed: {} bytes after the header (byte {}), need 8 for the \
                     sizes",
                    data.len(),
                    h.data_offset
                )));
            }
            let csize = u32::from_le_bytes(arr(data, 0)) as usize;
            let usize_ = u32::from_le_bytes(arr(data, 4)) as usize;
            if n.checked_mul(rec) != Some(usize_) {
                return Err(Error::format(format!(
                    "PCD binary_compressed: uncompressed size {usize_} (byte {}) is not {n} \
                     points x {rec} bytes",
                    h.data_offset + 4
                )));
            }
            let z = data.get(8..8 + csize).ok_or_else(|| {
                Error::format(format!(
                    "PCD binary_compressed: {csize} compressed bytes claimed but {} follow \
                     (byte {})",
                    data.len() - 8,
                    h.data_offset + 8
                ))
            })?;
            let raw = lzf::decompress(z, usize_).map_err(|e| {
                e.context(format!(
                    "PCD binary_compressed data at byte {}",
                    h.data_offset + 8
                ))
            })?;
            let cols: Vec<Col> = h
                .fields
                .iter()
                .zip(&offs)
                .map(|(f, &o)| Col {
                    base: o * n,
                    stride: f.size * f.count,
                    ty: Ty::of(f),
                })
                .collect();
            decode(&raw, n, &cols, &k)
        }
    };
    cloud.width = h.width;
    cloud.height = h.height;
    cloud.viewpoint = view;
    Ok(cloud)
}

/// Byte offset of each field in a record, and the record size (checked).
fn offsets(h: &PcdHeader) -> Result<(Vec<usize>, usize)> {
    let mut offs = Vec::with_capacity(h.fields.len());
    let mut o = 0usize;
    for f in &h.fields {
        offs.push(o);
        o = f
            .size
            .checked_mul(f.count)
            .and_then(|s| o.checked_add(s))
            .ok_or_else(|| Error::format("PCD header: record size overflows"))?;
    }
    Ok((offs, o))
}

fn decode(b: &[u8], n: usize, cols: &[Col], k: &Kept) -> PointCloud {
    let vec3 = |idx: [usize; 3]| {
        let mut v = alloc::vec![DVec3::ZERO; n];
        for (axis, &ci) in idx.iter().enumerate() {
            cols[ci].for_each(b, n, |i, x| v[i][axis] = x);
        }
        v
    };
    let points = vec3(k.xyz);
    let normals = k.normal.map(vec3);
    let colors = k.color.map(|ci| {
        let c = cols[ci];
        (0..n).map(|i| unpack(c.bits32(b, i))).collect()
    });
    PointCloud {
        points,
        normals,
        colors,
        width: n,
        height: 1,
        viewpoint: None,
    }
}

fn read_ascii(h: &PcdHeader, k: &Kept, data: &[u8]) -> Result<PointCloud> {
    // Column of element 0 of each field.
    let mut first = Vec::with_capacity(h.fields.len());
    let mut ncols = 0usize;
    for f in &h.fields {
        first.push(ncols);
        ncols = ncols
            .checked_add(f.count)
            .ok_or_else(|| Error::format("PCD header: column count overflows"))?;
    }
    // slot per column: 0..3 xyz, 3..6 normal, 6 colour, u8::MAX skipped.
    let mut slot = alloc::vec![u8::MAX; ncols];
    for (s, &fi) in k.xyz.iter().enumerate() {
        slot[first[fi]] = s as u8;
    }
    if let Some(nf) = k.normal {
        for (s, &fi) in nf.iter().enumerate() {
            slot[first[fi]] = 3 + s as u8;
        }
    }
    let color_kind = k.color.map(|ci| {
        slot[first[ci]] = 6;
        h.fields[ci].kind
    });
    // Field of each slot: its name for messages, whether it is F4 (parsed as f32 so that
    // what PCL wrote as the shortest f32 text reads back bit-exact).
    let mut slot_field = [0usize; 7];
    slot_field[..3].copy_from_slice(&k.xyz);
    if let Some(nf) = k.normal {
        slot_field[3..6].copy_from_slice(&nf);
    }
    if let Some(ci) = k.color {
        slot_field[6] = ci;
    }
    let names: [&str; 7] = slot_field.map(|fi| h.fields[fi].name.as_str());
    let single: [bool; 7] = slot_field.map(|fi| Ty::of(&h.fields[fi]) == Ty::F4);
    let n = h.points;
    let cap = n.min(data.len() / (2 * ncols).max(1) + 1);
    let mut points = Vec::with_capacity(cap);
    let mut normals = k.normal.map(|_| Vec::with_capacity(cap));
    let mut colors = k.color.map(|_| Vec::with_capacity(cap));
    let mut lines = Lines::new(data);
    let mut last_line = h.data_line;
    while points.len() < n {
        let Some((ln, line)) = lines.next() else {
            return Err(Error::format(format!(
                "PCD ascii data: {} points found, header says {n} (file ends at line {last_line})",
                points.len()
            )));
        };
        let ln = ln + h.data_line;
        last_line = ln;
        let line = text::trim(line);
        if line.is_empty() || line[0] == b'#' {
            continue;
        }
        let mut v = [0.0f64; 6];
        let mut rgb = 0u32;
        let mut got = 0usize;
        for (c, tok) in text::tokens(line).enumerate() {
            got = c + 1;
            let Some(&s) = slot.get(c) else { continue };
            if s == u8::MAX {
                continue;
            }
            let bad = || {
                Error::format(format!(
                    "PCD ascii data line {ln}, field '{}': '{}' is not a number",
                    names[s as usize],
                    show(tok)
                ))
            };
            if s < 6 {
                v[s as usize] = if single[s as usize] {
                    text::parse_f32(tok).ok_or_else(bad)? as f64
                } else {
                    text::parse_f64(tok).ok_or_else(bad)?
                };
            } else {
                rgb = match color_kind {
                    Some(b'F') if !tok.iter().all(u8::is_ascii_digit) => {
                        text::parse_f32(tok).ok_or_else(bad)?.to_bits()
                    }
                    _ => text::parse_i64(tok).ok_or_else(bad)? as u32,
                };
            }
        }
        if got != ncols {
            return Err(Error::format(format!(
                "PCD ascii data line {ln}: {got} values, expected {ncols}"
            )));
        }
        points.push(DVec3::new(v[0], v[1], v[2]));
        if let Some(nr) = &mut normals {
            nr.push(DVec3::new(v[3], v[4], v[5]));
        }
        if let Some(cl) = &mut colors {
            cl.push(unpack(rgb));
        }
    }
    Ok(PointCloud {
        points,
        normals,
        colors,
        width: n,
        height: 1,
        viewpoint: None,
    })
}

/// Write a cloud as PCD v0.7 with `F4` fields.
///
/// Errors: normals or colours whose length differs from the points ([`ErrorKind::Mismatch`]);
/// `binary_compressed` data over 4 GiB ([`ErrorKind::Unsupported`]).
pub fn write(cloud: &PointCloud, encoding: PcdEncoding) -> Result<Vec<u8>> {
    let n = cloud.points.len();
    check_attrs(cloud)?;
    let (w, h) = if cloud.is_organized() {
        (cloud.width, cloud.height)
    } else {
        (n, 1)
    };
    let nr = cloud.normals.as_deref();
    let cl = cloud.colors.as_deref();
    let nf = 3 + if nr.is_some() { 3 } else { 0 } + usize::from(cl.is_some());
    let mut s = String::new();
    s.push_str("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z");
    if nr.is_some() {
        s.push_str(" normal_x normal_y normal_z");
    }
    if cl.is_some() {
        s.push_str(" rgb");
    }
    let rep = |s: &mut String, v: &str| {
        for _ in 0..nf {
            s.push(' ');
            s.push_str(v);
        }
        s.push('\n');
    };
    s.push_str("\nSIZE");
    rep(&mut s, "4");
    s.push_str("TYPE");
    rep(&mut s, "F");
    s.push_str("COUNT");
    rep(&mut s, "1");
    let vp = cloud.viewpoint.unwrap_or_default();
    let q = vp.quaternion_wxyz();
    let _ = write!(
        s,
        "WIDTH {w}\nHEIGHT {h}\nVIEWPOINT {} {} {} {} {} {} {}\nPOINTS {n}\nDATA {}\n",
        vp.t.x,
        vp.t.y,
        vp.t.z,
        q[0],
        q[1],
        q[2],
        q[3],
        match encoding {
            PcdEncoding::Ascii => "ascii",
            PcdEncoding::Binary => "binary",
            PcdEncoding::BinaryCompressed => "binary_compressed",
        }
    );
    let rgb = |c: [u8; 3]| (c[0] as u32) << 16 | (c[1] as u32) << 8 | c[2] as u32;
    match encoding {
        PcdEncoding::Ascii => {
            s.reserve(n * nf * 10);
            for i in 0..n {
                let p = cloud.points[i];
                push_f32(&mut s, p.x as f32);
                for v in [p.y, p.z] {
                    s.push(' ');
                    push_f32(&mut s, v as f32);
                }
                if let Some(nr) = nr {
                    for v in nr[i].to_array() {
                        s.push(' ');
                        push_f32(&mut s, v as f32);
                    }
                }
                if let Some(cl) = cl {
                    let _ = write!(s, " {}", rgb(cl[i]));
                }
                s.push('\n');
            }
            Ok(s.into_bytes())
        }
        PcdEncoding::Binary => {
            let mut out = s.into_bytes();
            out.reserve(n * nf * 4);
            for i in 0..n {
                for v in cloud.points[i].to_array() {
                    out.extend_from_slice(&(v as f32).to_le_bytes());
                }
                if let Some(nr) = nr {
                    for v in nr[i].to_array() {
                        out.extend_from_slice(&(v as f32).to_le_bytes());
                    }
                }
                if let Some(cl) = cl {
                    out.extend_from_slice(&rgb(cl[i]).to_le_bytes());
                }
            }
            Ok(out)
        }
        PcdEncoding::BinaryCompressed => {
            let raw_len = n * nf * 4;
            let raw_u32 = u32::try_from(raw_len).map_err(|_| {
                Error::new(
                    ErrorKind::Unsupported,
                    format!("PCD binary_compressed: {raw_len} bytes of data exceed 4 GiB"),
                )
            })?;
            let mut raw = Vec::with_capacity(raw_len);
            for k in 0..3 {
                raw.extend(
                    cloud
                        .points
                        .iter()
                        .flat_map(|p| (p[k] as f32).to_le_bytes()),
                );
            }
            if let Some(nr) = nr {
                for k in 0..3 {
                    raw.extend(nr.iter().flat_map(|p| (p[k] as f32).to_le_bytes()));
                }
            }
            if let Some(cl) = cl {
                raw.extend(cl.iter().flat_map(|&c| rgb(c).to_le_bytes()));
            }
            let z = lzf::compress(&raw);
            let mut out = s.into_bytes();
            out.extend_from_slice(&(z.len() as u32).to_le_bytes());
            out.extend_from_slice(&raw_u32.to_le_bytes());
            out.extend_from_slice(&z);
            Ok(out)
        }
    }
}

/// Normals and colours, when present, must match the points.
pub(crate) fn check_attrs(cloud: &PointCloud) -> Result<()> {
    let n = cloud.points.len();
    if let Some(nr) = &cloud.normals {
        if nr.len() != n {
            return Err(Error::new(
                ErrorKind::Mismatch,
                format!("cloud has {n} points but {} normals", nr.len()),
            ));
        }
    }
    if let Some(c) = &cloud.colors {
        if c.len() != n {
            return Err(Error::new(
                ErrorKind::Mismatch,
                format!("cloud has {n} points but {} colours", c.len()),
            ));
        }
    }
    Ok(())
}

/// `f32` text PCL reads back exactly (shortest round-trip form; `nan`, `inf`, `-inf`).
fn push_f32(s: &mut String, v: f32) {
    if v.is_nan() {
        s.push_str("nan");
    } else {
        let _ = write!(s, "{v}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::DQuat;
    use crate::rng::Rng;

    fn sample_cloud(n: usize, normals: bool, colors: bool, seed: u64) -> PointCloud {
        let mut rng = Rng::new(seed);
        let pts: Vec<DVec3> = (0..n)
            .map(|i| {
                if i % 7 == 3 {
                    DVec3::NAN
                } else {
                    rng.normal_vec3(0.3)
                }
            })
            .collect();
        let mut c = PointCloud::from_points(pts);
        if normals {
            c.normals = Some((0..n).map(|_| rng.unit_vec3()).collect());
        }
        if colors {
            c.colors = Some(
                (0..n)
                    .map(|_| {
                        [
                            rng.below(256) as u8,
                            rng.below(256) as u8,
                            rng.below(256) as u8,
                        ]
                    })
                    .collect(),
            );
        }
        c
    }

    fn f32ify(c: &PointCloud) -> PointCloud {
        let r = |v: DVec3| DVec3::new(v.x as f32 as f64, v.y as f32 as f64, v.z as f32 as f64);
        let mut c = c.clone();
        c.points.iter_mut().for_each(|p| *p = r(*p));
        if let Some(n) = &mut c.normals {
            n.iter_mut().for_each(|p| *p = r(*p));
        }
        c
    }

    fn same(a: &PointCloud, b: &PointCloud) -> bool {
        let eq = |x: &[DVec3], y: &[DVec3]| {
            x.len() == y.len()
                && x.iter()
                    .zip(y)
                    .all(|(p, q)| (p.is_nan() && q.is_nan()) || p == q)
        };
        eq(&a.points, &b.points)
            && match (&a.normals, &b.normals) {
                (Some(x), Some(y)) => eq(x, y),
                (None, None) => true,
                _ => false,
            }
            && a.colors == b.colors
            && a.width == b.width
            && a.height == b.height
    }

    #[test]
    fn round_trips() {
        for enc in [
            PcdEncoding::Ascii,
            PcdEncoding::Binary,
            PcdEncoding::BinaryCompressed,
        ] {
            for (nr, cl) in [(false, false), (true, false), (false, true), (true, true)] {
                let mut c = sample_cloud(60, nr, cl, 1);
                let back = read(&write(&c, enc).unwrap()).unwrap();
                assert!(same(&f32ify(&c), &back), "{enc:?} {nr} {cl}");
                assert_eq!(back.viewpoint, None);
                // Organised, with a viewpoint.
                c.width = 10;
                c.height = 6;
                let vp = Pose::new(DQuat::from_rotation_y(0.5), DVec3::new(1.0, 2.0, 3.0));
                c.viewpoint = Some(vp);
                let back = read(&write(&c, enc).unwrap()).unwrap();
                assert!(same(&f32ify(&c), &back), "{enc:?} organised");
                assert_eq!((back.width, back.height), (10, 6));
                let bv = back.viewpoint.unwrap();
                assert!((bv.t - vp.t).length() < 1e-12 && bv.angle_to(&vp) < 1e-9);
            }
            // Empty cloud.
            let e = PointCloud::from_points(Vec::new());
            let back = read(&write(&e, enc).unwrap()).unwrap();
            assert!(back.is_empty());
        }
        let mut bad = sample_cloud(5, true, false, 2);
        bad.normals.as_mut().unwrap().pop();
        assert_eq!(
            write(&bad, PcdEncoding::Binary).unwrap_err().kind(),
            ErrorKind::Mismatch
        );
    }

    #[test]
    fn pcl_ascii_rgb() {
        // As PCL writes PointXYZRGB (new style: rgb as integer; old style: float text).
        let f =
            b"# .PCD v0.7 - Point Cloud Data file format\r\nVERSION 0.7\r\nFIELDS x y z rgb\r\n\
SIZE 4 4 4 4\r\nTYPE F F F F\r\nCOUNT 1 1 1 1\r\nWIDTH 3\r\nHEIGHT 1\r\n\
VIEWPOINT 0 0 0 1 0 0 0\r\nPOINTS 3\r\nDATA ascii\r\n\
0.93773 0.33763 0 4.2108e+06\r\n\
-1.5 2 nan 16711680\r\n\
1e-3 -0 3.25 4294967295\r\n";
        let c = read(f).unwrap();
        assert_eq!(c.len(), 3);
        assert_eq!(
            c.points[0],
            DVec3::new(0.93773f32 as f64, 0.33763f32 as f64, 0.0)
        );
        assert!(c.points[1].z.is_nan());
        assert_eq!(c.points[2].x, 1e-3f32 as f64);
        let col = c.colors.unwrap();
        let b = 4.2108e6f32.to_bits();
        assert_eq!(col[0], [(b >> 16) as u8, (b >> 8) as u8, b as u8]);
        assert_eq!(col[1], [255, 0, 0]);
        assert_eq!(col[2], [255, 255, 255]);
        assert_eq!(c.viewpoint, None);
        assert!(c.normals.is_none());
    }

    #[test]
    fn v05_and_mixed_types() {
        // v0.5 style: COLUMNS, no SIZE/TYPE/COUNT/WIDTH.
        let f = b"VERSION .5\nCOLUMNS x y z\nPOINTS 2\nDATA ascii\n1 2 3\n\n4 5 6\n";
        let c = read(f).unwrap();
        assert_eq!(c.points, [DVec3::new(1., 2., 3.), DVec3::new(4., 5., 6.)]);
        assert_eq!((c.width, c.height), (2, 1));
        // Before 0.7, a WIDTH that disagrees with POINTS is tolerated.
        let f = b"VERSION .6\nFIELDS x y z\nWIDTH 5\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n";
        assert_eq!(read(f).unwrap().width, 1);
        let f = b"VERSION 0.7\nFIELDS x y z\nWIDTH 5\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n";
        assert_eq!(read(f).unwrap_err().kind(), ErrorKind::Format);

        // Binary, every type, COUNT > 1, skipped fields before/between/after, viewpoint.
        let mut f =
            b"VERSION 0.7\nFIELDS label x _ y z normal_x normal_y normal_z rgba curvature\n\
SIZE 2 8 1 4 1 4 4 4 4 4\nTYPE U F I F I F F F U F\nCOUNT 1 1 3 1 1 1 1 1 1 2\n\
WIDTH 1\nHEIGHT 2\nVIEWPOINT 0.5 0 0 0 1 0 0\nPOINTS 2\nDATA binary\n"
                .to_vec();
        for i in 0..2i32 {
            f.extend_from_slice(&7u16.to_le_bytes());
            f.extend_from_slice(&(1.25f64 + i as f64).to_le_bytes());
            f.extend_from_slice(&[1, 2, 3]);
            f.extend_from_slice(&(-2.5f32).to_le_bytes());
            f.push((-3i8 - i as i8) as u8);
            for v in [0.0f32, 0.0, 1.0] {
                f.extend_from_slice(&v.to_le_bytes());
            }
            f.extend_from_slice(&0xFF10_2030u32.to_le_bytes());
            f.extend_from_slice(&[0; 8]);
        }
        let c = read(&f).unwrap();
        assert_eq!(
            c.points,
            [DVec3::new(1.25, -2.5, -3.0), DVec3::new(2.25, -2.5, -4.0)]
        );
        assert_eq!(c.normals.unwrap(), [DVec3::Z, DVec3::Z]);
        assert_eq!(c.colors.unwrap(), [[0x10, 0x20, 0x30]; 2]);
        assert_eq!((c.width, c.height), (1, 2));
        let vp = c.viewpoint.unwrap();
        assert_eq!(vp.t, DVec3::new(0.5, 0.0, 0.0));
        assert!((vp.transform_vector(DVec3::Y) + DVec3::Y).length() < 1e-12);
        // Truncating the binary data by one byte is an error naming the point.
        let e = read(&f[..f.len() - 1]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        assert!(e.message().contains("truncated at point 1"), "{e}");
    }

    #[test]
    fn hostile() {
        let k = |b: &[u8]| read(b).unwrap_err().kind();
        assert_eq!(k(b""), ErrorKind::Format);
        assert_eq!(k(b"FIELDS x y z\nPOINTS 1\n"), ErrorKind::Format); // no DATA
        assert_eq!(
            k(b"FIELDS x y\nPOINTS 1\nDATA ascii\n1 2\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nPOINTS nan\nDATA ascii\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nSIZE 4 4\nPOINTS 1\nDATA ascii\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nSIZE 4 4 3\nPOINTS 1\nDATA ascii\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nTYPE F F Q\nPOINTS 1\nDATA ascii\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nSIZE 4 4 2\nPOINTS 1\nDATA ascii\n"),
            ErrorKind::Unsupported
        );
        assert_eq!(
            k(b"FIELDS x y z\nPOINTS 1\nDATA zip\n"),
            ErrorKind::Unsupported
        );
        assert_eq!(
            k(b"FIELDS x y z\nPOINTS 2\nDATA ascii\n1 2 3\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nPOINTS 1\nDATA ascii\n1 2\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nPOINTS 1\nDATA ascii\n1 2 zz\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nVIEWPOINT 0 0 0 nan 0 0 0\nPOINTS 1\nDATA ascii\n1 2 3\n"),
            ErrorKind::NonFinite
        );
        assert_eq!(
            k(b"FIELDS x y z\nVIEWPOINT 0 0 0 2 0 0 0\nPOINTS 1\nDATA ascii\n1 2 3\n"),
            ErrorKind::NotARotation
        );
        // Huge claims do not allocate before checking the bytes.
        let big = b"FIELDS x y z\nCOUNT 16777216 16777216 16777216\nWIDTH 18446744073709551615\nDATA binary\n";
        assert_eq!(k(big), ErrorKind::Format);
        assert_eq!(
            k(b"FIELDS x y z\nPOINTS 4000000000\nDATA ascii\n1 2 3\n"),
            ErrorKind::Format
        );
        assert_eq!(
            k(b"FIELDS x y z\nPOINTS 4000000000\nDATA binary\n123456789012"),
            ErrorKind::Format
        );
        // binary_compressed: wrong uncompressed size, truncated, bad back-reference.
        let head = b"FIELDS x y z\nPOINTS 1\nDATA binary_compressed\n".to_vec();
        let with = |cs: u32, us: u32, z: &[u8]| {
            let mut f = head.clone();
            f.extend_from_slice(&cs.to_le_bytes());
            f.extend_from_slice(&us.to_le_bytes());
            f.extend_from_slice(z);
            f
        };
        assert_eq!(k(&with(2, 13, &[0, 0])), ErrorKind::Format);
        assert_eq!(k(&with(200, 12, &[0, 0])), ErrorKind::Format);
        assert_eq!(k(&with(4, 12, &[0, 9, 1 << 5, 200])), ErrorKind::Format);
        assert_eq!(k(&head[..head.len() - 1]), ErrorKind::Format);
        let e = read(&with(4, 12, &[0, 9, 1 << 5, 200])).unwrap_err();
        assert!(e.message().contains("back reference"), "{e}");
    }

    #[test]
    fn fuzz_no_panic() {
        let mut c = sample_cloud(40, true, true, 4);
        c.width = 8;
        c.height = 5;
        let mut rng = Rng::new(11);
        for enc in [
            PcdEncoding::Ascii,
            PcdEncoding::Binary,
            PcdEncoding::BinaryCompressed,
        ] {
            let f = write(&c, enc).unwrap();
            for cut in 0..f.len().min(400) {
                let _ = read(&f[..cut]);
            }
            for _ in 0..1500 {
                let mut g = f.clone();
                for _ in 0..1 + rng.below(4) {
                    let i = rng.below(g.len());
                    g[i] = match rng.below(4) {
                        0 => rng.below(256) as u8,
                        1 => b' ',
                        2 => b'9',
                        _ => b'\n',
                    };
                }
                if let Ok(c) = read(&g) {
                    assert_eq!(c.len(), c.width * c.height);
                }
            }
        }
    }
}
