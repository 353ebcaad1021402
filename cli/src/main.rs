//! `protograsp`: the host command line.
//!
//! Values go to stdout, diagnostics and progress to stderr; `--json` prints machine-readable
//! output. Exit code 0 on success, 1 on a reported error, 2 on bad usage.

mod bench;
mod demos;
mod evaluate;
mod plan_cmd;
mod plot;
mod progress;
mod robot_cmd;
mod scenes;
mod serve;
mod snap;

use clap::{Parser, Subcommand};
use protograsp::cluster::{normalized_cuts, ClusterCount};
use protograsp::dissimilarity::{dissimilarity, DissimilarityParams, Matrix, Search};
use protograsp::embedding::Embedding;
use protograsp::geometry::DVec3;
use protograsp::io::{read_geometry_file, Geometry};
use protograsp::similarity::{similarity, Estimator, Part};
use protograsp::{Error, ErrorKind};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "protograsp",
    version,
    about = "Learn a dictionary of prototypical grasp-predicting parts and use it to grasp novel objects"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Normalised similarity s*(A, B) of two clouds or meshes (meshes are sampled).
    Similarity {
        a: PathBuf,
        b: PathBuf,
        #[arg(long, default_value_t = 0.01)]
        sigma: f64,
        /// Closed-form inner products (O(nm)).
        #[arg(long, conflicts_with = "samples")]
        exact: bool,
        /// Monte Carlo draws (Eq. 2).
        #[arg(long)]
        samples: Option<usize>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Points sampled from a mesh input.
        #[arg(long, default_value_t = 5000)]
        mesh_samples: usize,
        #[arg(long)]
        json: bool,
    },
    /// Pose-robust dissimilarity d(A, B) of Eq. 4.
    Dissimilarity {
        a: PathBuf,
        b: PathBuf,
        #[arg(long, default_value_t = 0.01)]
        sigma: f64,
        #[arg(long, default_value_t = 50)]
        perturbations: usize,
        #[arg(long = "sigma-t", default_value_t = 0.05)]
        sigma_t: f64,
        /// 90 % of perturbation rotations fall below this angle.
        #[arg(long = "rot-deg", default_value_t = 10.0)]
        rot_deg: f64,
        #[arg(long, default_value_t = 2.0)]
        p: f64,
        #[arg(long, default_value_t = 1000)]
        samples: usize,
        /// `refine` (default) or `random` (the paper's search).
        #[arg(long, default_value = "refine")]
        search: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 5000)]
        mesh_samples: usize,
        #[arg(long)]
        json: bool,
    },
    /// Learn a dictionary from demonstrated grasps.
    Learn {
        demos: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// `parallel=3,cylindric=2,tips=1,wide=1` (default; any subset, the rest default) or
        /// `auto`. `wide` counts each group demonstrated at a wider opening than the standard.
        #[arg(long, default_value = "parallel=3,cylindric=2,tips=1,wide=1")]
        clusters: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Write the paper's Fig. 4 as SVG.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Also write the dictionary as postcard bytes.
        #[arg(long)]
        postcard: Option<PathBuf>,
        #[arg(long, default_value_t = 50)]
        perturbations: usize,
        #[arg(long, default_value_t = 1000)]
        samples: usize,
        #[arg(long, default_value = "refine")]
        search: String,
        #[arg(long)]
        json: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Normalised-cuts clustering of a dissimilarity matrix (CSV); one label per line.
    Cluster {
        matrix: PathBuf,
        /// Number of clusters (default: automatic by eigengap).
        #[arg(long)]
        k: Option<usize>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Check the geometry of every demo of a demo file (no penetration, object between fingers).
    CheckDemos {
        demos: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Place grasps from a rules file (approach, closing axis, target point) and write a demo file.
    Teach {
        rules: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Fit every prototype of a dictionary to a snapshot and print the best grasp.
    Fit {
        snapshot: PathBuf,
        #[arg(long)]
        dict: PathBuf,
        /// Camera optical frame in the robot base frame: tx,ty,tz,qw,qx,qy,qz.
        #[arg(long = "camera-pose", allow_hyphen_values = true)]
        camera_pose: Option<String>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Annealing chains per prototype.
        #[arg(long, default_value_t = 8)]
        chains: usize,
        /// Steps per chain.
        #[arg(long, default_value_t = 1500)]
        steps: usize,
        /// Model points per evaluation in the chains.
        #[arg(long, default_value_t = 120)]
        chain_points: usize,
        #[arg(long)]
        json: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Pose of a known model (mesh or cloud) in a raw snapshot, table included.
    Align {
        model: PathBuf,
        snapshot: PathBuf,
        #[arg(long = "camera-pose", allow_hyphen_values = true)]
        camera_pose: Option<String>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// Render a Kinect-like organised depth snapshot of a mesh on a table.
    Render {
        mesh: PathBuf,
        /// Mesh pose in the base frame: tx,ty,tz,qw,qx,qy,qz.
        #[arg(long = "object-pose", allow_hyphen_values = true)]
        object_pose: String,
        /// Camera optical frame in the base frame: tx,ty,tz,qw,qx,qy,qz.
        #[arg(long = "camera-pose", allow_hyphen_values = true)]
        camera_pose: String,
        #[arg(long)]
        out: PathBuf,
        /// Exact depths (no Kinect noise).
        #[arg(long)]
        no_noise: bool,
        /// Write base-frame points with the camera as PCD VIEWPOINT (default: camera frame).
        #[arg(long)]
        base_frame: bool,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Talk to a robot (firmware-sim or a real controller) over the command layer.
    Robot {
        #[command(subcommand)]
        cmd: robot_cmd::RobotCmd,
    },
    /// Plan a grasp on a snapshot as `grasp` would, without a robot: the chosen grasp, its motion, every candidate's verdict (`--json`: `{"choice": ...}` as `grasp --json` and the browser print it).
    Plan {
        snapshot: PathBuf,
        #[arg(long)]
        dict: PathBuf,
        /// Camera optical frame in the robot base frame: tx,ty,tz,qw,qx,qy,qz.
        #[arg(long = "camera-pose", allow_hyphen_values = true)]
        camera_pose: Option<String>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The arm's joints when planning, q1,...,q7 radians (default: the simulator's start pose).
        #[arg(long, allow_hyphen_values = true)]
        start: Option<String>,
        /// The object to grasp when the snapshot shows several: a point x,y,z on or near it
        /// in the robot base frame, metres (the nearest segmented object is the target).
        #[arg(long, allow_hyphen_values = true)]
        target: Option<String>,
        #[arg(long)]
        json: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Plan a grasp on a snapshot and execute it: pre-grasp, approach, close, lift, report.
    Grasp {
        snapshot: PathBuf,
        #[arg(long)]
        dict: PathBuf,
        /// Camera optical frame in the robot base frame: tx,ty,tz,qw,qx,qy,qz.
        #[arg(long = "camera-pose", allow_hyphen_values = true)]
        camera_pose: Option<String>,
        /// tcp://HOST:PORT or serial:///dev/...
        #[arg(long)]
        robot: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Grip force, newtons.
        #[arg(long, default_value_t = 20.0)]
        force: f64,
        /// Pre-grasp distance back along the approach axis, metres.
        #[arg(long, default_value_t = 0.10)]
        pregrasp: f64,
        /// Lift height, metres.
        #[arg(long, default_value_t = 0.10)]
        lift: f64,
        /// The object to grasp when the snapshot shows several: a point x,y,z on or near it
        /// in the robot base frame, metres (the nearest segmented object is the target).
        #[arg(long, allow_hyphen_values = true)]
        target: Option<String>,
        #[command(flatten)]
        conn: robot_cmd::ConnArgs,
        #[arg(long)]
        json: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// The paper's experiment in simulation: learn, then plan and execute grasps on novel objects; Table I.
    Evaluate {
        /// Scene files (objects, poses, masses, friction, camera poses), repeatable: e.g. the
        /// shipped scenes and a generated benchmark's dev.json and test.json, reported side by
        /// side per split.
        #[arg(long, default_value = "data/scenes/novel.json")]
        scenes: Vec<PathBuf>,
        /// Only scenes of this split (repeatable; `both` or none: every split given). The
        /// shipped scenes' split is `novel`.
        #[arg(long)]
        split: Vec<String>,
        /// Demos to learn the dictionary from.
        #[arg(long, default_value = "data/demos.json")]
        demos: PathBuf,
        /// Use this dictionary instead of learning one.
        #[arg(long)]
        dict: Option<PathBuf>,
        /// Only the first N scenes.
        #[arg(long)]
        limit: Option<usize>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Runs of the scene list: run t renders and fits with seed + t (learning once with
        /// seed); Table I counts every grasp of every run.
        #[arg(long, default_value_t = 1)]
        trials: u64,
        /// Grip force, newtons.
        #[arg(long, default_value_t = 20.0)]
        force: f64,
        /// Write every judged grasp's contacts and variants for scripts/validate_physics.py.
        #[arg(long)]
        dump_physics: Option<PathBuf>,
        /// Which planned grasp to execute: the one the preview on the perceived object ranks
        /// first, or the fit's best score (the paper's rule, for comparison).
        #[arg(long, value_enum, default_value = "preview")]
        select: evaluate::Selection,
        /// Who grades the executed grasps: the rigid-body engine (rapier: approach, close,
        /// lift, shake; the quasi-static verdict reported beside it; about 1.5 s per grasp),
        /// or the quasi-static friction-cone judge alone (the planner's preview model).
        #[arg(long, value_enum, default_value = "engine")]
        grading: evaluate::EvalGrading,
        /// How the preview completes the unseen back of the object: the prior mirror plane, or
        /// the plane checked against the space the camera saw through (for comparison).
        #[arg(long, value_enum, default_value = "prior")]
        back: evaluate::Back,
        /// Diagnostics of the preview (dev scenes only: tuning on what it shows of test scenes
        /// breaks the benchmark's rule): also execute up to N of each scene's other candidates
        /// on a fresh simulated robot and grade them (`graded_candidates` and `previews` in
        /// --json; about 1 s each).
        #[arg(long, default_value_t = 0)]
        grade_candidates: usize,
        /// With --grade-candidates: only on scenes whose executed grasp did not preview as
        /// holding (the attempts and the declined).
        #[arg(long)]
        grade_unheld_only: bool,
        #[arg(long)]
        json: bool,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Benchmark scenes drawn from a pool of object meshes.
    Scenes {
        #[command(subcommand)]
        cmd: ScenesCmd,
    },
    /// Serve the browser viewer (www/) on 127.0.0.1.
    Serve {
        /// Port (0 picks a free one).
        #[arg(long, default_value_t = 8080)]
        port: u16,
        /// Folder to serve.
        #[arg(long, default_value = "www")]
        root: PathBuf,
    },
    /// Benchmarks with figures and ratios against baselines run side by side.
    Bench {
        /// Fewer repetitions.
        #[arg(long)]
        quick: bool,
        /// Demo file for the end-to-end learn figure.
        #[arg(long, default_value = "data/demos.json")]
        demos: PathBuf,
        /// Only `learn`, `fit`, `plan` or `spatial` (box queries and the density field on a
        /// real cloud) figures.
        #[arg(long)]
        only: Option<String>,
        /// Scene file of the `plan` figures.
        #[arg(long, default_value = "data/scenes/generated/default/dev.json")]
        scenes: PathBuf,
        /// Render and plan the `plan` scenes as `evaluate`'s run number TRIAL does (seed TRIAL).
        #[arg(long, default_value_t = 0)]
        trial: u64,
    },
}

#[derive(Subcommand)]
enum ScenesCmd {
    /// Draw scenes (objects at rest on the table where the arm reaches, cameras, masses,
    /// frictions) and write DIR/<split>.json for `evaluate`, with PCD snapshots.
    Generate {
        /// Pool file (data/pools/default.json, data/pools/shared.json).
        #[arg(long)]
        pool: PathBuf,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Scenes per split.
        #[arg(long, default_value_t = 20)]
        count: usize,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Objects per scene, e.g. 1, 1..3 (the first is the target).
        #[arg(long, default_value = "1")]
        objects: String,
        /// Splits to draw (dev, test; repeatable).
        #[arg(long, default_values = ["dev", "test"])]
        split: Vec<String>,
        /// Do not write the PCD snapshots (evaluate renders its own).
        #[arg(long)]
        no_snapshots: bool,
    },
}

fn parse_split(s: &str) -> Result<protograsp::scene::Split, Error> {
    match s {
        "dev" => Ok(protograsp::scene::Split::Dev),
        "test" => Ok(protograsp::scene::Split::Test),
        _ => Err(Error::param(format!(
            "--split: {s} is not dev or test (training objects are never drawn)"
        ))),
    }
}

fn parse_range(s: &str) -> Result<(usize, usize), Error> {
    let bad = || Error::param(format!("--objects: {s} is not N or N..M with 1 <= N <= M"));
    let (a, b) = match s.split_once("..") {
        Some((a, b)) => (a, b.trim_start_matches('=')),
        None => (s, s),
    };
    let a: usize = a.trim().parse().map_err(|_| bad())?;
    let b: usize = b.trim().parse().map_err(|_| bad())?;
    if a == 0 || b < a {
        return Err(bad());
    }
    Ok((a, b))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.cmd) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("protograsp: error: {e}");
            ExitCode::from(1)
        }
    }
}

/// Points of a cloud file, or samples of a mesh file.
pub fn load_points(path: &Path, mesh_samples: usize, seed: u64) -> Result<Vec<DVec3>, Error> {
    match read_geometry_file(path)? {
        Geometry::Cloud(c) => {
            let f = c.finite();
            f.require_finite(&path.display().to_string())?;
            Ok(f.points)
        }
        Geometry::Mesh(m) => Ok(m
            .sample_surface(mesh_samples, seed)
            .map_err(|e| e.context(path.display()))?
            .points),
    }
}

fn parse_search(s: &str) -> Result<Search, Error> {
    match s {
        "refine" => Ok(Search::Refine),
        "random" => Ok(Search::Random),
        _ => Err(Error::param(format!(
            "--search must be refine or random, got {s:?}"
        ))),
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    std::fs::write(path, bytes)
        .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", path.display())))
}

fn run(cmd: Cmd) -> Result<(), Error> {
    match cmd {
        Cmd::Similarity {
            a,
            b,
            sigma,
            exact,
            samples,
            seed,
            mesh_samples,
            json,
        } => {
            let pa = load_points(&a, mesh_samples, seed)?;
            let pb = load_points(&b, mesh_samples, seed ^ 1)?;
            let est = if exact {
                Estimator::Exact
            } else {
                Estimator::MonteCarlo {
                    samples: samples.unwrap_or(1000),
                    seed,
                }
            };
            let s = similarity(&pa, &pb, sigma, est)?;
            if json {
                println!(
                    "{}",
                    serde_json::json!({"similarity": s, "sigma": sigma, "estimator": if exact {"exact"} else {"monte-carlo"}, "points": [pa.len(), pb.len()]})
                );
            } else {
                println!("{s:.6}");
            }
            Ok(())
        }
        Cmd::Dissimilarity {
            a,
            b,
            sigma,
            perturbations,
            sigma_t,
            rot_deg,
            p,
            samples,
            search,
            seed,
            mesh_samples,
            json,
        } => {
            let params = DissimilarityParams {
                sigma,
                perturbations,
                sigma_t,
                rot_deg,
                p,
                samples,
                seed,
                search: parse_search(&search)?,
            };
            params.validate()?;
            let pa = load_points(&a, mesh_samples, seed)?;
            let pb = load_points(&b, mesh_samples, seed ^ 1)?;
            let qa = Part::prepare(&pa, sigma, samples, seed ^ 2)?;
            let qb = Part::prepare(&pb, sigma, samples, seed ^ 3)?;
            let r = dissimilarity(&qa, &qb, &params.perturbation_set()?, &params);
            if json {
                println!(
                    "{}",
                    serde_json::json!({"dissimilarity": r.d, "max_similarity": r.max_similarity, "best_transform": r.best, "evaluations": r.evaluations})
                );
            } else {
                println!("{:.6}", r.d);
            }
            Ok(())
        }
        Cmd::Learn {
            demos,
            out,
            clusters,
            seed,
            plot,
            postcard,
            perturbations,
            samples,
            search,
            json,
            quiet,
        } => {
            let mut params = protograsp::learn::LearnParams {
                seed,
                ..Default::default()
            };
            params.set_clusters(&clusters)?;
            params.dissimilarity.perturbations = perturbations;
            params.dissimilarity.samples = samples;
            params.dissimilarity.search = parse_search(&search)?;
            let t0 = std::time::Instant::now();
            let bar = progress::Bar::new(quiet);
            let (dict, cands) = demos::learn_file(&demos, &params, &bar)?;
            bar.finish();
            let dt = t0.elapsed().as_secs_f64();
            write_file(&out, dict.to_json().as_bytes())?;
            if let Some(p) = &postcard {
                write_file(p, &dict.to_postcard()?)?;
            }
            if let Some(p) = &plot {
                write_file(p, plot::fig4(&dict).as_bytes())?;
            }
            if json {
                let protos: Vec<_> = dict
                    .prototypes
                    .iter()
                    .map(|p| serde_json::json!({"id": p.id, "preshape": p.preshape, "grip": p.grip, "demo": p.provenance.demo, "roi": p.provenance.roi, "cluster": p.provenance.cluster, "members": p.provenance.members.len(), "points": p.points.len()}))
                    .collect();
                let per: Vec<_> = dict.embeddings.iter().map(|e| serde_json::json!({"preshape": e.preshape, "grip": e.grip, "candidates": e.candidates.len(), "clusters": e.k})).collect();
                println!(
                    "{}",
                    serde_json::json!({"dictionary": out, "seconds": dt, "candidates": cands.len(), "preshapes": per, "prototypes": protos})
                );
            } else {
                println!("candidates: {}", cands.len());
                for e in &dict.embeddings {
                    println!(
                        "  {}: {} candidates, {} clusters (cluster sizes {:?})",
                        e.group(),
                        e.candidates.len(),
                        e.k,
                        (0..e.k)
                            .map(|c| e.labels.iter().filter(|&&l| l == c).count())
                            .collect::<Vec<_>>()
                    );
                }
                println!("prototypes: {}", dict.prototypes.len());
                for p in &dict.prototypes {
                    let opened = if protograsp::grasp::is_default_opening(&p.opening) {
                        String::new()
                    } else {
                        format!(" opened {:.0} deg", p.opening.to_degrees())
                    };
                    println!(
                        "  #{} {:9}{opened} cluster {} of {:2} members, from demo {} ({} ROI), {} points; member demos: {}",
                        p.id,
                        p.preshape.name(),
                        p.provenance.cluster,
                        p.provenance.members.len(),
                        p.provenance.demo,
                        p.provenance.roi,
                        p.points.len(),
                        p.provenance.member_demos.join(" ")
                    );
                }
                println!("wrote {} in {dt:.2} s", out.display());
            }
            Ok(())
        }
        Cmd::Cluster { matrix, k, seed } => {
            let text = std::fs::read_to_string(&matrix)
                .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", matrix.display())))?;
            let rows = parse_csv(&text).map_err(|e| e.context(matrix.display()))?;
            let m = Matrix::try_from_rows(&rows).map_err(|e| e.context(matrix.display()))?;
            let emb = Embedding::from_dissimilarities(&m)?;
            let n = m.n;
            let d2: Vec<f64> = (0..n * n).map(|t| emb.dist2(t / n, t % n)).collect();
            let count = k
                .map(ClusterCount::Fixed)
                .unwrap_or(ClusterCount::Auto { max: 8.min(n) });
            let c = normalized_cuts(&d2, n, count, seed)?;
            for l in c.labels {
                println!("{l}");
            }
            eprintln!("{} clusters (tau = {:.4})", c.k, c.tau);
            Ok(())
        }
        Cmd::CheckDemos { demos, json } => demos::check_file(&demos, json),
        Cmd::Serve { port, root } => serve::run(port, &root),
        Cmd::Teach { rules, out, json } => demos::teach_file(&rules, &out, json),
        Cmd::Bench {
            quick,
            demos,
            only,
            scenes,
            trial,
        } => bench::run(quick, &demos, only.as_deref(), &scenes, trial),
        Cmd::Fit {
            snapshot,
            dict,
            camera_pose,
            seed,
            chains,
            steps,
            chain_points,
            json,
            quiet,
        } => snap::fit(
            &snapshot,
            &dict,
            camera_pose.as_deref(),
            seed,
            (chains, steps, chain_points),
            json,
            quiet,
        ),
        Cmd::Align {
            model,
            snapshot,
            camera_pose,
            seed,
            json,
        } => snap::align(&model, &snapshot, camera_pose.as_deref(), seed, json),
        Cmd::Render {
            mesh,
            object_pose,
            camera_pose,
            out,
            no_noise,
            base_frame,
            seed,
        } => snap::render(
            &mesh,
            &object_pose,
            &camera_pose,
            &out,
            !no_noise,
            base_frame,
            seed,
        ),
        Cmd::Robot { cmd } => robot_cmd::run(cmd, &mut std::io::stdout()),
        Cmd::Plan {
            snapshot,
            dict,
            camera_pose,
            seed,
            start,
            target,
            json,
            quiet,
        } => plan_cmd::plan(
            &snapshot,
            &dict,
            camera_pose.as_deref(),
            seed,
            start.as_deref(),
            target.as_deref(),
            json,
            quiet,
            &mut std::io::stdout(),
        ),
        Cmd::Grasp {
            snapshot,
            dict,
            camera_pose,
            robot,
            seed,
            force,
            pregrasp,
            lift,
            target,
            conn,
            json,
            quiet,
        } => {
            let exec = robot_cmd::ExecOptions {
                force,
                pregrasp,
                lift,
                seed,
                ..Default::default()
            };
            let a = robot_cmd::GraspArgs {
                snapshot: &snapshot,
                dict: &dict,
                camera_pose: camera_pose.as_deref(),
                target: target.as_deref(),
                robot: &robot,
                seed,
                json,
                quiet,
                exec,
                conn: conn.connection(),
            };
            robot_cmd::grasp(&a, &mut std::io::stdout())
        }
        Cmd::Scenes {
            cmd:
                ScenesCmd::Generate {
                    pool,
                    seed,
                    count,
                    out,
                    objects,
                    split,
                    no_snapshots,
                },
        } => {
            let o = scenes::GenerateOptions {
                pool,
                seed,
                count,
                out,
                objects: parse_range(&objects)?,
                splits: split
                    .iter()
                    .map(|s| parse_split(s))
                    .collect::<Result<_, _>>()?,
                snapshots: !no_snapshots,
            };
            scenes::command(&o, &mut std::io::stdout())
        }
        Cmd::Evaluate {
            scenes,
            split,
            demos,
            dict,
            limit,
            seed,
            trials,
            force,
            dump_physics,
            select,
            grading,
            back,
            grade_candidates,
            grade_unheld_only,
            json,
            quiet,
        } => {
            let exec = robot_cmd::ExecOptions {
                force,
                seed,
                back: back.into(),
                ..Default::default()
            };
            let o = evaluate::EvalOptions {
                scenes,
                splits: split.into_iter().filter(|s| s != "both").collect(),
                demos,
                dict,
                limit,
                seed,
                trials,
                exec,
                select,
                grading,
                quiet,
                grade_candidates,
                grade_unheld_only,
            };
            evaluate::command(&o, json, dump_physics.as_deref(), &mut std::io::stdout())
        }
    }
}

/// Comma- or whitespace-separated numbers, one row per line; `#` starts a comment; a first
/// line that is not numeric is taken as a header.
fn parse_csv(text: &str) -> Result<Vec<Vec<f64>>, Error> {
    let mut rows = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let cells: Vec<&str> = line
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .collect();
        let parsed: Result<Vec<f64>, _> = cells.iter().map(|c| c.parse::<f64>()).collect();
        match parsed {
            Ok(r) => rows.push(r),
            Err(_) if rows.is_empty() && ln == 0 => continue,
            Err(_) => {
                return Err(Error::format(format!(
                    "line {}: not a number in {line:?}",
                    ln + 1
                )))
            }
        }
    }
    Ok(rows)
}
