//! protograsp in the browser: the core (default features off: no rayon, one thread per Web
//! Worker) compiled to WebAssembly and exported with wasm-bindgen for the viewer in `www/`.
//!
//! * files: [`load_geometry`] (PCD, PLY, OBJ, STL to flat `f32` positions, colours, triangles),
//!   [`Mesh`], [`Dict`] (dictionary JSON and postcard in and out, views for the page);
//! * learning and teaching: [`teach::Learner`], [`teach::rois`], `teachCandidates`,
//!   `teachCheck`, `teachPlace`;
//! * the robot: `armInfo`, `armLinkPoses`, `armIk`, `handLinkPoses`, `handBoxes`,
//!   `robotVisuals`;
//! * fitting: [`fit::fit`] once the core has `fit::fit_snapshot` (see `fitAvailable`);
//! * planning as the robot executes: [`plan::plan_grasp`] (`planGrasp`, the `choice` JSON of
//!   `protograsp grasp --json`);
//! * the page's Web Worker: [`worker::start_worker`] runs its whole message protocol in Rust
//!   (`web-sys`: `postMessage`, `FileReaderSync`, `performance.now()`);
//! * the similarity measures of the first cut: [`similarity`], [`dissimilarity_js`].
//!
//! Errors come back as JavaScript `Error`s carrying the core's message (`"kind: message"`);
//! nothing panics on input. Long calls take an optional `progress(stage, done, total)`
//! callback that cancels by returning true ([`progress`]). Every function here has a plain
//! Rust twin (`*_impl`) returning [`protograsp::Error`], which the native tests call.

pub mod dict;
pub mod fit;
pub mod geometry;
pub mod plan;
pub mod progress;
pub mod robot;
pub mod teach;
pub mod worker;

pub use dict::Dict;
pub use geometry::{load_geometry, Geometry, Mesh};

use protograsp::dissimilarity::{dissimilarity, DissimilarityParams};
use protograsp::geometry::DVec3;
use protograsp::io::Geometry as File;
use protograsp::similarity::{similarity as core_similarity, Estimator, Part};
use wasm_bindgen::prelude::*;

/// Largest file the viewer reads, bytes (200 MB).
pub const MAX_BYTES: usize = 200_000_000;

/// A core error as a JavaScript `Error` with the core's message.
pub(crate) fn err(e: protograsp::Error) -> JsError {
    JsError::new(&e.to_string())
}

#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(js_namespace = console, js_name = error)]
    pub(crate) fn console_error(s: &str);
}

/// Route Rust panics (bugs, never input) to the console before the trap.
#[wasm_bindgen(start)]
pub fn start() {
    std::panic::set_hook(Box::new(|info| {
        console_error(&format!("protograsp-web panicked: {info}"))
    }));
}

/// `{"crate": version, "dictionary_version": n, "max_bytes": n, "fit": bool}` (JSON).
#[wasm_bindgen]
pub fn about() -> String {
    serde_json::json!({
        "crate": env!("CARGO_PKG_VERSION"),
        "dictionary_version": protograsp::dictionary::VERSION,
        "max_bytes": MAX_BYTES,
        "fit": fit::AVAILABLE,
    })
    .to_string()
}

/// Points of a cloud, or `mesh_samples` area-uniform samples of a mesh, from file bytes.
fn points(
    bytes: &[u8],
    name: &str,
    mesh_samples: usize,
    seed: u64,
) -> Result<Vec<DVec3>, protograsp::Error> {
    match geometry::parse(bytes, name)? {
        File::Cloud(c) => {
            let f = c.finite();
            f.require_finite(name)?;
            Ok(f.points)
        }
        File::Mesh(m) => Ok(m.sample_surface(mesh_samples, seed)?.points),
    }
}

/// Flat `[x0, y0, z0, x1, ...]` coordinates (f32) of a cloud or of 20 000 samples of a mesh.
#[wasm_bindgen(js_name = loadPoints)]
pub fn load_points(bytes: &[u8], name: &str) -> Result<Vec<f32>, JsError> {
    points(bytes, name, 20_000, 0)
        .map(|p| geometry::flat(&p))
        .map_err(err)
}

pub(crate) fn similarity_impl(
    a: &[u8],
    a_name: &str,
    b: &[u8],
    b_name: &str,
    sigma: f64,
    samples: usize,
    seed: u64,
) -> Result<f64, protograsp::Error> {
    let pa = points(a, a_name, 5000, seed)?;
    let pb = points(b, b_name, 5000, seed ^ 1)?;
    let est = if samples == 0 {
        Estimator::Exact
    } else {
        Estimator::MonteCarlo { samples, seed }
    };
    core_similarity(&pa, &pb, sigma, est)
}

/// Normalised similarity s* of two clouds or meshes (file bytes and names), coordinates as
/// given. `samples == 0` selects the exact closed form.
#[wasm_bindgen]
pub fn similarity(
    a: &[u8],
    a_name: &str,
    b: &[u8],
    b_name: &str,
    sigma: f64,
    samples: usize,
    seed: u64,
) -> Result<f64, JsError> {
    similarity_impl(a, a_name, b, b_name, sigma, samples, seed).map_err(err)
}

pub(crate) fn dissimilarity_impl(
    a: &[u8],
    a_name: &str,
    b: &[u8],
    b_name: &str,
    perturbations: usize,
    seed: u64,
) -> Result<f64, protograsp::Error> {
    let params = DissimilarityParams {
        perturbations,
        seed,
        ..Default::default()
    };
    params.validate()?;
    let pa = points(a, a_name, 5000, seed)?;
    let pb = points(b, b_name, 5000, seed ^ 1)?;
    let qa = Part::prepare(&pa, params.sigma, params.samples, seed ^ 2)?;
    let qb = Part::prepare(&pb, params.sigma, params.samples, seed ^ 3)?;
    let perts = params.perturbation_set()?;
    Ok(dissimilarity(&qa, &qb, &perts, &params).d)
}

/// Pose-robust dissimilarity d of Eq. 4 with default parameters and `perturbations`.
#[wasm_bindgen(js_name = dissimilarity)]
pub fn dissimilarity_js(
    a: &[u8],
    a_name: &str,
    b: &[u8],
    b_name: &str,
    perturbations: usize,
    seed: u64,
) -> Result<f64, JsError> {
    dissimilarity_impl(a, a_name, b, b_name, perturbations, seed).map_err(err)
}

#[cfg(test)]
mod tests;
