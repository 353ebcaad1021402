//! `protograsp evaluate`: the paper's experiment (Table I) in simulation.
//!
//! Learn the dictionary on the shipped demos (or load one), then for every scene of a scene
//! file (novel objects at varied poses on the table): render a Kinect-like snapshot, plan
//! ([`fit_snapshot`]), and execute the plan on an in-process robot, the firmware-sim
//! controller with a [`SimRobot`] whose grasps a [`PhysicsJudge`] decides, driven through the
//! real wire protocol ([`Client`] over [`MemLink`], an in-memory link on a virtual clock, so
//! every command goes through frames, sessions and the controller's validation). Print
//! Table I: firm, loose, failure, success rate with a 95 % Wilson interval, and time per grasp.

use crate::robot_cmd::{execute, outcome_name, ExecOptions};
use firmware_sim::controller::{Config, Controller};
use firmware_sim::host::engine::{EngineJudge, EngineReport, Grading};
use firmware_sim::host::judge::{GraspReport, JudgeParams, PhysicsJudge};
use firmware_sim::host::physics::contact::{
    box_name, hand_boxes, hand_joints, open_hand_collision, Collision, Stall, FINGER_NAMES,
};
use firmware_sim::sim::SimRobot;
use firmware_sim::Port;
use protograsp::dictionary::Dictionary;
use protograsp::fit::GraspPlan;
use protograsp::progress::{Progress, Silent};
use protograsp::render::{render, Camera, Intrinsics, Placed, RenderOptions, Table};
use protograsp::wire::client::{Client, ClientConfig, Link};
use protograsp::wire::GraspOutcome;
use protograsp::{Error, ErrorKind, Pose, TriMesh};
use serde::Deserialize;
use std::collections::{BTreeMap, VecDeque};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The simulated robot's controller type.
pub type SimCtl = Controller<SimRobot<EngineJudge>>;

/// An in-memory link to an in-process controller on a virtual clock: every write (one request
/// frame) advances the controller's time by `step` and runs the control cycles due, then
/// hands the bytes to the controller's [`Port`]; replies are read back from a buffer.
pub struct MemLink {
    ctl: SimCtl,
    port: Port,
    now_us: u64,
    step_us: u64,
    rx: VecDeque<u8>,
}

impl MemLink {
    /// A link to `ctl` advancing `step` of robot time per request.
    pub fn new(ctl: SimCtl, step: Duration) -> MemLink {
        MemLink {
            ctl,
            port: Port::new(),
            now_us: 0,
            step_us: u64::try_from(step.as_micros()).unwrap_or(5_000).max(1),
            rx: VecDeque::new(),
        }
    }
    /// The controller.
    pub fn controller(&self) -> &SimCtl {
        &self.ctl
    }
}

impl Read for MemLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.rx.is_empty() {
            return Err(io::ErrorKind::WouldBlock.into());
        }
        let n = buf.len().min(self.rx.len());
        for (b, v) in buf.iter_mut().zip(self.rx.drain(..n)) {
            *b = v;
        }
        Ok(n)
    }
}

impl Write for MemLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.now_us = self.now_us.saturating_add(self.step_us);
        self.ctl.tick(self.now_us);
        let rx = &mut self.rx;
        self.port
            .receive(&mut self.ctl, buf, |r| rx.extend(r.iter().copied()));
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Link for MemLink {
    fn set_read_timeout(&mut self, _: Duration) -> io::Result<()> {
        Ok(())
    }
}

fn default_one() -> f64 {
    1.0
}

/// One scene of a scene file.
#[derive(Debug, Clone, Deserialize)]
pub struct SceneSpec {
    /// Name.
    pub name: String,
    /// Object mesh, relative to the scene file.
    pub object: String,
    /// Collision mesh (convex parts) for the independent physics check, relative to the scene
    /// file.
    #[serde(default)]
    pub collision: Option<String>,
    /// Uniform scale applied to the mesh (KIT scans are stored rescaled).
    #[serde(default = "default_one")]
    pub scale: f64,
    /// Skip the scene when the mesh is missing (meshes that may not be vendored).
    #[serde(default)]
    pub optional: bool,
    /// Object pose in the base frame: tx,ty,tz,qw,qx,qy,qz (of the scaled mesh).
    pub pose: [f64; 7],
    /// Mass, kg.
    pub mass: f64,
    /// Friction coefficient against the finger pads.
    pub friction: f64,
    /// Camera optical frame in the base frame: tx,ty,tz,qw,qx,qy,qz.
    pub camera_pose: [f64; 7],
    /// Free text.
    #[serde(default)]
    pub note: String,
    /// Benchmark split (`dev`, `test`; generated scenes): defaults to the file's `split`,
    /// else the file's name.
    #[serde(default)]
    pub split: Option<String>,
    /// Object name for per-object rows (defaults to the mesh file's stem).
    #[serde(default)]
    pub object_name: Option<String>,
    /// Other objects on the table (rendered into the snapshot; not graded).
    #[serde(default)]
    pub others: Vec<OtherObject>,
    /// The generator's rendered snapshot (PCD, relative to the scene file), if written;
    /// `evaluate` renders its own with the run's seed.
    #[serde(default)]
    pub snapshot: Option<String>,
    /// The generator's seed of this scene: a run's render and fit seed derives from it (and
    /// the run's seed), so a scene is graded the same whichever files, splits or limits it is
    /// evaluated with. Without it (hand-written scenes), from the scene's name.
    #[serde(default)]
    pub render_seed: Option<u64>,
}

/// Another object of a scene (clutter around the target).
#[derive(Debug, Clone, Deserialize)]
pub struct OtherObject {
    /// Name.
    #[serde(default)]
    pub object_name: String,
    /// Mesh, relative to the scene file.
    pub object: String,
    /// Uniform scale.
    #[serde(default = "default_one")]
    pub scale: f64,
    /// Pose: tx,ty,tz,qw,qx,qy,qz.
    pub pose: [f64; 7],
    /// Mass, kg.
    #[serde(default)]
    pub mass: f64,
}

impl SceneSpec {
    /// The object's name for per-object rows.
    pub fn object_label(&self) -> String {
        self.object_name.clone().unwrap_or_else(|| {
            Path::new(&self.object)
                .file_stem()
                .map_or_else(|| self.object.clone(), |s| s.to_string_lossy().into_owned())
        })
    }
}

/// A scene file.
#[derive(Debug, Clone, Deserialize)]
pub struct SceneFile {
    /// Format version (1).
    pub version: u32,
    /// Split of every scene without its own.
    #[serde(default)]
    pub split: Option<String>,
    /// The scenes.
    pub scenes: Vec<SceneSpec>,
}

fn pose7(p: &[f64; 7], what: &str) -> Result<Pose, Error> {
    Pose::try_from_parts([p[0], p[1], p[2]], [p[3], p[4], p[5], p[6]]).map_err(|e| e.context(what))
}

/// Read a scene file.
pub fn read_scenes(path: &Path) -> Result<SceneFile, Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", path.display())))?;
    let f: SceneFile = serde_json::from_str(&text)
        .map_err(|e| Error::format(format!("{}: {e}", path.display())))?;
    if f.version != 1 {
        return Err(Error::new(
            ErrorKind::Version,
            format!(
                "{}: scene file version {}, expected 1",
                path.display(),
                f.version
            ),
        ));
    }
    for s in &f.scenes {
        if !(s.scale.is_finite() && s.scale > 0.0) {
            return Err(Error::param(format!("scene {}: scale must be > 0", s.name)));
        }
        pose7(&s.pose, &format!("scene {} pose", s.name))?;
        pose7(&s.camera_pose, &format!("scene {} camera_pose", s.name))?;
        for o in &s.others {
            if !(o.scale.is_finite() && o.scale > 0.0) {
                return Err(Error::param(format!(
                    "scene {}: scale of {} must be > 0",
                    s.name, o.object
                )));
            }
            pose7(&o.pose, &format!("scene {} pose of {}", s.name, o.object))?;
        }
    }
    let mut f = f;
    let stem = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    for s in &mut f.scenes {
        if s.split.is_none() {
            s.split = Some(f.split.clone().unwrap_or_else(|| stem.clone()));
        }
    }
    Ok(f)
}

/// A scene's meshes: the target, the others at their poses, and the target's mesh and
/// collision-mesh paths.
pub type SceneMeshes = (TriMesh, Vec<(TriMesh, Pose)>, (PathBuf, Option<PathBuf>));

/// Read the meshes of scene `s` (paths relative to `base`), scaled; `Ok(Err(why))` when an
/// optional scene's mesh is not present (skipped).
pub fn scene_meshes(s: &SceneSpec, base: &Path) -> Result<Result<SceneMeshes, String>, Error> {
    let path = resolve(base, &s.object);
    let collision = s
        .collision
        .as_ref()
        .map(|c| resolve(base, c))
        .filter(|p| p.exists());
    let missing = std::iter::once(path.clone())
        .chain(s.others.iter().map(|x| resolve(base, &x.object)))
        .find(|p| !p.exists());
    if let (Some(m), true) = (missing, s.optional) {
        return Ok(Err(format!("{} not present", m.display())));
    }
    let mut mesh = protograsp::io::read_mesh_file(&path)
        .map_err(|e| e.context(format!("scene {}", s.name)))?;
    mesh.scale(s.scale);
    let mut others = Vec::new();
    for x in &s.others {
        let p = resolve(base, &x.object);
        let mut m = protograsp::io::read_mesh_file(&p)
            .map_err(|e| e.context(format!("scene {}", s.name)))?;
        m.scale(x.scale);
        others.push((m, pose7(&x.pose, "pose")?));
    }
    Ok(Ok((mesh, others, (path, collision))))
}

/// The result of one scene.
#[derive(Debug, Clone)]
pub struct SceneResult {
    /// Scene name.
    pub name: String,
    /// Run of the scene list ([`EvalOptions::trials`]).
    pub trial: u64,
    /// Outcome.
    pub outcome: GraspOutcome,
    /// Why (judge's reason, planner's or executor's error).
    pub reason: String,
    /// Cause category for the summary.
    pub cause: String,
    /// The plan.
    pub plan: Option<GraspPlan>,
    /// Pre-grasp distance and every move's joint target, when executed.
    pub approach: Option<(f64, Vec<[f64; 7]>)>,
    /// The executor's notes.
    pub log: Vec<String>,
    /// Seconds for planning and executing.
    pub seconds: f64,
    /// Seconds of the planning call alone (fit, preview, choice, motion).
    pub plan_seconds: f64,
    /// The judge's report.
    pub report: Option<GraspReport>,
    /// Whether the open hand at the planned grasp pose itself meets the true object or the
    /// table (the snapshot showed only one side): diagnostics.
    pub at_plan: Option<Collision>,
    /// The rigid-body engine's grade of the executed grasp (protograsp-grade), reported
    /// beside the quasi-static judge's outcome.
    pub engine: Option<EngineReport>,
    /// Other candidates executed and graded by the engine (`--grade-candidates`).
    pub candidates: Vec<GradedCandidate>,
    /// Every candidate's preview (with `--grade-candidates`): what the graded ones are
    /// compared with.
    pub previews: Vec<protograsp::plan::Candidate>,
    /// [`closing_features`] of each of `previews` (with `--grade-candidates`).
    pub features: Vec<serde_json::Value>,
    /// Mesh paths, scale, pose, mass, friction (for the physics dump).
    pub spec: SceneSpec,
    /// Resolved object and collision mesh paths.
    pub paths: (PathBuf, Option<PathBuf>),
    /// Split (see [`SceneSpec::split`]).
    pub split: String,
    /// Object name.
    pub object: String,
    /// The executed grasp's contact patches as the preview saw them (the hand closed on the
    /// perceived object) beside the true mesh's, at the planned wrist pose: diagnostics.
    pub perceived: Vec<PerceivedPatch>,
}

/// A candidate the planner did not choose, executed anyway and graded (`--grade-candidates`).
#[derive(Debug, Clone)]
pub struct GradedCandidate {
    /// Its index in the plan's candidates.
    pub index: usize,
    /// Whether the execution went through (why not, when not).
    pub executed: Result<(), String>,
    /// The engine's grade.
    pub engine: Option<EngineReport>,
}

/// One link's contact patch on the perceived object, and the true mesh's normal under the
/// same link when the hand closed at the same wrist pose touches the mesh there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerceivedPatch {
    /// Finger (0 finger 1, 1 finger 2, 2 thumb).
    pub finger: usize,
    /// Link name.
    pub link: &'static str,
    /// Perceived samples in the patch.
    pub samples: usize,
    /// Perceived normal into the object, base frame.
    pub normal: protograsp::geometry::DVec3,
    /// The true mesh's normal into the object under the same link, base frame.
    pub true_normal: Option<protograsp::geometry::DVec3>,
}

impl PerceivedPatch {
    /// Angle between the perceived and the true normal, degrees.
    pub fn error_deg(&self) -> Option<f64> {
        self.true_normal
            .map(|t| self.normal.dot(t).clamp(-1.0, 1.0).acos().to_degrees())
    }
}

/// The perceived object `k` of `scene` as the preview models it (default priors): its table
/// frame and its quasi-static judge.
fn perceived_judge(
    scene: &protograsp::snapshot::Scene,
    k: usize,
) -> Option<(
    protograsp::geometry::Pose,
    protograsp::physics::judge::StaticsJudge,
)> {
    use protograsp::physics::judge::{JudgeParams, StaticsJudge};
    use protograsp::plan::preview::{Perceived, Priors};
    let per = Perceived::from_scene(scene, k, &Priors::default()).ok()?;
    let judge = StaticsJudge::new(per.model, JudgeParams::default()).ok()?;
    Some((per.to_table, judge))
}

/// The hand of `preshape`, opened `opening`, closed on `perceived` ([`perceived_judge`]) with
/// the arm at `grasp`: the base-frame wrist pose and the closing.
fn closed_on_perceived(
    perceived: &(
        protograsp::geometry::Pose,
        protograsp::physics::judge::StaticsJudge,
    ),
    robot: &protograsp::plan::Robot,
    grasp: &[f64; 7],
    preshape: protograsp::kinematics::Preshape,
    opening: f64,
) -> Option<(
    protograsp::geometry::Pose,
    protograsp::physics::contact::Closing,
)> {
    let (to_table, judge) = perceived;
    let wrist = robot
        .arm
        .forward(grasp)
        .ok()?
        .mul_pose(&protograsp::kinematics::FLANGE_TO_PALM);
    let seen = judge
        .close_at_opening(&to_table.mul_pose(&wrist), preshape, opening)
        .ok()?;
    Some((wrist, seen))
}

/// The patches of the hand closed at `choice`'s executed grasp on the perceived object
/// (what the preview judged), each beside the true mesh's normal under the same link
/// ([`PerceivedPatch`]); empty without an executed motion or a perceived object.
fn perceived_patches(
    scene: &protograsp::snapshot::Scene,
    truth: &protograsp::physics::contact::ObjectModel,
    choice: &protograsp::plan::GraspChoice,
    robot: &protograsp::plan::Robot,
) -> Vec<PerceivedPatch> {
    let (Some(m), Some(g)) = (&choice.motion, &choice.grasp) else {
        return Vec::new();
    };
    let Some(per) = scene
        .object_nearest(g.part_pose.t)
        .and_then(|k| perceived_judge(scene, k))
    else {
        return Vec::new();
    };
    let Some((wrist, seen)) = closed_on_perceived(&per, robot, &m.grasp, g.preshape, m.opening)
    else {
        return Vec::new();
    };
    let truth =
        protograsp::physics::contact::close_hand(truth, &robot.hand, &wrist, g.preshape, m.opening)
            .ok();
    let back = per.0.inverse();
    let mut out = Vec::new();
    for (f, fc) in seen.fingers.iter().enumerate() {
        for p in &fc.patches {
            let true_normal = truth.as_ref().and_then(|t| {
                t.fingers[f]
                    .patches
                    .iter()
                    .find(|q| q.link == p.link)
                    .map(|q| q.normal)
            });
            out.push(PerceivedPatch {
                finger: f,
                link: p.link,
                samples: p.samples,
                normal: back.transform_vector(p.normal),
                true_normal,
            });
        }
    }
    out
}

/// Diagnostics of each closed candidate's closing at its planned pose: on the perceived
/// object (fingers touching, thumb touching, the largest angle between the thumb's and a
/// finger's patch normals, the statics' squeeze and load factor, the outcome at friction 1,
/// each finger's stall closure and what stopped it, what the fingers pressing at full grip
/// leave unbalanced) and on the true mesh (the quasi-static outcome), at grip `force`.
/// Dev-scene studies of the pick (BENCHMARKS.md, sessions 18 and 24).
fn closing_features(
    scene: &protograsp::snapshot::Scene,
    truth: &protograsp::physics::contact::ObjectModel,
    choice: &protograsp::plan::GraspChoice,
    robot: &protograsp::plan::Robot,
    force: f64,
) -> Vec<serde_json::Value> {
    use protograsp::physics::judge::{JudgeParams, StaticsJudge};
    let true_judge = StaticsJudge::new(truth.clone(), JudgeParams::default()).ok();
    let per_obj: Vec<_> = (0..scene.objects.len())
        .map(|k| perceived_judge(scene, k))
        .collect();
    choice
        .candidates
        .iter()
        .map(|c| {
            let p = &c.preview;
            let (Some(m), true) = (&p.motion, p.closed()) else {
                return serde_json::Value::Null;
            };
            let Some(per) = scene
                .object_nearest(p.plan.part_pose.t)
                .and_then(|k| per_obj[k].as_ref())
            else {
                return serde_json::Value::Null;
            };
            let Some((wrist, seen)) =
                closed_on_perceived(per, robot, &m.grasp, p.plan.preshape, p.opening)
            else {
                return serde_json::Value::Null;
            };
            let judge = &per.1;
            let thumb: Vec<_> = seen.fingers[2].patches.iter().map(|q| q.normal).collect();
            let mut opp: f64 = 0.0;
            for f in 0..2 {
                for q in &seen.fingers[f].patches {
                    for t in &thumb {
                        opp = opp.max(q.normal.angle_between(*t).to_degrees());
                    }
                }
            }
            let pressing = protograsp::physics::statics::pressing_imbalance(
                &seen.contacts(),
                judge.object().com,
                core::array::from_fn(|k| {
                    protograsp::kinematics::sdh::grip_share(p.plan.preshape, k)
                }),
            );
            let (o1, _, l1) = judge.assess_outcome(&seen, force, 1.0);
            let (_, _, st) = judge.assess(&seen, force);
            let tq = true_judge.as_ref().and_then(|tj| {
                let tc = tj
                    .close_at_opening(&wrist, p.plan.preshape, p.opening)
                    .ok()?;
                let (o, _, l) = tj.assess_outcome(&tc, force, tj.object().friction);
                Some((outcome_name(o), l))
            });
            serde_json::json!({
                "fingers": seen.fingers_in_contact(),
                "thumb": !thumb.is_empty(),
                "opposition_deg": opp,
                "squeeze": st.map(|s| s.squeeze),
                "lambda": st.map(|s| s.lambda_full),
                "at_mu1": outcome_name(o1),
                "lambda_mu1": l1,
                "truth": tq.map(|t| t.0),
                "truth_lambda": tq.and_then(|t| t.1),
                "closures": seen.fingers.iter().map(|f| f.closure).collect::<Vec<_>>(),
                "stalls": seen.fingers.iter().map(|f| stall_name(f.stall)).collect::<Vec<_>>(),
                "imbalance_force": pressing.map(|m| m.force),
                "imbalance_torque_m": pressing.map(|m| m.torque),
            })
        })
        .collect()
}

/// The median, the largest and the count over 30 degrees of the perceived normals' errors
/// ([`PerceivedPatch::error_deg`]) of `results`, and how many patches had a true normal.
pub fn normal_errors<'a>(
    results: impl IntoIterator<Item = &'a SceneResult>,
) -> Option<(f64, f64, usize, usize)> {
    let mut e: Vec<f64> = results
        .into_iter()
        .flat_map(|r| r.perceived.iter().filter_map(PerceivedPatch::error_deg))
        .collect();
    if e.is_empty() {
        return None;
    }
    e.sort_by(f64::total_cmp);
    let n = e.len();
    let median = if n % 2 == 1 {
        e[n / 2]
    } else {
        0.5 * (e[n / 2 - 1] + e[n / 2])
    };
    Some((median, e[n - 1], e.iter().filter(|x| **x > 30.0).count(), n))
}

/// The preview's verdict on every candidate that closed on the perceived object (the
/// snapshot's object at the prior friction: what the planner knows), against the quasi-static
/// judge's on the true mesh at the same wrist pose and opening (the object's own friction:
/// what the planner would know with perfect perception), over the candidates whose closing
/// features `--grade-candidates` computed: counts `[preview][truth]`, each in the order firm,
/// loose, failure. None without any.
///
/// Thousands of closings per dev run, where the engine grades a few hundred executed grasps:
/// a change to what the preview perceives shows here first (BENCHMARKS.md, session 23).
pub fn preview_against_truth<'a>(
    results: impl IntoIterator<Item = &'a SceneResult>,
) -> Option<[[usize; 3]; 3]> {
    let index = |o: GraspOutcome| OUTCOME_ORDER.iter().position(|x| *x == o);
    let by_name = |n: &str| OUTCOME_ORDER.iter().position(|x| outcome_name(*x) == n);
    let mut m = [[0usize; 3]; 3];
    let mut any = false;
    for r in results {
        for (c, f) in r.previews.iter().zip(&r.features) {
            let truth = f["truth"].as_str().and_then(by_name);
            if let (Some(p), Some(t)) = (index(c.preview.outcome), truth) {
                m[p][t] += 1;
                any = true;
            }
        }
    }
    any.then_some(m)
}

/// The order of the rows and columns of [`preview_against_truth`].
pub const OUTCOME_ORDER: [GraspOutcome; 3] = [
    GraspOutcome::Firm,
    GraspOutcome::Loose,
    GraspOutcome::Failure,
];

/// Of the closings that hold on the true mesh (firm or loose), the fraction the preview calls
/// holding (recall); of those the preview calls holding, the fraction that hold on the true
/// mesh (precision); and the number of closings. From [`preview_against_truth`]'s counts.
pub fn holding_recall_precision(m: &[[usize; 3]; 3]) -> (Option<f64>, Option<f64>, usize) {
    let hold = |i: usize| OUTCOME_ORDER[i] != GraspOutcome::Failure;
    let (mut tp, mut fp, mut fneg, mut n) = (0usize, 0usize, 0usize, 0usize);
    for (p, row) in m.iter().enumerate() {
        for (t, &k) in row.iter().enumerate() {
            n += k;
            match (hold(p), hold(t)) {
                (true, true) => tp += k,
                (true, false) => fp += k,
                (false, true) => fneg += k,
                _ => {}
            }
        }
    }
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    (ratio(tp, tp + fneg), ratio(tp, tp + fp), n)
}

/// `preview_vs_truth` of `--json`: [`preview_against_truth`]'s counts with their recall and
/// precision (null without `--grade-candidates`).
fn preview_truth_json<'a>(results: impl IntoIterator<Item = &'a SceneResult>) -> serde_json::Value {
    preview_against_truth(results).map_or(serde_json::Value::Null, |m| {
        let (recall, precision, n) = holding_recall_precision(&m);
        serde_json::json!({
            "closings": n,
            "order": OUTCOME_ORDER.map(outcome_name),
            "counts_preview_by_truth": m,
            "holding_recall": recall,
            "holding_precision": precision,
        })
    })
}

/// Table I counts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Table1 {
    /// Firm grasps.
    pub firm: usize,
    /// Loose grasps.
    pub loose: usize,
    /// Failures.
    pub failure: usize,
    /// Mean seconds per grasp (plan and execution).
    pub seconds_per_grasp: f64,
}

impl Table1 {
    /// Grasps.
    pub fn n(&self) -> usize {
        self.firm + self.loose + self.failure
    }
}

/// The Wilson score interval of `k` successes in `n` trials at z = 1.96 (95 %).
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n, z) = (k as f64, n as f64, 1.959_963_984_540_054);
    let p = k / n;
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * ((p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt()) / d;
    ((c - h).max(0.0), (c + h).min(1.0))
}

fn cause_of(outcome: GraspOutcome, reason: &str) -> String {
    let r = reason;
    let c = if r.starts_with("collision on approach") {
        if r.contains("table") {
            "collision with the table on approach"
        } else if r.contains("palm") {
            "palm hit the object on approach"
        } else {
            "a finger hit the object on approach"
        }
    } else if r.starts_with("fewer than two fingers") {
        "fewer than two fingers on the object"
    } else if r.starts_with("no opposing") {
        "no opposing contacts"
    } else if r.starts_with("friction cannot") {
        "friction cannot carry the load"
    } else if r.contains("turns in the hand") {
        "object turns in the hand"
    } else if r.contains("only") && outcome == GraspOutcome::Loose {
        "below the firm margin"
    } else if r.starts_with("no grasp planned") {
        "no feasible grasp planned"
    } else if r.starts_with("no_grasp") {
        "declined: the preview expects every candidate to fail"
    } else if r.starts_with("pushed away on approach") || r.starts_with("knocked over on approach")
    {
        "pushed or knocked over on approach"
    } else if r.contains("into the table on approach") {
        "collision with the table on approach"
    } else if r.starts_with("not lifted") {
        "not lifted"
    } else if r.starts_with("dropped in the shake") {
        "dropped in the shake"
    } else if r.starts_with("moved in the hand") {
        "object moves in the hand during the lift"
    } else if r.starts_with("slid in the hand as it left the table") {
        "object slides in the hand as it leaves the table"
    } else if outcome == GraspOutcome::Firm {
        "firm"
    } else {
        "execution error"
    };
    c.to_string()
}

/// Options of [`run`].
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Scene files (a split each, or scenes naming theirs).
    pub scenes: Vec<PathBuf>,
    /// Only scenes of these splits (all when empty).
    pub splits: Vec<String>,
    /// Demo file to learn from (when no dictionary is given).
    pub demos: PathBuf,
    /// A dictionary to use instead of learning.
    pub dict: Option<PathBuf>,
    /// Only the first N scenes.
    pub limit: Option<usize>,
    /// Seed of learning, rendering, fitting and IK.
    pub seed: u64,
    /// Runs of the whole scene list (at least 1): run `t` renders and fits with seed
    /// `seed + t` (the dictionary is learned once, with `seed`). The outcome moves a lot with
    /// the seed, so one run says little.
    pub trials: u64,
    /// Execution settings.
    pub exec: ExecOptions,
    /// Which planned grasp is executed.
    pub select: Selection,
    /// Who grades the executed grasps.
    pub grading: EvalGrading,
    /// No progress bar.
    pub quiet: bool,
    /// Also execute and grade up to this many of each scene's other candidates (diagnostics
    /// of the preview; slow).
    pub grade_candidates: usize,
    /// Grade the other candidates only where the executed one did not preview as holding.
    pub grade_unheld_only: bool,
}

/// Who grades the executed grasps. The default is the rigid-body engine
/// (firmware-sim/PHYSICS.md); the quasi-static judge is the planner's own model, reported
/// beside it, never the grade unless asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum EvalGrading {
    /// The rigid-body engine (`protograsp-grade`: approach, close, lift, shake); the
    /// quasi-static judge's verdict is reported beside it.
    #[default]
    Engine,
    /// The quasi-static friction-cone judge alone (the planner's preview model; the engine is
    /// not run): faster, for comparisons.
    QuasiStatic,
}

/// Which planned grasp is executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Selection {
    /// The candidate the preview on the perceived object ranks first ([`protograsp::plan::preview`]).
    Preview,
    /// The fit's best score (the paper's rule).
    BestScore,
}

/// Which mirror plane completes the preview's perceived object
/// ([`protograsp::snapshot::complete::Completion`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Back {
    /// The prior plane (the default; the fit's `R` uses it too).
    Prior,
    /// The plane checked against the space the camera saw through (sessions 5-10).
    Checked,
}

impl From<Back> for protograsp::snapshot::complete::Completion {
    fn from(b: Back) -> Self {
        match b {
            Back::Prior => Self::Prior,
            Back::Checked => Self::Checked,
        }
    }
}

/// The evaluation's results.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Per scene.
    pub results: Vec<SceneResult>,
    /// Scenes skipped (missing optional meshes), with why.
    pub skipped: Vec<(String, String)>,
    /// The table.
    pub table: Table1,
    /// Seconds spent learning (0 with a given dictionary).
    pub learn_seconds: f64,
}

/// Learn the dictionary from a demo file with the default settings (as `protograsp learn`).
fn learn(demos: &Path, seed: u64, progress: &dyn Progress) -> Result<Dictionary, Error> {
    let text = std::fs::read_to_string(demos)
        .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", demos.display())))?;
    let set =
        protograsp::grasp::DemoSet::from_json(&text).map_err(|e| e.context(demos.display()))?;
    let base = demos.parent().map(Path::to_path_buf).unwrap_or_default();
    let meshes = crate::demos::load_meshes(&base, set.demos.iter().map(|d| d.object.as_str()))?;
    let refs: Vec<&TriMesh> = set
        .demos
        .iter()
        .filter_map(|d| meshes.get(&d.object))
        .collect();
    let sdh = protograsp::kinematics::Sdh::new()?;
    let boxes = |p, o| sdh.hand_boxes_opened(p, o);
    let params = protograsp::learn::LearnParams {
        seed,
        ..Default::default()
    };
    Ok(protograsp::learn::learn(&set.demos, &refs, &boxes, &params, progress)?.0)
}

/// The render and fit seed of scene `s` in the run seeded `run_seed`: from the scene's own
/// `render_seed` (generated scenes) or its name, never from its position in the list.
pub fn scene_seed(s: &SceneSpec, run_seed: u64) -> u64 {
    let key = s.render_seed.unwrap_or_else(|| {
        // FNV-1a of the name: stable across builds and platforms.
        s.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
    });
    protograsp::rng::Rng::stream(run_seed, &[key]).next_u64()
}

fn resolve(base: &Path, p: &str) -> PathBuf {
    base.join(p)
}

/// Where the simulated arm starts every scene: the hand pointing down with its palm 65 cm
/// above the table at (0.4, 0), clear of every object (firmware-sim's `HOME` has the fingers
/// 11 cm above the table at x = 0.6, inside tall objects placed there).
pub fn ready_joints() -> Result<[f64; 7], Error> {
    protograsp::plan::ready_joints(&protograsp::kinematics::Chain::iiwa7()?)
}

/// Where the planner is told the target of scene `s` is: the centre of its mesh's bounds at
/// its pose, as a user points at the object to pick (the planner segments and fits on its own).
pub fn scene_target(s: &SceneSpec, mesh: &TriMesh) -> Result<[f64; 3], Error> {
    let b = mesh.bounds();
    Ok(pose7(&s.pose, "pose")?
        .transform_point(0.5 * (b.min + b.max))
        .to_array())
}

/// Render scene `s` (its object `mesh` at its pose, the `others` around it, the Kinect at its
/// camera pose, sensor noise seeded by `seed`) and prepare the snapshot as `grasp` does.
pub fn render_scene(
    s: &SceneSpec,
    mesh: &TriMesh,
    others: &[(TriMesh, Pose)],
    seed: u64,
) -> Result<protograsp::snapshot::Scene, Error> {
    let pose = pose7(&s.pose, "pose")?;
    let camera = Camera::new(Intrinsics::KINECT, pose7(&s.camera_pose, "camera_pose")?);
    let opts = RenderOptions {
        seed,
        ..Default::default()
    };
    let placed: Vec<Placed> = std::iter::once(Placed::new(mesh, pose))
        .chain(others.iter().map(|(m, p)| Placed::new(m, *p)))
        .collect();
    let img = render(
        &camera,
        &placed,
        &Table::rect(pose.t.x, pose.t.y, 1.2, 0.8),
        &opts,
    )?;
    let cloud = img.cloud_camera();
    let scene = protograsp::fit::prepare_snapshot(
        &cloud,
        Some(camera.pose),
        &protograsp::snapshot::PrepareParams::default(),
    )?;
    Ok(scene)
}

/// The engine's object of scene `s`: its shipped convex decomposition (`paths.1`) when there
/// is one, else the decomposition of `mesh` ([`protograsp_grade::ObjectSpec::from_mesh`]).
/// Built once per scene: every run grasps the same object, and a decomposition takes up to a
/// second.
fn engine_object(
    s: &SceneSpec,
    mesh: &TriMesh,
    paths: &(PathBuf, Option<PathBuf>),
) -> Result<protograsp_grade::ObjectSpec, Error> {
    let pose = pose7(&s.pose, "pose")?;
    let collision = match &paths.1 {
        Some(p) => {
            let mut c = protograsp::io::read_mesh_file(p)?;
            c.scale(s.scale);
            Some(c)
        }
        None => None,
    };
    Ok(protograsp_grade::ObjectSpec::from_mesh(
        mesh,
        collision.as_ref(),
        &pose,
        s.mass,
        s.friction,
    ))
}

/// A client of a fresh simulated robot at the ready joints whose judge grades on the scene's
/// true object (`grading` says who grades).
fn sim_client(
    mesh: &TriMesh,
    pose: &Pose,
    s: &SceneSpec,
    object: &protograsp_grade::ObjectSpec,
    grading: EvalGrading,
) -> Result<Client<MemLink>, Error> {
    let preview = PhysicsJudge::new(mesh, pose, s.mass, s.friction, JudgeParams::default())
        .map_err(|e| Error::param(format!("scene {}: {e}", s.name)))?;
    let judge = EngineJudge::new(
        preview,
        object.clone(),
        protograsp_grade::GradeParams::default(),
        match grading {
            EvalGrading::Engine => Grading::Engine,
            EvalGrading::QuasiStatic => Grading::QuasiStaticOnly,
        },
    )
    .map_err(|e| Error::param(format!("scene {}: {e}", s.name)))?;
    let ctl = Controller::new(
        SimRobot::with_judge(ready_joints()?, Some(judge)),
        Config::default(),
    );
    let link = MemLink::new(ctl, Duration::from_millis(5));
    let mut client = Client::new(
        link,
        ClientConfig {
            client_id: 1,
            ..ClientConfig::default()
        },
    );
    client
        .hello()
        .map_err(|e| crate::robot_cmd::client_error(e, "sim", "Hello"))?;
    Ok(client)
}

/// The engine's grade of up to `most` candidates other than the executed one, each executed
/// on a fresh simulated robot as if it had been chosen: what `--grade-candidates` reports, to
/// study the preview against the engine on dev scenes.
#[allow(clippy::too_many_arguments)]
fn grade_candidates(
    mesh: &TriMesh,
    pose: &Pose,
    s: &SceneSpec,
    object: &protograsp_grade::ObjectSpec,
    choice: &protograsp::plan::GraspChoice,
    sdh: &protograsp::kinematics::Sdh,
    exec: &ExecOptions,
    most: usize,
) -> Result<Vec<GradedCandidate>, Error> {
    let previews: Vec<_> = choice
        .candidates
        .iter()
        .map(|c| c.preview.clone())
        .collect();
    // The holding candidates first, then those whose motion plans, best score first within
    // each: the ones a pick could choose.
    let mut order: Vec<(usize, &protograsp::plan::MotionPlan)> = previews
        .iter()
        .enumerate()
        .filter(|&(i, _)| Some(i) != choice.chosen)
        .filter_map(|(i, p)| Some((i, p.motion.as_ref()?)))
        .collect();
    // Among the failures, those that closed on the object first: an attempt picks among them.
    order.sort_by_key(|&(i, _)| {
        (
            previews[i].outcome == GraspOutcome::Failure,
            !previews[i].closed(),
        )
    });
    let mut out = Vec::new();
    for (i, m) in order.into_iter().take(most) {
        let (plan, _) = protograsp::plan::executed_plan(sdh, &previews, Some(i), &[])?;
        let mut client = sim_client(mesh, pose, s, object, EvalGrading::Engine)?;
        let ex = execute(&mut client, &format!("sim:{}", s.name), &plan, m, exec);
        let judge = client.link_mut().controller().robot().judge();
        out.push(GradedCandidate {
            index: i,
            executed: ex.map_err(|e| e.to_string()).map(|_| ()),
            engine: judge.and_then(|j| j.last_engine()).cloned(),
        });
    }
    Ok(out)
}

/// One scene: render, plan, execute on a fresh simulated robot.
#[allow(clippy::too_many_arguments)]
fn run_scene(
    dict: &Dictionary,
    s: &SceneSpec,
    mesh: &TriMesh,
    others: &[(TriMesh, Pose)],
    paths: (PathBuf, Option<PathBuf>),
    object: &protograsp_grade::ObjectSpec,
    seed: u64,
    exec: &ExecOptions,
    select: Selection,
    grading: EvalGrading,
    grade_more: usize,
    grade_unheld_only: bool,
) -> Result<SceneResult, Error> {
    let pose = pose7(&s.pose, "pose")?;
    let t0 = Instant::now();
    let scene = render_scene(s, mesh, others, seed)?;
    let robot_model = protograsp::plan::Robot::iiwa7_sdh()?;
    let t_plan = Instant::now();
    let exec = ExecOptions {
        poll: Duration::ZERO,
        seed,
        ..*exec
    };
    let choice = protograsp::plan::plan(
        &scene,
        dict,
        &robot_model,
        &ready_joints()?,
        &protograsp::plan::PlanOptions {
            target: Some(scene_target(s, mesh)?),
            ..crate::robot_cmd::plan_options(
                &exec,
                seed,
                match select {
                    Selection::Preview => protograsp::plan::Selection::Preview,
                    Selection::BestScore => protograsp::plan::Selection::BestScore,
                },
            )
        },
        &Silent,
    )?;
    let plan_seconds = t_plan.elapsed().as_secs_f64();
    let mk = |outcome, reason: String, plan, approach, report, at_plan, log, t: f64| SceneResult {
        name: s.name.clone(),
        trial: 0,
        outcome,
        cause: cause_of(outcome, &reason),
        reason,
        plan,
        approach,
        log,
        seconds: t,
        plan_seconds,
        report,
        at_plan,
        engine: None,
        candidates: Vec::new(),
        previews: Vec::new(),
        features: Vec::new(),
        spec: s.clone(),
        paths: paths.clone(),
        split: s.split.clone().unwrap_or_default(),
        object: s.object_label(),
        perceived: Vec::new(),
    };
    // A predicted failure is not executed (the planner's verdict): the robot is not moved.
    if choice.verdict == protograsp::plan::Verdict::NoGrasp && choice.grasp.is_some() {
        let best = choice
            .chosen
            .and_then(|i| choice.candidates.get(i))
            .map_or_else(String::new, |c| {
                format!(" (best bet: {})", c.preview.reason)
            });
        return Ok(mk(
            GraspOutcome::Failure,
            format!("no_grasp: every candidate previews as failing{best}"),
            choice.grasp.clone(),
            None,
            None,
            None,
            Vec::new(),
            t0.elapsed().as_secs_f64(),
        ));
    }
    let Some(plan) = choice.grasp.clone() else {
        return Ok(mk(
            GraspOutcome::Failure,
            choice.reasons.join("; "),
            None,
            None,
            None,
            None,
            Vec::new(),
            t0.elapsed().as_secs_f64(),
        ));
    };
    let mut preview_log = Vec::new();
    for (i, c) in choice.candidates.iter().enumerate() {
        let p = &c.preview;
        preview_log.push(format!(
            "preview {}{}: #{} {} opened {:.0} deg, score {:.3}: {} ({})",
            i,
            if Some(i) == choice.chosen {
                " (chosen)"
            } else {
                ""
            },
            p.plan.prototype,
            p.plan.preshape.name(),
            p.opening.to_degrees(),
            p.plan.score,
            crate::robot_cmd::outcome_name(p.outcome),
            p.reason
        ));
    }
    let opening = choice
        .motion
        .as_ref()
        .map_or(protograsp::kinematics::sdh::DEFAULT_OPENING, |m| m.opening);
    let mut client = sim_client(mesh, &pose, s, object, grading)?;
    let robot = format!("sim:{}", s.name);
    let result = match &choice.motion {
        Some(m) => execute(&mut client, &robot, &plan, m, &exec),
        None => Err(Error::new(
            ErrorKind::NoConvergence,
            choice.reasons.join("; "),
        )),
    };
    let judge = client.link_mut().controller().robot().judge();
    let judge_report = judge.and_then(|j| j.last_report()).cloned();
    let engine = judge.and_then(|j| j.last_engine()).cloned();
    // Diagnostics: does the open hand at the planned pose itself meet the true object?
    let at_plan = judge.and_then(|j| {
        let p = plan.preshape;
        let b = hand_boxes(j.sdh(), &hand_joints(p, p.knuckle(), [0.0; 3], opening)).ok()?;
        open_hand_collision(j.object(), &b, &plan.wrist_pose)
    });
    let t = t0.elapsed().as_secs_f64();
    // Diagnostics, after the clock: the preview's contacts beside the true mesh's.
    let perceived = judge.map_or_else(Vec::new, |j| {
        perceived_patches(&scene, j.object(), &choice, &robot_model)
    });
    // The other candidates are graded everywhere, or only where the pick did not preview as
    // holding.
    let held = choice.expected.is_some_and(|o| o != GraspOutcome::Failure);
    let grade_others = grade_more > 0 && !(grade_unheld_only && held);
    let features = match judge {
        Some(j) if grade_others => {
            closing_features(&scene, j.object(), &choice, &robot_model, exec.force)
        }
        _ => Vec::new(),
    };
    let mut out = match result {
        Ok(ex) => {
            let outcome = ex.outcome.unwrap_or(GraspOutcome::Failure);
            // The reason of the judge that graded: the engine's, else the quasi-static one's.
            let reason = match (&engine, ex.outcome) {
                (Some(e), Some(_)) => e.reason(),
                _ => judge_report.as_ref().map_or_else(
                    || "robot reported no outcome".to_string(),
                    |r| r.reason.clone(),
                ),
            };
            mk(
                outcome,
                reason,
                Some(plan),
                Some((ex.pregrasp_distance, ex.approach.clone())),
                judge_report,
                at_plan,
                preview_log.iter().chain(&ex.log).cloned().collect(),
                t,
            )
        }
        Err(e) => mk(
            GraspOutcome::Failure,
            format!("execution: {e}"),
            Some(plan),
            None,
            judge_report,
            at_plan,
            preview_log,
            t,
        ),
    };
    out.engine = engine;
    out.perceived = perceived;
    if grade_others {
        out.candidates = grade_candidates(
            mesh,
            &pose,
            s,
            object,
            &choice,
            &robot_model.hand,
            &exec,
            grade_more,
        )?;
        out.previews = choice.candidates.clone();
        out.features = features;
    }
    Ok(out)
}

/// Run the evaluation.
pub fn run(o: &EvalOptions, progress: &dyn Progress) -> Result<Evaluation, Error> {
    if o.trials == 0 {
        return Err(Error::param("evaluate: trials must be at least 1"));
    }
    if o.scenes.is_empty() {
        return Err(Error::param("evaluate: no scene file"));
    }
    let mut all: Vec<(SceneSpec, PathBuf)> = Vec::new();
    for path in &o.scenes {
        let file = read_scenes(path)?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        all.extend(
            file.scenes
                .into_iter()
                .filter(|s| {
                    o.splits.is_empty() || o.splits.iter().any(|x| Some(x) == s.split.as_ref())
                })
                .map(|s| (s, base.clone())),
        );
    }
    let t0 = Instant::now();
    let dict = match &o.dict {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", p.display())))?;
            Dictionary::from_json(&text).map_err(|e| e.context(p.display()))?
        }
        None => learn(&o.demos, o.seed, progress)?,
    };
    let learn_seconds = if o.dict.is_some() {
        0.0
    } else {
        t0.elapsed().as_secs_f64()
    };
    let scenes: Vec<&SceneSpec> = all
        .iter()
        .map(|(s, _)| s)
        .take(o.limit.unwrap_or(usize::MAX))
        .collect();
    let mut results = Vec::new();
    let mut skipped = Vec::new();
    // The meshes are read, and the engine's objects built, once; every run grasps the same
    // objects.
    // Side by side over the scenes (a decomposition takes up to a second); the first failing
    // scene in file order reports, as one after the other would.
    progress.begin(
        "reading meshes, building the engine's objects",
        scenes.len() as u64,
    );
    let built: Vec<Result<Result<_, String>, Error>> = {
        use rayon::prelude::*;
        let bases: Vec<&Path> = all.iter().map(|(_, b)| b.as_path()).collect();
        scenes
            .par_iter()
            .zip(bases.par_iter())
            .map(|(s, base)| {
                if progress.cancelled() {
                    return Err(Error::cancelled());
                }
                let out = match scene_meshes(s, base)? {
                    Ok(m) => {
                        let object = engine_object(s, &m.0, &m.2)
                            .map_err(|e| e.context(format!("scene {}", s.name)))?;
                        Ok(Ok((m, object)))
                    }
                    Err(why) => Ok(Err(why)),
                };
                progress.advance(1);
                out
            })
            .collect()
    };
    let mut meshes = Vec::with_capacity(scenes.len());
    for (s, b) in scenes.iter().zip(built) {
        match b? {
            Ok(m) => meshes.push(Some(m)),
            Err(why) => {
                skipped.push((s.name.clone(), why));
                meshes.push(None);
            }
        }
    }
    progress.begin("grasping novel objects", o.trials * scenes.len() as u64);
    for trial in 0..o.trials {
        for (s, m) in scenes.iter().zip(&meshes) {
            if progress.cancelled() {
                return Err(Error::cancelled());
            }
            let Some(((mesh, others, paths), object)) = m else {
                progress.advance(1);
                continue;
            };
            let seed = scene_seed(s, o.seed.wrapping_add(trial));
            let mut r = run_scene(
                &dict,
                s,
                mesh,
                others,
                paths.clone(),
                object,
                seed,
                &o.exec,
                o.select,
                o.grading,
                o.grade_candidates,
                o.grade_unheld_only,
            )
            .map_err(|e| e.context(format!("scene {}", s.name)))?;
            r.trial = trial;
            results.push(r);
            progress.advance(1);
        }
    }
    let mut table = Table1::default();
    for r in &results {
        match r.outcome {
            GraspOutcome::Firm => table.firm += 1,
            GraspOutcome::Loose => table.loose += 1,
            GraspOutcome::Failure => table.failure += 1,
        }
    }
    table.seconds_per_grasp = if results.is_empty() {
        0.0
    } else {
        results.iter().map(|r| r.seconds).sum::<f64>() / results.len() as f64
    };
    Ok(Evaluation {
        results,
        skipped,
        table,
        learn_seconds,
    })
}

/// Table I counts of the results matching `keep`.
pub fn table_of<'a>(results: impl IntoIterator<Item = &'a SceneResult>) -> Table1 {
    let mut t = Table1::default();
    let mut secs = 0.0;
    for r in results {
        match r.outcome {
            GraspOutcome::Firm => t.firm += 1,
            GraspOutcome::Loose => t.loose += 1,
            GraspOutcome::Failure => t.failure += 1,
        }
        secs += r.seconds;
    }
    t.seconds_per_grasp = if t.n() == 0 { 0.0 } else { secs / t.n() as f64 };
    t
}

/// One split's table and its per-object tables.
pub type SplitTable = (String, Table1, Vec<(String, Table1)>);

/// The splits of the results in order of appearance, each with its table and its per-object
/// tables (objects sorted by name).
pub fn split_tables(e: &Evaluation) -> Vec<SplitTable> {
    let mut names: Vec<&str> = Vec::new();
    for r in &e.results {
        if !names.contains(&r.split.as_str()) {
            names.push(&r.split);
        }
    }
    names
        .into_iter()
        .map(|sp| {
            let rs: Vec<&SceneResult> = e.results.iter().filter(|r| r.split == sp).collect();
            let objects: std::collections::BTreeSet<&str> =
                rs.iter().map(|r| r.object.as_str()).collect();
            let per = objects
                .into_iter()
                .map(|o| {
                    (
                        o.to_string(),
                        table_of(rs.iter().copied().filter(|r| r.object == o)),
                    )
                })
                .collect();
            (sp.to_string(), table_of(rs.iter().copied()), per)
        })
        .collect()
}

fn table_json(t: &Table1) -> serde_json::Value {
    let n = t.n();
    let (lo, hi) = wilson(t.firm + t.loose, n);
    let (flo, fhi) = wilson(t.firm, n);
    serde_json::json!({
        "grasps": n, "firm": t.firm, "loose": t.loose, "failure": t.failure,
        "success": t.firm + t.loose,
        "success_rate": if n == 0 { 0.0 } else { (t.firm + t.loose) as f64 / n as f64 },
        "success_ci95": [lo, hi],
        "firm_rate": if n == 0 { 0.0 } else { t.firm as f64 / n as f64 },
        "firm_ci95": [flo, fhi],
        "seconds_per_grasp": t.seconds_per_grasp,
    })
}

/// The splits side by side: one column per split (success and firm with 95 % Wilson
/// intervals), then per-object rows of each split.
pub fn splits_text(e: &Evaluation) -> String {
    let sp = split_tables(e);
    let mut s = String::from("\nBy split (success, firm; 95% Wilson intervals)\n");
    let cell = |t: &Table1| {
        let n = t.n();
        let (lo, hi) = wilson(t.firm + t.loose, n);
        let (flo, fhi) = wilson(t.firm, n);
        format!(
            "{}/{} {:.0}% [{:.0}-{:.0}], firm {:.0}% [{:.0}-{:.0}]",
            t.firm + t.loose,
            n,
            pct(t.firm + t.loose, n),
            100.0 * lo,
            100.0 * hi,
            pct(t.firm, n),
            100.0 * flo,
            100.0 * fhi
        )
    };
    s.push_str(&format!("{:10}", ""));
    for (name, _, _) in &sp {
        s.push_str(&format!(" | {name:40}"));
    }
    s.push_str(&format!("\n{:10}", "all"));
    for (_, t, _) in &sp {
        s.push_str(&format!(" | {:40}", cell(t)));
    }
    s.push_str(&format!("\n{:10}", "objects"));
    for (_, _, per) in &sp {
        s.push_str(&format!(" | {:40}", per.len()));
    }
    for (name, _, per) in &sp {
        s.push_str(&format!("\n\nsplit {name}: per object\n"));
        for (o, t) in per {
            s.push_str(&format!(
                "  {o:34} {}/{} firm {} loose {} failure {}\n",
                t.firm + t.loose,
                t.n(),
                t.firm,
                t.loose,
                t.failure
            ));
        }
    }
    s
}

fn pct(k: usize, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * k as f64 / n as f64
    }
}

/// The evaluation as JSON.
pub fn to_json(e: &Evaluation) -> serde_json::Value {
    let mut causes: BTreeMap<String, usize> = BTreeMap::new();
    for r in &e.results {
        if r.outcome != GraspOutcome::Firm {
            *causes.entry(r.cause.clone()).or_default() += 1;
        }
    }
    let scenes: Vec<_> = e
        .results
        .iter()
        .map(|r| {
            let st = r.report.as_ref().and_then(|x| x.statics);
            let closing = r.report.as_ref().and_then(|x| x.closing.as_ref());
            let collision = r.report.as_ref().and_then(|x| x.collision.as_ref());
            let mut v = serde_json::json!({
                "name": r.name,
                "trial": r.trial,
                "outcome": outcome_name(r.outcome),
                "reason": r.reason,
                "cause": r.cause,
                "prototype": r.plan.as_ref().map(|p| p.prototype),
                "preshape": r.plan.as_ref().map(|p| p.preshape.name()),
                "score": r.plan.as_ref().map(|p| p.score),
                "wrist_pose": r.plan.as_ref().map(|p| p.wrist_pose),
                "pregrasp_distance": r.approach.as_ref().map(|a| a.0),
                "moves": r.approach.as_ref().map(|a| a.1.clone()),
                "steps": r.log,
                "collision": collision.map(|c| serde_json::json!({"link": c.link, "table": c.table, "wrist_pose": c.wrist})),
                "planned_pose_collision": r.at_plan.as_ref().map(|c| serde_json::json!({"link": c.link, "table": c.table})),
                "fingers": closing.map(|c| c.fingers.iter().enumerate().map(|(k, f)| serde_json::json!({
                    "finger": FINGER_NAMES[k],
                    "closure": f.closure,
                    "stall": stall_name(f.stall),
                    "contact_samples": f.patches.iter().map(|p| p.samples).sum::<usize>(),
                })).collect::<Vec<_>>()),
                "lambda_full": st.map(|s| s.lambda_full),
                "lambda_force": st.map(|s| s.lambda_force),
                "squeeze": st.map(|s| s.squeeze),
                "fingers_in_contact": r.report.as_ref().and_then(|x| x.closing.as_ref()).map(|c| c.fingers_in_contact()),
                "perceived_patches": r.perceived.iter().map(|p| serde_json::json!({
                    "finger": FINGER_NAMES[p.finger],
                    "link": p.link,
                    "samples": p.samples,
                    "normal": v3(p.normal),
                    "true_normal": p.true_normal.map(v3),
                    "error_deg": p.error_deg(),
                })).collect::<Vec<_>>(),
                "seconds": r.seconds,
                "plan_seconds": r.plan_seconds,
                "engine": r.engine.as_ref().map(engine_json),
                "quasi_static": r.report.as_ref().map(|q| serde_json::json!({"outcome": outcome_name(q.outcome), "reason": q.reason})),
                "note": r.spec.note,
                "split": r.split,
                "object": r.object,
                "others": r.spec.others.iter().map(|o| serde_json::json!({"object": o.object_name, "mass": o.mass})).collect::<Vec<_>>(),
                "snapshot": r.spec.snapshot,
            });
            if !r.previews.is_empty() {
                v["previews"] = previews_json(&r.previews);
                v["graded_candidates"] = graded_json(&r.candidates);
                v["features"] = serde_json::Value::Array(r.features.clone());
            }
            v
        })
        .collect();
    let ([ef, el, ex, en], esecs) = engine_counts(e);
    let engine_table = serde_json::json!({"firm": ef, "loose": el, "failure": ex, "not_graded": en, "seconds_per_grasp": esecs});
    let [qf, ql, qx, qn] = quasi_static_counts(e);
    serde_json::json!({
        "grading": if graded_by_engine(e) { "engine" } else { "quasi_static" },
        "table": table_json(&e.table),
        "engine": engine_table,
        "quasi_static": {"firm": qf, "loose": ql, "failure": qx, "not_graded": qn},
        "causes": causes,
        "perceived_normals": normals_json(e.results.iter()),
        "preview_vs_truth": preview_truth_json(e.results.iter()),
        "splits": split_tables(e).iter().map(|(name, t, per)| serde_json::json!({
            "split": name,
            "table": table_json(t),
            "perceived_normals": normals_json(e.results.iter().filter(|r| &r.split == name)),
            "objects": per.iter().map(|(o, t)| serde_json::json!({"object": o, "table": table_json(t)})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "scenes": scenes,
        "skipped": e.skipped.iter().map(|(n, w)| serde_json::json!({"name": n, "why": w})).collect::<Vec<_>>(),
        "learn_seconds": e.learn_seconds,
    })
}

/// Every candidate's preview for `--json` (with `--grade-candidates`).
fn previews_json(previews: &[protograsp::plan::Candidate]) -> serde_json::Value {
    previews
        .iter()
        .map(|c| {
            serde_json::json!({
                "fit": c.fit,
                "outcome": outcome_name(c.preview.outcome),
                "reason": c.preview.reason,
                "lambda": c.preview.lambda,
                "unseen": c.preview.unseen,
                "friction_needed": c.preview.friction_needed,
                "opening": c.preview.opening,
                "score": c.preview.plan.score,
                "prototype": c.preview.plan.prototype,
                "preshape": c.preview.plan.preshape.name(),
                "motion": c.preview.motion.is_some(),
                "closed": c.preview.closed(),
                "cues": c.preview.cues(),
            })
        })
        .collect()
}

/// The graded candidates for `--json` (`--grade-candidates`).
fn graded_json(graded: &[GradedCandidate]) -> serde_json::Value {
    graded
        .iter()
        .map(|g| {
            serde_json::json!({
                "index": g.index,
                "executed": g.executed.as_ref().err(),
                "engine": g.engine.as_ref().map(engine_json),
            })
        })
        .collect()
}

/// [`normal_errors`] for `--json`: median and largest error in degrees, patches over 30
/// degrees, patches compared (null without any).
fn normals_json<'a>(results: impl IntoIterator<Item = &'a SceneResult>) -> serde_json::Value {
    normal_errors(results).map_or(serde_json::Value::Null, |(median, max, over, n)| {
        serde_json::json!({"median_error_deg": median, "max_error_deg": max, "over_30_deg": over, "patches": n})
    })
}

/// The engine's grade of one grasp for `--json`: outcome, reason, measures, pushes and
/// slips (the trace is left out: it is in the engine's own output).
fn engine_json(e: &EngineReport) -> serde_json::Value {
    match &e.grade {
        Ok(g) => serde_json::json!({
            "outcome": g.outcome.name(),
            "reason": g.reason,
            "measures": g.measures,
            "pushes": g.pushes,
            "slips": g.slips,
            "fingers_on_object": g.fingers_on_object,
            "palm_on_object": g.palm_on_object,
            "seconds": e.seconds,
        }),
        Err(err) => serde_json::json!({"error": err, "seconds": e.seconds}),
    }
}

/// Median and largest seconds of the planning call over the results.
fn plan_time_summary(e: &Evaluation) -> String {
    let mut t: Vec<f64> = e.results.iter().map(|r| r.plan_seconds).collect();
    if t.is_empty() {
        return "no plans".into();
    }
    t.sort_by(f64::total_cmp);
    format!(
        "median {:.2} s, max {:.2} s per plan",
        t[t.len() / 2],
        t[t.len() - 1]
    )
}

/// Whether the engine graded (some grasp has an engine report: with quasi-static grading
/// the engine is not run).
fn graded_by_engine(e: &Evaluation) -> bool {
    e.results.iter().any(|r| r.engine.is_some())
}

/// The quasi-static judge's outcomes over the results: (firm, loose, failure, not judged).
pub fn quasi_static_counts(e: &Evaluation) -> [usize; 4] {
    let mut c = [0usize; 4];
    for r in &e.results {
        c[match r.report.as_ref().map(|q| q.outcome) {
            Some(GraspOutcome::Firm) => 0,
            Some(GraspOutcome::Loose) => 1,
            Some(GraspOutcome::Failure) => 2,
            None => 3,
        }] += 1;
    }
    c
}

/// Engine outcomes over the results: (firm, loose, failure, not graded), and mean seconds.
pub fn engine_counts(e: &Evaluation) -> ([usize; 4], f64) {
    let mut c = [0usize; 4];
    let mut secs = Vec::new();
    for r in &e.results {
        match r.engine.as_ref().map(|x| (&x.grade, x.seconds)) {
            Some((Ok(g), s)) => {
                secs.push(s);
                c[match g.outcome {
                    protograsp_grade::Outcome::Firm => 0,
                    protograsp_grade::Outcome::Loose => 1,
                    protograsp_grade::Outcome::Failure => 2,
                }] += 1;
            }
            _ => c[3] += 1,
        }
    }
    let mean = if secs.is_empty() {
        0.0
    } else {
        secs.iter().sum::<f64>() / secs.len() as f64
    };
    (c, mean)
}

/// The evaluation as the paper's Table I, with per-scene rows and failure causes.
pub fn to_text(e: &Evaluation) -> String {
    let t = &e.table;
    let n = t.n();
    let (lo, hi) = wilson(t.firm + t.loose, n);
    let mut s = String::new();
    s.push_str("scene                      outcome  prototype   reason\n");
    let trials = e.results.iter().map(|r| r.trial + 1).max().unwrap_or(1);
    for r in &e.results {
        let p = r.plan.as_ref().map_or("-".to_string(), |p| {
            format!("#{} {}", p.prototype, p.preshape.name())
        });
        let name = if trials > 1 {
            format!("{} (run {})", r.name, r.trial)
        } else {
            r.name.clone()
        };
        // Graded by the engine: the quasi-static verdict beside it, when it differs.
        let beside = match (&r.engine, &r.report) {
            (Some(_), Some(q)) if q.outcome != r.outcome => {
                format!(" [quasi-static: {}]", outcome_name(q.outcome))
            }
            _ => String::new(),
        };
        s.push_str(&format!(
            "{:26} {:8} {:11} {}{}\n",
            name,
            outcome_name(r.outcome),
            p,
            r.reason,
            beside
        ));
    }
    for (name, why) in &e.skipped {
        s.push_str(&format!("{name:26} skipped  ({why})\n"));
    }
    s.push_str(if graded_by_engine(e) {
        "\nTABLE I (simulation, graded by the rigid-body engine): grasp success on novel objects\n"
    } else {
        "\nTABLE I (simulation, graded by the quasi-static judge): grasp success on novel objects\n"
    });
    s.push_str(&format!(
        "Success   Firm     {:3}  ({:.0}%)\n",
        t.firm,
        pct(t.firm, n)
    ));
    s.push_str(&format!(
        "          Loose    {:3}  ({:.0}%)\n",
        t.loose,
        pct(t.loose, n)
    ));
    s.push_str(&format!(
        "          Total    {:3}  ({:.0}%, 95% Wilson interval {:.0}-{:.0}%)\n",
        t.firm + t.loose,
        pct(t.firm + t.loose, n),
        100.0 * lo,
        100.0 * hi
    ));
    s.push_str(&format!(
        "Failure            {:3}  ({:.0}%)\n",
        t.failure,
        pct(t.failure, n)
    ));
    s.push_str(&format!(
        "Grasps {n}, {:.2} s per grasp (plan + execution); planning: {}",
        t.seconds_per_grasp,
        plan_time_summary(e)
    ));
    if let Some((median, max, over, n)) = normal_errors(&e.results) {
        s.push_str(&format!(
            "\nPerceived contact normals against the true mesh's at the executed grasps: median error {median:.0} deg, max {max:.0} deg, {over} of {n} patches over 30 deg"
        ));
    }
    if let Some(m) = preview_against_truth(&e.results) {
        let (recall, precision, n) = holding_recall_precision(&m);
        let pc = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{:.0} %", 100.0 * v));
        s.push_str(&format!(
            "\nPreview against the true mesh (quasi-static, {n} closed candidates): it calls {} of those that hold there holding, and {} of those it calls holding hold",
            pc(recall),
            pc(precision)
        ));
    }
    let ([_, _, _, en], esecs) = engine_counts(e);
    if graded_by_engine(e) {
        let [qf, ql, qx, qn] = quasi_static_counts(e);
        s.push_str(&format!(
            "\nRigid-body engine: {esecs:.2} s per graded grasp, {en} not graded\nQuasi-static judge (the preview's model, reported beside): firm {qf}, loose {ql}, failure {qx}, not judged {qn}"
        ));
    }
    if trials > 1 {
        s.push_str("\nSuccess by run (seed + run):");
        for t in 0..trials {
            let run: Vec<_> = e.results.iter().filter(|r| r.trial == t).collect();
            let ok = run
                .iter()
                .filter(|r| r.outcome != GraspOutcome::Failure)
                .count();
            let firm = run
                .iter()
                .filter(|r| r.outcome == GraspOutcome::Firm)
                .count();
            s.push_str(&format!(
                "\n  run {t}: {ok}/{} ({:.0}%), firm {firm} ({:.0}%)",
                run.len(),
                pct(ok, run.len()),
                pct(firm, run.len())
            ));
        }
    }
    let mut causes: BTreeMap<&str, usize> = BTreeMap::new();
    for r in &e.results {
        if r.outcome != GraspOutcome::Firm {
            *causes.entry(&r.cause).or_default() += 1;
        }
    }
    if !causes.is_empty() {
        s.push_str("\nNot firm, by cause:");
        for (c, k) in causes {
            s.push_str(&format!("\n  {k:3}  {c}"));
        }
    }
    s.push_str(&splits_text(e));
    s
}

fn stall_name(s: Stall) -> &'static str {
    match s {
        Stall::Object => "object",
        Stall::Table => "table",
        Stall::Nothing => "nothing",
    }
}

fn v3(v: protograsp::geometry::DVec3) -> serde_json::Value {
    serde_json::json!([v.x, v.y, v.z])
}

fn obb_json(name: &str, b: &protograsp::geometry::Obb) -> serde_json::Value {
    let q = b.pose.quaternion_wxyz();
    serde_json::json!({"link": name, "center": v3(b.pose.t), "quaternion_wxyz": q, "half": v3(b.half)})
}

/// Mass and friction variants judged on every grasp for the physics dump, besides the scene's
/// own (factors of the scene's mass; friction coefficients).
pub const VARIANT_MASS: [f64; 5] = [0.5, 1.0, 2.0, 4.0, 8.0];
/// See [`VARIANT_MASS`].
pub const VARIANT_FRICTION: [f64; 4] = [0.2, 0.4, 0.6, 1.0];

/// Every judged grasp that closed without a collision, with the contact configuration and the
/// judge's outcomes for mass and friction variants (`grasps`), and every grasp the engine
/// graded with its task and grade (`executed`): the input of `scripts/validate_physics.py`.
pub fn physics_dump(e: &Evaluation, force: f64) -> Result<serde_json::Value, Error> {
    let mut grasps = Vec::new();
    for r in &e.results {
        let Some(rep) = &r.report else { continue };
        let Some(c) = &rep.closing else { continue };
        if rep.collision.is_some() {
            continue;
        }
        let pose = pose7(&r.spec.pose, "pose")?;
        let mut mesh = protograsp::io::read_mesh_file(&r.paths.0)?;
        mesh.scale(r.spec.scale);
        let judge = PhysicsJudge::new(
            &mesh,
            &pose,
            r.spec.mass,
            r.spec.friction,
            JudgeParams::default(),
        )
        .map_err(Error::param)?;
        let obj = judge.object().clone();
        let mut variants = Vec::new();
        let own = [(1.0, r.spec.friction)];
        let grid = VARIANT_MASS
            .iter()
            .flat_map(|&m| VARIANT_FRICTION.iter().map(move |&f| (m, f)));
        for (k, (mf, mu)) in own.into_iter().chain(grid).enumerate() {
            {
                let mut o = obj.clone();
                o.mass = r.spec.mass * mf;
                o.friction = mu;
                let j =
                    PhysicsJudge::with_object(o, JudgeParams::default()).map_err(Error::param)?;
                let (out, reason, st) = j.assess(c, force);
                variants.push(serde_json::json!({
                    "scene": k == 0, "mass": r.spec.mass * mf, "friction": mu, "outcome": outcome_name(out), "reason": reason,
                    "lambda_full": st.map(|s| s.lambda_full), "lambda_force": st.map(|s| s.lambda_force), "squeeze": st.map(|s| s.squeeze),
                    "squeeze_forces": st.map(|s| s.squeeze_forces),
                    "lambda_fixed_normal": st.map(|s| j.fixed_normal_lambda(c, force, &s)),
                }));
            }
        }
        let fingers: Vec<_> = c
            .fingers
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let push = f.patches.iter().fold(protograsp::geometry::DVec3::ZERO, |a, p| a + p.normal * p.samples as f64).normalize_or_zero();
                serde_json::json!({
                    "finger": FINGER_NAMES[k],
                    "closure": f.closure,
                    "stall": stall_name(f.stall),
                    "push": v3(push),
                    "patches": f.patches.iter().map(|p| serde_json::json!({"link": p.link, "samples": p.samples, "normal": v3(p.normal), "points": p.points.iter().map(|x| v3(*x)).collect::<Vec<_>>()})).collect::<Vec<_>>(),
                    "boxes": [obb_json(box_name(3 * k + 1), &c.boxes[3 * k + 1]), obb_json(box_name(3 * k + 2), &c.boxes[3 * k + 2]), obb_json(box_name(3 * k + 3), &c.boxes[3 * k + 3])],
                })
            })
            .collect();
        grasps.push(serde_json::json!({
            "scene": r.name,
            "object": std::fs::canonicalize(&r.paths.0).unwrap_or(r.paths.0.clone()),
            "collision": r.paths.1.as_ref().map(|p| std::fs::canonicalize(p).unwrap_or(p.clone())),
            "scale": r.spec.scale,
            "pose": r.spec.pose,
            "com": v3(obj.com),
            "grip_force": force,
            "lift": 0.1,
            "lift_acceleration": JudgeParams::default().lift_acceleration,
            "firm_margin": JudgeParams::default().firm_margin,
            "palm": obb_json(box_name(0), &c.boxes[0]),
            "fingers": fingers,
            "variants": variants,
        }));
    }
    // Every grasp the engine graded, with what a replay in another engine needs: the task
    // (object parts, pose, mass, friction, centre of mass; the recorded wrist trajectory with
    // the knuckle and opening; preshape, lift pose, grip force), the simulation settings and
    // the engine's grade.
    let executed: Vec<serde_json::Value> = e
        .results
        .iter()
        .filter_map(|r| {
            let x = r.engine.as_ref()?;
            let g = x.grade.as_ref().ok()?;
            Some(serde_json::json!({
                "scene": r.name,
                "trial": r.trial,
                "split": r.split,
                "object": r.object,
                "task": x.task,
                "params": protograsp_grade::GradeParams::default(),
                "grade": g.dumped(x.seconds),
                "quasi_static": r.report.as_ref().map(|q| outcome_name(q.outcome)),
            }))
        })
        .collect();
    Ok(serde_json::json!({"version": 2, "grasps": grasps, "executed": executed}))
}

/// `protograsp evaluate`.
pub fn command(
    o: &EvalOptions,
    json: bool,
    dump: Option<&Path>,
    out: &mut dyn Write,
) -> Result<(), Error> {
    let bar = crate::progress::Bar::new(o.quiet);
    let e = run(o, &bar);
    bar.finish();
    let e = e?;
    if let Some(p) = dump {
        let d = physics_dump(&e, o.exec.force)?;
        std::fs::write(p, d.to_string())
            .map_err(|er| Error::new(ErrorKind::Io, format!("{}: {er}", p.display())))?;
    }
    let text = if json {
        to_json(&e).to_string()
    } else {
        to_text(&e)
    };
    writeln!(out, "{text}").map_err(|er| Error::new(ErrorKind::Io, er.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every outcome the engine's classification can give has a cause of its own in the
    /// summary (a new rule once fell through to "execution error").
    #[test]
    fn every_engine_verdict_has_its_cause() {
        use protograsp_grade::classify::{classify, Measures};
        let held = Measures {
            palm_rise: 0.1,
            object_rise: 0.099,
            final_palm_rise: 0.1,
            final_rise: 0.099,
            ..Measures::default()
        };
        let cases = [
            (held, "firm"),
            (
                Measures {
                    approach_shift: 0.05,
                    ..held
                },
                "pushed or knocked over on approach",
            ),
            (
                Measures {
                    approach_tilt: 1.0,
                    ..held
                },
                "pushed or knocked over on approach",
            ),
            (
                Measures {
                    table_depth: 0.01,
                    ..held
                },
                "collision with the table on approach",
            ),
            (
                Measures {
                    object_rise: 0.0,
                    ..held
                },
                "not lifted",
            ),
            (
                Measures {
                    final_shift: 0.1,
                    ..held
                },
                "dropped in the shake",
            ),
            (
                Measures {
                    settle_shift: 0.02,
                    ..held
                },
                "object slides in the hand as it leaves the table",
            ),
            (
                Measures {
                    lift_shift: 0.008,
                    ..held
                },
                "object moves in the hand during the lift",
            ),
        ];
        for (m, want) in cases {
            let (outcome, reason) = classify(&m);
            let o = match outcome {
                protograsp_grade::Outcome::Firm => GraspOutcome::Firm,
                protograsp_grade::Outcome::Loose => GraspOutcome::Loose,
                _ => GraspOutcome::Failure,
            };
            assert_eq!(cause_of(o, &reason), want, "{reason}");
        }
    }

    /// A link that decodes and keeps every request the host writes before passing it on.
    struct Recorder {
        inner: MemLink,
        decoder: protograsp::wire::FrameDecoder,
        seen: Vec<protograsp::wire::Request>,
    }

    impl Read for Recorder {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            self.inner.read(buf)
        }
    }

    impl Write for Recorder {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            let seen = &mut self.seen;
            self.decoder.feed_all(buf, |ev| {
                if let protograsp::wire::Event::Frame(f) = ev {
                    if let Some(r) = protograsp::wire::decode_payload(f.payload) {
                        seen.push(r);
                    }
                }
            });
            self.inner.write(buf)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Link for Recorder {
        fn set_read_timeout(&mut self, _: Duration) -> io::Result<()> {
            Ok(())
        }
    }

    /// The first scene of the shipped scene file rendered with seed 0, the shipped dictionary
    /// and the scene's mesh.
    fn first_scene() -> (SceneSpec, TriMesh, protograsp::snapshot::Scene, Dictionary) {
        novel_scene(0)
    }

    /// Scene `i` of the shipped default-pool dev split (`data/scenes/generated/default/dev.json`),
    /// rendered as `evaluate` renders it with run seed 0, and the shipped dictionary.
    fn default_dev_scene(i: usize) -> (protograsp::snapshot::Scene, Dictionary) {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let path = root.join("data/scenes/generated/default/dev.json");
        let s = read_scenes(&path).unwrap().scenes[i].clone();
        let (mesh, others, _) = scene_meshes(&s, path.parent().unwrap()).unwrap().unwrap();
        let scene = render_scene(&s, &mesh, &others, scene_seed(&s, 0)).unwrap();
        let dict = Dictionary::from_json(
            &std::fs::read_to_string(root.join("www/assets/dictionary.json")).unwrap(),
        )
        .unwrap();
        (scene, dict)
    }

    /// Scene `i` of `data/scenes/novel.json`, rendered and prepared, with the shipped dictionary.
    fn novel_scene(i: usize) -> (SceneSpec, TriMesh, protograsp::snapshot::Scene, Dictionary) {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let path = root.join("data/scenes/novel.json");
        let file = read_scenes(&path).unwrap();
        let s = file.scenes[i].clone();
        let base = path.parent().unwrap().to_path_buf();
        let mut mesh = protograsp::io::read_mesh_file(&resolve(&base, &s.object)).unwrap();
        mesh.scale(s.scale);
        let pose = pose7(&s.pose, "pose").unwrap();
        let camera = Camera::new(
            Intrinsics::KINECT,
            pose7(&s.camera_pose, "camera_pose").unwrap(),
        );
        let img = render(
            &camera,
            &[Placed::new(&mesh, pose)],
            &Table::rect(pose.t.x, pose.t.y, 1.2, 0.8),
            &RenderOptions::default(),
        )
        .unwrap();
        let scene = protograsp::fit::prepare_snapshot(
            &img.cloud_camera(),
            Some(camera.pose),
            &protograsp::snapshot::PrepareParams::default(),
        )
        .unwrap();
        let dict = Dictionary::from_json(
            &std::fs::read_to_string(root.join("www/assets/dictionary.json")).unwrap(),
        )
        .unwrap();
        (s, mesh, scene, dict)
    }

    /// The plan in steps from `plan_start` (the iiwa and SDH at the ready joints): each fit
    /// the plan asks for is handed to `resume` with its kind. Returns the choice and the fits
    /// asked for, in order.
    fn stepped(
        scene: &protograsp::snapshot::Scene,
        dict: &Dictionary,
        robot: &protograsp::plan::Robot,
        opts: &protograsp::plan::PlanOptions,
        mut resume: impl FnMut(
            protograsp::plan::Pending,
            protograsp::plan::FitKind,
        ) -> protograsp::plan::Step,
    ) -> (
        protograsp::plan::GraspChoice,
        Vec<protograsp::plan::FitKind>,
    ) {
        use protograsp::plan::{plan_start, Step};
        let start = ready_joints().unwrap();
        let mut step = plan_start(scene, dict, robot, &start, opts, &Silent).unwrap();
        let mut asked = Vec::new();
        loop {
            match step {
                Step::Done(c) => return (c, asked),
                Step::Needs(p) => {
                    let kind = p.needs();
                    asked.push(kind);
                    step = resume(p, kind);
                }
            }
        }
    }

    /// A loose pick is settled for only once every fit has been tried. Default-pool dev scene
    /// 10 (a power drill): no standard candidate previews firm, some loose, so the plan asks
    /// for the retry first (not the wide fit, as it would when nothing held); the retry's best
    /// is still loose, so it then asks for the wide fit; each fit once. The plan executes the
    /// best of all three fits' candidates by the pick's own rule, or, when that is only loose,
    /// by [`protograsp::plan::choose::settle_loose`]'s.
    #[test]
    fn a_loose_pick_is_settled_for_only_after_every_fit() {
        use protograsp::plan::{choose, fallback_plans, plan, FitKind, PlanOptions, Robot};
        use protograsp::wire::GraspOutcome;
        let robot = Robot::iiwa7_sdh().unwrap();
        let start = ready_joints().unwrap();
        let opts = PlanOptions::default();
        let (scene, dict) = default_dev_scene(10);
        let (staged, asked) = stepped(&scene, &dict, &robot, &opts, |p, kind| {
            let plans = fallback_plans(&scene, &dict, &robot, &opts, kind, &Silent);
            p.resume(&scene, &robot, &start, &opts, kind, plans.unwrap())
                .unwrap()
        });
        assert_eq!(
            asked,
            [FitKind::Retry, FitKind::Wide],
            "scene 10's picks changed: pick another scene for this test"
        );
        let outcomes = |fit| -> Vec<GraspOutcome> {
            staged
                .candidates
                .iter()
                .filter(|c| c.fit == fit)
                .map(|c| c.preview.outcome)
                .collect()
        };
        let (standard, retry) = (outcomes(FitKind::Standard), outcomes(FitKind::Retry));
        assert!(!standard.contains(&GraspOutcome::Firm) && standard.contains(&GraspOutcome::Loose));
        assert!(!retry.contains(&GraspOutcome::Firm) && !retry.is_empty());
        assert!(!outcomes(FitKind::Wide).is_empty());
        let previews: Vec<_> = staged
            .candidates
            .iter()
            .map(|c| c.preview.clone())
            .collect();
        // The pick among all three fits' candidates; when that is only loose, settled for by
        // the best score at its unseen step.
        let settled = choose::settle(&previews, choose::pick(&previews));
        assert!(choose::holds(&previews, settled));
        assert_eq!(staged.chosen, settled);
        assert_eq!(staged.verdict, protograsp::plan::Verdict::Grasp);
        let whole = plan(&scene, &dict, &robot, &start, &opts, &Silent).unwrap();
        assert_eq!(
            serde_json::to_string(&staged).unwrap(),
            serde_json::to_string(&whole).unwrap()
        );
    }

    /// The plan in steps, its fallback fits computed beforehand (as the page's second worker
    /// does: the retry's plans previewed there too) and passed through postcard (the bytes
    /// between the workers), is the one-call plan, on a scene that needs all three fits (the
    /// drill of default-pool dev scene 2, whose standard and wide candidates all preview as
    /// failing).
    /// Plans of another fit are refused.
    #[test]
    fn the_plan_in_steps_with_fits_made_elsewhere_is_the_plan() {
        use protograsp::plan::{
            fallback_plans, plan, preview_plans, preview_share, FitKind, PlanOptions, Previewed,
            Robot,
        };
        let (scene, dict) = default_dev_scene(2);
        let robot = Robot::iiwa7_sdh().unwrap();
        let start = ready_joints().unwrap();
        let opts = PlanOptions::default();
        let whole = plan(&scene, &dict, &robot, &start, &opts, &Silent).unwrap();
        assert_eq!(
            whole.candidates.last().map(|c| c.fit),
            Some(FitKind::Retry),
            "scene 2 no longer needs the retry: pick another scene for this test"
        );
        let elsewhere = |kind| {
            let p = fallback_plans(&scene, &dict, &robot, &opts, kind, &Silent).unwrap();
            let bytes = postcard::to_allocvec(&p).unwrap();
            postcard::from_bytes::<Vec<protograsp::fit::GraspPlan>>(&bytes).unwrap()
        };
        let (wide, retry) = (elsewhere(FitKind::Wide), elsewhere(FitKind::Retry));
        assert!(!wide.is_empty() && !retry.is_empty());
        let (staged, asked) = stepped(&scene, &dict, &robot, &opts, |p, kind| {
            // The pending plan's own fallback fit (on the standard fit's scene fields, as
            // `plan` computes it) is the one computed from scratch elsewhere.
            let own = p
                .fallback_plans(&scene, &dict, &robot, &opts, &Silent)
                .unwrap();
            assert_eq!(&own, if kind == FitKind::Wide { &wide } else { &retry });
            let wrong = if kind == FitKind::Wide { &retry } else { &wide };
            let other = if kind == FitKind::Wide {
                FitKind::Retry
            } else {
                FitKind::Wide
            };
            let e = p
                .clone()
                .resume(&scene, &robot, &start, &opts, other, wrong.clone())
                .unwrap_err();
            assert_eq!(e.kind(), protograsp::ErrorKind::Mismatch, "{e}");
            if kind == FitKind::Wide {
                p.resume(&scene, &robot, &start, &opts, kind, wide.clone())
                    .unwrap()
            } else {
                // Previewed in two shares (the page's two workers), carried, joined.
                let share = |i| {
                    let r = preview_share(retry.len(), i, 2).unwrap();
                    let part = preview_plans(&scene, &robot, &start, &opts, kind, &retry[r]);
                    let bytes = postcard::to_allocvec(&part.unwrap()).unwrap();
                    postcard::from_bytes::<Previewed>(&bytes).unwrap()
                };
                let joined = Previewed::join(vec![share(0), share(1)]).unwrap();
                let whole = preview_plans(&scene, &robot, &start, &opts, kind, &retry);
                assert_eq!(joined, whole.unwrap());
                p.resume_previewed(&scene, &robot, &opts, joined).unwrap()
            }
        });
        assert_eq!(asked, [FitKind::Wide, FitKind::Retry]);
        assert_eq!(
            serde_json::to_string(&staged).unwrap(),
            serde_json::to_string(&whole).unwrap()
        );
        assert!(fallback_plans(&scene, &dict, &robot, &opts, FitKind::Standard, &Silent).is_err());
    }

    /// The library's plan is the same on 1 and 2 threads (candidates previewed in parallel,
    /// collected in order), and executing it against the in-process simulator sends exactly
    /// the planned moves, every command within the robot's limits (issue 11: a lift or
    /// transfer outside the joint limits is never sent).
    #[test]
    fn the_plan_is_deterministic_and_only_commands_within_the_limits_are_sent() {
        use protograsp::plan::{plan, PlanOptions, Robot, Verdict};
        use protograsp::wire::Request;
        let (s, mesh, scene, dict) = first_scene();
        let robot = Robot::iiwa7_sdh().unwrap();
        let start = ready_joints().unwrap();
        let opts = PlanOptions::default();
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| plan(&scene, &dict, &robot, &start, &opts, &Silent).unwrap())
        };
        let one = on(1);
        let two = on(2);
        assert_eq!(
            serde_json::to_string(&one).unwrap(),
            serde_json::to_string(&two).unwrap()
        );
        assert_eq!(one.verdict, Verdict::Grasp, "{:?}", one.reasons);
        let (grasp, motion) = one.executable().unwrap();
        // The same choice under a no-grasp verdict gives nothing to send.
        let mut declined = one.clone();
        declined.verdict = Verdict::NoGrasp;
        declined.reasons = vec!["every candidate previews as failing".into()];
        let e = declined.executable().unwrap_err();
        assert!(
            e.to_string()
                .contains("every candidate previews as failing"),
            "{e}"
        );
        motion.check_limits(&robot.limits).unwrap();
        let pose = pose7(&s.pose, "pose").unwrap();
        let preview =
            PhysicsJudge::new(&mesh, &pose, s.mass, s.friction, JudgeParams::default()).unwrap();
        let judge = EngineJudge::new(
            preview,
            protograsp_grade::ObjectSpec::from_mesh(&mesh, None, &pose, s.mass, s.friction),
            protograsp_grade::GradeParams::default(),
            Grading::QuasiStaticOnly,
        )
        .unwrap();
        let ctl = Controller::new(SimRobot::with_judge(start, Some(judge)), Config::default());
        let link = Recorder {
            inner: MemLink::new(ctl, Duration::from_millis(5)),
            decoder: protograsp::wire::FrameDecoder::new(),
            seen: Vec::new(),
        };
        let mut client = Client::new(link, ClientConfig::default());
        client.hello().unwrap();
        let exec = ExecOptions {
            poll: Duration::ZERO,
            ..ExecOptions::default()
        };
        let ex = crate::robot_cmd::execute(&mut client, "sim", grasp, motion, &exec).unwrap();
        assert!(ex.outcome.is_some());
        let lim = robot.limits;
        let mut moves = Vec::new();
        for r in &client.link_mut().seen {
            match *r {
                Request::MoveJoints {
                    target,
                    max_velocity,
                } => {
                    for (j, (q, (lo, hi))) in target.iter().zip(lim.position).enumerate() {
                        assert!(*q >= lo && *q <= hi, "joint {} target {q} sent", j + 1);
                        assert!(max_velocity > 0.0 && max_velocity <= lim.velocity[j]);
                    }
                    moves.push(target);
                }
                Request::CloseHand { force } => {
                    assert!(force >= lim.force.0 && force <= lim.force.1)
                }
                Request::Lift { distance } => assert!(distance <= lim.max_lift),
                Request::SetPreshapeOpening { opening, .. } => {
                    assert!(opening >= lim.opening.0 && opening <= lim.opening.1)
                }
                _ => {}
            }
        }
        // Exactly the planned moves (and the planned lift's, if the robot refused its own).
        let planned: Vec<[f64; 7]> = motion.moves.iter().map(|m| m.q).collect();
        assert_eq!(&moves[..planned.len()], &planned[..]);
        assert!(moves.len() == planned.len() || moves[planned.len()..] == motion.lift_path[..]);
    }

    #[test]
    fn wilson_interval() {
        // 46 of 55 (the paper): 84 %, interval about 72-91 %.
        let (lo, hi) = wilson(46, 55);
        assert!(
            (lo - 0.717).abs() < 0.005 && (hi - 0.911).abs() < 0.005,
            "{lo} {hi}"
        );
        assert_eq!(wilson(0, 0), (0.0, 1.0));
        let (lo, hi) = wilson(10, 10);
        assert!(hi > 0.9999 && lo > 0.69 && lo < 0.73, "{lo} {hi}");
    }

    /// Options of an evaluation of the first `limit` shipped scenes, learning the dictionary.
    fn novel_options(limit: usize) -> EvalOptions {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        EvalOptions {
            scenes: vec![root.join("data/scenes/novel.json")],
            splits: Vec::new(),
            demos: root.join("data/demos.json"),
            dict: None,
            limit: Some(limit),
            seed: 0,
            trials: 1,
            exec: ExecOptions::default(),
            select: Selection::Preview,
            grading: EvalGrading::default(),
            quiet: true,
            grade_candidates: 0,
            grade_unheld_only: false,
        }
    }

    /// The scenes' meshes and engine objects are built side by side: a scene whose mesh is
    /// missing fails the run with the first such scene in file order named, and a cancelled
    /// run stops before grasping anything.
    #[test]
    fn the_first_bad_scene_in_file_order_is_reported() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(root.join("data/scenes/novel.json")).unwrap(),
        )
        .unwrap();
        let scenes = v["scenes"].as_array_mut().unwrap();
        scenes.truncate(4);
        for (i, s) in scenes.iter_mut().enumerate() {
            // Absolute paths, so the file can live anywhere; scenes 2 and 3 lose their mesh.
            let object = if i >= 2 {
                format!("no-such-mesh-{i}.obj")
            } else {
                let o = s["object"].as_str().unwrap().to_string();
                root.join("data/scenes").join(o).display().to_string()
            };
            s["object"] = object.into();
            s["name"] = format!("scene-{i}").into();
            s.as_object_mut().unwrap().remove("collision");
        }
        let dir = std::env::temp_dir().join(format!("pg-eval-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("scenes.json");
        std::fs::write(&file, v.to_string()).unwrap();
        let o = EvalOptions {
            scenes: vec![file],
            dict: Some(root.join("www/assets/dictionary.json")),
            limit: None,
            ..novel_options(0)
        };
        let e = run(&o, &Silent).unwrap_err();
        assert!(e.to_string().contains("scene scene-2"), "{e}");
        assert!(!e.to_string().contains("scene-3"), "{e}");
        // Cancelled from the start: nothing is graded. (The grasping loop checks too, so this
        // holds with or without the check among the meshes; it pins the behaviour, not where.)
        let mut cancelled = o.clone();
        cancelled.scenes = vec![root.join("data/scenes/novel.json")];
        cancelled.limit = Some(2);
        let stop = protograsp::progress::Counter::default();
        stop.cancel
            .store(true, std::sync::atomic::Ordering::Relaxed);
        let e = run(&cancelled, &stop).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Cancelled, "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// `--grade-candidates`: other candidates than the executed one, each executed and graded
    /// by the engine, holding previews first; `--json` lists them with every preview.
    #[test]
    fn other_candidates_are_executed_and_graded_beside_the_chosen_one() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let o = EvalOptions {
            dict: Some(root.join("www/assets/dictionary.json")),
            grade_candidates: 2,
            grade_unheld_only: false,
            ..novel_options(1)
        };
        let e = run(&o, &Silent).unwrap();
        let r = &e.results[0];
        let chosen = r
            .log
            .iter()
            .find_map(|l| {
                l.strip_prefix("preview ")?
                    .split_once(" (chosen)")?
                    .0
                    .parse::<usize>()
                    .ok()
            })
            .expect("the executed candidate is named in the log");
        let with_motion = r
            .previews
            .iter()
            .enumerate()
            .filter(|(i, c)| *i != chosen && c.preview.motion.is_some())
            .count();
        assert_eq!(r.candidates.len(), with_motion.min(2));
        assert!(
            !r.candidates.is_empty(),
            "the mug has more than one candidate"
        );
        for g in &r.candidates {
            assert_ne!(g.index, chosen);
            assert!(g.executed.is_ok(), "{:?}", g.executed);
            assert!(g.engine.as_ref().is_some_and(|x| x.grade.is_ok()));
        }
        // Holding previews are graded before failing ones.
        let holds: Vec<bool> = r
            .candidates
            .iter()
            .map(|g| r.previews[g.index].preview.outcome != GraspOutcome::Failure)
            .collect();
        assert!(holds.windows(2).all(|w| w[0] >= w[1]), "{holds:?}");
        let v = to_json(&e);
        let j = &v["scenes"][0];
        assert_eq!(j["previews"].as_array().unwrap().len(), r.previews.len());
        let graded = j["graded_candidates"].as_array().unwrap();
        assert_eq!(graded.len(), r.candidates.len());
        assert!(graded.iter().all(|g| g["engine"]["outcome"].is_string()));
        // The closing features exist exactly for the candidates that closed on the object,
        // and they close it again as the preview did: two fingers or more.
        let features = j["features"].as_array().unwrap();
        assert_eq!(features.len(), r.previews.len());
        for (c, f) in r.previews.iter().zip(features) {
            let closed = c.preview.closed() && c.preview.motion.is_some();
            assert_eq!(!f.is_null(), closed, "{f}");
            if closed {
                assert!(f["fingers"].as_u64().unwrap() >= 2, "{f}");
                let opp = f["opposition_deg"].as_f64().unwrap();
                assert!((0.0..=180.0).contains(&opp), "{f}");
                // Without the thumb on the object no thumb-finger pair is measured.
                if !f["thumb"].as_bool().unwrap() {
                    assert_eq!(opp, 0.0, "{f}");
                }
                // Each finger's stall closure is on the closing line, and the fingers that
                // stalled on the object are the ones counted touching it.
                let closures = f["closures"].as_array().unwrap();
                let stalls = f["stalls"].as_array().unwrap();
                assert_eq!((closures.len(), stalls.len()), (3, 3), "{f}");
                assert!(closures
                    .iter()
                    .all(|c| (0.0..=1.0).contains(&c.as_f64().unwrap())));
                let on = stalls.iter().filter(|s| *s == "object").count() as u64;
                assert_eq!(on, f["fingers"].as_u64().unwrap(), "{f}");
                assert_eq!(stalls[2] == "object", f["thumb"].as_bool().unwrap(), "{f}");
                // The presses' net force is at most their sum; the lever arm is finite.
                let (mf, mt) = (
                    f["imbalance_force"].as_f64().unwrap(),
                    f["imbalance_torque_m"].as_f64().unwrap(),
                );
                assert!(
                    (0.0..=1.0 + 1e-12).contains(&mf) && mt.is_finite() && mt >= 0.0,
                    "{f}"
                );
            }
        }
        // The preview against the true mesh counts every closing judged on both, by the
        // preview's outcome in its rows.
        let m = preview_against_truth(&e.results).unwrap();
        let judged: Vec<_> = r
            .previews
            .iter()
            .zip(features)
            .filter(|(_, f)| f["truth"].is_string())
            .collect();
        assert!(!judged.is_empty());
        assert_eq!(m.iter().flatten().sum::<usize>(), judged.len());
        for (row, o) in m.iter().zip(OUTCOME_ORDER) {
            let n = judged
                .iter()
                .filter(|(c, _)| c.preview.outcome == o)
                .count();
            assert_eq!(row.iter().sum::<usize>(), n, "{o:?}: {m:?}");
        }
        let summary = &v["preview_vs_truth"];
        assert_eq!(summary["closings"].as_u64(), Some(judged.len() as u64));
    }

    #[test]
    fn recall_and_precision_of_the_preview_count_firm_and_loose_as_holding() {
        // Rows: the preview's firm, loose, failure; columns: the truth's.
        let m = [[5, 1, 2], [3, 0, 1], [6, 4, 10]];
        let (recall, precision, n) = holding_recall_precision(&m);
        // Hold on the truth: 5 + 1 + 3 + 0 + 6 + 4 = 19, of which the preview held 9.
        assert_eq!(recall, Some(9.0 / 19.0));
        // The preview holds 12, of which 9 hold on the truth.
        assert_eq!(precision, Some(9.0 / 12.0));
        assert_eq!(n, 32);
        // Nothing holds on either side: neither ratio exists.
        assert_eq!(
            holding_recall_precision(&[[0; 3], [0; 3], [0, 0, 7]]),
            (None, None, 7)
        );
        assert_eq!(preview_against_truth(core::iter::empty()), None);
    }

    #[test]
    fn small_evaluation_gives_a_well_formed_table() {
        let o = novel_options(2);
        let e = run(&o, &Silent).unwrap();
        assert_eq!(e.results.len() + e.skipped.len(), 2);
        assert_eq!(e.table.n(), e.results.len());
        let v = to_json(&e);
        // When the engine grades (the default), an executed grasp's outcome is the engine's,
        // and the quasi-static verdict is reported beside it.
        assert_eq!(
            v["grading"],
            if graded_by_engine(&e) {
                "engine"
            } else {
                "quasi_static"
            }
        );
        for (r, j) in e.results.iter().zip(v["scenes"].as_array().unwrap()) {
            if let Some(Ok(g)) = r.engine.as_ref().map(|x| &x.grade) {
                assert_eq!(
                    r.outcome,
                    firmware_sim::host::engine::wire_outcome(g.outcome)
                );
                assert_eq!(r.reason, g.reason);
                assert_eq!(j["engine"]["outcome"], g.outcome.name());
                assert!(j["engine"]["pushes"].is_array() && j["engine"]["slips"].is_array());
                assert!(j["quasi_static"]["outcome"].is_string(), "{j}");
            }
        }
        let q = &v["quasi_static"];
        assert_eq!(
            ["firm", "loose", "failure", "not_graded"]
                .iter()
                .map(|k| q[*k].as_u64().unwrap())
                .sum::<u64>(),
            e.results.len() as u64
        );
        let t = &v["table"];
        let n = t["grasps"].as_u64().unwrap();
        assert_eq!(
            t["firm"].as_u64().unwrap()
                + t["loose"].as_u64().unwrap()
                + t["failure"].as_u64().unwrap(),
            n
        );
        let ci = t["success_ci95"].as_array().unwrap();
        let rate = t["success_rate"].as_f64().unwrap();
        assert!(ci[0].as_f64().unwrap() <= rate && rate <= ci[1].as_f64().unwrap());
        assert!(t["seconds_per_grasp"].as_f64().unwrap() > 0.0);
        for s in v["scenes"].as_array().unwrap() {
            assert!(
                ["firm", "loose", "failure"].contains(&s["outcome"].as_str().unwrap()),
                "{s}"
            );
        }
        // The preview's contacts beside the true mesh's: every executed grasp's perceived
        // patches are reported, with unit normals, and where the true mesh is touched under
        // the same link the error is the angle between the two normals.
        for (r, j) in e.results.iter().zip(v["scenes"].as_array().unwrap()) {
            let pp = j["perceived_patches"].as_array().unwrap();
            assert_eq!(pp.len(), r.perceived.len());
            for p in &r.perceived {
                assert!((p.normal.length() - 1.0).abs() < 1e-9, "{p:?}");
                match (p.true_normal, p.error_deg()) {
                    (Some(t), Some(d)) => {
                        assert!((t.length() - 1.0).abs() < 1e-9);
                        let c = p.normal.dot(t);
                        assert!(
                            (d.to_radians().cos() - c).abs() < 1e-9 && (0.0..=180.0).contains(&d)
                        );
                    }
                    (None, None) => {}
                    other => panic!("{other:?}"),
                }
            }
        }
        let text = to_text(&e);
        assert!(
            text.contains("TABLE I")
                && text.contains("Firm")
                && text.contains("Loose")
                && text.contains("Failure")
                && text.contains("Wilson"),
            "{text}"
        );
        // Deterministic: the same seed gives the same outcomes; with two runs, run 0 is the
        // single run and run 1 is counted in the table too.
        let again = run(
            &EvalOptions {
                limit: Some(1),
                trials: 2,
                ..o.clone()
            },
            &Silent,
        )
        .unwrap();
        assert_eq!(again.results[0].outcome, e.results[0].outcome);
        assert_eq!(again.results[0].reason, e.results[0].reason);
        assert_eq!(again.results.len(), 2);
        assert_eq!((again.results[0].trial, again.results[1].trial), (0, 1));
        assert_eq!(again.table.n(), 2);
        assert!(to_text(&again).contains("run 1: "));
        assert!(run(&EvalOptions { trials: 0, ..o }, &Silent).is_err());
    }

    /// The perceived object of shared dev scene 21 (a KIT oil bottle, rendered as `evaluate`
    /// renders it with run seed 0: pixels and their completed back, many on one plane) made
    /// the convex hull's face list grow until memory ran out (session 12). Its hull must be a
    /// closed surface (V - E + F = 2, every edge in two faces) holding every point. Reads
    /// `../shared/data` (KIT scans are not vendorable): skips when it is absent.
    #[test]
    fn the_perceived_oil_bottle_has_a_closed_convex_hull() {
        use protograsp::plan::preview::{Perceived, Priors};
        use protograsp::scene::hull::ConvexHull;
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let path = root.join("data/scenes/generated/shared/dev.json");
        let file = read_scenes(&path).unwrap();
        let s = file
            .scenes
            .iter()
            .find(|s| s.name == "dev_kit_LivioClassicOil_021")
            .unwrap()
            .clone();
        let Ok((mesh, others, _)) = scene_meshes(&s, path.parent().unwrap()).unwrap() else {
            eprintln!("skipping: the KIT scan under ../shared/data is absent");
            return;
        };
        let scene = render_scene(&s, &mesh, &others, scene_seed(&s, 0)).unwrap();
        let per = Perceived::from_scene(&scene, 0, &Priors::default()).unwrap();
        let pts = &per.model.samples;
        let h = ConvexHull::new(pts).unwrap();
        let mut edges = std::collections::BTreeMap::new();
        for f in &h.faces {
            for e in 0..3 {
                *edges.entry((f[e], f[(e + 1) % 3])).or_insert(0) += 1;
            }
        }
        assert!(
            edges
                .iter()
                .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1)),
            "an edge not shared by exactly two faces"
        );
        let (v, e, f) = (
            h.vertices.len() as i64,
            edges.len() as i64 / 2,
            h.faces.len() as i64,
        );
        assert_eq!(v - e + f, 2, "V {v} E {e} F {f}");
        // Every point inside, within rounding of the 30 cm scene (the skipped points too).
        for i in 0..h.faces.len() {
            let [a, b, c] = h.triangle(i);
            let n = (b - a).cross(c - a).normalize();
            for q in pts {
                assert!(n.dot(*q - a) < 1e-8, "a point outside face {i}");
            }
        }
        assert!(h.volume() > 0.0);
    }
}
