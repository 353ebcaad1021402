//! Planning in the browser: `protograsp::plan::plan` on a snapshot, the same call and options
//! as `protograsp grasp` (its `--json` prints the same `choice` text byte for byte).

use crate::dict::Dict;
use crate::err;
use crate::fit::{camera, snapshot};
use crate::progress::Guard;
use protograsp::plan::{plan, PlanOptions, Robot};
use protograsp::progress::Progress;
use protograsp::wire::DOF;
use protograsp::Error;
use wasm_bindgen::prelude::*;

/// The joints the plan starts from when the page is not told the robot's: the simulator's
/// start pose (`protograsp::kinematics::HOME`), which `protograsp grasp` reads from a fresh
/// simulator.
pub const START: [f64; DOF] = protograsp::kinematics::HOME;

/// The object to grasp from `[x, y, z]` (base frame, metres): what `protograsp plan --target
/// x,y,z` and `grasp --target` pass as [`PlanOptions::target`] (the planner refuses a point
/// that is not finite).
pub fn target_point(target: Option<&[f64]>) -> Result<Option<[f64; 3]>, Error> {
    target
        .map(|t| {
            <[f64; 3]>::try_from(t).map_err(|_| {
                Error::param(format!(
                    "target: expected 3 numbers x, y, z, got {}",
                    t.len()
                ))
            })
        })
        .transpose()
}

/// The `serde_json` text of the [`protograsp::plan::GraspChoice`] for a snapshot (PCD/PLY
/// bytes named `name`), a dictionary (JSON or postcard) and a camera pose, with the default
/// [`PlanOptions`] at `seed`, starting from `start` (default [`START`]), on the segmented
/// object nearest `target` when given (as `protograsp plan --target`).
#[allow(clippy::too_many_arguments)]
pub fn plan_impl(
    cloud_bytes: &[u8],
    name: &str,
    dict_bytes: &[u8],
    camera_pose: Option<Vec<f64>>,
    seed: u64,
    start: Option<Vec<f64>>,
    target: Option<Vec<f64>>,
    progress: &dyn Progress,
) -> Result<String, Error> {
    let target = target_point(target.as_deref())?;
    let dict = Dict::parse_impl(dict_bytes, "dictionary")?.dict;
    let cloud = snapshot(cloud_bytes, name)?;
    let scene =
        protograsp::fit::prepare_snapshot(&cloud, camera(camera_pose)?, &Default::default())
            .map_err(|e| e.context(name))?;
    let robot = Robot::iiwa7_sdh()?;
    let opts = PlanOptions {
        seed,
        target,
        ..PlanOptions::default()
    };
    let choice = plan(
        &scene,
        &dict,
        &robot,
        &protograsp::plan::start_joints(start.as_deref())?,
        &opts,
        progress,
    )
    .map_err(|e| e.context(name))?;
    serde_json::to_string(&choice).map_err(|e| Error::format(e.to_string()))
}

/// Plan a grasp as the robot will execute it (`protograsp::plan::plan`: fit, preview of every
/// candidate, choice, motion): returns the `GraspChoice` JSON, the text `protograsp grasp
/// --json` prints under `"choice"` for the same files, camera pose and seed. `start`: the
/// arm's joints now (null: [`START`]). `target`: `[x, y, z]`, a point near the object to
/// grasp (null: any object; `protograsp plan --target`). `progress(stage, done, total)`
/// cancels by returning true.
#[allow(clippy::too_many_arguments)]
#[wasm_bindgen(js_name = planGrasp)]
pub fn plan_grasp(
    cloud_bytes: &[u8],
    name: &str,
    dict: &[u8],
    camera_pose: Option<Vec<f64>>,
    seed: u64,
    start: Option<Vec<f64>>,
    target: Option<Vec<f64>>,
    progress: Option<js_sys::Function>,
) -> Result<String, JsError> {
    let g = Guard::new(progress);
    plan_impl(
        cloud_bytes,
        name,
        dict,
        camera_pose,
        seed,
        start,
        target,
        g.progress(),
    )
    .map_err(err)
}
