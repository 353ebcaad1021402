use protograsp::geometry::Pose;
use protograsp::kinematics::{Chain, IkOptions};
use protograsp::rng::Rng;
#[test]
#[ignore]
fn tune() {
    let c = Chain::iiwa7().unwrap();
    let mut rng = Rng::new(1);
    let n = 1000;
    let targets: Vec<Pose> = (0..n).map(|_| c.forward(&c.random_configuration(&mut rng)).unwrap()).collect();
    for rw in [0.1, 0.2, 0.3, 0.5, 1.0] {
        for maxit in [30usize, 50, 100] {
            let opts = IkOptions { rotation_weight: rw, max_iterations: maxit, ..IkOptions::default() };
            let start = std::time::Instant::now();
            let (mut ok, mut iters, mut attempts) = (0, 0, 0);
            for (i, t) in targets.iter().enumerate() {
                if let Ok(s) = c.inverse(t, None, &IkOptions { seed: i as u64, ..opts }) {
                    ok += 1; iters += s.iterations; attempts += s.attempts;
                }
            }
            let dt = start.elapsed().as_secs_f64();
            println!("rw {rw} maxit {maxit}: {ok}/{n} {:.1} us, {:.1} it, {:.2} att, {:.2} us/it", 1e6*dt/n as f64, iters as f64/ok as f64, attempts as f64/ok as f64, 1e6*dt/iters as f64);
        }
    }
}
