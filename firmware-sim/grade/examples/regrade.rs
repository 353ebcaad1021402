//! Grade again the grasps of a physics dump (`protograsp evaluate --dump-physics DUMP`, its
//! `executed` list) with changed settings, and print the new outcome beside the recorded one:
//! the tool for asking "does this grade depend on that setting?".
//!
//! ```sh
//! cargo run --release -p protograsp-grade --example regrade -- DUMP \
//!     [--only SCENE] [--set table_friction=0 --set solver_iterations=4] [--force N] [--trace]
//!
//! `--force N` grades every task at a grip force of N newtons instead of the recorded one (the
//! same motion: what a stronger or weaker grip alone changes).
//! ```
use protograsp_grade::{grade, GradeParams, GraspTask, Hand};
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("regrade: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let mut dump = None;
    let mut only: Vec<String> = Vec::new();
    let mut sets: Vec<(String, f64)> = Vec::new();
    let mut trace = false;
    let mut force: Option<f64> = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--trace" => trace = true,
            "--force" => {
                let v = args.next().ok_or("--force needs newtons")?;
                force = Some(v.parse().map_err(|e| format!("--force: {e}"))?);
            }
            "--only" => only.push(args.next().ok_or("--only needs a scene name")?),
            "--set" => {
                let kv = args.next().ok_or("--set needs key=value")?;
                let (k, v) = kv.split_once('=').ok_or("--set needs key=value")?;
                let v: f64 = v.parse().map_err(|e| format!("--set {k}: {e}"))?;
                sets.push((k.to_string(), v));
            }
            _ if dump.is_none() => dump = Some(a),
            _ => return Err(format!("unexpected argument '{a}'")),
        }
    }
    let dump = dump.ok_or("usage: regrade DUMP [--only SCENE] [--set key=value]")?;
    let text = std::fs::read_to_string(&dump).map_err(|e| format!("{dump}: {e}"))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{dump}: {e}"))?;
    let executed = v["executed"]
        .as_array()
        .ok_or_else(|| format!("{dump}: no 'executed' list (a version 2 dump)"))?;
    let hand = Hand::sdh().map_err(|e| e.to_string())?;
    let (mut same, mut n) = (0, 0);
    for x in executed {
        let scene = x["scene"].as_str().unwrap_or("?");
        if !only.is_empty() && !only.iter().any(|o| o == scene) {
            continue;
        }
        let mut task: GraspTask =
            serde_json::from_value(x["task"].clone()).map_err(|e| format!("{scene}: task: {e}"))?;
        if let Some(f) = force {
            task.force = f;
        }
        let mut pv = serde_json::to_value(
            serde_json::from_value::<GradeParams>(x["params"].clone()).unwrap_or_default(),
        )
        .map_err(|e| e.to_string())?;
        for (k, val) in &sets {
            if pv.get(k).is_none() {
                return Err(format!("--set {k}: GradeParams has no such field"));
            }
            pv[k] = if pv[k].is_u64() {
                serde_json::json!(*val as u64)
            } else {
                serde_json::json!(*val)
            };
        }
        let params: GradeParams = serde_json::from_value(pv).map_err(|e| e.to_string())?;
        let t0 = std::time::Instant::now();
        let g = grade(&hand, &task, &params).map_err(|e| format!("{scene}: {e}"))?;
        let was = x["grade"]["outcome"].as_str().unwrap_or("?");
        n += 1;
        if was == g.outcome.name() {
            same += 1;
        }
        println!(
            "{scene:32} {was:8} -> {:8} approach {:4.1} mm {:4.1} deg, {} pushes  fingers {} rise {:5.1}/{:4.1} cm  in hand {:5.1} mm {:4.1} deg  [{}] {:.1} s  (quasi-static {})",
            g.outcome.name(),
            1000.0 * g.measures.approach_shift,
            g.measures.approach_tilt.to_degrees(),
            g.pushes.len(),
            g.fingers_on_object,
            100.0 * g.measures.object_rise,
            100.0 * g.measures.palm_rise,
            1000.0 * g.measures.lift_shift,
            g.measures.lift_turn.to_degrees(),
            g.reason,
            t0.elapsed().as_secs_f64(),
            x["quasi_static"].as_str().unwrap_or("?"),
        );
        if trace {
            print_trace(&g);
        }
    }
    println!("{same} of {n} unchanged");
    Ok(())
}

/// The object's shift and turn in the palm frame, relative to the last trace point before the
/// lift, at every trace point from then on.
fn print_trace(g: &protograsp_grade::Grade) {
    use protograsp_grade::Phase;
    let Some(k0) = g.trace.iter().rposition(|p| p.phase == Phase::Close) else {
        return;
    };
    let r = g.trace[k0].in_palm;
    for p in &g.trace[k0..] {
        let d = (p.in_palm.t - r.t).length();
        let turn = 2.0 * (p.in_palm.r * r.r.inverse()).w.abs().min(1.0).acos();
        println!(
            "  t {:6.3} {:?}: {:5.1} mm {:5.1} deg  palm z {:.3}",
            p.t,
            p.phase,
            1000.0 * d,
            turn.to_degrees(),
            p.palm_z
        );
    }
}
