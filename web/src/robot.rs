//! The KUKA iiwa arm and the Schunk SDH hand, for drawing: link poses by forward kinematics,
//! hand boxes at a preshape or along the closing motion, inverse kinematics of a wrist pose,
//! and the URDF visuals (mesh file and placement per link).

use crate::dict::boxes10;
use crate::err;
use crate::geometry::pose7;
use protograsp::geometry::{DQuat, DVec3, Pose};
use protograsp::grasp::Preshape;
use protograsp::kinematics::chain::IIWA7_URDF;
use protograsp::kinematics::sdh::{Sdh, SDH_URDF};
use protograsp::kinematics::urdf::{Geometry as Shape, Urdf};
use protograsp::kinematics::{Chain, IkOptions, FLANGE_TO_PALM};
use protograsp::{Error, ErrorKind};
use serde_json::{json, Value};
use std::sync::OnceLock;
use wasm_bindgen::prelude::*;

pub(crate) fn sdh() -> Result<&'static Sdh, Error> {
    static S: OnceLock<Result<Sdh, Error>> = OnceLock::new();
    S.get_or_init(Sdh::new).as_ref().map_err(Clone::clone)
}

pub(crate) fn arm() -> Result<&'static Chain, Error> {
    static A: OnceLock<Result<Chain, Error>> = OnceLock::new();
    A.get_or_init(Chain::iiwa7).as_ref().map_err(Clone::clone)
}

/// A pose from `[x, y, z, qw, qx, qy, qz]`.
pub(crate) fn pose_from(v: &[f64]) -> Result<Pose, Error> {
    if v.len() != 7 {
        return Err(Error::new(
            ErrorKind::Mismatch,
            format!(
                "a pose is 7 numbers [x, y, z, qw, qx, qy, qz], got {}",
                v.len()
            ),
        ));
    }
    Pose::try_from_parts([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
}

pub(crate) fn preshape(s: &str) -> Result<Preshape, Error> {
    Preshape::parse(s)
}

fn flat_poses(p: &[Pose]) -> Vec<f64> {
    p.iter().flat_map(pose7).collect()
}

pub(crate) fn arm_info_impl() -> Result<Value, Error> {
    let a = arm()?;
    let joints: Vec<Value> = a
        .joints()
        .iter()
        .map(|j| json!({"name": j.name, "lower": j.lower, "upper": j.upper, "link": j.link}))
        .collect();
    Ok(json!({
        "base": a.base(),
        "tip": a.tip(),
        "joints": joints,
        "links": a.link_names(),
        "flange_to_palm": pose7(&FLANGE_TO_PALM),
        "mid": a.mid_configuration(),
        // The joints plans start from when the page is not told the robot's (plan::START).
        "home": crate::plan::START,
    }))
}

/// The closing joints of `preshape` at `s` from `opening` (default: the standard opening).
fn closing(
    h: &Sdh,
    preshape: &str,
    s: f64,
    opening: Option<f64>,
) -> Result<Vec<(&'static str, f64)>, Error> {
    let o = opening.unwrap_or(protograsp::kinematics::sdh::DEFAULT_OPENING);
    h.closing_joints_from(self::preshape(preshape)?, o, s)
}

pub(crate) fn hand_link_poses_impl(
    preshape: &str,
    s: f64,
    opening: Option<f64>,
) -> Result<Value, Error> {
    let h = sdh()?;
    let j = closing(h, preshape, s, opening)?;
    let poses = h.link_poses(&j)?;
    let joints: serde_json::Map<String, Value> =
        j.iter().map(|(n, v)| (n.to_string(), json!(v))).collect();
    Ok(json!({
        "links": poses.iter().map(|(n, p)| json!({"link": n, "pose": pose7(p)})).collect::<Vec<_>>(),
        "joints": joints,
    }))
}

pub(crate) fn hand_boxes_impl(
    preshape: &str,
    s: f64,
    opening: Option<f64>,
) -> Result<Vec<f64>, Error> {
    let h = sdh()?;
    let j = closing(h, preshape, s, opening)?;
    let mut boxes = vec![h.palm_box()];
    boxes.extend(h.boxes_at(&j)?.into_iter().map(|(_, b)| b));
    Ok(boxes10(&boxes))
}

pub(crate) fn arm_ik_impl(
    wrist: &[f64],
    preferred: Option<Vec<f64>>,
    seed: u64,
) -> Result<Vec<f64>, Error> {
    let a = arm()?;
    let flange = pose_from(wrist)?.mul_pose(&FLANGE_TO_PALM.inverse());
    let opts = IkOptions {
        seed,
        ..Default::default()
    };
    Ok(a.inverse(&flange, preferred.as_deref(), &opts)?.q)
}

fn visuals(urdf: &Urdf) -> Value {
    let mut out = serde_json::Map::new();
    for l in &urdf.links {
        let v: Vec<Value> = l
            .visuals
            .iter()
            .map(|s| {
                let (kind, extra) = match &s.geometry {
                    Shape::Mesh { filename, scale } => {
                        let base = filename.rsplit('/').next().unwrap_or(filename);
                        ("mesh", json!({"mesh": base, "path": filename, "scale": [scale.x, scale.y, scale.z]}))
                    }
                    Shape::Box { size } => ("box", json!({"size": [size.x, size.y, size.z]})),
                    Shape::Cylinder { radius, length } => ("cylinder", json!({"radius": radius, "length": length})),
                    Shape::Sphere { radius } => ("sphere", json!({"radius": radius})),
                };
                json!({"kind": kind, "origin": pose7(&s.origin), "shape": extra})
            })
            .collect();
        out.insert(l.name.clone(), Value::Array(v));
    }
    Value::Object(out)
}

pub(crate) fn robot_visuals_impl() -> Result<Value, Error> {
    let iiwa = Urdf::parse(IIWA7_URDF)?;
    let hand = Urdf::parse(SDH_URDF)?;
    Ok(json!({"arm": visuals(&iiwa), "hand": visuals(&hand)}))
}

/// The arm: `{"base", "tip", "joints": [{name, lower, upper, link}], "links": [...],
/// "flange_to_palm": [7], "mid": [q]}` (JSON).
#[wasm_bindgen(js_name = armInfo)]
pub fn arm_info() -> Result<String, JsError> {
    arm_info_impl().map(|v| v.to_string()).map_err(err)
}

/// Poses `[x, y, z, qw, qx, qy, qz]` (concatenated) of the arm's links (`armInfo().links`:
/// base, each joint's child, the flange) in the base frame at joint positions `q` (radians).
#[wasm_bindgen(js_name = armLinkPoses)]
pub fn arm_link_poses(q: &[f64]) -> Result<Vec<f64>, JsError> {
    arm()
        .and_then(|a| a.link_poses(q))
        .map(|p| flat_poses(&p))
        .map_err(err)
}

/// Joint positions putting the hand frame `sdh_palm_link` at `wrist` (7 numbers, base
/// frame), near `preferred` when given. Errors when out of reach.
#[wasm_bindgen(js_name = armIk)]
pub fn arm_ik(wrist: &[f64], preferred: Option<Vec<f64>>, seed: u64) -> Result<Vec<f64>, JsError> {
    arm_ik_impl(wrist, preferred, seed).map_err(err)
}

/// Hand link poses in the palm frame along the closing motion of `preshape` (`s` = 0: the
/// preshape, 1: closed) from the fingers opened `opening` radians (default: the standard 30
/// degrees): `{"links": [{link, pose: [7]}], "joints": {name: angle}}` (JSON).
#[wasm_bindgen(js_name = handLinkPoses)]
pub fn hand_link_poses(preshape: &str, s: f64, opening: Option<f64>) -> Result<String, JsError> {
    hand_link_poses_impl(preshape, s, opening)
        .map(|v| v.to_string())
        .map_err(err)
}

/// The palm box then the nine finger boxes (knuckle, proximal, distal of finger 1, finger 2,
/// thumb) in the palm frame at closing `s` from `opening` (as [`hand_link_poses`]): 10 numbers
/// per box `[cx, cy, cz, qw, qx, qy, qz, hx, hy, hz]`.
#[wasm_bindgen(js_name = handBoxes)]
pub fn hand_boxes(preshape: &str, s: f64, opening: Option<f64>) -> Result<Vec<f64>, JsError> {
    hand_boxes_impl(preshape, s, opening).map_err(err)
}

/// The URDF visuals of both robots: `{"arm": {link: [shape]}, "hand": {link: [shape]}}` where
/// a shape is `{"kind": "mesh"|"box"|..., "origin": [7], "shape": {...}}` (JSON).
#[wasm_bindgen(js_name = robotVisuals)]
pub fn robot_visuals() -> Result<String, JsError> {
    robot_visuals_impl().map(|v| v.to_string()).map_err(err)
}

/// Compose two poses given as 7 numbers each: `a * b`.
#[wasm_bindgen(js_name = composePoses)]
pub fn compose_poses(a: &[f64], b: &[f64]) -> Result<Vec<f64>, JsError> {
    let (a, b) = (pose_from(a).map_err(err)?, pose_from(b).map_err(err)?);
    Ok(pose7(&a.mul_pose(&b)).to_vec())
}

/// A hand orientation `[qw, qx, qy, qz]` from an approach direction (hand +z) and a closing
/// axis (hand +x, made orthogonal to the approach).
#[wasm_bindgen(js_name = handRotation)]
pub fn hand_rotation(approach: &[f64], closing: &[f64]) -> Result<Vec<f64>, JsError> {
    let v = |a: &[f64]| -> Result<DVec3, Error> {
        match a {
            [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
            _ => Err(Error::new(ErrorKind::Mismatch, "a direction is 3 numbers")),
        }
    };
    let r: DQuat =
        protograsp::teach::hand_rotation(v(approach).map_err(err)?, v(closing).map_err(err)?)
            .map_err(err)?;
    Ok(vec![r.w, r.x, r.y, r.z])
}
