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
    let qs: Vec<Vec<f64>> = (0..n).map(|_| c.random_configuration(&mut rng)).collect();
    let start = std::time::Instant::now();
    for q in &qs { std::hint::black_box(c.forward(q).unwrap()); }
    println!("fk {:.3} us", 1e6*start.elapsed().as_secs_f64()/n as f64);
    for rw in [0.3] {
        for maxit in [100usize] {
            let opts = IkOptions { rotation_weight: rw, max_iterations: maxit, ..IkOptions::default() };
            protograsp::kinematics::ik::TRIALS.store(0, std::sync::atomic::Ordering::Relaxed);
            let start = std::time::Instant::now();
            let (mut ok, mut iters, mut attempts) = (0, 0, 0);
            for (i, t) in targets.iter().enumerate() {
                if let Ok(s) = c.inverse(t, None, &IkOptions { seed: i as u64, ..opts }) {
                    ok += 1; iters += s.iterations; attempts += s.attempts;
                }
            }
            let dt = start.elapsed().as_secs_f64();
            let tr = protograsp::kinematics::ik::TRIALS.load(std::sync::atomic::Ordering::Relaxed);
            use protograsp::kinematics::ik::{OK_IT, FAIL_IT, FAIL_N};
            let (a, b, c2) = (OK_IT.swap(0, std::sync::atomic::Ordering::Relaxed), FAIL_IT.swap(0, std::sync::atomic::Ordering::Relaxed), FAIL_N.swap(0, std::sync::atomic::Ordering::Relaxed));
            println!("ok-attempt it {:.1}, failed attempts {} x {:.1} it", a as f64 / ok as f64, c2, b as f64 / c2.max(1) as f64);
            println!("rw {rw} maxit {maxit}: {ok}/{n} {:.1} us, {:.1} it, {:.2} att, {:.2} us/it, trials/it {:.2}", 1e6*dt/n as f64, iters as f64/ok as f64, attempts as f64/ok as f64, 1e6*dt/iters as f64, tr as f64/iters as f64);
        }
    }
}
#[test]
#[ignore]
fn micro() {
    use protograsp::geometry::{DQuat, DVec3};
    let n = 1_000_000;
    let start = std::time::Instant::now();
    let mut acc = 0.0;
    for i in 0..n { let (s, c) = (i as f64 * 1e-6).sin_cos(); acc += s + c; }
    println!("sincos {:.1} ns {acc}", 1e9*start.elapsed().as_secs_f64()/n as f64);
    let start = std::time::Instant::now();
    let mut q = DQuat::IDENTITY;
    for i in 0..n { q = (q * DQuat::from_axis_angle(DVec3::Z, i as f64 * 1e-6)).normalize(); }
    println!("axis_angle+mul+norm {:.1} ns {q}", 1e9*start.elapsed().as_secs_f64()/n as f64);
    let start = std::time::Instant::now();
    let mut p = Pose::IDENTITY;
    let o = Pose::new(DQuat::from_rotation_x(0.3), DVec3::new(0.1, 0.2, 0.3));
    for _ in 0..n { p = p.mul_pose(&o); }
    println!("mul_pose {:.1} ns {:?}", 1e9*start.elapsed().as_secs_f64()/n as f64, p.t);
}
