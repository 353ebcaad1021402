//! Planning in the browser: `protograsp::plan::plan` on a snapshot, the same call and options
//! as `protograsp grasp` (its `--json` prints the same `choice` text byte for byte).
//!
//! The page plans with two workers, because a worker has one thread and the CLI two: the
//! first runs the plan in steps ([`plan_start_impl`], [`plan_resume_impl`]: the standard fit
//! and its previews, then the wide fit's previews), the second the fallback fits meanwhile
//! ([`fallback_impl`]; they need neither the start joints nor the standard fit), handed over
//! as postcard bytes when the first needs them; both preview half the retry's plans
//! ([`preview_share_impl`]). The steps are the ones `plan` itself takes, so the answer
//! is the one-call answer ([`plan_impl`]) byte for byte.

use crate::dict::Dict;
use crate::err;
use crate::fit::{camera, snapshot};
use crate::progress::Guard;
use protograsp::dictionary::Dictionary;
use protograsp::fit::GraspPlan;
use protograsp::plan::{plan, FitKind, Pending, PlanOptions, Previewed, Robot, Shared, Step};
use protograsp::progress::Progress;
use protograsp::snapshot::Scene;
use protograsp::wire::DOF;
use protograsp::{Error, ErrorKind};
use std::cell::RefCell;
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
    let Inputs {
        scene, dict, opts, ..
    } = Inputs::new(cloud_bytes, name, dict_bytes, camera_pose, seed, target)?;
    let robot = Robot::iiwa7_sdh()?;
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

/// What a plan is made from: the prepared snapshot, the dictionary and the options, as
/// [`plan_impl`] builds them from the page's arguments.
struct Inputs {
    scene: Scene,
    dict: Dictionary,
    opts: PlanOptions,
    /// What the fallback fits and previews made here share of the snapshot, once the first
    /// of them has built it ([`protograsp::plan::Shared`]).
    shared: Option<Shared>,
}

/// The page's arguments of a plan but the start joints: snapshot bytes and name, dictionary
/// bytes, camera pose, seed, target.
type Key = (
    Vec<u8>,
    String,
    Vec<u8>,
    Option<Vec<f64>>,
    u64,
    Option<Vec<f64>>,
);

fn key(
    cloud_bytes: &[u8],
    name: &str,
    dict_bytes: &[u8],
    camera_pose: &Option<Vec<f64>>,
    seed: u64,
    target: &Option<Vec<f64>>,
) -> Key {
    (
        cloud_bytes.to_vec(),
        name.to_string(),
        dict_bytes.to_vec(),
        camera_pose.clone(),
        seed,
        target.clone(),
    )
}

impl Inputs {
    fn new(
        cloud_bytes: &[u8],
        name: &str,
        dict_bytes: &[u8],
        camera_pose: Option<Vec<f64>>,
        seed: u64,
        target: Option<Vec<f64>>,
    ) -> Result<Inputs, Error> {
        let target = target_point(target.as_deref())?;
        let dict = Dict::parse_impl(dict_bytes, "dictionary")?.dict;
        let cloud = snapshot(cloud_bytes, name)?;
        let scene =
            protograsp::fit::prepare_snapshot(&cloud, camera(camera_pose)?, &Default::default())
                .map_err(|e| e.context(name))?;
        let opts = PlanOptions {
            seed,
            target,
            ..PlanOptions::default()
        };
        Ok(Inputs {
            scene,
            dict,
            opts,
            shared: None,
        })
    }
}

/// A plan waiting for a fallback fit, with what it is planned on.
struct Waiting {
    inputs: Inputs,
    robot: Robot,
    start: [f64; DOF],
    pending: Pending,
}

thread_local! {
    /// The first worker's plan waiting for a fit ([`plan_start_impl`]); one at a time: a new
    /// plan replaces it.
    static WAITING: RefCell<Option<Waiting>> = const { RefCell::new(None) };
    /// The second worker's last inputs and the arguments they were made from, so its second
    /// fit does not prepare the snapshot again.
    static PREPARED: RefCell<Option<(Key, Inputs)>> = const { RefCell::new(None) };
}

/// Where a plan in steps stands, for the page: the `GraspChoice` JSON text, or the fit it
/// needs (its page name, [`fit_name`], is what [`fallback_impl`] takes).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Staged {
    /// The choice's `serde_json` text, as [`plan_impl`] returns it.
    Done(String),
    /// The fit whose plans [`plan_resume_impl`] needs.
    Needs(FitKind),
}

/// The page's name of a fit: its serde name (`"wide"`, `"retry"`).
pub fn fit_name(kind: FitKind) -> String {
    match serde_json::to_value(kind) {
        Ok(serde_json::Value::String(s)) => s,
        other => format!("{other:?}"),
    }
}

/// The fallback fit named `name` ([`fit_name`]); the standard fit is not one.
fn fit_kind(name: &str) -> Result<FitKind, Error> {
    match serde_json::from_value(serde_json::Value::String(name.into())) {
        Ok(k) if k != FitKind::Standard => Ok(k),
        _ => Err(Error::param(format!(
            "fit: expected \"wide\" or \"retry\", got {name:?}"
        ))),
    }
}

fn staged(step: Step, waiting: impl FnOnce(Pending) -> Waiting) -> Result<Staged, Error> {
    match step {
        Step::Done(choice) => {
            WAITING.with(|w| w.borrow_mut().take());
            serde_json::to_string(&choice)
                .map(Staged::Done)
                .map_err(|e| Error::format(e.to_string()))
        }
        Step::Needs(p) => {
            let needs = p.needs();
            WAITING.with(|w| *w.borrow_mut() = Some(waiting(p)));
            Ok(Staged::Needs(needs))
        }
    }
}

/// The first step of [`plan_impl`]'s plan (`protograsp::plan::plan_start`), the same
/// arguments: done, or kept in this worker until [`plan_resume_impl`] brings the fit it needs.
#[allow(clippy::too_many_arguments)]
pub fn plan_start_impl(
    cloud_bytes: &[u8],
    name: &str,
    dict_bytes: &[u8],
    camera_pose: Option<Vec<f64>>,
    seed: u64,
    start: Option<Vec<f64>>,
    target: Option<Vec<f64>>,
    progress: &dyn Progress,
) -> Result<Staged, Error> {
    WAITING.with(|w| w.borrow_mut().take());
    let inputs = Inputs::new(cloud_bytes, name, dict_bytes, camera_pose, seed, target)?;
    let robot = Robot::iiwa7_sdh()?;
    let start = protograsp::plan::start_joints(start.as_deref())?;
    let step = protograsp::plan::plan_start(
        &inputs.scene,
        &inputs.dict,
        &robot,
        &start,
        &inputs.opts,
        progress,
    )
    .map_err(|e| e.context(name))?;
    staged(step, |pending| Waiting {
        inputs,
        robot,
        start,
        pending,
    })
}

/// What the other worker made of a fallback fit, as postcard bytes: its plans
/// ([`fallback_impl`]) or their previews in shares ([`preview_share_impl`], in order).
pub enum Made<'a> {
    /// The fit's plans.
    Plans(&'a [u8]),
    /// The previews of every share of them.
    Previews(Vec<Vec<u8>>),
}

/// The next step of the plan [`plan_start_impl`] left waiting in this worker, with what was
/// made of fit `fit` (`"wide"` or `"retry"`).
pub fn plan_resume_impl(fit: &str, made: Made<'_>) -> Result<Staged, Error> {
    let kind = fit_kind(fit)?;
    let bad = |e: postcard::Error| Error::format(format!("the {fit} fit's plans: {e}"));
    enum Given {
        Plans(Vec<GraspPlan>),
        Previewed(Previewed),
    }
    // Decoded before the waiting plan is taken: bad bytes leave it waiting.
    let given = match made {
        Made::Plans(b) => Given::Plans(postcard::from_bytes(b).map_err(bad)?),
        Made::Previews(parts) => Given::Previewed(Previewed::join(
            parts
                .iter()
                .map(|b| postcard::from_bytes::<Previewed>(b).map_err(bad))
                .collect::<Result<Vec<_>, _>>()?,
        )?),
    };
    let w = WAITING.with(|w| w.borrow_mut().take()).ok_or_else(|| {
        Error::new(
            ErrorKind::Mismatch,
            "no plan is waiting for a fit here (start one with planStart)",
        )
    })?;
    let Waiting {
        inputs,
        robot,
        start,
        pending,
    } = w;
    // The previews say which fit they are of; `resume_previewed` checks it.
    let step = match given {
        Given::Plans(plans) => {
            pending.resume(&inputs.scene, &robot, &start, &inputs.opts, kind, plans)?
        }
        Given::Previewed(previewed) => {
            pending.resume_previewed(&inputs.scene, &robot, &inputs.opts, previewed)?
        }
    };
    staged(step, |pending| Waiting {
        inputs,
        robot,
        start,
        pending,
    })
}

/// The plans of fallback fit `fit` (`"wide"` or `"retry"`) for the plan with these
/// arguments (`protograsp::plan::fallback_plans`), as postcard bytes for
/// [`plan_resume_impl`] in the other worker. The prepared snapshot is kept for the next call
/// with the same arguments, and for [`preview_share_impl`].
#[allow(clippy::too_many_arguments)]
pub fn fallback_impl(
    cloud_bytes: &[u8],
    name: &str,
    dict_bytes: &[u8],
    camera_pose: Option<Vec<f64>>,
    seed: u64,
    target: Option<Vec<f64>>,
    fit: &str,
    progress: &dyn Progress,
) -> Result<Vec<u8>, Error> {
    let kind = fit_kind(fit)?;
    let k = key(cloud_bytes, name, dict_bytes, &camera_pose, seed, &target);
    let kept = PREPARED
        .with(|p| p.borrow_mut().take())
        .filter(|(kept, _)| *kept == k);
    let mut inputs = match kept {
        Some((_, i)) => i,
        None => Inputs::new(cloud_bytes, name, dict_bytes, camera_pose, seed, target)?,
    };
    let robot = Robot::iiwa7_sdh()?;
    // Built by the first fallback fit here, kept for the next and for the previews.
    let shared = match inputs.shared.take() {
        Some(s) => s,
        None => Shared::new(&inputs.scene, &inputs.opts).map_err(|e| e.context(name))?,
    };
    let plans = shared
        .fallback_plans(
            &inputs.scene,
            &inputs.dict,
            &robot,
            &inputs.opts,
            kind,
            progress,
        )
        .map_err(|e| e.context(name))?;
    inputs.shared = Some(shared);
    PREPARED.with(|p| *p.borrow_mut() = Some((k, inputs)));
    postcard::to_allocvec(&plans).map_err(|e| Error::format(e.to_string()))
}

/// The previews of share `index` of `of` (`protograsp::plan::preview_share`) of the plans
/// of fit `fit` (postcard bytes of [`fallback_impl`]) from joints `start` (default
/// [`START`]), as postcard bytes for [`plan_resume_impl`]: on the plan waiting in this
/// worker, or else on the snapshot [`fallback_impl`] last prepared here.
pub fn preview_share_impl(
    fit: &str,
    plans: &[u8],
    index: usize,
    of: usize,
    start: Option<Vec<f64>>,
) -> Result<Vec<u8>, Error> {
    let kind = fit_kind(fit)?;
    let plans: Vec<GraspPlan> = postcard::from_bytes(plans)
        .map_err(|e| Error::format(format!("the {fit} fit's plans: {e}")))?;
    let range = protograsp::plan::preview_share(plans.len(), index, of)?;
    let start = protograsp::plan::start_joints(start.as_deref())?;
    let robot = Robot::iiwa7_sdh()?;
    // On what the plan or the fallback fits here built of the snapshot.
    let preview = |i: &Inputs, shared: Option<&Shared>| {
        let plans = &plans[range.clone()];
        match shared {
            Some(s) => s.preview_plans(&i.scene, &robot, &start, &i.opts, kind, plans),
            None => protograsp::plan::preview_plans(&i.scene, &robot, &start, &i.opts, kind, plans),
        }
    };
    let waiting = WAITING.with(|w| {
        w.borrow()
            .as_ref()
            .map(|w| preview(&w.inputs, Some(w.pending.shared())))
    });
    let made = match waiting {
        Some(p) => p,
        None => PREPARED
            .with(|p| {
                p.borrow()
                    .as_ref()
                    .map(|(_, i)| preview(i, i.shared.as_ref()))
            })
            .ok_or_else(|| {
                Error::new(
                    ErrorKind::Mismatch,
                    "no snapshot here to preview on (no plan waits, no fallback fit was made)",
                )
            })?,
    }?;
    postcard::to_allocvec(&made).map_err(|e| Error::format(e.to_string()))
}
