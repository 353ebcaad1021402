//! `protograsp bench`: figures for BENCHMARKS.md, each beside a baseline run in the same
//! process so ratios are meaningful on any machine.

use crate::demos::learn_file;
use crate::progress::Bar;
use protograsp::density::Density;
use protograsp::dissimilarity::{dissimilarity, DissimilarityParams, Search};
use protograsp::geometry::{DVec3, Pose};
use protograsp::io::read_mesh_file;
use protograsp::learn::LearnParams;
use protograsp::rng::Rng;
use protograsp::similarity::{Part, MC_SCALE};
use protograsp::Error;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    // Median of `reps` timed runs, seconds.
    let mut t: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t0 = Instant::now();
            black_box(f());
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn centred(points: Vec<DVec3>) -> Vec<DVec3> {
    let c = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    points
        .into_iter()
        .map(|p| p - c + DVec3::new(0.0, 0.0, 0.15))
        .collect()
}

pub fn run(
    quick: bool,
    demos: &Path,
    only: Option<&str>,
    scenes: &Path,
    trial: u64,
) -> Result<(), Error> {
    match only {
        None => {
            learning(quick, demos)?;
            fitting(quick, demos)
        }
        Some("learn") => learning(quick, demos),
        Some("fit") => fitting(quick, demos),
        Some("plan") => planning(quick, demos, scenes, trial),
        Some("spatial") => spatial(quick),
        Some(o) => Err(Error::param(format!(
            "--only must be learn, fit, plan or spatial, got {o:?}"
        ))),
    }
}

fn on_table(m: &protograsp::TriMesh, x: f64, y: f64, yaw: f64) -> Pose {
    let r = protograsp::geometry::DQuat::from_rotation_z(yaw);
    let lo = m
        .vertices
        .iter()
        .map(|v| (r * *v).z)
        .fold(f64::INFINITY, f64::min);
    Pose::new(r, DVec3::new(x, y, -lo))
}

/// Alignment accuracy and time, and whole-dictionary fit time, on rendered 640x480 snapshots.
fn fitting(quick: bool, demos: &Path) -> Result<(), Error> {
    use protograsp::fit::{add_s, align, fit, FitParams, SnapshotView};
    use protograsp::render::{render, Camera, Placed, RenderOptions, Table};
    use protograsp::snapshot::{prepare, PrepareParams};
    let cam = Camera::look_at(
        DVec3::new(0.0, 0.0, 0.9),
        DVec3::new(0.6, 0.0, 0.05),
        DVec3::Z,
    )?;
    let objects = [
        "tomato_soup_can",
        "master_chef_can",
        "mustard_bottle",
        "bleach_cleanser",
        "cracker_box",
        "sugar_box",
        "potted_meat_can",
        "shampoo",
    ];
    let n = if quick { 4 } else { objects.len() };
    println!("\n## align (rendered 640x480 Kinect-noise snapshots, camera 0.9 m up, table included; {} threads)", rayon::current_num_threads());
    let mut errs = Vec::new();
    let mut base = Vec::new();
    let mut times = Vec::new();
    for (k, name) in objects.iter().take(n).enumerate() {
        let m = read_mesh_file(Path::new(&format!("data/meshes/ycb/{name}.obj")))?;
        let truth = on_table(
            &m,
            0.55 + 0.03 * (k % 3) as f64,
            -0.06 + 0.04 * (k % 4) as f64,
            0.7 * k as f64,
        );
        let img = render(
            &cam,
            &[Placed::new(&m, truth)],
            &Table::rect(0.6, 0.0, 1.2, 0.8),
            &RenderOptions {
                seed: k as u64,
                ..Default::default()
            },
        )?;
        let cloud = img.cloud_camera();
        let model = m.sample_surface(3000, 7)?;
        let t0 = Instant::now();
        let scene = prepare(&cloud, Some(cam.pose), &PrepareParams::default())?;
        let t_prep = t0.elapsed().as_secs_f64();
        let params = FitParams {
            seed: 1,
            ..Default::default()
        };
        let a = align(
            &model.points,
            model.normals.as_ref().unwrap(),
            &SnapshotView::new(&scene),
            &params,
        )?;
        let t = t0.elapsed().as_secs_f64();
        let e = add_s(&model.points, &a.pose, &truth);
        // Baseline: the same without the final ICP (the field-only alignment).
        let t1 = Instant::now();
        let mut no_icp = params;
        no_icp.icp.iterations = 0;
        let b = align(
            &model.points,
            model.normals.as_ref().unwrap(),
            &SnapshotView::new(&scene),
            &no_icp,
        )?;
        let tb = t1.elapsed().as_secs_f64() + t_prep;
        let eb = add_s(&model.points, &b.pose, &truth);
        println!(
            "{name:18} ADD-S {:5.2} mm   {:.3} s (prepare {:.3} s) | without ICP {:5.2} mm {:.3} s",
            e * 1e3,
            t,
            t_prep,
            eb * 1e3,
            tb
        );
        base.push(eb);
        errs.push(e);
        times.push(t);
    }
    errs.sort_by(f64::total_cmp);
    base.sort_by(f64::total_cmp);
    times.sort_by(f64::total_cmp);
    println!("median ADD-S {:.2} mm, worst {:.2} mm; median time {:.3} s, worst {:.3} s (Nuklei pe: 7.6 s, ~1 mm on a clean 6920-point scene)", errs[errs.len() / 2] * 1e3, errs[errs.len() - 1] * 1e3, times[times.len() / 2], times[times.len() - 1]);
    println!(
        "baseline without ICP: median ADD-S {:.2} mm, worst {:.2} mm (ratio of medians {:.2})",
        base[base.len() / 2] * 1e3,
        base[base.len() - 1] * 1e3,
        errs[errs.len() / 2] / base[base.len() / 2]
    );

    if demos.exists() {
        let bar = Bar::new(true);
        let (dict, _) = learn_file(demos, &LearnParams::default(), &bar)?;
        println!(
            "\n## fit of the whole dictionary ({} prototypes) onto a 640x480 snapshot",
            dict.prototypes.len()
        );
        let arm = protograsp::kinematics::Chain::iiwa7()?;
        for name in ["ycb-novel/mug", "tomato_soup_can"] {
            let path = format!(
                "data/meshes/{}.obj",
                if name.contains('/') {
                    name.to_string()
                } else {
                    format!("ycb/{name}")
                }
            );
            let Ok(m) = read_mesh_file(Path::new(&path)) else {
                continue;
            };
            let truth = on_table(&m, 0.6, 0.0, 0.5);
            let img = render(
                &cam,
                &[Placed::new(&m, truth)],
                &Table::rect(0.6, 0.0, 1.2, 0.8),
                &RenderOptions::default(),
            )?;
            let cloud = img.cloud_camera();
            let t0 = Instant::now();
            let scene = prepare(&cloud, Some(cam.pose), &PrepareParams::default())?;
            let t_prep = t0.elapsed().as_secs_f64();
            let r = fit(
                &dict,
                &SnapshotView::new(&scene),
                &arm,
                &FitParams::default(),
                &bar,
            )?;
            let t = t0.elapsed().as_secs_f64();
            println!(
                "{name:18} {:.3} s wall (prepare {:.3} s, fit {:.3} s); best: {}",
                t,
                t_prep,
                t - t_prep,
                r.best
                    .as_ref()
                    .map(|b| format!(
                        "prototype #{} {} score {:.3}",
                        b.prototype,
                        b.preshape.name(),
                        b.score
                    ))
                    .unwrap_or_else(|| "none".into())
            );
        }
    }
    Ok(())
}

fn learning(quick: bool, demos: &Path) -> Result<(), Error> {
    let reps = if quick { 5 } else { 31 };
    let mesh_a = read_mesh_file(Path::new("data/meshes/ycb/tomato_soup_can.obj"))?;
    let mesh_b = read_mesh_file(Path::new("data/meshes/ycb/master_chef_can.obj"))?;
    let a = centred(mesh_a.sample_surface(5000, 1)?.points);
    let b = centred(mesh_b.sample_surface(5000, 2)?.points);
    let sigma = 0.01;
    println!(
        "# protograsp bench ({} repetitions, median; single thread unless stated)",
        reps
    );
    println!("parts: 5000 points each (YCB tomato soup can, master chef can), sigma = 1 cm");

    // 1. One Monte Carlo s* with 1000 samples.
    let t_prep = time(reps.min(9), || Part::prepare(&a, sigma, 1000, 3).unwrap());
    let pa = Part::prepare(&a, sigma, 1000, 3)?;
    let pb = Part::prepare(&b, sigma, 1000, 4)?;
    let t_field = time(reps * 10, || pa.similarity(&pb, &Pose::IDENTITY));
    // Baseline: the same estimator evaluating phi_P by summing over P's points.
    let da = Density::try_new(a.clone(), sigma)?;
    let draws: Vec<DVec3> = pb.draws().iter().map(|v| v.as_dvec3()).collect();
    let t_brute = time(reps.min(9), || {
        draws.iter().map(|x| da.eval(*x)).sum::<f64>() * MC_SCALE / 1000.0
    });
    println!("\n## s* Monte Carlo, M = 1000, |P| = 5000");
    println!(
        "grid field (protograsp)       {:9.4} ms   ({:.1} ns per evaluation)",
        t_field * 1e3,
        t_field * 1e9 / 1000.0
    );
    println!(
        "sum over points (baseline)    {:9.4} ms   ratio {:.0}x",
        t_brute * 1e3,
        t_brute / t_field
    );
    println!(
        "Nuklei (SPEC anchor, k-d tree)   3.2000 ms   ratio {:.0}x",
        3.2e-3 / t_field
    );
    println!(
        "part preparation (field + self term, once per part) {:.2} ms",
        t_prep * 1e3
    );

    // 2. d(P, Q) with l = 50.
    println!("\n## d(P, Q), l = 50, M = 1000");
    let mut params = DissimilarityParams {
        sigma,
        perturbations: 50,
        samples: 1000,
        seed: 5,
        search: Search::Random,
        ..Default::default()
    };
    let perts = params.perturbation_set()?;
    let t_random = time(reps, || dissimilarity(&pa, &pb, &perts, &params));
    let r_random = dissimilarity(&pa, &pb, &perts, &params);
    params.search = Search::Refine;
    let t_refine = time(reps, || dissimilarity(&pa, &pb, &perts, &params));
    let r_refine = dissimilarity(&pa, &pb, &perts, &params);
    println!(
        "random search (paper)         {:9.4} ms   max s* {:.4}  evaluations {}",
        t_random * 1e3,
        r_random.max_similarity,
        r_random.evaluations
    );
    println!(
        "refine search (default)       {:9.4} ms   max s* {:.4}  evaluations {}",
        t_refine * 1e3,
        r_refine.max_similarity,
        r_refine.evaluations
    );
    println!(
        "Nuklei (SPEC anchor)            52.0000 ms   ratio {:.0}x (random), {:.0}x (refine)",
        52e-3 / t_random,
        52e-3 / t_refine
    );

    // 3. Convergence of the max in l, over pairs of real candidates.
    println!(
        "\n## convergence of max s* in l (random search, 6 part pairs from rotated/shifted copies)"
    );
    let mut rng = Rng::new(11);
    let pairs: Vec<(Part, Part)> = (0..6)
        .map(|k| {
            let t = Pose::new(
                protograsp::perturbation::sample_vmf(
                    protograsp::perturbation::kappa_for_angle(10.0).unwrap(),
                    &mut rng,
                ),
                rng.normal_vec3(0.02),
            );
            let src = if k % 2 == 0 { &a } else { &b };
            let moved: Vec<DVec3> = src.iter().map(|p| t.transform_point(*p)).collect();
            (
                Part::prepare(src, sigma, 1000, 20 + k).unwrap(),
                Part::prepare(&moved, sigma, 1000, 40 + k).unwrap(),
            )
        })
        .collect();
    for l in [10usize, 25, 50, 100, 200, 400] {
        let mut pr = DissimilarityParams {
            sigma,
            perturbations: l,
            samples: 1000,
            seed: 9,
            search: Search::Random,
            ..Default::default()
        };
        let pe = pr.perturbation_set()?;
        let mean_random: f64 = pairs
            .iter()
            .map(|(p, q)| dissimilarity(p, q, &pe, &pr).max_similarity)
            .sum::<f64>()
            / 6.0;
        pr.search = Search::Refine;
        let mean_refine: f64 = pairs
            .iter()
            .map(|(p, q)| dissimilarity(p, q, &pe, &pr).max_similarity)
            .sum::<f64>()
            / 6.0;
        println!("l = {l:4}: mean max s* random {mean_random:.4}   refine {mean_refine:.4}");
    }

    // 4. learn end to end.
    if demos.exists() {
        println!(
            "\n## protograsp learn {} (end to end, {} threads)",
            demos.display(),
            rayon::current_num_threads()
        );
        let params = LearnParams::default();
        let bar = Bar::new(true);
        let t = time(if quick { 1 } else { 3 }, || {
            learn_file(demos, &params, &bar).unwrap()
        });
        let (dict, c) = learn_file(demos, &params, &bar)?;
        println!(
            "learn: {:.2} s wall, {} candidates, {} prototypes",
            t,
            c.len(),
            dict.prototypes.len()
        );
        let bar1 = Bar::new(true);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map_err(|e| Error::param(e.to_string()))?;
        let t1 = pool.install(|| time(1, || learn_file(demos, &params, &bar1).unwrap()));
        println!(
            "learn on 1 thread: {:.2} s (parallel speed-up {:.2}x)",
            t1,
            t1 / t
        );
    }
    Ok(())
}

/// Box queries on a real Kinect cloud's obstacle points, with and without block counts
/// (`SpatialGrid::with_block_counts`), and the build of the fit's scene fields on it.
fn spatial(quick: bool) -> Result<(), Error> {
    use protograsp::fit::score::SceneView;
    use protograsp::geometry::Obb;
    use protograsp::spatial::SpatialGrid;
    let path = Path::new("www/assets/milk_cartoon_all_small_clorox.pcd");
    let cloud = protograsp::io::read_cloud_file(path)?;
    let scene = protograsp::fit::prepare_snapshot(&cloud, None, &Default::default())
        .map_err(|e| e.context(path.display()))?;
    let view = protograsp::fit::SnapshotView::new(&scene);
    let points = view.obstacle_points();
    println!(
        "\n## box queries ({}: {} obstacle points, 2 cm cells, one thread)",
        path.display(),
        points.len()
    );
    let build_plain = time(5, || SpatialGrid::build(points, 0.02));
    let build_blocks = time(5, || {
        SpatialGrid::build(points, 0.02).map(SpatialGrid::with_block_counts)
    });
    let plain = SpatialGrid::build(points, 0.02)?;
    let blocks = plain.clone().with_block_counts();
    // Finger-link boxes near the objects, as the fit's and the motion's collision tests ask:
    // centred within 10 cm of an obstacle point, in any orientation.
    let mut r = Rng::new(1);
    let n = if quick { 20_000 } else { 200_000 };
    let boxes: Vec<Obb> = (0..n)
        .map(|_| {
            let p = points[r.below(points.len())];
            let off = DVec3::new(r.uniform(), r.uniform(), r.uniform()) * 0.2 - 0.1;
            Obb::new(
                Pose::new(r.uniform_rotation(), p + off),
                DVec3::new(0.01, 0.012, 0.04),
            )
        })
        .collect();
    let hits = boxes.iter().filter(|b| plain.any_in_obb(b)).count();
    let same = boxes.iter().all(|b| {
        plain.any_in_obb(b) == blocks.any_in_obb(b)
            && plain.count_in_obb(b) == blocks.count_in_obb(b)
    });
    let t_plain = time(5, || boxes.iter().filter(|b| plain.any_in_obb(b)).count());
    let t_blocks = time(5, || boxes.iter().filter(|b| blocks.any_in_obb(b)).count());
    println!(
        "{n} boxes, {:.1} % holding a point; answers identical: {same}",
        100.0 * hits as f64 / n as f64
    );
    println!(
        "any_in_obb: {:.0} ns per box with block counts, {:.0} ns without (baseline): ratio {:.2}",
        t_blocks / n as f64 * 1e9,
        t_plain / n as f64 * 1e9,
        t_blocks / t_plain
    );
    println!(
        "grid build: {:.2} ms with block counts, {:.2} ms without ({} cell table)",
        build_blocks * 1e3,
        build_plain * 1e3,
        plain.layout()
    );
    // The fit's scene fields at the shipped dictionary's bandwidth (1 cm): the surface field
    // at sigma and at 2 sigma over the reachable object points, and the obstacle grid.
    protograsp::fit::SceneFields::new(&view, 0.01)?;
    let t_fields = time(5, || protograsp::fit::SceneFields::new(&view, 0.01));
    println!(
        "the fit's scene fields (sigma 1 cm and 2 cm, the obstacle grid; side by side on the thread pool): {:.1} ms to build",
        t_fields * 1e3
    );
    Ok(())
}

/// The planning call (fit, preview, choice, motion) on the generated dev scenes shipped in
/// `data/` (the split the planner may be tuned on), with the planner's search budget beside
/// the previous one ([`protograsp::plan::Search::THOROUGH`]) on the same scenes: seconds per
/// plan and whether both come to the same verdict and expectation (the planner told the
/// scene's target, as `evaluate` does).
fn planning(quick: bool, demos: &Path, file: &Path, trial: u64) -> Result<(), Error> {
    use protograsp::plan::{plan, PlanOptions, Robot, Search};
    let scenes = crate::evaluate::read_scenes(file)?;
    let base = file.parent().unwrap_or(Path::new("."));
    let bar = Bar::new(true);
    let (dict, _) = learn_file(demos, &LearnParams::default(), &bar)?;
    let robot = Robot::iiwa7_sdh()?;
    let start = crate::evaluate::ready_joints()?;
    let n = if quick { 6 } else { scenes.scenes.len() };
    println!(
        "\n## plan ({} scenes of {}, {} threads): seconds per plan, default search vs the previous (thorough) one",
        n,
        file.display(),
        rayon::current_num_threads()
    );
    println!("| scene | default s | thorough s | ratio | default: verdict, expected | thorough: verdict, expected | default, by stage: fit + preview s |");
    println!("|---|---|---|---|---|---|---|");
    let (mut td, mut tt) = (Vec::new(), Vec::new());
    for s in scenes.scenes.iter().take(n) {
        let Ok((mesh, others, _)) = crate::evaluate::scene_meshes(s, base)? else {
            continue;
        };
        // Rendered and planned as `evaluate`'s run `trial` does (its options, its seed).
        let seed = crate::evaluate::scene_seed(s, trial);
        let scene = crate::evaluate::render_scene(s, &mesh, &others, seed)?;
        let target = crate::evaluate::scene_target(s, &mesh)?;
        let run = |search: Search| -> Result<(f64, String), Error> {
            let opts = PlanOptions {
                search,
                target: Some(target),
                ..evaluate_options(seed)
            };
            let t0 = Instant::now();
            let c = plan(
                &scene,
                &dict,
                &robot,
                &start,
                &opts,
                &protograsp::progress::Silent,
            )?;
            let t = t0.elapsed().as_secs_f64();
            let v = serde_json::to_value(c.verdict).unwrap_or_default();
            let e = serde_json::to_value(c.expected).unwrap_or_default();
            Ok((
                t,
                format!(
                    "{} {}",
                    v.as_str().unwrap_or("?"),
                    e.as_str().unwrap_or("-")
                ),
            ))
        };
        let (a, va) = run(Search::DEFAULT)?;
        let (b, vb) = run(Search::THOROUGH)?;
        let phases = plan_phases(
            &scene,
            &dict,
            &robot,
            &start,
            &PlanOptions {
                target: Some(target),
                ..evaluate_options(seed)
            },
        )?;
        println!(
            "| {} | {a:.2} | {b:.2} | {:.2} | {va} | {vb} | {phases} |",
            s.name,
            a / b
        );
        td.push(a);
        tt.push(b);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let (a, b) = (med(&mut td), med(&mut tt));
    println!(
        "median: default {a:.2} s, thorough {b:.2} s, ratio {:.2}",
        a / b
    );
    Ok(())
}

/// The plan options `evaluate` plans a scene rendered with `seed` with (the default
/// execution options; the caller sets the target and the search).
fn evaluate_options(seed: u64) -> protograsp::plan::PlanOptions {
    crate::robot_cmd::plan_options(
        &crate::robot_cmd::ExecOptions {
            seed,
            ..Default::default()
        },
        seed,
        protograsp::plan::Selection::Preview,
    )
}

/// Where the default plan of `scene` spends its time, stage by stage (the same plan as
/// [`protograsp::plan::plan`], driven through its steps): "standard 0.12 + 0.08, wide ...",
/// each stage's fit seconds, then its preview seconds.
fn plan_phases(
    scene: &protograsp::snapshot::Scene,
    dict: &protograsp::dictionary::Dictionary,
    robot: &protograsp::plan::Robot,
    start: &[f64; protograsp::wire::DOF],
    opts: &protograsp::plan::PlanOptions,
) -> Result<String, Error> {
    use protograsp::plan::{candidate_params, fallback_plans, plan_start, Step};
    let silent = &protograsp::progress::Silent;
    // The standard fit alone (plan_start repeats it, then previews).
    let k = opts
        .target
        .and_then(|t| scene.object_nearest(DVec3::from_array(t)));
    let view = match k {
        Some(k) => protograsp::fit::SnapshotView::of_object(scene, k),
        None => protograsp::fit::SnapshotView::new(scene),
    };
    let t0 = Instant::now();
    protograsp::fit::fit(
        dict,
        &view,
        &robot.arm,
        &candidate_params(opts.seed, &opts.search),
        silent,
    )?;
    let fit = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let mut step = plan_start(scene, dict, robot, start, opts, silent)?;
    let mut out = format!(
        "standard {fit:.2} + {:.2}",
        t0.elapsed().as_secs_f64() - fit
    );
    while let Step::Needs(pending) = step {
        let kind = pending.needs();
        let t0 = Instant::now();
        let plans = fallback_plans(scene, dict, robot, opts, kind, silent)?;
        let fit = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        step = pending.resume(scene, robot, start, opts, kind, plans)?;
        out.push_str(&format!(
            ", {} {fit:.2} + {:.2}",
            format!("{kind:?}").to_lowercase(),
            t0.elapsed().as_secs_f64()
        ));
    }
    Ok(out)
}
