//! `protograsp plan`: the plan `protograsp grasp` would execute, without a robot. With
//! `--json` it prints `{"choice": CHOICE}`, CHOICE byte for byte the text `grasp --json` prints
//! under `"choice"` and the browser's `planGrasp` returns for the same files, camera pose, seed
//! and start joints.

use crate::robot_cmd::{outcome_name, parse_point, plan_options, with_choice, ExecOptions};
use protograsp::plan::{Selection, Verdict};
use protograsp::wire::DOF;
use protograsp::{Error, ErrorKind};
use std::io::Write;
use std::path::Path;

/// Start joints from `q1,...,q7` (radians); default the simulator's start pose
/// ([`protograsp::kinematics::HOME`]), where `grasp` against a fresh simulator starts.
pub fn start_joints(s: Option<&str>) -> Result<[f64; DOF], Error> {
    let Some(s) = s else {
        return protograsp::plan::start_joints(None);
    };
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| Error::param(format!("--start: expected {DOF} numbers, got {s:?}")))?;
    protograsp::plan::start_joints(Some(&v)).map_err(|e| e.context("--start"))
}

/// `protograsp plan SNAPSHOT --dict DICT [--camera-pose P] [--seed N] [--start Q] [--target X]
/// [--json]`. `target`: a point `x,y,z` near the object to grasp (as `grasp --target`).
#[allow(clippy::too_many_arguments)]
pub fn plan(
    snapshot: &Path,
    dict: &Path,
    camera_pose: Option<&str>,
    seed: u64,
    start: Option<&str>,
    target: Option<&str>,
    json: bool,
    quiet: bool,
    out: &mut dyn Write,
) -> Result<(), Error> {
    let start = start_joints(start)?;
    let target = target.map(parse_point).transpose()?;
    let cloud = protograsp::io::read_cloud_file(snapshot)?;
    let text = std::fs::read_to_string(dict)
        .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", dict.display())))?;
    let dict = protograsp::dictionary::Dictionary::from_json(&text)
        .map_err(|e| e.context(dict.display()))?;
    let camera = camera_pose
        .map(|c| crate::snap::parse_pose(c, "--camera-pose"))
        .transpose()?;
    let scene = protograsp::fit::prepare_snapshot(&cloud, camera, &Default::default())
        .map_err(|e| e.context(snapshot.display()))?;
    let robot = protograsp::plan::Robot::iiwa7_sdh()?;
    let bar = crate::progress::Bar::new(quiet || json);
    let choice = protograsp::plan::plan(
        &scene,
        &dict,
        &robot,
        &start,
        &protograsp::plan::PlanOptions {
            target,
            ..plan_options(&ExecOptions::default(), seed, Selection::Preview)
        },
        &bar,
    )
    .map_err(|e| e.context(snapshot.display()))?;
    bar.finish();
    let text = if json {
        with_choice(&choice, serde_json::json!({}))?
    } else {
        // What the robot would be sent: `grasp` and `attempt` execute (GraspChoice::executable).
        let mut t = match choice.executable() {
            Ok((g, _)) => format!(
                "{}: candidate {} of {}, prototype #{} ({}), score {:.4}, expected {}\n",
                if choice.verdict == Verdict::Attempt {
                    "attempt"
                } else {
                    "grasp"
                },
                choice
                    .chosen
                    .map_or_else(|| "-".to_string(), |i| i.to_string()),
                choice.candidates.len(),
                g.prototype,
                g.preshape.name(),
                g.score,
                choice.expected.map_or("?", outcome_name)
            ),
            Err(e) => format!("{e}\n"),
        };
        for (i, c) in choice.candidates.iter().enumerate() {
            let p = &c.preview;
            t.push_str(&format!(
                "{} {i}: #{} {} opened {:.0} deg: {}: {}\n",
                if Some(i) == choice.chosen { "*" } else { " " },
                p.plan.prototype,
                p.plan.preshape.name(),
                p.opening.to_degrees(),
                outcome_name(p.outcome),
                p.reason
            ));
        }
        t
    };
    writeln!(out, "{}", text.trim_end()).map_err(|e| Error::new(ErrorKind::Io, e.to_string()))
}
