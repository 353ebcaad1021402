//! Readers and writers for clouds and meshes: PCD, PLY, OBJ, STL.
//!
//! Everything works on byte slices with `core` and `alloc` only; the `*_file` helpers (feature
//! `std`) add the file system. Readers never panic: malformed, truncated or hostile input gives
//! an [`Error`] whose message names the file, the format, the line or byte offset and the
//! field, and counts claimed by a header are checked against the bytes present before anything
//! is allocated for them.
//!
//! | format | reads | writes |
//! |---|---|---|
//! | [PCD](pcd) | ascii, binary, binary_compressed; v0.5-0.7 | ascii, binary, binary_compressed |
//! | [PLY](ply) | ascii, binary little/big endian; cloud or mesh | cloud and mesh, all three |
//! | [OBJ](obj) | `v`, `vn`, `f` (any corner form, negative indices) | mesh |
//! | [STL](stl) | ascii, binary | mesh (binary) |
//!
//! ```
//! use protograsp::io::{self, Geometry};
//! let obj = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
//! let mesh = io::read_mesh(obj, "square.obj").unwrap();
//! assert_eq!(mesh.faces.len(), 2);
//! let bytes = io::write_ply_mesh(&mesh, io::PlyEncoding::BinaryLittleEndian).unwrap();
//! assert!(matches!(io::read_geometry(&bytes, "square.ply").unwrap(), Geometry::Mesh(_)));
//! ```

pub(crate) mod lzf;
pub mod obj;
pub mod pcd;
pub mod ply;
pub mod stl;
pub(crate) mod text;

pub use pcd::PcdEncoding;
pub use ply::PlyEncoding;

use crate::cloud::PointCloud;
use crate::error::{Error, ErrorKind, Result};
use crate::mesh::TriMesh;
use alloc::format;
use alloc::vec::Vec;

/// A file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// PCL point cloud data.
    Pcd,
    /// Stanford polygon file.
    Ply,
    /// Wavefront OBJ.
    Obj,
    /// Stereolithography.
    Stl,
}

impl Format {
    /// The format named by a path's extension (case-insensitive), if any.
    pub fn from_path(path: &str) -> Option<Format> {
        let name = path.rsplit(['/', '\\']).next().unwrap_or(path);
        let (_, ext) = name.rsplit_once('.')?;
        [
            ("pcd", Format::Pcd),
            ("ply", Format::Ply),
            ("obj", Format::Obj),
            ("stl", Format::Stl),
        ]
        .into_iter()
        .find(|(e, _)| ext.eq_ignore_ascii_case(e))
        .map(|(_, f)| f)
    }

    /// The format of some bytes, judged from their beginning (and, for binary STL, the size).
    pub fn sniff(bytes: &[u8]) -> Option<Format> {
        let head = &bytes[..bytes.len().min(4096)];
        if head.starts_with(b"ply\n") || head.starts_with(b"ply\r\n") {
            return Some(Format::Ply);
        }
        if stl::is_binary(bytes) || stl::starts_with_solid(bytes) {
            return Some(Format::Stl);
        }
        let mut obj = false;
        for (_, line) in text::Lines::new(head).take(64) {
            let line = text::trim(line);
            if line.is_empty() {
                continue;
            }
            if line.starts_with(b"# .PCD") {
                return Some(Format::Pcd);
            }
            if line[0] == b'#' {
                continue;
            }
            let key = text::tokens(line).next().unwrap_or_default();
            match key {
                b"VERSION" | b"FIELDS" | b"COLUMNS" => return Some(Format::Pcd),
                b"v" | b"vn" | b"vt" | b"f" | b"o" | b"g" | b"s" | b"mtllib" | b"usemtl" => {
                    obj = true;
                    if key == b"v" || key == b"f" {
                        return Some(Format::Obj);
                    }
                }
                _ => return obj.then_some(Format::Obj),
            }
        }
        obj.then_some(Format::Obj)
    }

    /// The usual extension (`"pcd"`, ...).
    pub fn extension(self) -> &'static str {
        match self {
            Format::Pcd => "pcd",
            Format::Ply => "ply",
            Format::Obj => "obj",
            Format::Stl => "stl",
        }
    }
}

/// A file's normal made unit: kept bit-exact when already unit within 1e-9 (so written files
/// read back unchanged), normalised otherwise, zero when zero or not finite.
pub(crate) fn unit_normal(n: glam::DVec3) -> glam::DVec3 {
    let l = n.length_squared();
    if (l - 1.0).abs() <= 2e-9 {
        n
    } else {
        n.normalize_or_zero()
    }
}

/// What a file holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A point cloud (PCD, or PLY/OBJ without faces).
    Cloud(PointCloud),
    /// A triangle mesh.
    Mesh(TriMesh),
}

impl Geometry {
    /// The cloud, or a mesh's vertices (and vertex normals) as an unorganised cloud.
    pub fn into_cloud(self) -> PointCloud {
        match self {
            Geometry::Cloud(c) => c,
            Geometry::Mesh(m) => {
                let mut c = PointCloud::from_points(m.vertices);
                c.normals = m.normals;
                c
            }
        }
    }
}

/// The format of `bytes` named `name`: by extension, else by content.
fn format_of(bytes: &[u8], name: &str) -> Result<Format> {
    if bytes.is_empty() {
        return Err(Error::new(
            ErrorKind::Empty,
            format!("{name}: the file is empty"),
        ));
    }
    Format::from_path(name)
        .or_else(|| Format::sniff(bytes))
        .ok_or_else(|| {
            Error::new(
                ErrorKind::Unsupported,
                format!("{name}: not a PCD, PLY, OBJ or STL file (by extension or content)"),
            )
        })
}

/// Read a cloud or mesh. `name` (a file name or path) picks the format by its extension,
/// falling back to [`Format::sniff`], and prefixes error messages.
///
/// Errors: [`ErrorKind::Empty`] for an empty buffer, [`ErrorKind::Unsupported`] for an
/// unknown format, and the format readers' errors ([`ErrorKind::Format`] mostly,
/// [`ErrorKind::NonFinite`] for a mesh with a NaN vertex).
pub fn read_geometry(bytes: &[u8], name: &str) -> Result<Geometry> {
    let f = format_of(bytes, name)?;
    match f {
        Format::Pcd => pcd::read(bytes).map(Geometry::Cloud),
        Format::Ply => ply::read(bytes),
        Format::Obj => obj::read(bytes),
        Format::Stl => stl::read(bytes).map(Geometry::Mesh),
    }
    .map_err(|e| e.context(name))
}

/// Read a point cloud. A mesh file gives its vertices (with vertex normals) as an
/// unorganised cloud, not a surface sample: use [`read_mesh`] and
/// [`TriMesh::sample_surface`] for that.
pub fn read_cloud(bytes: &[u8], name: &str) -> Result<PointCloud> {
    read_geometry(bytes, name).map(Geometry::into_cloud)
}

/// Read a triangle mesh.
///
/// Errors, besides [`read_geometry`]'s: a PCD file is [`ErrorKind::Mismatch`] (it holds a
/// cloud); a PLY or OBJ file without faces is [`ErrorKind::Empty`].
pub fn read_mesh(bytes: &[u8], name: &str) -> Result<TriMesh> {
    match read_geometry(bytes, name)? {
        Geometry::Mesh(m) => Ok(m),
        Geometry::Cloud(c) => {
            if format_of(bytes, name)? == Format::Pcd {
                Err(Error::new(
                    ErrorKind::Mismatch,
                    format!("{name}: a PCD file holds a point cloud, not a mesh"),
                ))
            } else {
                Err(Error::new(
                    ErrorKind::Empty,
                    format!("{name}: no faces ({} vertices only)", c.len()),
                ))
            }
        }
    }
}

/// Write a cloud as PCD ([`pcd::write`]).
pub fn write_pcd(cloud: &PointCloud, encoding: PcdEncoding) -> Result<Vec<u8>> {
    pcd::write(cloud, encoding)
}

/// Write a cloud as PLY vertices ([`ply::write_cloud`]).
pub fn write_ply_cloud(cloud: &PointCloud, encoding: PlyEncoding) -> Result<Vec<u8>> {
    ply::write_cloud(cloud, encoding)
}

/// Write a mesh as PLY ([`ply::write_mesh`]).
pub fn write_ply_mesh(mesh: &TriMesh, encoding: PlyEncoding) -> Result<Vec<u8>> {
    ply::write_mesh(mesh, encoding)
}

/// Write a mesh as OBJ ([`obj::write`]).
pub fn write_obj(mesh: &TriMesh) -> Result<Vec<u8>> {
    obj::write(mesh)
}

/// Write a mesh as binary STL ([`stl::write_binary`]).
pub fn write_stl(mesh: &TriMesh) -> Result<Vec<u8>> {
    stl::write_binary(mesh)
}

#[cfg(feature = "std")]
fn read_file(path: &std::path::Path) -> Result<(Vec<u8>, alloc::string::String)> {
    let name = path.display().to_string();
    std::fs::read(path)
        .map(|b| (b, name.clone()))
        .map_err(|e| Error::new(ErrorKind::Io, format!("{name}: cannot read: {e}")))
}

/// Read a cloud or mesh from a file ([`read_geometry`]; I/O failures are
/// [`ErrorKind::Io`] naming the path).
#[cfg(feature = "std")]
pub fn read_geometry_file(path: &std::path::Path) -> Result<Geometry> {
    let (b, name) = read_file(path)?;
    read_geometry(&b, &name)
}

/// Read a point cloud from a file ([`read_cloud`]).
#[cfg(feature = "std")]
pub fn read_cloud_file(path: &std::path::Path) -> Result<PointCloud> {
    let (b, name) = read_file(path)?;
    read_cloud(&b, &name)
}

/// Read a mesh from a file ([`read_mesh`]).
#[cfg(feature = "std")]
pub fn read_mesh_file(path: &std::path::Path) -> Result<TriMesh> {
    let (b, name) = read_file(path)?;
    read_mesh(&b, &name)
}

/// Write bytes to a file, I/O failures as [`ErrorKind::Io`] naming the path.
#[cfg(feature = "std")]
pub fn write_file(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("{}: cannot write: {e}", path.display()),
        )
    })
}

/// Write a cloud to a file in the format of its extension: `.pcd` (binary_compressed) or
/// `.ply` (binary little endian). Other extensions are [`ErrorKind::Unsupported`].
#[cfg(feature = "std")]
pub fn write_cloud_file(path: &std::path::Path, cloud: &PointCloud) -> Result<()> {
    let name = path.display().to_string();
    let bytes = match Format::from_path(&name) {
        Some(Format::Pcd) => write_pcd(cloud, PcdEncoding::BinaryCompressed),
        Some(Format::Ply) => write_ply_cloud(cloud, PlyEncoding::BinaryLittleEndian),
        _ => Err(Error::new(
            ErrorKind::Unsupported,
            "clouds are written as .pcd or .ply",
        )),
    }
    .map_err(|e| e.context(&name))?;
    write_file(path, &bytes)
}

/// Write a mesh to a file in the format of its extension: `.ply` (binary little endian),
/// `.obj` or `.stl` (binary). Other extensions are [`ErrorKind::Unsupported`].
#[cfg(feature = "std")]
pub fn write_mesh_file(path: &std::path::Path, mesh: &TriMesh) -> Result<()> {
    let name = path.display().to_string();
    let bytes = match Format::from_path(&name) {
        Some(Format::Ply) => write_ply_mesh(mesh, PlyEncoding::BinaryLittleEndian),
        Some(Format::Obj) => write_obj(mesh),
        Some(Format::Stl) => write_stl(mesh),
        _ => Err(Error::new(
            ErrorKind::Unsupported,
            "meshes are written as .ply, .obj or .stl",
        )),
    }
    .map_err(|e| e.context(&name))?;
    write_file(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use glam::DVec3;

    #[test]
    fn format_detection() {
        assert_eq!(Format::from_path("a/b.c/MILK.PCD"), Some(Format::Pcd));
        assert_eq!(Format::from_path("C:\\x\\link.STL"), Some(Format::Stl));
        assert_eq!(Format::from_path("x.ply"), Some(Format::Ply));
        assert_eq!(Format::from_path("x.obj"), Some(Format::Obj));
        assert_eq!(Format::from_path("x.gltf"), None);
        assert_eq!(Format::from_path("dir.pcd/file"), None);
        assert_eq!(Format::from_path("noext"), None);
        assert_eq!(Format::sniff(b"ply\nformat ascii 1.0\n"), Some(Format::Ply));
        assert_eq!(
            Format::sniff(b"# .PCD v0.7\nVERSION 0.7\n"),
            Some(Format::Pcd)
        );
        assert_eq!(
            Format::sniff(b"VERSION .5\nFIELDS x y z\n"),
            Some(Format::Pcd)
        );
        assert_eq!(Format::sniff(b"solid x\nfacet normal"), Some(Format::Stl));
        assert_eq!(
            Format::sniff(b"####\n# Meshlab\n\nmtllib a.mtl\n\nvn 1 0 0\nv 1 2 3\n"),
            Some(Format::Obj)
        );
        assert_eq!(Format::sniff(b"hello world\n"), None);
        assert_eq!(Format::sniff(b""), None);
        let mut stl = alloc::vec![0u8; 84 + 50];
        stl[80] = 1;
        assert_eq!(Format::sniff(&stl), Some(Format::Stl));
    }

    #[test]
    fn dispatch_and_errors() {
        let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        // Unknown extension: sniffed.
        let m = read_mesh(obj, "blob.bin").unwrap();
        assert_eq!(m.faces.len(), 1);
        let c = read_cloud(obj, "x.obj").unwrap();
        assert_eq!(c.len(), 3);
        let e = read_geometry(b"", "x.pcd").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Empty);
        assert!(e.message().contains("x.pcd"));
        assert_eq!(
            read_geometry(b"\x00\x01", "x.gltf").unwrap_err().kind(),
            ErrorKind::Unsupported
        );
        let pcd = write_pcd(
            &PointCloud::from_points(alloc::vec![DVec3::X]),
            PcdEncoding::Ascii,
        )
        .unwrap();
        assert_eq!(
            read_mesh(&pcd, "c.pcd").unwrap_err().kind(),
            ErrorKind::Mismatch
        );
        assert_eq!(
            read_mesh(b"v 1 2 3\n", "c.obj").unwrap_err().kind(),
            ErrorKind::Empty
        );
        let e = read_geometry(b"v 1 2 q\n", "bad.obj").unwrap_err();
        assert!(e.message().starts_with("bad.obj: OBJ line 1 (v)"), "{e}");
    }

    #[test]
    fn fuzz_all_formats() {
        // Random byte mutations of valid files under every name never panic.
        let m = TriMesh::try_new(
            alloc::vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z],
            alloc::vec![[0, 1, 2], [0, 2, 3], [0, 3, 1]],
        )
        .unwrap();
        let mut c = PointCloud::from_points(m.vertices.clone());
        c.colors = Some(alloc::vec![[1, 2, 3]; 4]);
        let files = [
            write_pcd(&c, PcdEncoding::Ascii).unwrap(),
            write_pcd(&c, PcdEncoding::BinaryCompressed).unwrap(),
            write_ply_mesh(&m, PlyEncoding::Ascii).unwrap(),
            write_ply_mesh(&m, PlyEncoding::BinaryBigEndian).unwrap(),
            write_obj(&m).unwrap(),
            write_stl(&m).unwrap(),
        ];
        let mut rng = Rng::new(77);
        for f in &files {
            for name in ["a.pcd", "a.ply", "a.obj", "a.stl", "a"] {
                for _ in 0..300 {
                    let mut g = f.clone();
                    for _ in 0..1 + rng.below(3) {
                        let i = rng.below(g.len());
                        g[i] = rng.below(256) as u8;
                    }
                    let _ = read_geometry(&g, name);
                    let cut = rng.below(g.len());
                    let _ = read_geometry(&g[..cut], name);
                }
            }
        }
    }

    /// Small files as other tools write them, in `core/tests/fixtures/`.
    mod fixtures {
        use super::*;
        use glam::DQuat;

        macro_rules! fixture {
            ($name:literal) => {
                (
                    &include_bytes!(concat!("../../tests/fixtures/", $name))[..],
                    $name,
                )
            };
        }

        fn close(a: DVec3, b: DVec3) -> bool {
            (a - b).length() < 1e-6
        }

        #[test]
        fn pcl_ascii_xyzrgbnormal() {
            let (b, n) = fixture!("pcl_xyzrgbnormal_ascii.pcd");
            let c = read_cloud(b, n).unwrap();
            assert_eq!((c.len(), c.width, c.height), (4, 4, 1));
            assert_eq!(
                c.points[0],
                DVec3::new(0.1f32 as f64, 0.2f32 as f64, 0.3f32 as f64)
            );
            assert_eq!(c.points[2], DVec3::new(3.0, -4.0, 0.05f32 as f64));
            assert!(c.points[3].is_nan());
            let nr = c.normals.as_ref().unwrap();
            assert_eq!(&nr[..3], &[DVec3::Z, DVec3::Y, DVec3::X]);
            assert_eq!(
                c.colors.as_deref().unwrap(),
                [[255, 0, 0], [0, 255, 0], [0, 0, 255], [128, 128, 128]]
            );
            assert_eq!(c.viewpoint, None);
            assert_eq!(c.finite_count(), 3);
        }

        #[test]
        fn organised_binary_pcd() {
            let (b, n) = fixture!("organised_xyzrgba_binary.pcd");
            let c = read_cloud(b, n).unwrap();
            assert!(c.is_organized());
            assert_eq!((c.width, c.height), (3, 2));
            assert_eq!(c.finite_count(), 4);
            assert!(c.points[2].is_nan() && c.points[4].is_nan());
            assert_eq!(c.points[5], DVec3::new(0.5, 0.5, 2.0));
            assert_eq!(c.colors.as_ref().unwrap()[3], [120, 60, 3]);
            let vp = c.viewpoint.unwrap();
            assert!(close(vp.t, DVec3::new(0.1, 0.2, 0.3)));
            assert!(
                vp.angle_to(&crate::Pose::new(
                    DQuat::from_rotation_z(core::f64::consts::FRAC_PI_2),
                    vp.t
                )) < 1e-6
            );
            // Re-written in every encoding it reads back the same.
            for enc in [
                PcdEncoding::Ascii,
                PcdEncoding::Binary,
                PcdEncoding::BinaryCompressed,
            ] {
                let back = read_cloud(&write_pcd(&c, enc).unwrap(), "x.pcd").unwrap();
                assert_eq!(back.colors, c.colors);
                assert_eq!((back.width, back.height), (3, 2));
                assert_eq!(back.points[5], c.points[5]);
            }
        }

        #[test]
        fn big_endian_ply_cube() {
            let (b, n) = fixture!("cube_quads_be.ply");
            let m = read_mesh(b, n).unwrap();
            assert_eq!(m.vertices.len(), 8);
            assert_eq!(m.vertices[7], DVec3::ONE);
            assert_eq!(m.faces.len(), 12);
            assert_eq!(&m.faces[..2], &[[0, 2, 3], [0, 3, 1]]);
            assert!((m.area() - 6.0).abs() < 1e-12);
            // As a cloud: the vertices with their colours.
            let c = read_cloud(b, n).unwrap();
            assert_eq!(c.len(), 8);
            assert!(c.colors.is_none()); // meshes carry no colours
                                         // Closed, outward-wound: sampled normals point away from the centre.
            let s = m.sample_surface(500, 1).unwrap();
            let nr = s.normals.unwrap();
            assert!(s
                .points
                .iter()
                .zip(&nr)
                .all(|(p, n)| (*p - DVec3::splat(0.5)).dot(*n) > 0.0));
        }

        #[test]
        fn meshlab_ascii_ply() {
            let (b, n) = fixture!("tetra_meshlab_ascii.ply");
            let m = read_mesh(b, n).unwrap();
            assert_eq!(m.faces, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]);
            let nr = m.normals.unwrap();
            assert_eq!(nr[3], DVec3::Z);
            assert!(close(nr[0], DVec3::splat(-1.0 / 3f64.sqrt())));
        }

        #[test]
        fn stl_ascii_and_solid_binary() {
            let (b, n) = fixture!("square_ascii.stl");
            let m = read_mesh(b, n).unwrap();
            assert_eq!(m.vertices.len(), 4);
            assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3]]);
            assert!((m.area() - 1.0).abs() < 1e-12);
            let (b, n) = fixture!("solid_header_binary.stl");
            assert!(b.starts_with(b"solid"));
            assert_eq!(Format::sniff(b), Some(Format::Stl));
            let m = read_mesh(b, n).unwrap();
            assert_eq!(m.vertices.len(), 5);
            assert_eq!(m.vertices[4], DVec3::new(2.0, 0.0, 4.0));
            assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 4]]);
            assert!((m.area() - 10.0).abs() < 1e-12);
        }

        #[test]
        fn obj_mixed_corners() {
            let (b, n) = fixture!("mixed_corners.obj");
            let m = read_mesh(b, n).unwrap();
            assert_eq!(m.vertices.len(), 6);
            assert_eq!(m.faces, [[0, 1, 2], [0, 2, 3], [4, 5, 1], [4, 1, 0]]);
            let nr = m.normals.unwrap();
            let s5 = 5f64.sqrt();
            assert!(close(nr[0], DVec3::new(0.0, -1.0, 2.0) / s5));
            assert!(close(nr[1], DVec3::new(0.0, -2.0, 1.0) / s5));
            assert_eq!(nr[2], DVec3::Z);
            assert_eq!(nr[5], -DVec3::Y);
        }
    }

    #[cfg(feature = "std")]
    #[test]
    fn files() {
        let dir = std::env::temp_dir().join(format!("protograsp-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let m = TriMesh::try_new(
            alloc::vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            alloc::vec![[0, 1, 2]],
        )
        .unwrap();
        for ext in ["ply", "obj", "stl"] {
            let p = dir.join(format!("m.{ext}"));
            write_mesh_file(&p, &m).unwrap();
            assert_eq!(read_mesh_file(&p).unwrap(), m);
        }
        let c = PointCloud::from_points(m.vertices.clone());
        for ext in ["pcd", "ply"] {
            let p = dir.join(format!("c.{ext}"));
            write_cloud_file(&p, &c).unwrap();
            assert_eq!(read_cloud_file(&p).unwrap(), c);
            assert!(matches!(
                read_geometry_file(&p).unwrap(),
                Geometry::Cloud(_)
            ));
        }
        let missing = dir.join("missing.ply");
        let e = read_geometry_file(&missing).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io);
        assert!(e.message().contains("missing.ply"));
        assert_eq!(
            write_cloud_file(&dir.join("c.stl"), &c).unwrap_err().kind(),
            ErrorKind::Unsupported
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
