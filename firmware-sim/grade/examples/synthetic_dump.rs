//! A physics dump (the `executed` list of `protograsp evaluate --dump-physics`, version 2) of
//! the synthetic tasks of `tests/grade.rs`, graded by the engine, for
//! `scripts/validate_physics.py`:
//!
//! ```text
//! cargo run --release -p protograsp-grade --example synthetic_dump -- OUT.json
//! python3 scripts/validate_physics.py OUT.json
//! ```
//!
//! Each entry also carries `truth`: what first principles say of the case (`firm`, `failure`,
//! `not_firm` = loose or failure).

#[path = "../tests/synthetic/mod.rs"]
mod synthetic;

use protograsp_grade::{grade, GradeParams, Hand};
use std::process::ExitCode;

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let (Some(out), None) = (args.next(), args.next()) else {
        return Err("usage: synthetic_dump OUT.json".into());
    };
    let hand = Hand::sdh().map_err(|e| e.to_string())?;
    let params = GradeParams::default();
    let mut executed = Vec::new();
    for (name, task, truth) in synthetic::cases() {
        let t0 = std::time::Instant::now();
        let g = grade(&hand, &task, &params).map_err(|e| format!("{name}: {e}"))?;
        let seconds = t0.elapsed().as_secs_f64();
        eprintln!("{name:<18} {:<8} {}", g.outcome.name(), g.reason);
        executed.push(serde_json::json!({
            "scene": name,
            "trial": 0,
            "split": "synthetic",
            "object": name,
            "task": task,
            "params": params,
            "truth": truth.name(),
            "grade": g.dumped(seconds),
        }));
    }
    let dump = serde_json::json!({"version": 2, "grasps": [], "executed": executed});
    let text = serde_json::to_string_pretty(&dump).map_err(|e| e.to_string())?;
    std::fs::write(&out, text).map_err(|e| format!("{out}: {e}"))?;
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("synthetic_dump: {e}");
            ExitCode::FAILURE
        }
    }
}
