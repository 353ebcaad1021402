//! Clouds and meshes from file bytes, flattened for WebGL.

use crate::{err, MAX_BYTES};
use protograsp::geometry::{DVec3, Pose};
use protograsp::io::{read_geometry, Geometry as File};
use protograsp::{Error, ErrorKind, PointCloud, TriMesh};
use wasm_bindgen::prelude::*;

/// Refuse inputs larger than [`MAX_BYTES`] before parsing them.
pub(crate) fn check_size(bytes: &[u8], name: &str) -> Result<(), Error> {
    check_len(bytes.len(), name)
}

pub(crate) fn check_len(len: usize, name: &str) -> Result<(), Error> {
    if len > MAX_BYTES {
        return Err(Error::new(
            ErrorKind::InvalidParameter,
            format!(
                "{name}: {:.0} MB is more than the {} MB the viewer reads",
                len as f64 / 1e6,
                MAX_BYTES / 1_000_000
            ),
        ));
    }
    Ok(())
}

pub(crate) fn flat(points: &[DVec3]) -> Vec<f32> {
    points
        .iter()
        .flat_map(|v| [v.x as f32, v.y as f32, v.z as f32])
        .collect()
}

pub(crate) fn pose7(p: &Pose) -> [f64; 7] {
    let q = p.quaternion_wxyz();
    [p.t.x, p.t.y, p.t.z, q[0], q[1], q[2], q[3]]
}

/// A cloud or mesh ready to draw: finite points (and their colours), and for meshes a
/// triangle soup with flat normals.
#[wasm_bindgen]
pub struct Geometry {
    kind: &'static str,
    positions: Vec<f32>,
    colors: Option<Vec<u8>>,
    triangles: Vec<f32>,
    triangle_normals: Vec<f32>,
    total: usize,
    width: usize,
    height: usize,
    viewpoint: Option<Pose>,
    bounds: [f64; 6],
}

impl Geometry {
    pub(crate) fn from_cloud(c: &PointCloud) -> Result<Geometry, Error> {
        let keep: Vec<usize> = (0..c.len()).filter(|&i| c.points[i].is_finite()).collect();
        if keep.is_empty() {
            return Err(Error::new(
                ErrorKind::Empty,
                format!(
                    "the cloud has no finite point ({} points, all NaN or empty)",
                    c.len()
                ),
            ));
        }
        let pts: Vec<DVec3> = keep.iter().map(|&i| c.points[i]).collect();
        let colors = c
            .colors
            .as_ref()
            .filter(|v| v.len() == c.len())
            .map(|v| keep.iter().flat_map(|&i| v[i]).collect());
        Ok(Geometry {
            kind: "cloud",
            positions: flat(&pts),
            colors,
            triangles: Vec::new(),
            triangle_normals: Vec::new(),
            total: c.len(),
            width: c.width,
            height: c.height,
            viewpoint: c.viewpoint,
            bounds: bounds(&pts),
        })
    }

    pub(crate) fn from_mesh(m: &TriMesh) -> Geometry {
        let mut tri = Vec::with_capacity(m.faces.len() * 9);
        let mut nrm = Vec::with_capacity(m.faces.len() * 9);
        for i in 0..m.faces.len() {
            let [a, b, c] = m.triangle(i);
            let n = (b - a).cross(c - a).normalize_or_zero();
            for v in [a, b, c] {
                tri.extend([v.x as f32, v.y as f32, v.z as f32]);
                nrm.extend([n.x as f32, n.y as f32, n.z as f32]);
            }
        }
        Geometry {
            kind: "mesh",
            positions: flat(&m.vertices),
            colors: None,
            triangles: tri,
            triangle_normals: nrm,
            total: m.vertices.len(),
            width: m.vertices.len(),
            height: 1,
            viewpoint: None,
            bounds: bounds(&m.vertices),
        }
    }
}

fn bounds(p: &[DVec3]) -> [f64; 6] {
    let b = protograsp::Aabb::from_points(p);
    [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z]
}

/// Parse file bytes into a cloud or a mesh (format by name, else by content).
pub(crate) fn parse(bytes: &[u8], name: &str) -> Result<File, Error> {
    check_size(bytes, name)?;
    read_geometry(bytes, name)
}

pub(crate) fn load_impl(bytes: &[u8], name: &str) -> Result<Geometry, Error> {
    match parse(bytes, name)? {
        File::Cloud(c) => Geometry::from_cloud(&c).map_err(|e| e.context(name)),
        File::Mesh(m) => Ok(Geometry::from_mesh(&m)),
    }
}

/// Read a PCD, PLY, OBJ or STL file: `name` picks the format by extension, else the content
/// does. Clouds keep their finite points; meshes also give a triangle soup.
#[wasm_bindgen(js_name = loadGeometry)]
pub fn load_geometry(bytes: &[u8], name: &str) -> Result<Geometry, JsError> {
    load_impl(bytes, name).map_err(err)
}

#[wasm_bindgen]
impl Geometry {
    /// `"cloud"` or `"mesh"`.
    #[wasm_bindgen(getter)]
    pub fn kind(&self) -> String {
        self.kind.to_string()
    }
    /// Finite points (cloud) or vertices (mesh), `[x0, y0, z0, x1, ...]`.
    #[wasm_bindgen(getter)]
    pub fn positions(&self) -> Vec<f32> {
        self.positions.clone()
    }
    /// `[r0, g0, b0, r1, ...]` per finite point when the cloud has colours.
    #[wasm_bindgen(getter)]
    pub fn colors(&self) -> Option<Vec<u8>> {
        self.colors.clone()
    }
    /// Mesh triangles, three corners each (empty for clouds).
    #[wasm_bindgen(getter)]
    pub fn triangles(&self) -> Vec<f32> {
        self.triangles.clone()
    }
    /// Flat normal per triangle corner (same layout as `triangles`).
    #[wasm_bindgen(getter, js_name = triangleNormals)]
    pub fn triangle_normals(&self) -> Vec<f32> {
        self.triangle_normals.clone()
    }
    /// Number of points kept (finite ones).
    #[wasm_bindgen(getter)]
    pub fn count(&self) -> usize {
        self.positions.len() / 3
    }
    /// Number of points in the file, NaN ones included.
    #[wasm_bindgen(getter)]
    pub fn total(&self) -> usize {
        self.total
    }
    /// Image width of an organised cloud (the count otherwise).
    #[wasm_bindgen(getter)]
    pub fn width(&self) -> usize {
        self.width
    }
    /// Image height of an organised cloud (1 otherwise).
    #[wasm_bindgen(getter)]
    pub fn height(&self) -> usize {
        self.height
    }
    /// PCD `VIEWPOINT` as `[x, y, z, qw, qx, qy, qz]`, if the file gave one.
    #[wasm_bindgen(getter)]
    pub fn viewpoint(&self) -> Option<Vec<f64>> {
        self.viewpoint.map(|p| pose7(&p).to_vec())
    }
    /// `[minx, miny, minz, maxx, maxy, maxz]` of the kept points.
    #[wasm_bindgen(getter)]
    pub fn bounds(&self) -> Vec<f64> {
        self.bounds.to_vec()
    }
}

/// A mesh kept in wasm memory (training objects of the Teach view).
#[wasm_bindgen]
pub struct Mesh {
    pub(crate) mesh: TriMesh,
}

impl Mesh {
    pub(crate) fn load_impl(bytes: &[u8], name: &str) -> Result<Mesh, Error> {
        check_size(bytes, name)?;
        Ok(Mesh {
            mesh: protograsp::io::read_mesh(bytes, name)?,
        })
    }
}

#[wasm_bindgen]
impl Mesh {
    /// Read a mesh (OBJ, STL, PLY with faces).
    pub fn load(bytes: &[u8], name: &str) -> Result<Mesh, JsError> {
        Mesh::load_impl(bytes, name).map_err(err)
    }
    /// The mesh for drawing.
    pub fn geometry(&self) -> Geometry {
        Geometry::from_mesh(&self.mesh)
    }
    /// Number of triangles.
    #[wasm_bindgen(getter)]
    pub fn faces(&self) -> usize {
        self.mesh.faces.len()
    }
}

impl Geometry {
    /// The geometry as the worker posts it: a plain object of typed arrays (copied out of wasm
    /// memory) and the list of their buffers to transfer.
    pub(crate) fn to_js(&self) -> (js_sys::Object, js_sys::Array) {
        use crate::worker::set;
        use js_sys::{Array, Float32Array, Float64Array, Object, Uint8Array};
        let o = Object::new();
        let transfer = Array::new();
        let f32s = |k: &str, v: &[f32]| {
            let a = Float32Array::from(v);
            transfer.push(&a.buffer());
            set(&o, k, &a);
        };
        f32s("positions", &self.positions);
        f32s("triangles", &self.triangles);
        f32s("triangleNormals", &self.triangle_normals);
        match &self.colors {
            Some(c) => {
                let a = Uint8Array::from(c.as_slice());
                transfer.push(&a.buffer());
                set(&o, "colors", &a);
            }
            None => set(&o, "colors", &JsValue::NULL),
        }
        set(&o, "kind", &self.kind.into());
        set(&o, "count", &((self.positions.len() / 3) as f64).into());
        set(&o, "total", &(self.total as f64).into());
        set(&o, "width", &(self.width as f64).into());
        set(&o, "height", &(self.height as f64).into());
        let vp = match self.viewpoint {
            Some(p) => Array::from(&Float64Array::from(&pose7(&p)[..])).into(),
            None => JsValue::NULL,
        };
        set(&o, "viewpoint", &vp);
        set(
            &o,
            "bounds",
            &Array::from(&Float64Array::from(&self.bounds[..])),
        );
        (o, transfer)
    }
}
