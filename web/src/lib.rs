//! protograsp in the browser: the core compiled to WebAssembly, exported with wasm-bindgen.
//!
//! This first cut exports file loading and the similarity measures; the viewer pages in
//! `www/` call them. Errors come back as JavaScript exceptions carrying the core's message.

use protograsp::dissimilarity::{dissimilarity, DissimilarityParams};
use protograsp::geometry::DVec3;
use protograsp::io::{read_geometry, Geometry};
use protograsp::similarity::{similarity as core_similarity, Estimator, Part};
use wasm_bindgen::prelude::*;

fn js(e: protograsp::Error) -> JsValue {
    JsValue::from_str(&e.to_string())
}

/// Points of a cloud, or `mesh_samples` area-uniform samples of a mesh, from file bytes.
fn points(bytes: &[u8], name: &str, mesh_samples: usize, seed: u64) -> Result<Vec<DVec3>, JsValue> {
    match read_geometry(bytes, name).map_err(js)? {
        Geometry::Cloud(c) => {
            let f = c.finite();
            f.require_finite(name).map_err(js)?;
            Ok(f.points)
        }
        Geometry::Mesh(m) => Ok(m.sample_surface(mesh_samples, seed).map_err(js)?.points),
    }
}

/// Flat `[x0, y0, z0, x1, ...]` coordinates (f32) of a cloud or mesh file, for drawing.
#[wasm_bindgen(js_name = loadPoints)]
pub fn load_points(bytes: &[u8], name: &str) -> Result<Vec<f32>, JsValue> {
    let p = points(bytes, name, 20_000, 0)?;
    Ok(p.iter().flat_map(|v| [v.x as f32, v.y as f32, v.z as f32]).collect())
}

/// Normalised similarity s* of two clouds or meshes (file bytes and names), coordinates as
/// given. `samples == 0` selects the exact closed form.
#[wasm_bindgen]
pub fn similarity(a: &[u8], a_name: &str, b: &[u8], b_name: &str, sigma: f64, samples: usize, seed: u64) -> Result<f64, JsValue> {
    let pa = points(a, a_name, 5000, seed)?;
    let pb = points(b, b_name, 5000, seed ^ 1)?;
    let est = if samples == 0 { Estimator::Exact } else { Estimator::MonteCarlo { samples, seed } };
    core_similarity(&pa, &pb, sigma, est).map_err(js)
}

/// Pose-robust dissimilarity d of Eq. 4 with default parameters and `perturbations`.
#[wasm_bindgen(js_name = dissimilarity)]
pub fn dissimilarity_js(a: &[u8], a_name: &str, b: &[u8], b_name: &str, perturbations: usize, seed: u64) -> Result<f64, JsValue> {
    let params = DissimilarityParams { perturbations, seed, ..Default::default() };
    params.validate().map_err(js)?;
    let pa = points(a, a_name, 5000, seed)?;
    let pb = points(b, b_name, 5000, seed ^ 1)?;
    let qa = Part::prepare(&pa, params.sigma, params.samples, seed ^ 2).map_err(js)?;
    let qb = Part::prepare(&pb, params.sigma, params.samples, seed ^ 3).map_err(js)?;
    let perts = params.perturbation_set().map_err(js)?;
    Ok(dissimilarity(&qa, &qb, &perts, &params).d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn similarity_of_a_cloud_with_itself_is_one() {
        let pcd = b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA ascii\n0 0 0\n0.01 0 0\n0 0.01 0\n";
        let s = similarity(pcd, "a.pcd", pcd, "b.pcd", 0.01, 0, 0).unwrap();
        assert!((s - 1.0).abs() < 1e-9);
    }
}
