//! Demo files: loading meshes, learning, teaching (placing) and checking.

use crate::progress::Bar;
use protograsp::dictionary::Dictionary;
use protograsp::grasp::DemoSet;
use protograsp::io::read_mesh_file;
use protograsp::kinematics::sdh::Sdh;
use protograsp::learn::{learn, LearnParams};
use protograsp::parts::PartCandidate;
use protograsp::teach::{check, place, Placement};
use protograsp::{Error, ErrorKind, TriMesh};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn read_text(path: &Path) -> Result<String, Error> {
    std::fs::read_to_string(path)
        .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", path.display())))
}

/// Load each distinct mesh once; paths are relative to the demo file's folder.
pub fn load_meshes<'a>(
    base: &Path,
    objects: impl Iterator<Item = &'a str>,
) -> Result<BTreeMap<String, TriMesh>, Error> {
    let mut meshes = BTreeMap::new();
    for o in objects {
        if meshes.contains_key(o) {
            continue;
        }
        let p: PathBuf = base.join(o);
        let m = read_mesh_file(&p)?;
        meshes.insert(o.to_string(), m);
    }
    Ok(meshes)
}

fn base_of(path: &Path) -> PathBuf {
    path.parent().map(Path::to_path_buf).unwrap_or_default()
}

pub fn learn_file(
    path: &Path,
    params: &LearnParams,
    bar: &Bar,
) -> Result<(Dictionary, Vec<PartCandidate>), Error> {
    let set = DemoSet::from_json(&read_text(path)?).map_err(|e| e.context(path.display()))?;
    let meshes = load_meshes(&base_of(path), set.demos.iter().map(|d| d.object.as_str()))?;
    let refs: Vec<&TriMesh> = set.demos.iter().map(|d| &meshes[&d.object]).collect();
    let sdh = Sdh::new()?;
    let boxes = |p, o| sdh.hand_boxes_opened(p, o);
    learn(&set.demos, &refs, &boxes, params, bar)
}

pub fn check_file(path: &Path, json: bool) -> Result<(), Error> {
    let set = DemoSet::from_json(&read_text(path)?).map_err(|e| e.context(path.display()))?;
    let meshes = load_meshes(&base_of(path), set.demos.iter().map(|d| d.object.as_str()))?;
    let sdh = Sdh::new()?;
    let mut results = Vec::new();
    for d in &set.demos {
        results.push(check(d, &meshes[&d.object], &sdh)?);
    }
    report(&results, json)
}

fn report(results: &[protograsp::teach::DemoCheck], json: bool) -> Result<(), Error> {
    let bad = results.iter().filter(|r| !r.ok).count();
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(results).unwrap_or_default()
        );
    } else {
        for r in results {
            let c = |x: Option<f64>| x.map(|s| format!("{s:.2}")).unwrap_or_else(|| "-".into());
            println!(
                "{:24} {} penetrating {:3}  contacts f1 {:>4} f2 {:>4} thumb {:>4}  palm gap {:.1} mm  {}",
                r.id,
                if r.ok { "ok  " } else { "FAIL" },
                r.penetrating,
                c(r.contacts[0]),
                c(r.contacts[1]),
                c(r.contacts[2]),
                r.palm_clearance * 1000.0,
                r.problems.join("; ")
            );
        }
        println!("{} demos, {} fail", results.len(), bad);
    }
    if bad > 0 {
        return Err(Error::new(
            ErrorKind::Mismatch,
            format!("{bad} demos fail the geometric checks"),
        ));
    }
    Ok(())
}

#[derive(serde::Deserialize)]
struct Rules {
    provenance: String,
    grasps: Vec<Placement>,
}

/// Place every grasp of a rules file and write the demo file.
pub fn teach_file(rules: &Path, out: &Path, json: bool) -> Result<(), Error> {
    let r: Rules = serde_json::from_str(&read_text(rules)?)
        .map_err(|e| Error::format(format!("{}: {e}", rules.display())))?;
    // Mesh paths in the rules are relative to the output file's folder.
    let base = base_of(out);
    let meshes = load_meshes(&base, r.grasps.iter().map(|g| g.object.as_str()))?;
    let sdh = Sdh::new()?;
    let mut demos = Vec::new();
    let mut checks = Vec::new();
    for g in &r.grasps {
        let (d, c) = place(g, &meshes[&g.object], &sdh)?;
        demos.push(d);
        checks.push(c);
    }
    let set = DemoSet {
        format: DemoSet::FORMAT.into(),
        version: DemoSet::VERSION,
        provenance: r.provenance,
        demos,
    };
    std::fs::write(out, set.to_json() + "\n")
        .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", out.display())))?;
    eprintln!("wrote {}", out.display());
    report(&checks, json)
}
