//! How fast the object of each executed grasp of a physics dump creeps on the table by itself
//! (no hand near it): `rest_pose` over 1 s and over 3 s, the difference per second.
//!
//! ```sh
//! cargo run --release -p protograsp-grade --example rest -- DUMP [--no-com] [--one-hull] [--max-points N] [--set k=v]...
//! ```
//!
//! `--no-com`: the centre of mass of the collision parts instead of the visual mesh's solid;
//! `--one-hull`: one hull of all the parts; `--max-points N`: each part thinned to N points
//! (`object::simplified`); `--set k=v`: a `GradeParams` field (JSON value). PHYSICS.md, "The
//! objects that walk on the table by themselves", has the figures.
use protograsp_grade::{object::simplified, rest_pose, GradeParams, GraspTask, Hand};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: rest DUMP [--no-com] [--one-hull] [--max-points N] [--set k=v]...";
    let path = args.first().ok_or(usage)?;
    let dump: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path)?)?;
    let mut params = serde_json::to_value(GradeParams::default())?;
    let mut it = args[1..].iter();
    let (mut no_com, mut one_hull, mut max_points) = (false, false, None);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--no-com" => no_com = true,
            "--one-hull" => one_hull = true,
            "--max-points" => max_points = Some(it.next().ok_or(usage)?.parse::<usize>()?),
            "--set" => {
                let kv = it.next().ok_or("--set needs k=v")?;
                let (k, v) = kv.split_once('=').ok_or("--set needs k=v")?;
                params[k] = serde_json::from_str(v)?;
            }
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let params: GradeParams = serde_json::from_value(params)?;
    let hand = Hand::sdh()?;
    let executed = dump["executed"]
        .as_array()
        .ok_or("the dump has no executed grasps")?;
    for x in executed {
        let mut task: GraspTask = serde_json::from_value(x["task"].clone())?;
        if no_com {
            task.object.com = None;
        }
        if one_hull {
            task.object.parts = vec![task.object.parts.concat()];
        }
        if let Some(n) = max_points {
            for part in &mut task.object.parts {
                *part = simplified(part, n);
            }
        }
        let (a, _) = rest_pose(&hand, &task.object, &params, 1.0)?;
        let (b, t) = rest_pose(&hand, &task.object, &params, 3.0)?;
        println!(
            "{:40} moved {:5.1} mm in 1 s, then {:4.1} mm/s (at rest after {t:.2} s, or not by 3 s)",
            x["scene"].as_str().unwrap_or("?"),
            (a.t - task.object.pose.t).length() * 1000.0,
            (b.t - a.t).length() * 1000.0 / 2.0,
        );
    }
    Ok(())
}
