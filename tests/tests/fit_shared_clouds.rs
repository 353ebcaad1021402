//! Every real cloud in ../shared/data/clouds (Kinect mOSD scans and PCL test clouds, no camera
//! pose known) gets a plan or a clear refusal. Reads ../shared/data: skips when it is absent.

use protograsp::dictionary::Dictionary;
use protograsp::fit::{fit_snapshot, FitParams};
use protograsp::io::read_cloud_file;
use protograsp::progress::Silent;
use protograsp::ErrorKind;

fn dictionary() -> Dictionary {
    use protograsp::grasp::DemoSet;
    use protograsp::io::read_mesh_file;
    use protograsp::kinematics::Sdh;
    use protograsp::learn::{learn, LearnParams};
    let data = protograsp_tests::data_dir();
    let set =
        DemoSet::from_json(&std::fs::read_to_string(data.join("demos.json")).unwrap()).unwrap();
    let meshes: Vec<_> = set
        .demos
        .iter()
        .map(|d| read_mesh_file(&data.join(&d.object)).unwrap())
        .collect();
    let refs: Vec<_> = meshes.iter().collect();
    let sdh = Sdh::new().unwrap();
    let boxes = |p, o| sdh.finger_boxes_opened(p, o);
    let mut p = LearnParams::default();
    p.dissimilarity.perturbations = 10;
    p.dissimilarity.samples = 300;
    learn(&set.demos, &refs, &boxes, &p, &Silent).unwrap().0
}

#[test]
fn every_real_cloud_gets_a_plan_or_a_clear_answer() {
    let Some(shared) = protograsp_tests::shared_data("clouds") else {
        eprintln!(
            "skipping: <repo>/../shared/data/clouds is absent (this test reads ../shared/data)"
        );
        return;
    };
    let dict = dictionary();
    let mut params = FitParams::default();
    params.anneal.steps = 300;
    let mut planned = 0;
    for p in protograsp_tests::files_below(&shared, &|p| p.extension().is_some_and(|e| e == "pcd"))
    {
        let cloud = read_cloud_file(&p).unwrap();
        match fit_snapshot(&dict, &cloud, None, &params, &Silent) {
            Ok((r, _)) => match &r.best {
                Some(b) => {
                    assert_eq!(b.joints.len(), 7);
                    planned += 1;
                }
                None => assert!(
                    r.reason.is_some(),
                    "{}: null plan without a reason",
                    p.display()
                ),
            },
            // Object-only clouds (milk.pcd) have no table to plan against.
            Err(e) => assert_eq!(e.kind(), ErrorKind::NoConvergence, "{}: {e}", p.display()),
        }
    }
    // The ten mOSD table-top scans and the two PCL table scenes have objects within reach.
    assert!(planned >= 10, "only {planned} clouds got a plan");
}
