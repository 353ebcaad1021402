//! Dictionaries: JSON and postcard in and out, and views of them for the page.

use crate::err;
use crate::geometry::{check_size, flat, pose7};
use protograsp::dictionary::Dictionary;
use protograsp::geometry::Obb;
use protograsp::{Aabb, Error};
use serde_json::{json, Value};
use wasm_bindgen::prelude::*;

/// `[cx, cy, cz, qw, qx, qy, qz, hx, hy, hz]` of each box, concatenated.
pub(crate) fn boxes10(boxes: &[Obb]) -> Vec<f64> {
    boxes
        .iter()
        .flat_map(|b| {
            let p = pose7(&b.pose);
            [
                p[0], p[1], p[2], p[3], p[4], p[5], p[6], b.half.x, b.half.y, b.half.z,
            ]
        })
        .collect()
}

/// A dictionary kept in wasm memory.
#[wasm_bindgen]
pub struct Dict {
    pub(crate) dict: Dictionary,
}

impl Dict {
    /// JSON when the bytes start with `{` (after white space), postcard otherwise.
    pub(crate) fn parse_impl(bytes: &[u8], name: &str) -> Result<Dict, Error> {
        check_size(bytes, name)?;
        let json = bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{');
        let dict = if json {
            let s = core::str::from_utf8(bytes)
                .map_err(|e| Error::format(format!("dictionary JSON is not UTF-8: {e}")))?;
            Dictionary::from_json(s)
        } else {
            Dictionary::from_postcard(bytes)
        }
        .map_err(|e| e.context(name))?;
        Ok(Dict { dict })
    }

    pub(crate) fn summary_value(&self) -> Value {
        let d = &self.dict;
        let protos: Vec<Value> = d
            .prototypes
            .iter()
            .map(|p| {
                let b = Aabb::from_points(&p.points);
                json!({
                    "id": p.id,
                    "preshape": p.preshape,
                    "grip": p.grip,
                    "opening": p.opening,
                    "points": p.points.len(),
                    "bounds": [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z],
                    "wrist_in_part": pose7(&p.grasp.wrist_in_part),
                    "finger_boxes": boxes10(&p.finger_boxes),
                    "provenance": p.provenance,
                })
            })
            .collect();
        let emb: Vec<Value> = d
            .embeddings
            .iter()
            .map(|e| json!({"preshape": e.preshape, "grip": e.grip, "opening": e.opening, "group": e.group(), "candidates": e.candidates, "coords": e.coords, "labels": e.labels, "k": e.k, "eigenvalues": e.eigenvalues}))
            .collect();
        json!({
            "format": d.format,
            "version": d.version,
            "sigma": d.sigma,
            "prototypes": protos,
            "candidates": d.candidates,
            "embeddings": emb,
        })
    }

    fn proto(&self, i: usize) -> Result<&protograsp::dictionary::Prototype, Error> {
        self.dict.prototypes.get(i).ok_or_else(|| {
            Error::param(format!(
                "prototype index {i} out of range (the dictionary has {})",
                self.dict.prototypes.len()
            ))
        })
    }
}

#[wasm_bindgen]
impl Dict {
    /// Read a dictionary file (JSON or postcard, told apart by the first byte), checking its
    /// format tag and version.
    pub fn parse(bytes: &[u8], name: &str) -> Result<Dict, JsError> {
        Dict::parse_impl(bytes, name).map_err(err)
    }
    /// The dictionary as JSON (as `protograsp learn` writes it).
    #[wasm_bindgen(js_name = toJson)]
    pub fn to_json(&self) -> String {
        self.dict.to_json()
    }
    /// The dictionary as postcard bytes.
    #[wasm_bindgen(js_name = toPostcard)]
    pub fn to_postcard(&self) -> Result<Vec<u8>, JsError> {
        self.dict.to_postcard().map_err(err)
    }
    /// Everything but the point sets and the dissimilarity matrices, as JSON: prototypes
    /// (`id`, `preshape`, `points` count, `bounds`, `wrist_in_part` as `[x,y,z,qw,qx,qy,qz]`,
    /// `finger_boxes` as 10 numbers per box, `provenance`), `candidates`, `embeddings`.
    pub fn summary(&self) -> String {
        self.summary_value().to_string()
    }
    /// Number of prototypes.
    #[wasm_bindgen(getter)]
    pub fn length(&self) -> usize {
        self.dict.prototypes.len()
    }
    /// Surface points of prototype `i` in its part frame.
    pub fn points(&self, i: usize) -> Result<Vec<f32>, JsError> {
        self.proto(i).map(|p| flat(&p.points)).map_err(err)
    }
    /// Unit normals of prototype `i`.
    pub fn normals(&self, i: usize) -> Result<Vec<f32>, JsError> {
        self.proto(i).map(|p| flat(&p.normals)).map_err(err)
    }
}
