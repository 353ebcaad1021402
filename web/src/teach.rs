//! Teaching and learning: ROIs, part candidates of one demo, grasp checks and placement,
//! and the whole learning pipeline from a demo file and its meshes.

use crate::err;
use crate::geometry::{check_size, flat, Mesh};
use crate::progress::Guard;
use crate::robot::{preshape, sdh};
use protograsp::grasp::{Demo, DemoSet};
use protograsp::learn::{learn, LearnParams};
use protograsp::parts::{candidates, CandidateParams, Roi};
use protograsp::teach::{check, grasp_centre, place, Placement};
use protograsp::{Error, ErrorKind, TriMesh};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use wasm_bindgen::prelude::*;

fn demo_from(json: &str) -> Result<Demo, Error> {
    serde_json::from_str(json).map_err(|e| Error::format(format!("demo JSON: {e}")))
}

pub(crate) fn rois_impl(p: &str) -> Result<Value, Error> {
    let rois = Roi::standard(preshape(p)?);
    Ok(Value::Array(
        rois.iter()
            .map(|r| json!({"name": r.name, "min": r.region.min.to_array(), "max": r.region.max.to_array()}))
            .collect(),
    ))
}

pub(crate) fn candidates_impl(mesh: &TriMesh, demo_json: &str, seed: u64) -> Result<Value, Error> {
    let demo = demo_from(demo_json)?;
    let params = CandidateParams {
        seed,
        ..Default::default()
    };
    let c = candidates(0, &demo, mesh, &params)?;
    Ok(Value::Array(
        c.iter()
            .map(|c| json!({"roi": c.roi, "count": c.cloud.len(), "points": flat(&c.cloud.points)}))
            .collect(),
    ))
}

pub(crate) fn check_impl(mesh: &TriMesh, demo_json: &str) -> Result<Value, Error> {
    let demo = demo_from(demo_json)?;
    serde_json::to_value(check(&demo, mesh, sdh()?)?).map_err(|e| Error::format(e.to_string()))
}

pub(crate) fn place_impl(mesh: &TriMesh, placement_json: &str) -> Result<Value, Error> {
    let p: Placement = serde_json::from_str(placement_json)
        .map_err(|e| Error::format(format!("placement JSON: {e}")))?;
    let (demo, chk) = place(&p, mesh, sdh()?)?;
    Ok(json!({"demo": demo, "check": chk}))
}

/// The three ROIs of a preshape in the hand frame: `[{name, min, max}]` (JSON).
#[wasm_bindgen]
pub fn rois(preshape: &str) -> Result<String, JsError> {
    rois_impl(preshape).map(|v| v.to_string()).map_err(err)
}

/// The hand-frame point a grasp of `preshape` centres on, `[x, y, z]`.
#[wasm_bindgen(js_name = graspCentre)]
pub fn grasp_centre_js(preshape: &str) -> Result<Vec<f64>, JsError> {
    crate::robot::preshape(preshape)
        .map(|p| grasp_centre(p).to_array().to_vec())
        .map_err(err)
}

/// The three part candidates a demo (JSON, as in a demo file) cuts from `mesh`, in the hand
/// frame: `[{roi, count, points: [x, y, z, ...]}]` (JSON).
#[wasm_bindgen(js_name = teachCandidates)]
pub fn teach_candidates(mesh: &Mesh, demo_json: &str, seed: u64) -> Result<String, JsError> {
    candidates_impl(&mesh.mesh, demo_json, seed)
        .map(|v| v.to_string())
        .map_err(err)
}

/// Geometric check of a demo (JSON) on its mesh: `teach::check`, as JSON
/// (`penetrating`, `contacts`, `palm_clearance`, `ok`, `problems`).
#[wasm_bindgen(js_name = teachCheck)]
pub fn teach_check(mesh: &Mesh, demo_json: &str) -> Result<String, JsError> {
    check_impl(&mesh.mesh, demo_json)
        .map(|v| v.to_string())
        .map_err(err)
}

/// Place a grasp (`teach::place`, placement JSON as in `data/teach_rules.json`): slides the
/// hand along its approach to the deepest clear pose and checks it: `{"demo", "check"}` (JSON).
#[wasm_bindgen(js_name = teachPlace)]
pub fn teach_place(mesh: &Mesh, placement_json: &str) -> Result<String, JsError> {
    place_impl(&mesh.mesh, placement_json)
        .map(|v| v.to_string())
        .map_err(err)
}

/// Learning from a demo file in the browser: add each object mesh under the path the demos
/// name it by (`meshes/ycb/...`), then [`Learner::learn`].
#[wasm_bindgen]
#[derive(Default)]
pub struct Learner {
    meshes: BTreeMap<String, TriMesh>,
}

impl Learner {
    pub(crate) fn add_impl(
        &mut self,
        name: &str,
        bytes: &[u8],
        file: Option<&str>,
    ) -> Result<(), Error> {
        let file = file.unwrap_or(name);
        check_size(bytes, file)?;
        let m = protograsp::io::read_mesh(bytes, file)?;
        self.meshes.insert(name.to_string(), m);
        Ok(())
    }

    pub(crate) fn missing_impl(&self, demos_json: &str) -> Result<Vec<String>, Error> {
        let set = DemoSet::from_json(demos_json)?;
        let mut out: Vec<String> = set
            .demos
            .iter()
            .map(|d| d.object.clone())
            .filter(|o| !self.meshes.contains_key(o))
            .collect();
        out.sort();
        out.dedup();
        Ok(out)
    }

    pub(crate) fn learn_impl(
        &self,
        demos_json: &str,
        seed: u64,
        clusters: &str,
        perturbations: usize,
        progress: &dyn protograsp::progress::Progress,
    ) -> Result<String, Error> {
        let set = DemoSet::from_json(demos_json)?;
        let mut refs = Vec::with_capacity(set.demos.len());
        for d in &set.demos {
            refs.push(self.meshes.get(&d.object).ok_or_else(|| {
                Error::new(
                    ErrorKind::Mismatch,
                    format!("demo {:?}: mesh {:?} was not added", d.id, d.object),
                )
            })?);
        }
        let mut params = LearnParams {
            seed,
            ..Default::default()
        };
        params.set_clusters(clusters)?;
        if perturbations > 0 {
            params.dissimilarity.perturbations = perturbations;
        }
        let h = sdh()?;
        let boxes = |p, o| h.hand_boxes_opened(p, o);
        let (dict, _) = learn(&set.demos, &refs, &boxes, &params, progress)?;
        Ok(dict.to_json())
    }
}

#[wasm_bindgen]
impl Learner {
    /// An empty learner.
    #[wasm_bindgen(constructor)]
    pub fn new() -> Learner {
        Learner::default()
    }
    /// Add (or replace) the mesh a demo file names `name` (`meshes/ycb/...`), read from
    /// `bytes` whose format the file name `file` tells (`name` when omitted).
    #[wasm_bindgen(js_name = addMesh)]
    pub fn add_mesh(
        &mut self,
        name: &str,
        bytes: &[u8],
        file: Option<String>,
    ) -> Result<(), JsError> {
        self.add_impl(name, bytes, file.as_deref()).map_err(err)
    }
    /// The object paths of a demo file (JSON) that have no mesh yet.
    pub fn missing(&self, demos_json: &str) -> Result<Vec<String>, JsError> {
        self.missing_impl(demos_json).map_err(err)
    }
    /// Learn a dictionary (`protograsp::learn::learn` with the SDH's boxes) from a demo file
    /// (JSON). `clusters`: `""` (3 parallel, 2 cylindric), `"auto"` or
    /// `"parallel=3,cylindric=2"`; `perturbations`: 0 for the default. `progress(stage, done,
    /// total)` is called as work advances and cancels by returning true. Returns the
    /// dictionary JSON.
    pub fn learn(
        &self,
        demos_json: &str,
        seed: u64,
        clusters: &str,
        perturbations: usize,
        progress: Option<js_sys::Function>,
    ) -> Result<String, JsError> {
        let g = Guard::new(progress);
        self.learn_impl(demos_json, seed, clusters, perturbations, g.progress())
            .map_err(err)
    }
}

/// A demo (JSON) made from an object pose and a wrist pose (7 numbers each, world frame).
#[wasm_bindgen(js_name = makeDemo)]
pub fn make_demo(
    id: &str,
    object: &str,
    object_pose: &[f64],
    wrist_pose: &[f64],
    preshape: &str,
    note: &str,
) -> Result<String, JsError> {
    let d = (|| -> Result<Demo, Error> {
        Ok(Demo {
            id: id.to_string(),
            object: object.to_string(),
            object_pose: crate::robot::pose_from(object_pose)?,
            wrist_pose: crate::robot::pose_from(wrist_pose)?,
            preshape: crate::robot::preshape(preshape)?,
            grip: Default::default(),
            opening: protograsp::kinematics::sdh::DEFAULT_OPENING,
            note: note.to_string(),
        })
    })()
    .map_err(err)?;
    serde_json::to_string(&d).map_err(|e| JsError::new(&e.to_string()))
}

/// A demo file (JSON) from a JSON array of demos: checks ids are unique.
#[wasm_bindgen(js_name = makeDemoSet)]
pub fn make_demo_set(demos_json: &str, provenance: &str) -> Result<String, JsError> {
    let demos: Vec<Demo> = serde_json::from_str(demos_json)
        .map_err(|e| err(Error::format(format!("demos JSON: {e}"))))?;
    let set = DemoSet {
        format: DemoSet::FORMAT.to_string(),
        version: DemoSet::VERSION,
        provenance: provenance.to_string(),
        demos,
    };
    let s = set.to_json();
    DemoSet::from_json(&s).map_err(err)?;
    Ok(s)
}
