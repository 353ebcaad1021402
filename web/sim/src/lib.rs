//! The page's "simulate" button: the simulator's rigid-body grading ([`protograsp_grade`],
//! rapier3d) of a planned grasp, as a second WebAssembly module that the page loads only when
//! the button is first pressed (the first paint and the initial bundle stay those of
//! `protograsp-web`).
//!
//! * [`task`]: the [`GraspTask`](protograsp_grade::GraspTask) of a plan's motion, sampled the
//!   way the simulator's engine judge samples the executed arm;
//! * [`object`]: what is simulated: the true mesh when the page knows it (a rendered scene),
//!   else the planner's completed object from the snapshot;
//! * [`simulate_mesh`] (`simulateMesh`) and [`simulate_completed`] (`simulateCompleted`): task
//!   and grade in one call, returning [`Simulation`] as JSON (the grade as
//!   [`protograsp_grade::grade`] returns it, and the object's and palm's poses over time in
//!   the robot base frame for drawing).
//!
//! Every export has a plain Rust twin (`*_impl`) returning [`protograsp::Error`]; the native
//! test `mug_grade` grades the shipped mug plan with it and records the grade the page must
//! show (`web/tests/data/mug_grade.json`).

pub mod object;
pub mod task;

use protograsp::geometry::Pose;
use protograsp::kinematics::Chain;
use protograsp::plan::PlanOptions;
use protograsp::{Error, ErrorKind, Result};
use protograsp_grade::{grade, Grade, GradeParams, GraspTask, Hand, Phase};
use serde::{Deserialize, Serialize};
use task::Execution;
use wasm_bindgen::prelude::*;

/// `[x, y, z, qw, qx, qy, qz]` of a pose.
pub fn pose7(p: &Pose) -> [f64; 7] {
    [p.t.x, p.t.y, p.t.z, p.r.w, p.r.x, p.r.y, p.r.z]
}

/// A pose from `[x, y, z, qw, qx, qy, qz]`; `what` names it in the error.
pub fn pose_from(v: &[f64], what: &str) -> Result<Pose> {
    if v.len() != 7 {
        return Err(Error::new(
            ErrorKind::Mismatch,
            format!(
                "{what}: a pose is 7 numbers [x, y, z, qw, qx, qy, qz], got {}",
                v.len()
            ),
        ));
    }
    Pose::try_from_parts([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]]).map_err(|e| e.context(what))
}

/// One drawn instant of a simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Seconds from the start of the simulated approach (negative while the object settles).
    pub t: f64,
    /// Phase.
    pub phase: Phase,
    /// The object frame in the robot base frame.
    pub object: [f64; 7],
    /// The palm (`sdh_palm_link`) in the robot base frame: the approach's samples, then the
    /// grasp pose at the simulated palm height (the shake's 1 cm sideways motion is not
    /// recorded by the grade's trace and not drawn).
    pub palm: [f64; 7],
}

/// What the page shows of a simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Simulation {
    /// `"mesh"` (the true object) or `"completed"` (the planner's estimate from the snapshot).
    pub object: String,
    /// In words, what was simulated.
    pub note: String,
    /// The engine's grade.
    pub grade: Grade,
    /// Approach samples simulated (near the object and the table).
    pub approach_samples: usize,
    /// The object's and palm's poses over the grade's trace.
    pub frames: Vec<Frame>,
    /// The simulated object's points in its frame (the completed object's, for drawing;
    /// empty for a mesh, which the page already has).
    pub points: Vec<[f32; 3]>,
}

/// Grade `task` with the default [`GradeParams`] and the SDH, and the frames to draw
/// (`to_sim`: base frame to the simulation frame).
pub fn run(task: &GraspTask, to_sim: &Pose) -> Result<(Grade, Vec<Frame>)> {
    let hand = Hand::sdh()?;
    let g = grade(&hand, task, &GradeParams::default())?;
    let from_sim = to_sim.inverse();
    // The trace's times count from the first approach sample near the object (the engine
    // drops the far one before it), waits cut: this task's samples are evenly spaced and
    // never still, so its times are the samples' own less that sample's.
    let approach = &task.approach;
    let radius = task::object_radius(&task.object);
    let t0 = approach
        .iter()
        .find(|s| task::near(&s.palm, &task.object, radius))
        .or(approach.last())
        .map_or(0.0, |s| s.t);
    let grasp = approach.last().map(|s| s.palm).unwrap_or(Pose::IDENTITY);
    let frames = g
        .trace
        .iter()
        .map(|p| {
            let palm = if p.t <= 0.0 {
                approach.first().map_or(grasp, |s| s.palm)
            } else if let Some(s) = approach.iter().find(|s| s.t - t0 >= p.t - 1e-9) {
                s.palm
            } else {
                let mut g = grasp;
                g.t.z = p.palm_z;
                g
            };
            Frame {
                t: p.t,
                phase: p.phase,
                object: pose7(&from_sim.mul_pose(&palm.mul_pose(&p.in_palm))),
                palm: pose7(&from_sim.mul_pose(&palm)),
            }
        })
        .collect();
    Ok((g, frames))
}

fn execution(json: &str) -> Result<Execution> {
    serde_json::from_str(json).map_err(|e| {
        Error::new(
            ErrorKind::Format,
            format!("execution: expected {{\"grasp\": ..., \"motion\": ...}} JSON: {e}"),
        )
    })
}

/// The simulation of `exec_json` (`{"grasp", "motion"}`, see [`Execution`]) from joints
/// `start` on the mesh `mesh` (file bytes named `mesh_name`, with an optional convex
/// decomposition) at `pose` (base frame, table `z = 0`) with `mass` and `friction`.
#[allow(clippy::too_many_arguments)]
pub fn simulate_mesh_impl(
    exec_json: &str,
    start: Option<&[f64]>,
    mesh: &[u8],
    mesh_name: &str,
    collision: Option<(&[u8], &str)>,
    pose: &[f64],
    mass: f64,
    friction: f64,
) -> Result<Simulation> {
    let exec = execution(exec_json)?;
    let m = protograsp::io::read_mesh(mesh, mesh_name).map_err(|e| e.context(mesh_name))?;
    let c = collision
        .map(|(b, n)| protograsp::io::read_mesh(b, n).map_err(|e| e.context(n)))
        .transpose()?;
    let pose = pose_from(pose, "object pose")?;
    let o = object::mesh_object(&m, c.as_ref(), &pose, mass, friction)?;
    let arm = Chain::iiwa7()?;
    let task = task::grasp_task(
        &arm,
        &protograsp::plan::start_joints(start)?,
        &exec,
        o,
        &Pose::IDENTITY,
    )?;
    let (grade, frames) = run(&task, &Pose::IDENTITY)?;
    Ok(Simulation {
        object: "mesh".into(),
        note: format!(
            "the true object ({mesh_name}{}, {mass} kg, friction {friction})",
            if c.is_some() {
                ", its convex decomposition"
            } else {
                ", its convex hull"
            }
        ),
        grade,
        approach_samples: task.approach.len(),
        frames,
        points: Vec::new(),
    })
}

/// The simulation of `exec_json` from joints `start` on the planner's completed object of the
/// snapshot (PCD/PLY bytes named `name`, camera pose as for planning), with the planner's
/// priors for mass and friction, in the snapshot's table frame.
pub fn simulate_completed_impl(
    exec_json: &str,
    start: Option<&[f64]>,
    snapshot: &[u8],
    name: &str,
    camera_pose: Option<&[f64]>,
) -> Result<Simulation> {
    let exec = execution(exec_json)?;
    let cloud = protograsp::io::read_cloud(snapshot, name).map_err(|e| e.context(name))?;
    let camera = camera_pose
        .map(|p| pose_from(p, "camera pose"))
        .transpose()?;
    let scene = protograsp::fit::prepare_snapshot(&cloud, camera, &Default::default())
        .map_err(|e| e.context(name))?;
    let priors = PlanOptions::default().priors;
    let (o, to_table) = object::perceived_object(&scene, &exec.grasp, &priors)?;
    // Drawn subsampled: the page needs the shape, not every pixel.
    let step = (o.parts[0].len() / 4000).max(1);
    let points = o.parts[0]
        .iter()
        .step_by(step)
        .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
        .collect();
    let arm = Chain::iiwa7()?;
    let task = task::grasp_task(
        &arm,
        &protograsp::plan::start_joints(start)?,
        &exec,
        o,
        &to_table,
    )?;
    let (grade, frames) = run(&task, &to_table)?;
    Ok(Simulation {
        object: "completed".into(),
        note: format!(
            "the planner's completed object from the snapshot (seen points mirrored, one convex hull; prior mass {} kg, friction {}): the true object is unknown",
            priors.mass, priors.friction
        ),
        grade,
        approach_samples: task.approach.len(),
        frames,
        points,
    })
}

fn js(r: Result<Simulation>) -> std::result::Result<String, JsError> {
    r.and_then(|s| serde_json::to_string(&s).map_err(|e| Error::format(e.to_string())))
        .map_err(|e| JsError::new(&e.to_string()))
}

#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(js_namespace = console, js_name = error)]
    fn console_error(s: &str);
}

/// Route Rust panics (bugs, never input) to the console before the trap.
#[wasm_bindgen(start)]
pub fn start() {
    std::panic::set_hook(Box::new(|info| {
        console_error(&format!("protograsp-web-sim panicked: {info}"))
    }));
}

/// Simulate a planned grasp on the true object: `exec` the JSON `{"grasp", "motion"}` of a
/// plan (or of a candidate), `start` the arm's joints when the plan started (null: the
/// simulator's start pose), the mesh's bytes and name, its convex decomposition (null: the
/// mesh's convex hull), its pose `[x, y, z, qw, qx, qy, qz]` (base frame, table `z = 0`),
/// mass (kg) and friction. Returns the [`Simulation`] JSON.
#[wasm_bindgen(js_name = simulateMesh)]
#[allow(clippy::too_many_arguments)]
pub fn simulate_mesh(
    exec: &str,
    start: Option<Vec<f64>>,
    mesh: &[u8],
    mesh_name: &str,
    collision: Option<Vec<u8>>,
    collision_name: &str,
    pose: Vec<f64>,
    mass: f64,
    friction: f64,
) -> std::result::Result<String, JsError> {
    js(simulate_mesh_impl(
        exec,
        start.as_deref(),
        mesh,
        mesh_name,
        collision.as_deref().map(|b| (b, collision_name)),
        &pose,
        mass,
        friction,
    ))
}

/// Simulate a planned grasp on the planner's completed object of the snapshot (bytes and
/// name, camera pose as for planning): see [`simulate_completed_impl`]. Returns the
/// [`Simulation`] JSON.
#[wasm_bindgen(js_name = simulateCompleted)]
pub fn simulate_completed(
    exec: &str,
    start: Option<Vec<f64>>,
    snapshot: &[u8],
    name: &str,
    camera_pose: Option<Vec<f64>>,
) -> std::result::Result<String, JsError> {
    js(simulate_completed_impl(
        exec,
        start.as_deref(),
        snapshot,
        name,
        camera_pose.as_deref(),
    ))
}

#[cfg(test)]
mod tests;
