//! Snapshot commands: fit, align, render.

use crate::progress::Bar;
use protograsp::dictionary::Dictionary;
use protograsp::fit::{align_snapshot, fit_snapshot, FitParams};
use protograsp::io::{read_cloud_file, read_geometry_file, write_cloud_file, Geometry};
use protograsp::render::{render as core_render, Camera, Intrinsics, Placed, RenderOptions, Table};
use protograsp::snapshot::CameraPlacement;
use protograsp::{Error, ErrorKind, Pose};
use std::path::Path;
use std::time::Instant;

/// `tx,ty,tz,qw,qx,qy,qz` to a pose, refusing non-rotations.
pub fn parse_pose(s: &str, what: &str) -> Result<Pose, Error> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    let v = v.map_err(|_| {
        Error::param(format!(
            "{what}: {s:?} is not seven comma-separated numbers"
        ))
    })?;
    if v.len() != 7 {
        return Err(Error::param(format!(
            "{what}: expected tx,ty,tz,qw,qx,qy,qz (7 numbers), got {}",
            v.len()
        )));
    }
    Pose::try_from_parts([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]]).map_err(|e| e.context(what))
}

/// The camera placement as a `--camera-pose` value and its height and tilt over the table.
fn placement_line(c: &CameraPlacement) -> String {
    // q and -q are the same rotation: print the one with w >= 0.
    let mut q = c.pose.quaternion_wxyz();
    if q[0] < 0.0 {
        q = q.map(|x| -x);
    }
    format!(
        "camera pose {} --camera-pose {:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5} ({:.3} m above the table, optical axis {:.1} deg below it)",
        if c.estimated { "estimated (none given):" } else { "given:" },
        c.pose.t.x, c.pose.t.y, c.pose.t.z, q[0], q[1], q[2], q[3], c.height, c.tilt_deg
    )
}

fn read_dict(path: &Path) -> Result<Dictionary, Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", path.display())))?;
    Dictionary::from_json(&text).map_err(|e| e.context(path.display()))
}

pub fn fit(
    snapshot: &Path,
    dict: &Path,
    camera: Option<&str>,
    seed: u64,
    (chains, steps, chain_points): (usize, usize, usize),
    json: bool,
    quiet: bool,
) -> Result<(), Error> {
    let t0 = Instant::now();
    let cloud = read_cloud_file(snapshot)?;
    let dict = read_dict(dict)?;
    let camera = camera.map(|c| parse_pose(c, "--camera-pose")).transpose()?;
    let mut params = FitParams {
        seed,
        ..Default::default()
    };
    params.anneal.chains = chains;
    params.anneal.steps = steps;
    params.chain_points = chain_points;
    let bar = Bar::new(quiet || json);
    let (report, scene) = match fit_snapshot(&dict, &cloud, camera, &params, &bar) {
        Ok(r) => r,
        // No table plane in the snapshot (an object-only cloud): nothing to plan against, a
        // clear `best: null` rather than a failure.
        Err(e) if e.kind() == ErrorKind::NoConvergence => {
            bar.finish();
            let reason = format!("cannot plan: {e}");
            if json {
                println!(
                    "{}",
                    serde_json::json!({"best": null, "reason": reason, "prototypes": [], "seconds": t0.elapsed().as_secs_f64()})
                );
            } else {
                println!("best: none ({reason})");
            }
            return Ok(());
        }
        Err(e) => return Err(e.context(snapshot.display())),
    };
    bar.finish();
    let secs = t0.elapsed().as_secs_f64();
    if json {
        let mut v = serde_json::to_value(&report).map_err(|e| Error::format(e.to_string()))?;
        v["seconds"] = serde_json::json!(secs);
        v["camera_pose"] = serde_json::to_value(scene.camera_pose).unwrap_or_default();
        v["camera_pose_estimated"] = serde_json::json!(scene.camera_pose_estimated);
        v["camera"] = serde_json::to_value(scene.camera_placement()).unwrap_or_default();
        println!("{v}");
    } else {
        eprintln!(
            "scene: {} points, {} above the table in {} objects",
            scene.points.len(),
            report.scene.object_points,
            scene.objects.len(),
        );
        eprintln!("{}", placement_line(&scene.camera_placement()));
        for p in &report.prototypes {
            match p.score {
                Some(s) => println!("prototype #{} {:9} score {s:.3}", p.prototype, p.preshape.name()),
                None => println!(
                    "prototype #{} {:9} no feasible pose (refused: {} table, {} collision, {} unreachable)",
                    p.prototype,
                    p.preshape.name(),
                    p.refusals.table,
                    p.refusals.collision,
                    p.refusals.unreachable
                ),
            }
        }
        match &report.best {
            Some(b) => {
                let w = b.wrist_pose;
                println!(
                    "best: prototype #{} ({}), score {:.3}, wrist at [{:.3}, {:.3}, {:.3}] q_wxyz [{:.3}, {:.3}, {:.3}, {:.3}]",
                    b.prototype, b.preshape.name(), b.score, w.t.x, w.t.y, w.t.z, w.r.w, w.r.x, w.r.y, w.r.z
                );
                println!(
                    "joints: {}",
                    b.joints
                        .iter()
                        .map(|q| format!("{q:.4}"))
                        .collect::<Vec<_>>()
                        .join(" ")
                );
            }
            None => println!(
                "best: none ({})",
                report.reason.as_deref().unwrap_or("no feasible grasp")
            ),
        }
        eprintln!("{secs:.2} s");
    }
    Ok(())
}

pub fn align(
    model: &Path,
    snapshot: &Path,
    camera: Option<&str>,
    seed: u64,
    json: bool,
) -> Result<(), Error> {
    let t0 = Instant::now();
    let (mp, mn) = match read_geometry_file(model)? {
        Geometry::Mesh(m) => {
            let c = m.sample_surface(4000, seed)?;
            let n = c.normals.clone().unwrap_or_default();
            (c.points, n)
        }
        Geometry::Cloud(c) => {
            let c = c.finite();
            c.require_finite(&model.display().to_string())?;
            let n = c
                .normals
                .clone()
                .unwrap_or_else(|| vec![Default::default(); c.len()]);
            (c.points, n)
        }
    };
    let cloud = read_cloud_file(snapshot)?;
    let camera = camera.map(|c| parse_pose(c, "--camera-pose")).transpose()?;
    let params = FitParams {
        seed,
        ..Default::default()
    };
    // The same rules as `fit` for the table and the base frame; the pose comes back in the
    // snapshot's own coordinates either way.
    let (a, scene) = align_snapshot(&mp, &mn, &cloud, camera, &params)
        .map_err(|e| e.context(snapshot.display()))?;
    let pose = a.pose;
    let placement = scene.camera_placement();
    let secs = t0.elapsed().as_secs_f64();
    if json {
        println!(
            "{}",
            serde_json::json!({"pose": pose, "score": a.score, "camera": placement, "seconds": secs})
        );
    } else {
        let q = pose.quaternion_wxyz();
        println!(
            "pose: {:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5}  score {:.3}",
            pose.t.x, pose.t.y, pose.t.z, q[0], q[1], q[2], q[3], a.score
        );
        eprintln!("{}", placement_line(&placement));
        eprintln!("{secs:.2} s");
    }
    Ok(())
}

pub fn render(
    mesh: &Path,
    object_pose: &str,
    camera_pose: &str,
    out: &Path,
    noise: bool,
    base_frame: bool,
    seed: u64,
) -> Result<(), Error> {
    let m = protograsp::io::read_mesh_file(mesh)?;
    let op = parse_pose(object_pose, "--object-pose")?;
    let cp = parse_pose(camera_pose, "--camera-pose")?;
    let cam = Camera::new(Intrinsics::KINECT, cp);
    let opts = RenderOptions {
        noise,
        seed,
        ..Default::default()
    };
    let img = core_render(
        &cam,
        &[Placed::new(&m, op)],
        &Table::rect(op.t.x, op.t.y, 1.2, 0.8),
        &opts,
    )?;
    let cloud = if base_frame {
        img.cloud_world()
    } else {
        img.cloud_camera()
    };
    write_cloud_file(out, &cloud)?;
    eprintln!(
        "wrote {} ({} x {}, {} finite points)",
        out.display(),
        cloud.width,
        cloud.height,
        cloud.finite_count()
    );
    Ok(())
}
