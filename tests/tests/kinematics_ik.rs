//! Inverse kinematics of the iiwa: round trips, limits, refusal, determinism, preference.
//!
//! The timing figures come from the ignored test `ik_speed` (run
//! `cargo test --release -p protograsp-tests --test kinematics_ik -- --ignored --nocapture`).

use protograsp::geometry::{DVec3, Pose};
use protograsp::kinematics::{Chain, IkOptions};
use protograsp::rng::Rng;
use protograsp::ErrorKind;

fn err(c: &Chain, q: &[f64], t: &Pose) -> (f64, f64) {
    let r = c.forward(q).unwrap();
    ((r.t - t.t).length(), r.angle_to(t))
}

#[test]
fn round_trips_on_200_random_reachable_poses() {
    let c = Chain::iiwa7().unwrap();
    let opts = IkOptions::default();
    let mut rng = Rng::new(2024);
    let mut ok = 0;
    for i in 0..200 {
        let q = c.random_configuration(&mut rng);
        let t = c.forward(&q).unwrap();
        assert!(c.may_reach(&t));
        match c.inverse(&t, None, &IkOptions { seed: i, ..opts }) {
            Ok(s) => {
                c.check_limits(&s.q).unwrap();
                let (pe, re) = err(&c, &s.q, &t);
                assert!(pe <= 1e-4 && re <= 1e-3 + 1e-9, "pose {i}: {pe} m {re} rad");
                assert!((pe - s.position_error).abs() < 1e-12);
                ok += 1;
            }
            Err(e) => {
                assert_eq!(e.kind(), ErrorKind::NoConvergence);
                eprintln!("pose {i} not solved: {e}");
            }
        }
    }
    assert!(ok >= 198, "success {ok}/200");
}

#[test]
fn refuses_unreachable_poses() {
    let c = Chain::iiwa7().unwrap();
    let opts = IkOptions::default();
    let mut rng = Rng::new(5);
    for _ in 0..20 {
        let dir = rng.unit_vec3();
        let t = Pose::new(
            rng.uniform_rotation(),
            DVec3::new(0.0, 0.0, 0.34) + 2.0 * dir,
        );
        assert!(!c.may_reach(&t));
        let e = c.inverse(&t, None, &opts).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NoConvergence);
        assert!(e.message().contains("out of reach"), "{e}");
    }
    // Within the distance bounds but impossible (flange pointing at the base through the
    // shoulder, wrist centre right at the minimum distance): refused after the attempts.
    let t = Pose::new(
        protograsp::geometry::DQuat::from_rotation_x(std::f64::consts::PI),
        DVec3::new(0.0, 0.0, 0.34 + 0.41 - 0.126),
    );
    let e = c
        .inverse(
            &t,
            None,
            &IkOptions {
                max_attempts: 5,
                ..opts
            },
        )
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NoConvergence, "{e}");
}

#[test]
fn deterministic_for_a_seed() {
    let c = Chain::iiwa7().unwrap();
    let mut rng = Rng::new(9);
    for _ in 0..10 {
        let t = c.forward(&c.random_configuration(&mut rng)).unwrap();
        let o = IkOptions {
            seed: 77,
            ..IkOptions::default()
        };
        let a = c.inverse(&t, None, &o).unwrap();
        let b = c.inverse(&t, None, &o).unwrap();
        assert_eq!(a, b);
    }
}

#[test]
fn prefers_the_solution_nearest_the_preferred_configuration() {
    let c = Chain::iiwa7().unwrap();
    let mut rng = Rng::new(41);
    let opts = IkOptions::default();
    let (mut near, mut total) = (0, 0);
    for _ in 0..30 {
        let q0 = c.random_configuration(&mut rng);
        // Target a small motion away from q0 (clamped into the limits).
        let mut q1: Vec<f64> = q0.iter().map(|v| v + 0.1 * (rng.uniform() - 0.5)).collect();
        c.clamp(&mut q1);
        let t = c.forward(&q1).unwrap();
        let s = c.inverse(&t, Some(&q0), &opts).unwrap();
        let d: f64 =
            s.q.iter()
                .zip(&q0)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        total += 1;
        if d < 0.2 {
            near += 1;
        }
        assert_eq!(s.attempts, 1, "started from the preference");
    }
    assert!(near >= 28, "{near}/{total} solutions near the preference");
}

#[test]
fn bad_inputs_are_typed_errors() {
    let c = Chain::iiwa7().unwrap();
    let t = c.forward(&[0.1, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0]).unwrap();
    let o = IkOptions::default();
    let mut nan = t;
    nan.t.x = f64::NAN;
    assert_eq!(
        c.inverse(&nan, None, &o).unwrap_err().kind(),
        ErrorKind::NonFinite
    );
    assert_eq!(
        c.inverse(&t, Some(&[0.0; 3]), &o).unwrap_err().kind(),
        ErrorKind::Mismatch
    );
    let bad = IkOptions {
        position_tolerance: -1.0,
        ..o
    };
    assert_eq!(
        c.inverse(&t, None, &bad).unwrap_err().kind(),
        ErrorKind::InvalidParameter
    );
    let bad = IkOptions {
        max_attempts: 0,
        ..o
    };
    assert_eq!(
        c.inverse(&t, None, &bad).unwrap_err().kind(),
        ErrorKind::InvalidParameter
    );
    // A preferred configuration outside the limits is clamped, not refused.
    let s = c.inverse(&t, Some(&[9.0; 7]), &o).unwrap();
    c.check_limits(&s.q).unwrap();
}

/// Timing and success figures (release): mean time per reachable pose, per refused pose.
#[test]
#[ignore]
fn ik_speed() {
    let start = std::time::Instant::now();
    let c = Chain::iiwa7().unwrap();
    println!(
        "Chain::iiwa7(): {:.2} ms (parse + reach bounds)",
        1e3 * start.elapsed().as_secs_f64()
    );
    let start = std::time::Instant::now();
    let h = protograsp::kinematics::Sdh::new().unwrap();
    println!("Sdh::new(): {:.2} ms", 1e3 * start.elapsed().as_secs_f64());
    let start = std::time::Instant::now();
    for _ in 0..1000 {
        std::hint::black_box(c.forward(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]).unwrap());
    }
    println!("forward: {:.3} us", 1e3 * start.elapsed().as_secs_f64());
    drop(h);
    let opts = IkOptions::default();
    let mut rng = Rng::new(1);
    let n = 10_000;
    let targets: Vec<Pose> = (0..n)
        .map(|_| c.forward(&c.random_configuration(&mut rng)).unwrap())
        .collect();
    let start = std::time::Instant::now();
    let (mut ok, mut iters, mut attempts) = (0, 0, 0);
    let mut hist = [0usize; 21];
    for (i, t) in targets.iter().enumerate() {
        if let Ok(s) = c.inverse(
            t,
            None,
            &IkOptions {
                seed: i as u64,
                ..opts
            },
        ) {
            ok += 1;
            iters += s.iterations;
            attempts += s.attempts;
            hist[s.attempts.min(20)] += 1;
        }
    }
    let dt = start.elapsed().as_secs_f64();
    println!("attempts used (1..20): {:?}", &hist[1..]);
    println!(
        "reachable: {ok}/{n} solved ({:.2} %), mean {:.1} us per pose, {:.1} iterations, {:.2} attempts",
        100.0 * ok as f64 / n as f64,
        1e6 * dt / n as f64,
        iters as f64 / ok as f64,
        attempts as f64 / ok as f64
    );
    // With a preferred configuration near the answer (tracking).
    let qs: Vec<Vec<f64>> = (0..n).map(|_| c.random_configuration(&mut rng)).collect();
    let start = std::time::Instant::now();
    let mut ok2 = 0;
    for q in &qs {
        let mut q1: Vec<f64> = q.iter().map(|v| v + 0.2 * (rng.uniform() - 0.5)).collect();
        c.clamp(&mut q1);
        let t = c.forward(&q1).unwrap();
        if c.inverse(&t, Some(q), &opts).is_ok() {
            ok2 += 1;
        }
    }
    let dt2 = start.elapsed().as_secs_f64();
    println!(
        "seeded near the answer: {ok2}/{n}, mean {:.1} us per pose",
        1e6 * dt2 / n as f64
    );
    // Far poses (pre-check) and random poses in a 1.6 m box around the base (a mix).
    let start = std::time::Instant::now();
    for i in 0..n {
        let t = Pose::new(
            rng.uniform_rotation(),
            DVec3::new(2.0, 0.0, 0.0) + rng.normal_vec3(0.1),
        );
        assert!(c
            .inverse(
                &t,
                None,
                &IkOptions {
                    seed: i as u64,
                    ..opts
                }
            )
            .is_err());
    }
    println!(
        "far poses: mean {:.3} us per refusal",
        1e6 * start.elapsed().as_secs_f64() / n as f64
    );
    let m = 300;
    let start = std::time::Instant::now();
    let mut ok3 = 0;
    for i in 0..m {
        let p = DVec3::new(
            rng.uniform() * 1.6 - 0.8,
            rng.uniform() * 1.6 - 0.8,
            rng.uniform() * 1.2,
        );
        let t = Pose::new(rng.uniform_rotation(), p);
        if c.inverse(
            &t,
            None,
            &IkOptions {
                seed: i as u64,
                ..opts
            },
        )
        .is_ok()
        {
            ok3 += 1;
        }
    }
    println!(
        "random poses in the workspace box: {ok3}/{m} solved, mean {:.1} us per pose",
        1e6 * start.elapsed().as_secs_f64() / m as f64
    );
}
