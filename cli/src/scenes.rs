//! `protograsp scenes generate`: draw benchmark scenes from a pool ([`protograsp::scene`]),
//! render their snapshots with the Kinect model, and write scene files `evaluate` reads.
//!
//! One file per split, `DIR/<split>.json` (the scene format of [`crate::evaluate`], version 1,
//! with the generator's fields added), mesh paths relative to it; with snapshots, each
//! scene's depth cloud in the camera frame as `DIR/<split>/<scene>.pcd`.

use protograsp::kinematics::Chain;
use protograsp::render::{render, Camera, Intrinsics, Placed, RenderOptions, Table};
use protograsp::scene::{generate, GenParams, Pool, Prepared, RestParams, Scene, Split};
use protograsp::{Error, ErrorKind};
use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// Options of [`command`].
#[derive(Debug, Clone)]
pub struct GenerateOptions {
    /// Pool file.
    pub pool: PathBuf,
    /// Seed.
    pub seed: u64,
    /// Scenes per split.
    pub count: usize,
    /// Output folder.
    pub out: PathBuf,
    /// Objects per scene (min, max).
    pub objects: (usize, usize),
    /// Splits to draw.
    pub splits: Vec<Split>,
    /// Write the rendered snapshots as PCD.
    pub snapshots: bool,
}

fn io_err(p: &Path, e: impl std::fmt::Display) -> Error {
    Error::new(ErrorKind::Io, format!("{}: {e}", p.display()))
}

/// `path` made absolute and free of `.` and `..` (without touching the file system).
fn normal(path: &Path) -> Result<PathBuf, Error> {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(|e| io_err(path, e))?
            .join(path)
    };
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    Ok(out)
}

/// `to` relative to the folder `from` (both normalised), with `/` separators.
pub fn relative(from: &Path, to: &Path) -> Result<String, Error> {
    let (f, t) = (normal(from)?, normal(to)?);
    let fc: Vec<_> = f.components().collect();
    let tc: Vec<_> = t.components().collect();
    let common = fc.iter().zip(&tc).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".into(); fc.len() - common];
    parts.extend(
        tc[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    Ok(parts.join("/"))
}

/// Prepared objects, and the names of those that could not be prepared with why.
pub type PreparedPool = (Vec<Prepared>, Vec<(String, String)>);

/// Load and prepare the pool's objects of `splits`; objects that cannot be prepared are
/// returned with why.
pub fn prepare(pool_path: &Path, pool: &Pool, splits: &[Split]) -> Result<PreparedPool, Error> {
    let base = pool_path.parent().unwrap_or(Path::new("."));
    let mut ok = Vec::new();
    let mut bad = Vec::new();
    for o in pool.objects.iter().filter(|o| splits.contains(&o.split)) {
        let path = base.join(&o.mesh);
        let mesh = protograsp::io::read_mesh_file(&path).map_err(|e| e.context(&o.name))?;
        match Prepared::new(o, mesh, &RestParams::default()) {
            Ok(p) => ok.push(p),
            Err(e) => bad.push((o.name.clone(), e.to_string())),
        }
    }
    Ok((ok, bad))
}

fn pose_json(p: &protograsp::Pose) -> serde_json::Value {
    let q = p.quaternion_wxyz();
    serde_json::json!([p.t.x, p.t.y, p.t.z, q[0], q[1], q[2], q[3]])
}

/// The scene file entry of one drawn scene.
pub fn scene_json(
    s: &Scene,
    objects: &[Prepared],
    pool_dir: &Path,
    out_dir: &Path,
    snapshot: Option<&str>,
) -> Result<serde_json::Value, Error> {
    let t = &s.target;
    let o = &objects[t.object];
    let mesh = |m: &str| relative(out_dir, &pool_dir.join(m));
    let f = &o.faces[t.face];
    let name = format!("{}_{}_{:03}", s.split.name(), o.object.name, s.index);
    let others: Vec<serde_json::Value> = s
        .others
        .iter()
        .map(|p| {
            let q = &objects[p.object];
            Ok(serde_json::json!({
                "object_name": q.object.name,
                "object": mesh(&q.object.mesh)?,
                "scale": q.object.scale,
                "pose": pose_json(&p.pose),
                "mass": p.mass,
            }))
        })
        .collect::<Result<_, Error>>()?;
    let mut v = serde_json::json!({
        "name": name,
        "split": s.split.name(),
        "object_name": o.object.name,
        "object": mesh(&o.object.mesh)?,
        "scale": o.object.scale,
        "pose": pose_json(&t.pose),
        "mass": t.mass,
        "friction": t.friction,
        "camera_pose": pose_json(&s.camera),
        "optional": true,
        "others": others,
        "render_seed": s.render_seed,
        "note": format!(
            "{}; resting face {} of {} (tipping angle {:.0} deg), yaw {:.0} deg, reached from the {}, {} camera",
            o.object.note,
            t.face,
            o.faces.len(),
            f.tipping_angle.to_degrees(),
            t.yaw.to_degrees(),
            t.approach.name(),
            if s.fixed_camera { "fixed" } else { "placed" }
        ),
    });
    if let Some(c) = &o.object.collision {
        v["collision"] = mesh(c)?.into();
    }
    if let Some(p) = snapshot {
        v["snapshot"] = p.into();
    }
    Ok(v)
}

/// Render a drawn scene's snapshot (all its objects, the table) with the Kinect model.
pub fn render_scene(
    s: &Scene,
    objects: &[Prepared],
) -> Result<protograsp::render::DepthImage, Error> {
    let placed: Vec<Placed> = std::iter::once(&s.target)
        .chain(&s.others)
        .map(|p| Placed::new(&objects[p.object].mesh, p.pose))
        .collect();
    let c = s.target.pose.t;
    render(
        &Camera::new(Intrinsics::KINECT, s.camera),
        &placed,
        &Table::rect(c.x, c.y, 1.2, 0.8),
        &RenderOptions {
            seed: s.render_seed,
            ..Default::default()
        },
    )
}

/// `protograsp scenes generate`.
pub fn command(o: &GenerateOptions, out: &mut dyn Write) -> Result<(), Error> {
    let text = std::fs::read_to_string(&o.pool).map_err(|e| io_err(&o.pool, e))?;
    let pool = Pool::from_json(&text).map_err(|e| e.context(o.pool.display()))?;
    let (objects, bad) = prepare(&o.pool, &pool, &o.splits)?;
    for (n, why) in &bad {
        writeln!(out, "left out {n}: {why}").map_err(|e| io_err(&o.out, e))?;
    }
    std::fs::create_dir_all(&o.out).map_err(|e| io_err(&o.out, e))?;
    let arm = Chain::iiwa7()?;
    let pool_dir = o.pool.parent().unwrap_or(Path::new("."));
    for &split in &o.splits {
        let params = GenParams {
            seed: o.seed,
            count: o.count,
            objects: o.objects,
            ..Default::default()
        };
        let scenes = generate(&objects, split, &arm, &params)?;
        let mut entries = Vec::new();
        for s in &scenes {
            let snap = if o.snapshots {
                let img = render_scene(s, &objects)?;
                let dir = o.out.join(split.name());
                std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
                let name = format!(
                    "{}_{}_{:03}.pcd",
                    split.name(),
                    objects[s.target.object].object.name,
                    s.index
                );
                protograsp::io::write_cloud_file(&dir.join(&name), &img.cloud_camera())?;
                Some(format!("{}/{name}", split.name()))
            } else {
                None
            };
            entries.push(scene_json(s, &objects, pool_dir, &o.out, snap.as_deref())?);
        }
        let n_obj = objects.iter().filter(|p| p.object.split == split).count();
        let file = serde_json::json!({
            "version": 1,
            "split": split.name(),
            "note": format!(
                "Generated by `protograsp scenes generate --pool {} --seed {} --count {} --objects {}..{}`: {} scenes of the {} split ({} objects). Paths are relative to this file.",
                o.pool.display(), o.seed, o.count, o.objects.0, o.objects.1, scenes.len(), split.name(), n_obj
            ),
            "left_out": bad.iter().map(|(n, w)| serde_json::json!({"name": n, "why": w})).collect::<Vec<_>>(),
            "scenes": entries,
        });
        let path = o.out.join(format!("{}.json", split.name()));
        let mut text =
            serde_json::to_string_pretty(&file).map_err(|e| Error::format(e.to_string()))?;
        text.push('\n');
        std::fs::write(&path, text).map_err(|e| io_err(&path, e))?;
        writeln!(
            out,
            "{}: {} scenes from {} objects",
            path.display(),
            scenes.len(),
            n_obj
        )
        .map_err(|e| io_err(&path, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths() {
        assert_eq!(
            relative(Path::new("/a/b/c"), Path::new("/a/d/e.obj")).unwrap(),
            "../../d/e.obj"
        );
        assert_eq!(
            relative(Path::new("/a/b"), Path::new("/a/b/x/../y.obj")).unwrap(),
            "y.obj"
        );
    }

    /// The committed pools: dev and test share no object, neither shares one with
    /// training, every demo mesh is training, and an object keeps its split across pools.
    #[test]
    fn pools_keep_dev_test_and_training_apart() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut split_of: std::collections::BTreeMap<String, Split> = Default::default();
        let mut mesh_of: std::collections::BTreeMap<PathBuf, String> = Default::default();
        for name in ["default.json", "shared.json"] {
            let path = root.join("data/pools").join(name);
            let pool = Pool::from_json(&std::fs::read_to_string(&path).unwrap()).unwrap();
            for o in &pool.objects {
                if let Some(s) = split_of.insert(o.name.clone(), o.split) {
                    assert_eq!(s, o.split, "{} changes split between pools", o.name);
                }
                let m = normal(&path.parent().unwrap().join(&o.mesh)).unwrap();
                if let Some(n) = mesh_of.insert(m.clone(), o.name.clone()) {
                    panic!("{} is both {n} and {}", m.display(), o.name);
                }
            }
            for s in &pool.skipped {
                assert!(!s.reason.is_empty());
            }
        }
        let demos: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(root.join("data/demos.json")).unwrap())
                .unwrap();
        for d in demos["demos"].as_array().unwrap() {
            let m = normal(&root.join("data").join(d["object"].as_str().unwrap())).unwrap();
            let name = &mesh_of[&m];
            assert_eq!(split_of[name], Split::Training, "{name}");
        }
        let count = |s| split_of.values().filter(|&&x| x == s).count();
        assert!(count(Split::Test) >= 10 && count(Split::Dev) >= 4);
    }

    /// Generating from the default pool twice gives the same files, and every scene's
    /// objects rest on the table.
    #[test]
    fn generate_default_pool_is_deterministic() {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let dir = std::env::temp_dir().join(format!("pg-scenes-{}", std::process::id()));
        let o = GenerateOptions {
            pool: root.join("data/pools/default.json"),
            seed: 3,
            count: 3,
            out: dir.join("a"),
            objects: (1, 2),
            splits: vec![Split::Dev],
            snapshots: true,
        };
        command(&o, &mut Vec::new()).unwrap();
        command(
            &GenerateOptions {
                out: dir.join("b"),
                ..o.clone()
            },
            &mut Vec::new(),
        )
        .unwrap();
        let a = std::fs::read_to_string(dir.join("a/dev.json")).unwrap();
        let b = std::fs::read_to_string(dir.join("b/dev.json")).unwrap();
        assert_eq!(a, b);
        let f = crate::evaluate::read_scenes(&dir.join("a/dev.json")).unwrap();
        assert_eq!(f.scenes.len(), 3);
        for s in &f.scenes {
            assert_eq!(s.split.as_deref(), Some("dev"));
            let mut mesh = protograsp::io::read_mesh_file(&dir.join("a").join(&s.object)).unwrap();
            mesh.scale(s.scale);
            let p = protograsp::Pose::try_from_parts(
                [s.pose[0], s.pose[1], s.pose[2]],
                [s.pose[3], s.pose[4], s.pose[5], s.pose[6]],
            )
            .unwrap();
            let low = mesh
                .vertices
                .iter()
                .map(|v| p.transform_point(*v).z)
                .fold(f64::INFINITY, f64::min);
            assert!(low.abs() < 1e-3, "{}: lowest point {low}", s.name);
            let snap = dir.join("a").join(s.snapshot.as_ref().unwrap());
            let cloud = protograsp::io::read_cloud_file(&snap).unwrap();
            assert!(cloud.len() > 1000);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
