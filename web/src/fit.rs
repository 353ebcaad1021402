//! Fitting a dictionary to a depth snapshot in the browser (`protograsp::fit::fit_snapshot`).

use crate::dict::Dict;
use crate::err;
use crate::geometry::{flat, parse, pose7};
use crate::progress::Guard;
use crate::robot::pose_from;
use protograsp::fit::{fit_snapshot, FitParams};
use protograsp::io::Geometry as File;
use protograsp::progress::Progress;
use protograsp::snapshot::{prepare, PrepareParams, Scene};
use protograsp::{Error, ErrorKind, PointCloud, Pose};
use serde_json::{json, Value};
use wasm_bindgen::prelude::*;

/// Whether this build can fit (the core's `fit_snapshot` exists).
pub const AVAILABLE: bool = true;

/// Whether [`AVAILABLE`].
#[wasm_bindgen(js_name = fitAvailable)]
pub fn fit_available() -> bool {
    AVAILABLE
}

pub(crate) fn snapshot(bytes: &[u8], name: &str) -> Result<PointCloud, Error> {
    match parse(bytes, name)? {
        File::Cloud(c) => Ok(c),
        File::Mesh(_) => Err(Error::new(
            ErrorKind::Mismatch,
            format!("{name}: a mesh, not a depth snapshot (expected a PCD or PLY point cloud)"),
        )),
    }
}

pub(crate) fn camera(pose: Option<Vec<f64>>) -> Result<Option<Pose>, Error> {
    pose.map(|p| pose_from(&p).map_err(|e| e.context("camera pose")))
        .transpose()
}

/// What the page needs to draw the scene in the base frame.
fn view(scene: &Scene, cloud: &PointCloud) -> Value {
    // Raw cloud coordinates to base: camera_pose * viewpoint^-1 (prepare's step 1).
    let to_base = scene
        .camera_pose
        .mul_pose(&cloud.viewpoint.unwrap_or_default().inverse());
    json!({
        "camera_pose": pose7(&scene.camera_pose),
        "camera_pose_estimated": scene.camera_pose_estimated,
        "cloud_to_base": pose7(&to_base),
        "table": {"normal": scene.table.n.to_array(), "offset": scene.table.d},
        "table_outline": scene.table_outline.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
        "objects": scene.objects.iter().map(|o| json!({"points": o.indices.len(), "centroid": o.centroid.to_array(), "min": o.aabb.min.to_array(), "max": o.aabb.max.to_array()})).collect::<Vec<_>>(),
    })
}

pub(crate) fn fit_impl(
    cloud_bytes: &[u8],
    name: &str,
    dict_bytes: &[u8],
    camera_pose: Option<Vec<f64>>,
    seed: u64,
    progress: &dyn Progress,
) -> Result<Value, Error> {
    let dict = Dict::parse_impl(dict_bytes, "dictionary")?.dict;
    let cloud = snapshot(cloud_bytes, name)?;
    let params = FitParams {
        seed,
        ..Default::default()
    };
    let (report, scene) = fit_snapshot(&dict, &cloud, camera(camera_pose)?, &params, progress)
        .map_err(|e| e.context(name))?;
    let mut v = serde_json::to_value(&report).map_err(|e| Error::format(e.to_string()))?;
    if let Value::Object(m) = &mut v {
        m.insert("view".into(), view(&scene, &cloud));
    }
    Ok(v)
}

/// Fit a dictionary (JSON or postcard bytes; a JSON string is passed as its UTF-8 bytes) to a
/// snapshot (PCD or PLY bytes named `name`): `protograsp::fit::fit_snapshot` with the default
/// parameters and `seed`. `camera_pose` is the camera-to-base transform `[x, y, z, qw, qx, qy,
/// qz]`, or null for the default placement. Returns the JSON of `protograsp fit --json`
/// (`best`, `reason`, `prototypes`, `scene`) plus `view` (camera pose used, raw-cloud-to-base
/// transform, table, segmented objects) for drawing. `progress(stage, done, total)` cancels by
/// returning true.
#[wasm_bindgen]
pub fn fit(
    cloud_bytes: &[u8],
    name: &str,
    dict: &[u8],
    camera_pose: Option<Vec<f64>>,
    seed: u64,
    progress: Option<js_sys::Function>,
) -> Result<String, JsError> {
    let g = Guard::new(progress);
    fit_impl(cloud_bytes, name, dict, camera_pose, seed, g.progress())
        .map(|v| v.to_string())
        .map_err(err)
}

pub(crate) fn prepare_impl(
    cloud_bytes: &[u8],
    name: &str,
    camera_pose: Option<Vec<f64>>,
) -> Result<(Value, Vec<f32>, Vec<u32>), Error> {
    let cloud = snapshot(cloud_bytes, name)?;
    let scene = prepare(&cloud, camera(camera_pose)?, &PrepareParams::default())
        .map_err(|e| e.context(name))?;
    Ok((
        view(&scene, &cloud),
        flat(&scene.points),
        scene.labels.clone(),
    ))
}

/// A prepared snapshot (`protograsp::snapshot::prepare`): downsampled base-frame points with
/// their labels (table, object k, none), and the `view` of [`fit`].
#[wasm_bindgen]
pub struct PreparedScene {
    view: String,
    points: Vec<f32>,
    labels: Vec<u32>,
}

#[wasm_bindgen]
impl PreparedScene {
    /// The `view` JSON (as in [`fit`]'s result).
    #[wasm_bindgen(getter)]
    pub fn view(&self) -> String {
        self.view.clone()
    }
    /// Voxel-downsampled points, base frame.
    #[wasm_bindgen(getter)]
    pub fn points(&self) -> Vec<f32> {
        self.points.clone()
    }
    /// Label per point: `protograsp::render::LABEL_TABLE`, `LABEL_OBJECT0 + k` or `LABEL_NONE`.
    #[wasm_bindgen(getter)]
    pub fn labels(&self) -> Vec<u32> {
        self.labels.clone()
    }
}

/// Prepare a snapshot without fitting (to show the table and the segmented objects).
#[wasm_bindgen(js_name = prepareScene)]
pub fn prepare_scene(
    cloud_bytes: &[u8],
    name: &str,
    camera_pose: Option<Vec<f64>>,
) -> Result<PreparedScene, JsError> {
    let (v, points, labels) = prepare_impl(cloud_bytes, name, camera_pose).map_err(err)?;
    Ok(PreparedScene {
        view: v.to_string(),
        points,
        labels,
    })
}

/// The label values of [`PreparedScene::labels`]: `{"none", "table", "object0"}` (JSON).
#[wasm_bindgen(js_name = sceneLabels)]
pub fn scene_labels() -> String {
    use protograsp::render::{LABEL_NONE, LABEL_OBJECT0, LABEL_TABLE};
    json!({"none": LABEL_NONE, "table": LABEL_TABLE, "object0": LABEL_OBJECT0}).to_string()
}
